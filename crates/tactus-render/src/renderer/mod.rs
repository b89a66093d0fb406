//! The wgpu passes. One frame, in order:
//!
//! 0. **shadow map**: the surfaces' depth from the key light;
//! 1. **opaque**: the surfaces (camera-facing wall parts left out unless walls are solid), and rigid and
//!    static particles without a surface as ray-cast sphere splats, into the scene colour and the shared
//!    depth buffer;
//! 2. **deformable surface**: deformable splats into a linear front-depth image and a colour image, depth
//!    tested (and written) against the shared depth, so rigid bodies in front hide them;
//! 3. **deformable smoothing** (the depth filter) and **deformable composite**: normals from the smoothed
//!    depth, shaded opaque into the scene colour; then the **translucent walls** into their own image;
//! 4. **fluid front depth**: fluid splats against a copy of the shared depth (front-most fluid surface in
//!    front of everything opaque);
//! 5. **fluid thickness** (half resolution): fluid splats added up (ray length inside each sphere up to the
//!    opaque surface, and optical depth per colour channel), occluded by reading the opaque depth;
//!    then blurred over about a particle (separable Gaussian);
//! 6. **fluid smoothing** (narrow-range filter of the front depth, or the former bilateral one);
//! 7. **fluid composite** into the output: normals from the smoothed depth, Fresnel (Schlick) mix of the
//!    reflected sky and the refracted scene behind, absorbed by thickness (Beer-Lambert), the translucent
//!    walls over it.
//!
//! Here: the [`Renderer`], its GPU data layouts and per-frame buffers. Each frame's uploads are in
//! [`frame`], the passes in [`passes`], the image-sized textures in [`targets`], the pipelines in
//! [`pipelines`].

use bytemuck::{Pod, Zeroable};

mod device;
mod frame;
mod passes;
mod pipelines;
mod skins;
mod targets;

use pipelines::Pipelines;
use targets::{texture, Targets};

use crate::readback::Readback;
use crate::{BodyTable, Camera, DeviceFrame, Frame, RenderError, RenderParticles, RenderSettings};
use device::DeviceSplats;
use skins::DeviceSkins;

/// Where a frame's particles are: host slices, or a buffer on the device.
#[derive(Clone, Copy)]
pub(super) enum Source<'a> {
    Host(&'a Frame<'a>),
    Device(&'a DeviceFrame<'a>),
}

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const HDR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
const LINEAR_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const ALBEDO_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// The read-back output: sRGB-encoded RGBA8.
const OUTPUT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view: [[f32; 4]; 4],
    proj: [[f32; 4]; 4],
    inv_view: [[f32; 4]; 4],
    viewport: [f32; 4],
    proj_params: [f32; 4],
    light_view: [f32; 4],
    splat: [f32; 4],
    splat_extra: [f32; 4],
    fluid: [f32; 4],
    background: [f32; 4],
    /// x, y: image pixels per output pixel (the final pass may draw the image scaled into a region of
    /// another size)
    output_map: [f32; 4],
    /// World to the key light's clip space (orthographic, over the scene).
    light_viewproj: [[f32; 4]; 4],
    /// x: shadow strength (0: no shadow casters this frame), y: one shadow-map texel in depth units.
    shadow: [f32; 4],
}

/// Side of the square shadow map of the key light, texels.
const SHADOW_SIZE: u32 = 2048;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FilterParams {
    direction: [i32; 2],
    _pad: [i32; 2],
}

/// Per-particle instance: centre and linear RGBA8 colour.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Instance {
    center: [f32; 3],
    color: [u8; 4],
}

/// Per-vertex data of a surface in world space: position, normal, the wall's outward direction and linear
/// RGBA8 colour (alpha 255 for a body's surface, 0 for a container wall, which may be cut away).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MeshVertex {
    position: [f32; 3],
    normal: [f32; 3],
    outward: [f32; 3],
    color: [u8; 4],
}

/// Which adapter the renderer runs on.
#[derive(Clone, Debug)]
pub struct RendererInfo {
    pub adapter_name: String,
    pub backend: String,
    pub device_type: String,
    /// True for a CPU (software) adapter such as lavapipe.
    pub software: bool,
}

/// A growable GPU buffer of `T` (vertices, instances or indices), rewritten every frame.
struct GrowBuffer<T: Pod> {
    buffer: wgpu::Buffer,
    capacity: usize,
    len: u32,
    label: &'static str,
    usage: wgpu::BufferUsages,
    _element: std::marker::PhantomData<T>,
}

type InstanceBuffer = GrowBuffer<Instance>;

impl<T: Pod> GrowBuffer<T> {
    fn new(device: &wgpu::Device, label: &'static str) -> Self {
        Self::with_usage(device, label, wgpu::BufferUsages::VERTEX)
    }

    fn with_usage(device: &wgpu::Device, label: &'static str, usage: wgpu::BufferUsages) -> Self {
        let capacity = 1024;
        let usage = usage | wgpu::BufferUsages::COPY_DST;
        Self {
            buffer: Self::create(device, label, capacity, usage),
            capacity,
            len: 0,
            label,
            usage,
            _element: std::marker::PhantomData,
        }
    }

    fn create(device: &wgpu::Device, label: &'static str, capacity: usize, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: (capacity * std::mem::size_of::<T>()) as u64,
            usage,
            mapped_at_creation: false,
        })
    }

    fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, data: &[T]) {
        if data.len() > self.capacity {
            self.capacity = data.len().next_power_of_two();
            self.buffer = Self::create(device, self.label, self.capacity, self.usage);
        }
        if !data.is_empty() {
            queue.write_buffer(&self.buffer, 0, bytemuck::cast_slice(data));
        }
        self.len = data.len() as u32;
    }
}

/// The frame's uniforms, the two directions of the filter, and the key light's shadow map.
struct Uniforms {
    globals: wgpu::Buffer,
    filter_h: wgpu::Buffer,
    filter_v: wgpu::Buffer,
    shadow_view: wgpu::TextureView,
    shadow_sampler: wgpu::Sampler,
    /// Globals only, for the shadow pass (which writes the shadow map the other passes read).
    shadow_bind: wgpu::BindGroup,
}

/// The screen-space renderer. Create with [`Renderer::new_headless`], draw with [`Renderer::render`].
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: RendererInfo,
    width: u32,
    height: u32,
    /// Parameters of the passes; change freely between frames.
    pub settings: RenderSettings,
    output_format: wgpu::TextureFormat,
    pipelines: Pipelines,
    uniforms: Uniforms,
    splat_bind: wgpu::BindGroup,
    opaque: InstanceBuffer,
    deformable: InstanceBuffer,
    fluid: InstanceBuffer,
    /// Particles drawn from a device buffer (empty ranges for host frames).
    device_splats: DeviceSplats,
    /// Skinned surfaces deformed on the device (none for host frames).
    device_skins: DeviceSkins,
    /// Where the device skins' vertices and indices start in the surface buffers this frame.
    skin_base: (u32, u32),
    targets: Targets,
    readback: Readback,
    scratch: [Vec<Instance>; 3],
    mesh_vertices: GrowBuffer<MeshVertex>,
    mesh_indices: GrowBuffer<u32>,
    scratch_vertices: Vec<MeshVertex>,
    scratch_indices: Vec<u32>,
    /// Per body: whether a surface stands for its particles this frame.
    scratch_surfaced: Vec<bool>,
    /// Per body: whether it is skinned on the device this frame ([`crate::DeviceSkin`]).
    scratch_skinned: Vec<bool>,
    scratch_colors: Vec<[u8; 4]>,
    /// Whether this frame has walls to blend over the scene (translucent mode).
    overlay_walls: bool,
    /// Size of the region of the target the final pass fills (the image size unless drawn scaled).
    region: (u32, u32),
}

impl Renderer {
    /// A renderer drawing `width` x `height` frames into an offscreen texture. Picks the first adapter wgpu
    /// offers (a real GPU before a software one); returns [`RenderError::NoAdapter`] when there is none.
    pub fn new_headless(width: u32, height: u32) -> Result<Self, RenderError> {
        check_size(width, height, u32::MAX)?;
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let limits = wgpu::Limits::default().using_resolution(adapter.limits());
        check_size(width, height, limits.max_texture_dimension_2d)?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("tactus-render"),
            required_features: wgpu::Features::empty(),
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        Self::from_device(&adapter, device, queue, width, height, OUTPUT_FORMAT)
    }

    /// [`Renderer::from_device`] without the adapter (its description comes from the device): for a device
    /// another part of the program opened, such as a GPU simulation's, whose buffers the renderer then draws
    /// from ([`Renderer::render_device`]).
    pub fn on_device(
        device: wgpu::Device,
        queue: wgpu::Queue,
        width: u32,
        height: u32,
        output_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        let info = device.adapter_info();
        Self::with_info(info, device, queue, width, height, output_format)
    }

    /// A renderer on a device the caller made (e.g. one that can present to a window surface), whose final
    /// pass writes `output_format`: one of `Rgba8UnormSrgb`, `Bgra8UnormSrgb`, `Rgba8Unorm`, `Bgra8Unorm`
    /// (the non-sRGB ones get the sRGB encoding in the shader). Draw into a view of that format with
    /// [`Renderer::render_into`]; [`Renderer::render`] still reads frames back as RGBA.
    pub fn from_device(
        adapter: &wgpu::Adapter,
        device: wgpu::Device,
        queue: wgpu::Queue,
        width: u32,
        height: u32,
        output_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        Self::with_info(adapter.get_info(), device, queue, width, height, output_format)
    }

    fn with_info(
        adapter_info: wgpu::AdapterInfo,
        device: wgpu::Device,
        queue: wgpu::Queue,
        width: u32,
        height: u32,
        output_format: wgpu::TextureFormat,
    ) -> Result<Self, RenderError> {
        use wgpu::TextureFormat as F;
        if !matches!(output_format, F::Rgba8UnormSrgb | F::Bgra8UnormSrgb | F::Rgba8Unorm | F::Bgra8Unorm) {
            return Err(RenderError::InvalidInput(format!(
                "output format {output_format:?}: use Rgba8UnormSrgb, Bgra8UnormSrgb, Rgba8Unorm or Bgra8Unorm"
            )));
        }
        check_size(width, height, device.limits().max_texture_dimension_2d)?;
        let info = RendererInfo {
            adapter_name: adapter_info.name.clone(),
            backend: format!("{:?}", adapter_info.backend),
            device_type: format!("{:?}", adapter_info.device_type),
            software: adapter_info.device_type == wgpu::DeviceType::Cpu,
        };

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipelines = Pipelines::new(&device, output_format);
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Gpu(format!("building the pipelines: {error}")));
        }
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let filter_buffer = |label, direction: [i32; 2]| {
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: std::mem::size_of::<FilterParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            queue.write_buffer(&buffer, 0, bytemuck::bytes_of(&FilterParams { direction, _pad: [0; 2] }));
            buffer
        };
        let filter_h = filter_buffer("filter horizontal", [1, 0]);
        let filter_v = filter_buffer("filter vertical", [0, 1]);
        let (_, shadow_view) = texture(
            &device,
            "shadow map",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            SHADOW_SIZE,
            SHADOW_SIZE,
        );
        let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow compare"),
            compare: Some(wgpu::CompareFunction::LessEqual),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            ..Default::default()
        });
        let splat_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("splat"),
            layout: &pipelines.splat_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 8, resource: wgpu::BindingResource::TextureView(&shadow_view) },
                wgpu::BindGroupEntry { binding: 9, resource: wgpu::BindingResource::Sampler(&shadow_sampler) },
            ],
        });
        let shadow_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shadow pass"),
            layout: &pipelines.shadow_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() }],
        });
        let uniforms =
            Uniforms { globals, filter_h, filter_v, shadow_view, shadow_sampler, shadow_bind };
        let targets = Targets::new(&device, &pipelines, &uniforms, width, height, output_format);
        let readback = Readback::new(&device, width, height);
        Ok(Self {
            opaque: InstanceBuffer::new(&device, "opaque instances"),
            deformable: InstanceBuffer::new(&device, "deformable instances"),
            fluid: InstanceBuffer::new(&device, "fluid instances"),
            device_splats: DeviceSplats::new(&device),
            device_skins: DeviceSkins::new(&device),
            skin_base: (0, 0),
            // (STORAGE: the device skinning passes write the skinned bodies' part.)
            mesh_vertices: GrowBuffer::with_usage(
                &device,
                "surface vertices",
                wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
            ),
            mesh_indices: GrowBuffer::with_usage(
                &device,
                "surface indices",
                wgpu::BufferUsages::INDEX | wgpu::BufferUsages::STORAGE,
            ),
            device,
            queue,
            info,
            width,
            height,
            settings: RenderSettings::default(),
            output_format,
            pipelines,
            uniforms,
            splat_bind,
            targets,
            readback,
            scratch: [Vec::new(), Vec::new(), Vec::new()],
            scratch_vertices: Vec::new(),
            scratch_indices: Vec::new(),
            scratch_surfaced: Vec::new(),
            scratch_skinned: Vec::new(),
            scratch_colors: Vec::new(),
            overlay_walls: false,
            region: (width, height),
        })
    }

    pub fn info(&self) -> &RendererInfo {
        &self.info
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Changes the image size (reallocates the targets).
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        check_size(width, height, self.device.limits().max_texture_dimension_2d)?;
        if (width, height) == (self.width, self.height) {
            return Ok(());
        }
        self.targets =
            Targets::new(&self.device, &self.pipelines, &self.uniforms, width, height, self.output_format);
        self.readback = Readback::new(&self.device, width, height);
        self.width = width;
        self.height = height;
        Ok(())
    }

    /// Draws one frame of particles only and returns it as `width * height * 4` RGBA8 bytes (sRGB), rows
    /// top to bottom.
    pub fn render(
        &mut self,
        particles: &RenderParticles,
        bodies: &BodyTable,
        camera: &Camera,
    ) -> Result<Vec<u8>, RenderError> {
        self.render_frame(&Frame::new(*particles, &[]), bodies, camera)
    }

    /// Draws one frame of particles and surfaces and returns it as `width * height * 4` RGBA8 bytes (sRGB),
    /// rows top to bottom.
    pub fn render_frame(&mut self, frame: &Frame, bodies: &BodyTable, camera: &Camera) -> Result<Vec<u8>, RenderError> {
        self.render_source(Source::Host(frame), bodies, camera)
    }

    /// [`Renderer::render_frame`] with the particles in a buffer on this renderer's device: nothing of
    /// them passes through the host.
    pub fn render_device(&mut self, frame: &DeviceFrame, bodies: &BodyTable, camera: &Camera) -> Result<Vec<u8>, RenderError> {
        self.render_source(Source::Device(frame), bodies, camera)
    }

    fn render_source(&mut self, source: Source, bodies: &BodyTable, camera: &Camera) -> Result<Vec<u8>, RenderError> {
        self.region = (self.width, self.height);
        self.prepare(source, bodies, camera)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        self.encode_passes(&mut encoder, &self.targets.output);
        self.readback.encode_copy(&mut encoder, &self.targets.output_tex);
        self.queue.submit([encoder.finish()]);
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Gpu(error.to_string()));
        }
        self.readback.read(&self.device, self.output_format)
    }

    /// Draws one frame into `target` (a view of the renderer's output format and size, e.g. a window
    /// surface texture) and submits it; nothing is read back.
    pub fn render_into(
        &mut self,
        target: &wgpu::TextureView,
        particles: &RenderParticles,
        bodies: &BodyTable,
        camera: &Camera,
    ) -> Result<(), RenderError> {
        let region = (self.width, self.height);
        self.render_frame_into(target, region, &Frame::new(*particles, &[]), bodies, camera)
    }

    /// [`Renderer::render_into`] with surfaces, the image scaled (nearest pixel) to fill the top-left
    /// `region` (width, height) of `target`; the rest of the target is left as it is. A window draws a
    /// smaller image (render scale) into the part of the window a side panel leaves free this way.
    pub fn render_frame_into(
        &mut self,
        target: &wgpu::TextureView,
        region: (u32, u32),
        frame: &Frame,
        bodies: &BodyTable,
        camera: &Camera,
    ) -> Result<(), RenderError> {
        self.render_source_into(target, region, Source::Host(frame), bodies, camera)
    }

    /// [`Renderer::render_frame_into`] with the particles in a buffer on this renderer's device.
    pub fn render_device_into(
        &mut self,
        target: &wgpu::TextureView,
        region: (u32, u32),
        frame: &DeviceFrame,
        bodies: &BodyTable,
        camera: &Camera,
    ) -> Result<(), RenderError> {
        self.render_source_into(target, region, Source::Device(frame), bodies, camera)
    }

    fn render_source_into(
        &mut self,
        target: &wgpu::TextureView,
        region: (u32, u32),
        source: Source,
        bodies: &BodyTable,
        camera: &Camera,
    ) -> Result<(), RenderError> {
        check_size(region.0, region.1, self.device.limits().max_texture_dimension_2d)?;
        self.region = region;
        self.prepare(source, bodies, camera)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        self.encode_passes(&mut encoder, target);
        self.queue.submit([encoder.finish()]);
        match pollster::block_on(scope.pop()) {
            Some(error) => Err(RenderError::Gpu(error.to_string())),
            None => Ok(()),
        }
    }

    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    pub fn output_format(&self) -> wgpu::TextureFormat {
        self.output_format
    }
}

fn check_size(width: u32, height: u32, max: u32) -> Result<(), RenderError> {
    if width == 0 || height == 0 {
        return Err(RenderError::InvalidInput(format!("image size {width}x{height} must be positive")));
    }
    if width > max || height > max {
        return Err(RenderError::InvalidInput(format!(
            "image size {width}x{height} exceeds the adapter's limit of {max} pixels"
        )));
    }
    Ok(())
}

fn check_camera(camera: &Camera) -> Result<(), RenderError> {
    let finite = camera.eye.is_finite() && camera.target.is_finite() && camera.up.is_finite();
    let dir = camera.target - camera.eye;
    if !finite || dir.length() < 1e-9 || dir.cross(camera.up).length() < 1e-9 * dir.length() * camera.up.length() {
        return Err(RenderError::InvalidInput(format!(
            "camera eye {} target {} up {}: needs distinct eye and target and an up not along the view",
            camera.eye, camera.target, camera.up
        )));
    }
    if !(camera.fov_y > 0.0 && camera.fov_y < std::f32::consts::PI) {
        return Err(RenderError::InvalidInput(format!("camera fov_y {} must be in (0, pi)", camera.fov_y)));
    }
    if !(camera.near > 0.0 && camera.far > camera.near) {
        return Err(RenderError::InvalidInput(format!(
            "camera near {} and far {} need 0 < near < far",
            camera.near, camera.far
        )));
    }
    Ok(())
}

pub(super) fn srgb_to_linear(c: [f32; 3]) -> [f32; 3] {
    c.map(|v| {
        let v = v.clamp(0.0, 1.0);
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    })
}

pub(super) fn to_byte(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

// The renderer moves to a render thread of its own (the viewer's): it must stay `Send`.
const _: () = {
    fn assert_send<T: Send>() {}
    #[allow(dead_code)]
    fn renderer_is_send() {
        assert_send::<Renderer>();
    }
};
