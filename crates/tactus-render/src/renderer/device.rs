//! Particles drawn from a position buffer on the renderer's own device ([`crate::DeviceFrame`]), with no
//! round trip through the host: a compute pass at the start of the frame copies each drawn particle's
//! position into the splat instance layout, the particles of one kind after another (opaque, deformable,
//! fluid) in index order, as the host path sorts them. What it copies is a list of (particle index,
//! colour) entries built on the host from the body indices, the body table and which bodies have a surface;
//! it is rebuilt and uploaded only when one of those changes, so a frame uploads nothing per particle.
//! The particles of bodies skinned on the device are entries too, with colour alpha 0: drawn only where the
//! skinning pass marked them as on a tear (`marks`, one u32 per particle), the torn edges.

use std::ops::Range;

use super::{GrowBuffer, Instance};
use crate::{BodyKind, BodyTable, DeviceParticles, RenderError};

const GATHER_WGSL: &str = include_str!("../shaders/gather.wgsl");
const WORKGROUP: u32 = 256;

/// The gather pass and its buffers.
pub(super) struct DeviceSplats {
    pipeline: wgpu::ComputePipeline,
    params: wgpu::Buffer,
    entries: GrowBuffer<[u32; 2]>,
    pub(super) instances: GrowBuffer<Instance>,
    bind: Option<wgpu::BindGroup>,
    /// The position buffer the bind group reads.
    positions: Option<wgpu::Buffer>,
    /// What the entries were built from: body per particle, surfaced per body, kind and colour per body.
    key_body: Vec<u32>,
    key_surfaced: Vec<bool>,
    key_skinned: Vec<bool>,
    /// Per particle: on a tear of a skin deformed on the device this frame (written by the skinning pass).
    pub(super) marks: wgpu::Buffer,
    key_styles: Vec<(BodyKind, [u8; 4])>,
    scratch: Vec<[u32; 2]>,
    /// Instances of each kind (opaque, deformable, fluid) in `instances`; empty when the frame is drawn
    /// from host particles.
    pub(super) ranges: [Range<u32>; 3],
    /// The ranges of the entries as built (`ranges` is cleared for frames drawn from the host).
    built: [Range<u32>; 3],
    /// Workgroups of the dispatch (x, y).
    groups: (u32, u32),
}

impl DeviceSplats {
    pub(super) fn new(device: &wgpu::Device) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("gather.wgsl"),
            source: wgpu::ShaderSource::Wgsl(GATHER_WGSL.into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("gather particles"),
            layout: None,
            module: &module,
            entry_point: Some("gather"),
            compilation_options: Default::default(),
            cache: None,
        });
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("gather params"),
            size: 16,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Self {
            pipeline,
            params,
            entries: GrowBuffer::with_usage(device, "gather entries", wgpu::BufferUsages::STORAGE),
            instances: GrowBuffer::with_usage(
                device,
                "device instances",
                wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE,
            ),
            bind: None,
            positions: None,
            key_body: Vec::new(),
            key_surfaced: Vec::new(),
            key_skinned: Vec::new(),
            marks: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("torn-edge marks"),
                size: 4,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            key_styles: Vec::new(),
            scratch: Vec::new(),
            ranges: [0..0, 0..0, 0..0],
            built: [0..0, 0..0, 0..0],
            groups: (0, 0),
        }
    }

    /// This frame is drawn from host particles: nothing from the device.
    pub(super) fn clear(&mut self) {
        self.ranges = [0..0, 0..0, 0..0];
    }

    /// Sets up the gather of `particles` for this frame: checks the buffer, rebuilds the entries if the
    /// bodies, their styles, which of them have a surface (`surfaced`) or are skinned on the device
    /// (`skinned`: their particles are drawn where marked as torn) changed.
    pub(super) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        particles: &DeviceParticles,
        bodies: &BodyTable,
        colors: &[[u8; 4]],
        surfaced: &[bool],
        skinned: &[bool],
    ) -> Result<(), RenderError> {
        let n = particles.body.len() as u64;
        let buffer = particles.positions;
        if buffer.size() < 16 * n {
            return Err(RenderError::InvalidInput(format!(
                "the position buffer holds {} bytes, {n} particles need {} (a vec4<f32> each)",
                buffer.size(),
                16 * n
            )));
        }
        if !buffer.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(RenderError::InvalidInput(format!(
                "the position buffer has usage {:?}: it must be a STORAGE buffer",
                buffer.usage()
            )));
        }
        let styles = bodies.bodies.iter().zip(colors).map(|(s, &c)| (s.kind, c));
        let same = self.key_body == particles.body
            && self.key_surfaced == surfaced
            && self.key_skinned == skinned
            && self.key_styles.len() == bodies.bodies.len()
            && self.key_styles.iter().copied().eq(styles.clone());
        if !same {
            if let Some((i, &b)) = particles.body.iter().enumerate().find(|(_, &b)| b as usize >= bodies.bodies.len()) {
                return Err(RenderError::InvalidInput(format!(
                    "particle {i} belongs to body {b}, but the body table has {} entries",
                    bodies.bodies.len()
                )));
            }
            self.scratch.clear();
            let mut ranges = [0..0, 0..0, 0..0];
            for (k, kind) in [BodyKind::Opaque, BodyKind::Deformable, BodyKind::Fluid].into_iter().enumerate() {
                let start = self.scratch.len() as u32;
                for (i, &b) in particles.body.iter().enumerate() {
                    let b = b as usize;
                    if bodies.bodies[b].kind != kind {
                        continue;
                    }
                    if !surfaced[b] {
                        self.scratch.push([i as u32, u32::from_le_bytes(colors[b])]);
                    } else if skinned[b] {
                        let c = colors[b];
                        self.scratch.push([i as u32, u32::from_le_bytes([c[0], c[1], c[2], 0])]);
                    }
                }
                ranges[k] = start..self.scratch.len() as u32;
            }
            self.entries.upload(device, queue, &self.scratch);
            self.key_body.clear();
            self.key_body.extend_from_slice(particles.body);
            self.key_surfaced.clear();
            self.key_surfaced.extend_from_slice(surfaced);
            self.key_skinned.clear();
            self.key_skinned.extend_from_slice(skinned);
            self.key_styles.clear();
            self.key_styles.extend(styles);
            let total = self.scratch.len();
            if total > self.instances.capacity {
                self.instances.capacity = total.next_power_of_two();
                self.instances.buffer =
                    GrowBuffer::<Instance>::create(device, self.instances.label, self.instances.capacity, self.instances.usage);
            }
            self.instances.len = total as u32;
            self.bind = None;
            let groups = (total as u32).div_ceil(WORKGROUP);
            let max = device.limits().max_compute_workgroups_per_dimension.max(1);
            self.groups = (groups.min(max), groups.div_ceil(max));
            let row = self.groups.0 * WORKGROUP;
            queue.write_buffer(&self.params, 0, bytemuck::cast_slice(&[total as u32, row, 0, 0]));
            self.built = ranges;
        }
        self.ranges = self.built.clone();
        if self.marks.size() < 4 * n.max(1) {
            self.marks = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("torn-edge marks"),
                size: 4 * n.max(1).next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.bind = None;
        }
        if self.positions.as_ref() != Some(buffer) {
            self.positions = Some(buffer.clone());
            self.bind = None;
        }
        if self.bind.is_none() && self.instances.len > 0 {
            self.bind = Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("gather particles"),
                layout: &self.pipeline.get_bind_group_layout(0),
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: self.params.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: buffer.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: self.entries.buffer.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 3, resource: self.instances.buffer.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 4, resource: self.marks.as_entire_binding() },
                ],
            }));
        }
        Ok(())
    }

    /// The gather pass (before the render passes of the frame that draws its instances).
    pub(super) fn encode(&self, encoder: &mut wgpu::CommandEncoder) {
        let Some(bind) = &self.bind else { return };
        if self.ranges.iter().all(|r| r.is_empty()) {
            return;
        }
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("gather particles"), timestamp_writes: None });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind, &[]);
        pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
    }
}
