//! `tactus view --backend gpu`: the device the GPU backend and the window share, and what the window keeps
//! to draw the particles from the backend's buffers (docs/gpu.md).

use tactus_render::wgpu;

/// The device of `tactus view --backend gpu`, opened before the window (with the adapter's own limits, as
/// the GPU backend needs) and shared by the backend and the window's renderer.
pub(super) struct SharedGpu {
    pub(super) instance: wgpu::Instance,
    pub(super) adapter: wgpu::Adapter,
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
}

impl SharedGpu {
    pub(super) fn open() -> Result<Self, String> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| tactus_render::RenderError::NoAdapter(e.to_string()).to_string())?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("tactus-view (gpu backend)"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| format!("could not open the GPU device: {e}"))?;
        Ok(Self { instance, adapter, device, queue })
    }
}
