//! The window's graphics: the winit window, its wgpu surface and device, the scene renderer and egui's
//! renderer ([`Gfx`]), and the sizes of the scene's part of the window and of its image.

use std::sync::Arc;

use tactus_render::{wgpu, Renderer};
use winit::event_loop::ActiveEventLoop;
use winit::window::Window;

use super::panel;
use super::shared_gpu::SharedGpu;
use super::ViewOptions;

pub(super) struct Gfx {
    pub(super) window: Arc<Window>,
    pub(super) surface: wgpu::Surface<'static>,
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub(super) config: wgpu::SurfaceConfiguration,
    pub(super) renderer: Renderer,
    pub(super) egui_ctx: egui::Context,
    pub(super) egui_state: egui_winit::State,
    pub(super) egui_renderer: egui_wgpu::Renderer,
    pub(super) adapter: String,
    /// The adapter rasterizes on the CPU (lavapipe, llvmpipe, SwiftShader): its frames take CPU from
    /// the simulation, so the pacing starts at its floor (`Pacer::start_at_floor`).
    pub(super) software: bool,
}

impl Gfx {
    /// The scene's image resized to the scene's region of the window at render scale `scale`.
    pub(super) fn fit_image(&mut self, scale: f32) -> Result<(), String> {
        let region = scene_region(self.config.width, self.config.height, self.window.scale_factor() as f32);
        let (w, h) = image_size(region, scale);
        self.renderer.resize(w, h).map_err(|e| format!("resizing: {e}"))
    }

    /// Opens the window (`opts.size`, `title`) and its surface, on the GPU backend's device when the
    /// simulation runs on one (`shared`), with the scene drawn at render scale `scale`.
    pub(super) fn create(el: &ActiveEventLoop, opts: &ViewOptions, title: &str, shared: Option<&SharedGpu>, scale: f32) -> Result<Gfx, String> {
        let attributes = Window::default_attributes()
            .with_inner_size(winit::dpi::PhysicalSize::new(opts.size.0, opts.size.1))
            .with_title(title.to_string());
        let window = Arc::new(el.create_window(attributes).map_err(|e| format!("cannot create the window: {e}"))?);
        let (surface, adapter, device, queue) = match shared {
            // The GPU backend's device: the window must be able to present from its adapter.
            Some(g) => {
                let surface =
                    g.instance.create_surface(window.clone()).map_err(|e| format!("cannot draw into the window: {e}"))?;
                if !g.adapter.is_surface_supported(&surface) {
                    return Err("--backend gpu: the GPU adapter cannot present to this window".into());
                }
                (surface, g.adapter.clone(), g.device.clone(), g.queue.clone())
            }
            None => {
                let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
                let surface =
                    instance.create_surface(window.clone()).map_err(|e| format!("cannot draw into the window: {e}"))?;
                let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::HighPerformance,
                    compatible_surface: Some(&surface),
                    ..Default::default()
                }))
                .map_err(|e| tactus_render::RenderError::NoAdapter(e.to_string()).to_string())?;
                let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
                    label: Some("tactus-view"),
                    required_limits: wgpu::Limits::default().using_resolution(adapter.limits()),
                    ..Default::default()
                }))
                .map_err(|e| format!("could not open the GPU device: {e}"))?;
                (surface, adapter, device, queue)
            }
        };
        let caps = surface.get_capabilities(&adapter);
        use wgpu::TextureFormat as F;
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| matches!(f, F::Bgra8UnormSrgb | F::Rgba8UnormSrgb))
            .or_else(|| caps.formats.iter().copied().find(|f| matches!(f, F::Bgra8Unorm | F::Rgba8Unorm)))
            .ok_or_else(|| format!("the window offers no 8-bit RGBA format (it offers {:?})", caps.formats))?;
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        if opts.screenshot.is_some() {
            if !caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
                return Err("--screenshot: this window surface cannot be read back (no COPY_SRC usage)".into());
            }
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let size = window.inner_size();
        let (width, height) = (size.width.max(1), size.height.max(1));
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            width,
            height,
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: Default::default(),
        };
        surface.configure(&device, &config);
        let region = scene_region(width, height, window.scale_factor() as f32);
        let (w, h) = image_size(region, scale);
        let renderer = Renderer::from_device(&adapter, device.clone(), queue.clone(), w, h, format).map_err(|e| e.to_string())?;
        let egui_ctx = egui::Context::default();
        let egui_state = egui_winit::State::new(egui_ctx.clone(), egui::ViewportId::ROOT, &window, Some(window.scale_factor() as f32), None, None);
        let egui_renderer = egui_wgpu::Renderer::new(&device, format, egui_wgpu::RendererOptions::default());
        let info = adapter.get_info();
        Ok(Gfx {
            window,
            surface,
            device,
            queue,
            config,
            renderer,
            egui_ctx,
            egui_state,
            egui_renderer,
            adapter: format!("{} ({:?})", info.name, info.backend),
            software: info.device_type == wgpu::DeviceType::Cpu,
        })
    }
}

/// The part of a `width` x `height` window (physical pixels) the scene is drawn in: left of the side
/// panel (`scale_factor` physical pixels per panel point), at least half the window.
pub(super) fn scene_region(width: u32, height: u32, scale_factor: f32) -> (u32, u32) {
    let panel = (panel::PANEL_WIDTH * scale_factor).round() as u32;
    (width.saturating_sub(panel).max(width / 2).max(1), height.max(1))
}

/// The size of the image drawn for a region at a render scale.
pub(super) fn image_size((w, h): (u32, u32), scale: f32) -> (u32, u32) {
    let s = if scale > 0.0 && scale <= 1.0 { scale } else { 1.0 };
    (((w as f32 * s).round() as u32).max(1), ((h as f32 * s).round() as u32).max(1))
}

/// Writes the pixels of a screenshot (RGBA8, the window is opaque whatever the surface's alpha says).
pub(super) fn save_png(path: &std::path::Path, mut pixels: Vec<u8>, (width, height): (u32, u32)) -> Result<(), String> {
    for px in pixels.chunks_exact_mut(4) {
        px[3] = 255;
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    image::save_buffer(path, &pixels, width, height, image::ColorType::Rgba8).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
