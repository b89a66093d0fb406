//! Tearing on the GPU backend (`docs/gpu.md`, "Tearing"): the CPU's own bond-break rule and correction
//! rebuild (`tactus_core::backend::host::tear_after_stress`) run on the host, on the tearing bodies'
//! positions and rotations read back with each step's results; when a bond broke, the live bonds are
//! written into the device's existing buffers.
//!
//! Device layout of the live bonds (no shader change): particle i keeps its CSR slots
//! `start(i)..start(i + 1)`; its live bonds come first, in the CPU's order (`LiveBonds::bonds`), and a
//! broken slot is written as a bond from i to itself with zero weights, (0, i), (0, 0): it adds exactly
//! nothing to F_i (x_ii = 0), to the force (S_i · 0) or to the damping (v_i − v_i = 0), so the sums over
//! the live bonds are the CPU's, term for term.

use std::ops::Range;

use tactus_core::backend::host;
use tactus_core::{Model, State};

use crate::gpu::Gpu;
use crate::upload::Constants;
use crate::GpuError;

/// The device buffers tearing rewrites.
pub(crate) struct LiveBuffers<'a> {
    pub bonds: &'a wgpu::Buffer,
    pub einfo: &'a wgpu::Buffer,
    pub mat: &'a wgpu::Buffer,
    pub info: &'a wgpu::Buffer,
}

/// The host side of tearing: the read-back of the tearing bodies and the scratch of the live bonds'
/// device copy (sized at build: no allocation per step).
pub(crate) struct Fracture {
    /// The particles of the tearing bodies (the span from the first to the last one).
    range: Range<usize>,
    /// Positions then rotations of `range`.
    staging: wgpu::Buffer,
    readback: Vec<[f32; 4]>,
    bonds: Vec<[f32; 4]>,
    einfo: Vec<[f32; 4]>,
}

impl Fracture {
    /// For a model with a tearing body, or a state that has torn already; None otherwise.
    pub(crate) fn new(gpu: &Gpu, model: &Model, state: &State, c: &Constants) -> Option<Self> {
        if !host::tears(model) && state.bonds.broken == 0 && state.bonds.freed == 0 {
            return None;
        }
        let tearing = model.bodies().iter().filter(|b| b.material.tear_strain.is_some() && b.state == tactus_core::MatterState::Deformable);
        let (start, end) = tearing.fold((usize::MAX, 0), |(s, e), b| (s.min(b.particles.start), e.max(b.particles.end)));
        let range = if start < end { start..end } else { 0..0 };
        let len = range.len() as u64;
        Some(Fracture {
            range,
            staging: gpu.staging((32 * len).max(32)),
            readback: vec![[0.0; 4]; 2 * len as usize],
            bonds: c.bonds.clone(),
            einfo: c.einfo.clone(),
        })
    }

    /// Copy the tearing bodies' positions and rotations into the read-back, in the step's submission.
    pub(crate) fn encode_readback(&self, enc: &mut wgpu::CommandEncoder, pos: &wgpu::Buffer, rot: &wgpu::Buffer) {
        let (offset, bytes) = (16 * self.range.start as u64, 16 * self.range.len() as u64);
        if bytes > 0 {
            enc.copy_buffer_to_buffer(pos, offset, &self.staging, 0, bytes);
            enc.copy_buffer_to_buffer(rot, offset, &self.staging, bytes, bytes);
        }
    }

    /// After the step's submission has finished: read back, run the CPU's tear on the host state, and
    /// when a bond broke write the live bonds to the device. Returns whether one broke.
    pub(crate) fn tear(&mut self, gpu: &Gpu, model: &Model, state: &mut State, c: &mut Constants, bufs: &LiveBuffers) -> Result<bool, GpuError> {
        if self.range.is_empty() {
            return Ok(false);
        }
        gpu.read_staging(&self.staging, &mut self.readback)?;
        let len = self.range.len();
        for (k, i) in self.range.clone().enumerate() {
            let (p, q) = (self.readback[k], self.readback[len + k]);
            state.position[i] = glam::Vec3::new(p[0], p[1], p[2]);
            if model.particles().state[i] == tactus_core::MatterState::Deformable {
                state.rotation[i] = glam::Quat::from_xyzw(q[0], q[1], q[2], q[3]);
            }
        }
        if !host::tear_after_stress(model, state) {
            return Ok(false);
        }
        self.upload(gpu, model, state, c, bufs);
        Ok(true)
    }

    /// Write the state's live bonds (`State::bonds`) into the device buffers and `c`'s copies: the bond
    /// slots, G_i, the own-body rest number densities and the pair groups of freed particles.
    pub(crate) fn upload(&mut self, gpu: &Gpu, model: &Model, state: &State, c: &mut Constants, bufs: &LiveBuffers) {
        let live = &state.bonds;
        let start = model.bonds().start;
        for i in 0..c.n {
            let end = live.end()[i] as usize;
            for k in start[i] as usize..start[i + 1] as usize {
                let (a, b) = if k < end {
                    let b = live.bonds()[k];
                    ([b.g_ij.x, b.g_ij.y, b.g_ij.z, f32::from_bits(b.j)], [b.g_ji.x, b.g_ji.y, b.g_ji.z, 0.0])
                } else {
                    ([0.0, 0.0, 0.0, f32::from_bits(i as u32)], [0.0; 4])
                };
                self.bonds[2 * k] = a;
                self.bonds[2 * k + 1] = b;
            }
            let g = live.gradient_sum()[i];
            self.einfo[i] = [g.x, g.y, g.z, f32::from_bits(start[i])];
            c.mat[i][3] = live.own_number_density()[i];
            c.info[i][2] = live.pair_group()[i];
        }
        let q = &gpu.queue;
        if !self.bonds.is_empty() {
            q.write_buffer(bufs.bonds, 0, bytemuck::cast_slice(&self.bonds));
        }
        q.write_buffer(bufs.einfo, 0, bytemuck::cast_slice(&self.einfo));
        q.write_buffer(bufs.mat, 0, bytemuck::cast_slice(&c.mat));
        q.write_buffer(bufs.info, 0, bytemuck::cast_slice(&c.info));
    }
}
