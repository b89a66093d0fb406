//! Drawing the GPU state where it is: what a renderer made on the backend's device needs to draw the
//! particles from the backend's own buffers, with no read-back of the particle arrays (issue 14 §2).
//!
//! [`DrawSource`] holds clones of the device, the queue and the position and rotation buffers (wgpu
//! handles are reference-counted: they stay valid while a clone lives), so an observer can keep it while
//! the driver owns the backend. The one read-back it offers is [`DrawSource::read_range`]: positions and
//! rotations of chosen particle ranges only (the deformable bodies that can tear, whose surfaces are skinned on
the host; the renderer skins the others on the device), counted with every
//! other read-back of the device ([`DrawSource::read_bytes`], [`crate::Gpu::read_bytes`]).

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use glam::{Quat, Vec3};

use crate::gpu::read_mapped;
use crate::{Gpu, GpuBackend, GpuError};

impl Gpu {
    /// A device another part of the program opened (the viewer's, which presents to its window), for
    /// [`GpuBackend::on_gpu`]: the backend and a renderer then share it. Its limits are the device's own
    /// (open it with the adapter's limits: the defaults may be too small for a scene); no timestamps.
    pub fn shared(device: wgpu::Device, queue: wgpu::Queue) -> Gpu {
        let info = device.adapter_info();
        Gpu {
            adapter_name: format!("{} ({:?})", info.name, info.backend),
            limits: device.limits(),
            device,
            queue,
            timestamps: false,
            read_bytes: Default::default(),
        }
    }
}

/// The backend's device and particle buffers, for drawing. A clone shares the device, the buffers and
/// the read-back count, not the staging of [`DrawSource::read_range`].
pub struct DrawSource {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// Positions, `vec4<f32>` per particle (xyz), in particle index order, current after every step.
    pub position: wgpu::Buffer,
    /// Corotations as quaternions (x, y, z, w), same order.
    pub rotation: wgpu::Buffer,
    pub count: usize,
    read_bytes: Arc<AtomicU64>,
    /// Staging for [`DrawSource::read_range`] (grown as needed; not shared between clones).
    staging: Option<wgpu::Buffer>,
    scratch: Vec<[f32; 4]>,
}

impl Clone for DrawSource {
    fn clone(&self) -> Self {
        Self {
            device: self.device.clone(),
            queue: self.queue.clone(),
            position: self.position.clone(),
            rotation: self.rotation.clone(),
            count: self.count,
            read_bytes: self.read_bytes.clone(),
            staging: None,
            scratch: Vec::new(),
        }
    }
}

impl std::fmt::Debug for DrawSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DrawSource {{ {} particles, {} B read back }}", self.count, self.read_bytes())
    }
}

impl DrawSource {
    /// Whether `other` draws from the same position buffer (the same backend).
    pub fn same_buffers(&self, other: &DrawSource) -> bool {
        self.position == other.position
    }

    pub fn new(backend: &GpuBackend) -> Self {
        let gpu = backend.gpu();
        let b = backend.particle_buffers();
        Self {
            device: gpu.device.clone(),
            queue: gpu.queue.clone(),
            position: b.position.clone(),
            rotation: b.rotation.clone(),
            count: b.count,
            read_bytes: gpu.read_bytes.clone(),
            staging: None,
            scratch: Vec::new(),
        }
    }

    /// Bytes read back from the backend's device so far, by the backend and by every clone of this.
    pub fn read_bytes(&self) -> u64 {
        self.read_bytes.load(Ordering::Relaxed)
    }

    /// Reads back the positions and rotations of the particles in `ranges` (index ranges within
    /// `0..count`) into the same places of `positions` and `rotations` (at least `count` long); the rest
    /// of them is left as it is. 32 bytes per particle in the ranges, in one submission and one map.
    pub fn read_range(&mut self, ranges: &[Range<usize>], positions: &mut [Vec3], rotations: &mut [Quat]) -> Result<(), GpuError> {
        let n: usize = ranges.iter().map(|r| r.len()).sum();
        if n == 0 {
            return Ok(());
        }
        if let Some(r) = ranges.iter().find(|r| r.end > self.count || r.end > positions.len() || r.end > rotations.len()) {
            return Err(GpuError::Device(format!(
                "read_range {r:?}: the device has {} particles, the host arrays {} and {}",
                self.count,
                positions.len(),
                rotations.len()
            )));
        }
        let bytes = 32 * n as u64;
        if self.staging.as_ref().is_none_or(|s| s.size() < bytes) {
            self.staging = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("draw read_range"),
                size: bytes.next_power_of_two().max(256),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let staging = self.staging.as_ref().expect("made above");
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("draw read_range") });
        let mut at = 0;
        for (buffer, base) in [(&self.position, 0u64), (&self.rotation, 16 * n as u64)] {
            let mut off = 0;
            for r in ranges.iter().filter(|r| !r.is_empty()) {
                let len = 16 * r.len() as u64;
                enc.copy_buffer_to_buffer(buffer, 16 * r.start as u64, staging, base + off, len);
                off += len;
            }
            at += off;
        }
        debug_assert_eq!(at, bytes);
        self.queue.submit([enc.finish()]);
        self.scratch.resize(2 * n, [0.0; 4]);
        read_mapped(&self.device, &self.read_bytes, staging, &mut self.scratch)?;
        let (pos, rot) = self.scratch.split_at(n);
        let mut k = 0;
        for r in ranges {
            for i in r.clone() {
                positions[i] = Vec3::new(pos[k][0], pos[k][1], pos[k][2]);
                rotations[i] = Quat::from_xyzw(rot[k][0], rot[k][1], rot[k][2], rot[k][3]);
                k += 1;
            }
        }
        Ok(())
    }
}
