//! Skinned surfaces deformed on the renderer's device ([`crate::DeviceSkin`]), from the particle position
//! and rotation buffers, with no round trip through the host: two compute passes at the start of the frame
//! write each skin's vertices (the formula of [`crate::Skin::deform`]) and its triangles (torn ones made
//! degenerate) into the surface vertex and index buffers, over the rest surface that
//! [`Renderer::prepare_surfaces`](super::Renderer) placed there. The binding (per vertex its particles,
//! weights and rest offsets, per triangle its edges' rest lengths plus the tear length) is built on the
//! host and uploaded only when the set of skins or their colours change.

use super::GrowBuffer;
use crate::{DeviceSkin, RenderError};

const SKIN_WGSL: &str = include_str!("../shaders/skin.wgsl");
const WORKGROUP: u32 = 64;

/// The skinning passes and their buffers.
pub(super) struct DeviceSkins {
    vertex_pipeline: wgpu::ComputePipeline,
    triangle_pipeline: wgpu::ComputePipeline,
    params: wgpu::Buffer,
    vertices: GrowBuffer<[u32; 12]>,
    bound: GrowBuffer<[f32; 4]>,
    bound_particle: GrowBuffer<u32>,
    triangles: GrowBuffer<[u32; 8]>,
    /// What the uploaded binding was built from: per skin its address, body, first particle, vertex and
    /// index counts, colour.
    key: Vec<(usize, u32, u32, usize, usize, [u8; 4])>,
    /// The buffers the bind groups hold: positions, rotations, surface vertices, surface indices, the
    /// torn-edge marks (per particle, cleared at the start of the frame's passes).
    bound_to: Option<[wgpu::Buffer; 5]>,
    binds: Option<(wgpu::BindGroup, wgpu::BindGroup)>,
    /// Vertices and triangles of this frame's skins (0: nothing to do).
    counts: (u32, u32),
    /// Skins this frame: the marks are cleared (the gather reads them for the skins' particles).
    active: bool,
    groups: [(u32, u32); 2],
}

fn groups(device: &wgpu::Device, n: u32) -> (u32, u32) {
    let groups = n.div_ceil(WORKGROUP);
    let max = device.limits().max_compute_workgroups_per_dimension.max(1);
    (groups.min(max), groups.div_ceil(max))
}

fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: buffer.as_entire_binding() }
}

impl DeviceSkins {
    pub(super) fn new(device: &wgpu::Device) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("skin.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SKIN_WGSL.into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let storage = wgpu::BufferUsages::STORAGE;
        Self {
            vertex_pipeline: pipeline("skin_vertices"),
            triangle_pipeline: pipeline("skin_triangles"),
            params: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("skin params"),
                size: 32,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            vertices: GrowBuffer::with_usage(device, "skin vertices", storage),
            bound: GrowBuffer::with_usage(device, "skin bound", storage),
            bound_particle: GrowBuffer::with_usage(device, "skin bound particles", storage),
            triangles: GrowBuffer::with_usage(device, "skin triangles", storage),
            key: Vec::new(),
            bound_to: None,
            binds: None,
            counts: (0, 0),
            active: false,
            groups: [(0, 0); 2],
        }
    }

    /// Nothing skinned on the device this frame.
    pub(super) fn clear(&mut self) {
        self.counts = (0, 0);
        self.active = false;
    }

    /// Sets up this frame's skinning of `skins` (the colour of each in `colors`, by body; `count`
    /// particles in `positions`), whose rest
    /// surfaces start at vertex `base_vertex` and index `base_index` of `mesh_vertices` and `mesh_indices`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        skins: &[DeviceSkin],
        positions: &wgpu::Buffer,
        count: usize,
        colors: &[[u8; 4]],
        (base_vertex, base_index): (u32, u32),
        mesh_vertices: &wgpu::Buffer,
        mesh_indices: &wgpu::Buffer,
        marks: &wgpu::Buffer,
    ) -> Result<(), RenderError> {
        self.clear();
        if skins.is_empty() {
            return Ok(());
        }
        let rotations = skins[0].rotations;
        for (k, s) in skins.iter().enumerate() {
            let particles = s.first as u64 + s.skin.binding().1.iter().map(|b| b.0 as u64 + 1).max().unwrap_or(0);
            if particles > count as u64 {
                return Err(RenderError::InvalidInput(format!(
                    "skin {k} follows particles up to {}, but the frame has {count} particles",
                    particles - 1
                )));
            }
            for (what, b) in [("position", positions), ("rotation", s.rotations)] {
                if b.size() < 16 * particles {
                    return Err(RenderError::InvalidInput(format!(
                        "skin {k} follows particles up to {}, but the {what} buffer holds {} bytes (a vec4<f32> each)",
                        particles - 1,
                        b.size()
                    )));
                }
                if !b.usage().contains(wgpu::BufferUsages::STORAGE) {
                    return Err(RenderError::InvalidInput(format!(
                        "skin {k}: the {what} buffer has usage {:?}: it must be a STORAGE buffer",
                        b.usage()
                    )));
                }
            }
            if s.rotations != rotations {
                return Err(RenderError::InvalidInput(format!("skin {k} reads another rotation buffer than skin 0")));
            }
        }
        let key = skins.iter().map(|s| {
            let c = colors[s.body as usize];
            (s.skin as *const _ as usize, s.body, s.first, s.skin.rest().positions.len(), s.skin.rest().indices.len(), c)
        });
        if !self.key.iter().copied().eq(key.clone()) {
            let (mut vertices, mut bound, mut bound_particle, mut triangles) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for s in skins {
                let (start, entries, offsets, tear) = s.skin.binding();
                let rest = s.skin.rest();
                let c = colors[s.body as usize];
                let color = u32::from_le_bytes([c[0], c[1], c[2], 255]);
                let local = vertices.len() as u32;
                let first_entry = bound.len() as u32;
                for v in 0..rest.positions.len() {
                    let (x, n) = (rest.positions[v], rest.normals[v]);
                    // The particle the vertex follows most, as Skin::deform picks it for the torn edge.
                    let own = &entries[start[v] as usize..start[v + 1] as usize];
                    let main = own.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map_or(u32::MAX, |b| s.first + b.0);
                    vertices.push([
                        x.x.to_bits(),
                        x.y.to_bits(),
                        x.z.to_bits(),
                        0,
                        n.x.to_bits(),
                        n.y.to_bits(),
                        n.z.to_bits(),
                        0,
                        first_entry + start[v],
                        first_entry + start[v + 1],
                        color,
                        main,
                    ]);
                }
                for (&(j, w), d) in entries.iter().zip(offsets) {
                    bound.push([d.x, d.y, d.z, w]);
                    bound_particle.push(s.first + j);
                }
                for t in rest.indices.chunks_exact(3) {
                    let limit = |a: u32, b: u32| {
                        let rest_length = (rest.positions[a as usize] - rest.positions[b as usize]).length();
                        (rest_length + tear).to_bits()
                    };
                    triangles.push([
                        local + t[0],
                        local + t[1],
                        local + t[2],
                        0,
                        limit(t[0], t[1]),
                        limit(t[1], t[2]),
                        limit(t[2], t[0]),
                        0,
                    ]);
                }
            }
            self.vertices.upload(device, queue, &vertices);
            self.bound.upload(device, queue, &bound);
            self.bound_particle.upload(device, queue, &bound_particle);
            self.triangles.upload(device, queue, &triangles);
            self.key.clear();
            self.key.extend(key);
            self.binds = None;
        }
        let counts = (self.vertices.len, self.triangles.len);
        let buffers = [positions.clone(), rotations.clone(), mesh_vertices.clone(), mesh_indices.clone(), marks.clone()];
        if self.bound_to.as_ref() != Some(&buffers) {
            self.binds = None;
        }
        if self.binds.is_none() {
            let vertex = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("skin vertices"),
                layout: &self.vertex_pipeline.get_bind_group_layout(0),
                entries: &[
                    entry(0, &self.params),
                    entry(1, positions),
                    entry(2, rotations),
                    entry(3, &self.vertices.buffer),
                    entry(4, &self.bound.buffer),
                    entry(5, &self.bound_particle.buffer),
                    entry(6, mesh_vertices),
                ],
            });
            let triangle = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("skin triangles"),
                layout: &self.triangle_pipeline.get_bind_group_layout(0),
                entries: &[
                    entry(0, &self.params),
                    entry(3, &self.vertices.buffer),
                    entry(7, &self.triangles.buffer),
                    entry(8, mesh_vertices),
                    entry(9, mesh_indices),
                    entry(10, marks),
                ],
            });
            self.binds = Some((vertex, triangle));
            self.bound_to = Some(buffers);
        }
        self.groups = [groups(device, counts.0), groups(device, counts.1)];
        let params = [
            base_vertex,
            base_index,
            counts.0,
            counts.1,
            self.groups[0].0 * WORKGROUP,
            self.groups[1].0 * WORKGROUP,
            0,
            0,
        ];
        queue.write_buffer(&self.params, 0, bytemuck::cast_slice(&params));
        self.counts = counts;
        self.active = true;
        Ok(())
    }

    /// The skinning passes (before the render passes that draw the surfaces, and before the gather pass,
    /// which reads the torn-edge marks): vertices, then triangles (which read the vertices).
    pub(super) fn encode(&self, encoder: &mut wgpu::CommandEncoder) {
        let (Some((vertex, triangle)), Some(buffers)) = (&self.binds, &self.bound_to) else { return };
        if !self.active {
            return;
        }
        encoder.clear_buffer(&buffers[4], 0, None);
        for (pipeline, bind, groups, label) in [
            (&self.vertex_pipeline, vertex, self.groups[0], "skin vertices"),
            (&self.triangle_pipeline, triangle, self.groups[1], "skin triangles"),
        ] {
            if groups.0 == 0 {
                continue;
            }
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups(groups.0, groups.1, 1);
        }
    }
}
