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

/// Drawing from the GPU backend's buffers: its draw source and host copies of the particles the skinned
/// surfaces follow (read back per frame, those ranges only).
pub(super) struct DeviceDraw {
    pub(super) source: tactus_gpu::DrawSource,
    pub(super) ranges: Vec<std::ops::Range<usize>>,
    pub(super) positions: Vec<glam::Vec3>,
    pub(super) rotations: Vec<glam::Quat>,
}

impl DeviceDraw {
    /// Follows the snapshot's draw source: a new one (a new backend after a reset) gets fresh host copies
    /// of the skinned particles; none (the CPU) drops it.
    pub(super) fn follow(
        current: &mut Option<DeviceDraw>,
        published: &Option<tactus_gpu::DrawSource>,
        surfaces: &crate::surfaces::BodySurfaces,
    ) {
        match published {
            Some(source) if !current.as_ref().is_some_and(|d| d.source.same_buffers(source)) => {
                *current = Some(DeviceDraw {
                    source: source.clone(),
                    ranges: surfaces.skinned_ranges().collect(),
                    positions: vec![glam::Vec3::ZERO; source.count],
                    rotations: vec![glam::Quat::IDENTITY; source.count],
                });
            }
            Some(_) => {}
            None => *current = None,
        }
    }
}
