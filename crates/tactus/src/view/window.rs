//! The window of `tactus view`: winit events, the wgpu surface, the scene renderer, the egui panel and
//! the mouse as a 6-DoF pseudo-device. Runs on the main thread; the simulation runs on its own thread
//! ([`super::session`]) and the haptic loop on another (tactus-haptics), so a slow frame slows neither.
//! The frames are paced ([`super::pacing`]): at most `--max-fps`, fewer and smaller when the simulation
//! falls behind real time; between frames the event loop waits (`ControlFlow::WaitUntil`).

use std::path::PathBuf;
use std::time::Instant;

use glam::DVec3;
use tactus_haptics::{PointerTarget, Pose};
use tactus_render::{
    wgpu, BodyTable, Camera, DeviceFrame, DeviceParticles, Frame, Orbit, Readback, RenderParticles, WallMode,
};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, ModifiersState, NamedKey};
use winit::window::WindowId;

use super::gesture;
use super::gfx::{save_png, scene_region, Gfx};
use super::pacing::{Change, Pacer, SimLoad};
use super::panel::{self, FrameInfo, Panel, PanelAction};
use super::session::{self, Command, ProxyDriver, SimHandle, Snapshot};
use super::shared_gpu::SharedGpu;
use crate::surfaces::DeviceDraw;
use super::{ViewOptions, ViewReport};

/// Opens the window on `scene` and runs until it is closed (or `exit_after` passes).
pub fn view(scene: tactus_scene::Scene, opts: &ViewOptions) -> Result<ViewReport, String> {
    let (model, state) = scene.build().map_err(|e| e.to_string())?;
    let bodies = crate::render_cmd::body_table(&model);
    // The scene is drawn in the part of the window the panel leaves free (its own viewport), so the
    // default camera frames it there and orbiting turns about the centre of what is visible.
    let (width, height) = scene_region(opts.size.0, opts.size.1, 1.0);
    let aspect = width as f32 / height as f32;
    let see_through = |b: usize| opts.walls != WallMode::Solid && crate::render_cmd::is_wall(&scene.desc, &model, b);
    let camera = crate::render_cmd::scene_camera(&model, &state, aspect, opts.camera.as_deref(), &see_through)?;
    let (lo, hi) = crate::render_cmd::particle_bounds(&state.position);
    let orbit = Orbit::from_camera(&camera, (hi - lo).length() * 0.5);
    let surfaces = crate::surfaces::BodySurfaces::new(&scene.desc, &model, &state);
    let (driver, pointer) = match (&opts.device, session::pointer_proxy(&scene, opts.proxy.as_deref())) {
        (Some(spec), _) => (ProxyDriver::Device(tactus_haptics::DeviceSpec::parse(spec).map_err(|e| e.to_string())?), None),
        (None, Some(_)) => {
            let target = PointerTarget::new(Pose::IDENTITY);
            (ProxyDriver::Pointer(target.clone()), Some(target))
        }
        (None, None) => (ProxyDriver::None, None),
    };
    // The event loop first: without a display there is no point starting the simulation.
    let event_loop = EventLoop::new().map_err(|e| {
        format!("cannot open a window ({e}); is DISPLAY set? For output without a window use `tactus render`")
    })?;
    // With --backend gpu the device is opened first, and the backend runs on it: the window draws the
    // particles from the backend's buffers (docs/gpu.md).
    let shared = match crate::driver::BackendChoice::chosen() {
        crate::driver::BackendChoice::Gpu => Some(SharedGpu::open()?),
        crate::driver::BackendChoice::Cpu => None,
    };
    let device = shared.as_ref().map(|g| (g.device.clone(), g.queue.clone()));
    let sim = session::spawn_on(scene.clone(), driver, opts.proxy.clone(), opts.paused, device)?;
    let title = format!("tactus view: {}", scene.path.display());
    let mut app = App {
        opts: opts.clone(),
        title,
        gfx: None,
        sim: Some(sim),
        shared,
        device_draw: None,
        bodies,
        surfaces,
        rest_position: model.particles().rest_position.to_vec(),
        show_particles: false,
        walls: opts.walls,
        particle_body: model.particles().body.to_vec(),
        spacing: model.solver().spacing,
        home: orbit,
        orbit,
        pointer,
        target: Pose::IDENTITY,
        panel: Panel::new(opts.device.is_none()),
        snapshot: Snapshot::default(),
        generation: u64::MAX,
        mouse: MouseState::default(),
        started: None,
        frames: 0,
        frame_ms: 0.0,
        frame_ms_total: 0.0,
        error: None,
        screenshot_saved: None,
        proxy_path: None,
        pacer: Pacer::new(opts.pacing),
        next_frame: Instant::now(),
        rate_window: 0,
        paced_from: None,
        drawn_fps: 0.0,
    };
    // No busy redraws: the loop sleeps until the next frame is due or an event comes (about_to_wait).
    event_loop.set_control_flow(ControlFlow::Wait);
    event_loop.run_app(&mut app).map_err(|e| format!("window event loop: {e}"))?;
    let totals = app.sim.take().map(SimHandle::stop).unwrap_or_default();
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    Ok(ViewReport {
        frames: app.frames,
        mean_frame_ms: app.frame_ms_total / app.frames.max(1) as f64,
        window_s: app.started.map_or(0.0, |t| t.elapsed().as_secs_f64()),
        paced_fps: app.pacer.fps(),
        render_scale: app.pacer.scale(),
        totals,
        adapter: app.gfx.as_ref().map(|g| g.adapter.clone()).unwrap_or_default(),
        screenshot: app.screenshot_saved,
        proxy: app.proxy_path.map(|(b, start, end)| (model.bodies()[b].name.clone(), start, end)),
    })
}

#[derive(Default)]
struct MouseState {
    position: Option<(f64, f64)>,
    left: bool,
    right: bool,
    middle: bool,
    modifiers: ModifiersState,
}

struct App {
    opts: ViewOptions,
    title: String,
    gfx: Option<Gfx>,
    sim: Option<SimHandle>,
    /// With --backend gpu: the device the backend runs on, which the window draws with.
    shared: Option<SharedGpu>,
    device_draw: Option<DeviceDraw>,
    bodies: BodyTable,
    /// The bodies' surfaces (rigid, static, skinned deformable) and the rest positions they are bound to.
    surfaces: crate::surfaces::BodySurfaces,
    rest_position: Vec<glam::Vec3>,
    /// Key P: particles instead of surfaces.
    show_particles: bool,
    /// Key W: camera-facing container walls solid, translucent or hidden.
    walls: WallMode,
    particle_body: Vec<u32>,
    spacing: f32,
    /// The camera the view started with (key F returns to it).
    home: Orbit,
    orbit: Orbit,
    /// The mouse's pseudo-device target (None when a device or nothing drives the proxy).
    pointer: Option<PointerTarget>,
    /// The window's copy of the pointer target.
    target: Pose,
    panel: Panel,
    snapshot: Snapshot,
    generation: u64,
    mouse: MouseState,
    started: Option<Instant>,
    frames: u64,
    frame_ms: f64,
    frame_ms_total: f64,
    error: Option<String>,
    screenshot_saved: Option<PathBuf>,
    /// The proxy's body and its centre of mass in the first and the latest frame.
    proxy_path: Option<(usize, DVec3, DVec3)>,
    /// The frame rate and render scale, adapted to the simulation's rate windows.
    pacer: Pacer,
    /// When the next frame is due.
    next_frame: Instant,
    /// The simulation's last rate window the pacer saw.
    rate_window: u64,
    /// The instant and frame count at the pacer's last update (the frame rate drawn since).
    paced_from: Option<(Instant, u64)>,
    /// Frames drawn per second between the pacer's last two updates.
    drawn_fps: f64,
}

impl App {
    fn send(&self, c: Command) {
        if let Some(s) = &self.sim {
            s.send(c);
        }
    }

    fn fail(&mut self, el: &ActiveEventLoop, e: String) {
        self.error.get_or_insert(e);
        el.exit();
    }

    fn camera(&self) -> Camera {
        self.orbit.camera()
    }

    fn viewport_height(&self) -> f32 {
        self.gfx.as_ref().map_or(self.opts.size.1, |g| g.config.height) as f32
    }

    /// Whether mouse gestures drive the proxy (else the camera).
    fn drives_proxy(&self) -> bool {
        self.pointer.is_some() && self.panel.mouse_drives_proxy && self.snapshot.proxy.is_some() && self.snapshot.error.is_none()
    }

    fn set_target(&mut self, pose: Pose) {
        if let Some(p) = &self.pointer {
            self.target = pose;
            p.set(pose);
        }
    }

    /// Copies the newest snapshot (a short lock; the simulation never waits for it).
    fn refresh(&mut self) {
        let Some(sim) = &self.sim else { return };
        {
            let shared = sim.snapshot.lock().unwrap_or_else(|e| e.into_inner());
            if shared.serial == self.snapshot.serial {
                return;
            }
            self.snapshot.clone_from(&shared);
        }
        if self.snapshot.generation != self.generation {
            // A new world (start or reset): the sliders show its materials, the pointer starts on the proxy.
            self.generation = self.snapshot.generation;
            self.panel.sync_materials(&self.snapshot.materials);
            if let Some(p) = &self.pointer {
                self.target = p.get();
            }
        }
    }

    /// At a new rate window of the simulation: the pacer's next frame rate and scale (the scene's image
    /// resized when the scale changed).
    fn pace(&mut self) -> Result<(), String> {
        if self.snapshot.rate_window == self.rate_window {
            return Ok(());
        }
        self.rate_window = self.snapshot.rate_window;
        let now = Instant::now();
        let (since, frames) = self.paced_from.replace((now, self.frames)).unwrap_or((now, self.frames));
        let (wall, drawn) = ((now - since).as_secs_f64(), self.frames - frames);
        if drawn == 0 || wall <= 0.0 {
            return Ok(());
        }
        self.drawn_fps = drawn as f64 / wall;
        let s = &self.snapshot;
        let load = SimLoad { real_time_factor: s.real_time_factor, busy: s.busy, running: !s.paused && s.error.is_none() };
        if matches!(self.pacer.update(load, wall / drawn as f64), Change::Lowered { scale: true } | Change::Raised { scale: true }) {
            if let Some(g) = self.gfx.as_mut() {
                g.fit_image(self.pacer.scale())?;
            }
        }
        Ok(())
    }

    fn handle_key(&mut self, el: &ActiveEventLoop, key: &Key) {
        match key {
            Key::Named(NamedKey::Space) => self.send(Command::Pause(!self.snapshot.paused)),
            Key::Named(NamedKey::ArrowRight) => self.send(Command::Step),
            Key::Named(NamedKey::Tab) => self.panel.mouse_drives_proxy = !self.panel.mouse_drives_proxy,
            Key::Named(NamedKey::Escape) => el.exit(),
            Key::Character(c) => match c.as_str() {
                "n" | "N" => self.send(Command::Step),
                "r" | "R" => self.send(Command::Reset),
                "f" | "F" => self.orbit = self.home,
                "p" | "P" => self.show_particles = !self.show_particles,
                "w" | "W" => self.walls = self.walls.next(),
                "q" | "Q" => el.exit(),
                _ => {}
            },
            _ => {}
        }
    }

    fn handle_drag(&mut self, dx: f32, dy: f32) {
        let shift = self.mouse.modifiers.shift_key();
        let alt = self.mouse.modifiers.alt_key();
        let h = self.viewport_height();
        let camera = self.camera();
        if self.drives_proxy() && !alt {
            if self.mouse.left && !shift {
                let t = gesture::drag(&camera, h, self.target, dx, dy);
                self.set_target(t);
                return;
            }
            if self.mouse.right {
                let t = gesture::rotate(&camera, self.target, dx, dy);
                self.set_target(t);
                return;
            }
            if self.mouse.middle {
                if shift {
                    self.orbit.pan(dx, dy, h);
                } else {
                    self.orbit.orbit(dx, dy);
                }
            }
            return;
        }
        // Camera: left (or Alt+left) orbits, right, middle or Shift+left pans.
        if (self.mouse.left && shift) || self.mouse.right || self.mouse.middle {
            self.orbit.pan(dx, dy, h);
        } else if self.mouse.left {
            self.orbit.orbit(dx, dy);
        }
    }

    fn handle_wheel(&mut self, notches: f32) {
        let zoom = self.mouse.modifiers.control_key() || self.mouse.modifiers.shift_key();
        if self.drives_proxy() && !zoom {
            let t = gesture::wheel(&self.camera(), self.target, notches, gesture::wheel_step(self.spacing));
            self.set_target(t);
        } else {
            self.orbit.zoom(notches);
        }
    }

    fn redraw(&mut self, el: &ActiveEventLoop) {
        self.refresh();
        let started = *self.started.get_or_insert_with(Instant::now);
        if let Err(e) = self.pace() {
            return self.fail(el, e);
        }
        // The next frame is due one interval after this one starts (at once if this one takes longer).
        self.next_frame = Instant::now() + self.pacer.interval();
        // A caught SIGINT/SIGTERM/SIGHUP (with a device) closes the window too, after the device got zero.
        let finishing = self.opts.exit_after.is_some_and(|s| started.elapsed().as_secs_f64() >= s) || tactus_haptics::interrupted();
        let camera = self.camera();
        let overlay = panel::Overlay::new(&self.snapshot, &camera, self.pointer.as_ref().map(|_| self.target));
        let frame_start = Instant::now();
        let Some(g) = self.gfx.as_mut() else { return };
        let frame = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return,
            _ => {
                // Lost or outdated (resized underneath us): configure again and try next frame.
                g.surface.configure(&g.device, &g.config);
                return;
            }
        };
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor::default());
        let particles = RenderParticles { positions: &self.snapshot.positions, body: &self.particle_body };
        let region = scene_region(g.config.width, g.config.height, g.window.scale_factor() as f32);
        // With --backend gpu: the particles from the backend's buffers (a new backend after a reset).
        DeviceDraw::follow(&mut self.device_draw, &self.snapshot.draw);
        if let Some(d) = &mut self.device_draw {
            g.renderer.settings.show_particles = self.show_particles;
            g.renderer.settings.walls = self.walls;
            let (surfaces, skins) = d.surfaces(&self.surfaces, &self.snapshot.rigid_poses);
            let scene = DeviceFrame {
                particles: DeviceParticles { positions: &d.source.position, body: &self.particle_body },
                surfaces: &surfaces,
                // (The torn edges are the device skins' own: none from the host.)
                edges: RenderParticles { positions: &[], body: &[] },
                skins: &skins,
            };
            let drawn =
                g.renderer.render_device_into(&view, region, &scene, &self.bodies, &camera).map_err(|e| e.to_string());
            if let Err(e) = drawn {
                self.error = Some(format!("rendering: {e}"));
                el.exit();
                return;
            }
        } else if particles.positions.len() == particles.body.len() {
            g.renderer.settings.show_particles = self.show_particles;
            g.renderer.settings.walls = self.walls;
            if !self.show_particles && self.snapshot.rotations.len() == self.snapshot.positions.len() {
                self.surfaces.update(&self.rest_position, &self.snapshot.positions, &self.snapshot.rotations);
            }
            let surfaces = self.surfaces.instances(&self.snapshot.rigid_poses);
            let scene = Frame { particles, surfaces: &surfaces, edges: self.surfaces.edges() };
            if let Err(e) = g.renderer.render_frame_into(&view, region, &scene, &self.bodies, &camera) {
                self.error = Some(format!("rendering: {e}"));
                el.exit();
                return;
            }
        }
        // The panel and the overlay (proxy, device handle and the coupling spring between them).
        let input = g.egui_state.take_egui_input(&g.window);
        let mut actions: Vec<PanelAction> = Vec::new();
        let frame_info = FrameInfo { ms: self.frame_ms, fps: self.drawn_fps, paced_fps: self.pacer.fps(), scale: self.pacer.scale() };
        let (snapshot, panel_state, adapter) = (&self.snapshot, &mut self.panel, &g.adapter);
        let size = (g.config.width, g.config.height);
        let mut out = g.egui_ctx.run_ui(input, |ui| {
            overlay.draw(ui, region);
            actions = panel::show(ui, panel_state, snapshot, &frame_info, adapter);
        });
        g.egui_state.handle_platform_output(&g.window, std::mem::take(&mut out.platform_output));
        let jobs = g.egui_ctx.tessellate(std::mem::take(&mut out.shapes), out.pixels_per_point);
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas {
                g.egui_renderer.update_texture(&g.device, &g.queue, *id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: [g.config.width, g.config.height], pixels_per_point: out.pixels_per_point };
        let mut encoder = g.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("egui") });
        let extra = g.egui_renderer.update_buffers(&g.device, &g.queue, &mut encoder, &jobs, &screen);
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
                })],
                ..Default::default()
            });
            let mut pass = pass.forget_lifetime();
            g.egui_renderer.render(&mut pass, &jobs, &screen);
        }
        let shot = if finishing { self.opts.screenshot.clone() } else { None };
        let readback = shot.as_ref().map(|_| {
            let rb = Readback::new(&g.device, frame.texture.width(), frame.texture.height());
            rb.encode_copy(&mut encoder, &frame.texture);
            rb
        });
        g.queue.submit(extra.into_iter().chain([encoder.finish()]));
        for id in &out.textures_delta.free {
            g.egui_renderer.free_texture(id);
        }
        if let (Some(path), Some(rb)) = (shot, readback) {
            match rb.read(&g.device, g.config.format).map_err(|e| e.to_string()).and_then(|px| save_png(&path, px, rb.size())) {
                Ok(()) => self.screenshot_saved = Some(path),
                Err(e) => self.error = Some(format!("--screenshot: {e}")),
            }
        }
        g.window.pre_present_notify();
        g.queue.present(frame);
        let ms = frame_start.elapsed().as_secs_f64() * 1e3;
        if let Some(p) = &self.snapshot.proxy {
            let start = self.proxy_path.map_or(p.pose.position, |(_, s, _)| s);
            self.proxy_path = Some((p.body, start, p.pose.position));
        }
        if self.frames == 0 {
            eprintln!("view: window open, {}x{} on {}", size.0, size.1, g.adapter);
        }
        self.frames += 1;
        self.frame_ms_total += ms;
        self.frame_ms = if self.frames == 1 { ms } else { 0.9 * self.frame_ms + 0.1 * ms };
        for a in actions {
            match a {
                PanelAction::Send(c) => self.send(c),
                PanelAction::ResetCamera => self.orbit = self.home,
            }
        }
        if finishing {
            el.exit();
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        match Gfx::create(el, &self.opts, &self.title, self.shared.as_ref(), self.pacer.scale()) {
            Ok(mut g) => {
                // A software renderer starts at the pacing's floor and earns its frames back: started at
                // the cap, it took 2 s to come down in rate and 7.5 s more in scale, with the simulation
                // behind real time all along (docs/rendering.md, *Frame pacing*).
                if g.software && self.pacer.start_at_floor() {
                    if let Err(e) = g.fit_image(self.pacer.scale()) {
                        return self.fail(el, e);
                    }
                }
                g.window.request_redraw();
                self.gfx = Some(g);
            }
            Err(e) => self.fail(el, e),
        }
    }

    /// Between events: a frame when it is due, else sleep until it is (events wake the loop earlier:
    /// the mouse drives the proxy whatever the frame rate).
    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        let Some(g) = &self.gfx else { return };
        if Instant::now() >= self.next_frame {
            g.window.request_redraw();
            el.set_control_flow(ControlFlow::Wait);
        } else {
            el.set_control_flow(ControlFlow::WaitUntil(self.next_frame));
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(g) = self.gfx.as_mut() else { return };
        let consumed = g.egui_state.on_window_event(&g.window, &event).consumed;
        let over_panel = g.egui_ctx.is_pointer_over_egui() || g.egui_ctx.egui_wants_pointer_input();
        let typing = g.egui_ctx.egui_wants_keyboard_input();
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if size.width > 0 && size.height > 0 {
                    g.config.width = size.width;
                    g.config.height = size.height;
                    g.surface.configure(&g.device, &g.config);
                    if let Err(e) = g.fit_image(self.pacer.scale()) {
                        self.fail(el, e);
                        return;
                    }
                    g.window.request_redraw();
                }
            }
            WindowEvent::RedrawRequested => self.redraw(el),
            WindowEvent::ModifiersChanged(m) => self.mouse.modifiers = m.state(),
            WindowEvent::KeyboardInput { event, .. } if !consumed && !typing && event.state == ElementState::Pressed && !event.repeat => {
                self.handle_key(el, &event.logical_key);
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                // A press on the panel belongs to the panel; a release always ends our drag.
                if down && (consumed || over_panel) {
                    return;
                }
                match button {
                    MouseButton::Left => self.mouse.left = down,
                    MouseButton::Right => self.mouse.right = down,
                    MouseButton::Middle => self.mouse.middle = down,
                    _ => {}
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let now = (position.x, position.y);
                if let Some(last) = self.mouse.position.replace(now) {
                    if self.mouse.left || self.mouse.right || self.mouse.middle {
                        self.handle_drag((now.0 - last.0) as f32, (now.1 - last.1) as f32);
                    }
                }
            }
            WindowEvent::CursorLeft { .. } => self.mouse.position = None,
            WindowEvent::MouseWheel { delta, .. } if !consumed && !over_panel => {
                let notches = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => (p.y / 40.0) as f32,
                };
                self.handle_wheel(notches);
            }
            _ => {}
        }
    }
}
