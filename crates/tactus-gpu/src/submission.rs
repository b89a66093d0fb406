//! The submission and read-back of the GPU step ([`GpuBackend`]'s part that encodes steps, submits them,
//! and takes their results back through the ring of mapped buffers, `ring.rs`): the synchronous step is
//! a submission of one step settled at once; the pipelined path (`Backend::submit`) returns once its
//! steps are submitted (docs/gpu.md, "Haptics with a GPU simulation"). A child module of `backend.rs`.

use glam::DVec3;
use tactus_core::step::{check_divergence, Inputs, StepError};

use super::retry::Start;
use super::{GpuBackend, LIST_CAPACITY, MAX_STEPS_PER_SUBMISSION, PASSES};
use crate::ring::{self, Taken};
use crate::upload;
use crate::GpuError;

impl GpuBackend {
    /// Copy the step's small result (partials, flag, lists' count) into the ring's next slot, submit
    /// `enc`, and hand the slot to the ring (mapped when the device is done). The result belongs to the
    /// state after `steps` more steps than the host's.
    pub(super) fn submit_into_ring(&mut self, mut enc: wgpu::CommandEncoder, steps: u32) {
        let chunk_bytes = 48 * self.c.chunks.len() as u64;
        let staging = self.ring.next_buffer();
        if chunk_bytes > 0 {
            enc.copy_buffer_to_buffer(&self.bufs.partials, 0, staging, 0, chunk_bytes);
        }
        enc.copy_buffer_to_buffer(&self.bufs.flag, 0, staging, chunk_bytes, 16);
        enc.copy_buffer_to_buffer(&self.bufs.lists, 0, staging, chunk_bytes + 16, 16);
        let rigid_bytes = 64 * self.c.rigid_count as u64;
        if rigid_bytes > 0 {
            enc.copy_buffer_to_buffer(&self.bufs.rigid_state, 0, staging, chunk_bytes + 32, rigid_bytes);
        }
        let report_bytes = match &self.dfsph {
            Some(d) => {
                d.copy_report(&mut enc, staging, chunk_bytes + 32 + rigid_bytes);
                crate::dfsph::REPORT_BYTES
            }
            None => 0,
        };
        if let Some(t) = &self.timestamps {
            let count = 2 * PASSES.len() as u32;
            enc.resolve_query_set(&t.set, 0..count, &t.resolve, 0);
            enc.copy_buffer_to_buffer(&t.resolve, 0, &t.staging, 0, 8 * count as u64);
        }
        let index = self.gpu.queue.submit([enc.finish()]);
        self.in_flight_steps += steps as u64;
        self.ring.submitted(index, self.state.step + self.in_flight_steps, chunk_bytes + 32 + rigid_bytes + report_bytes);
    }

    /// Take the oldest result of the ring (waiting for it with `block`; None when it is not ready),
    /// finish its body sums in f64, and bring the host state to its step: the rigid bodies' last half
    /// kick with the submission's inputs, the clock. Returns whether the step is suspect (a flagged
    /// particle or a rigid body out of bounds: the caller runs the CPU's divergence check).
    pub(super) fn take_result(&mut self, block: bool) -> Result<Option<bool>, GpuError> {
        let mut partials = std::mem::take(&mut self.partials);
        let r = if block { self.ring.wait(&self.gpu, &mut partials).map(Some) } else { self.ring.try_take(&self.gpu, &mut partials) };
        self.partials = partials;
        let Some(Taken { slot, step, latency_s }) = r? else {
            return Ok(None);
        };
        let steps = step - self.state.step;
        self.in_flight_steps -= steps;
        if self.repeat_if_incomplete(slot, steps)? {
            // Done again with all DFSPH rounds (retry.rs): its result is the one to take, and its
            // latency counts from this first submission.
            self.repeated_latency_s += latency_s;
            return if block { self.take_result(true) } else { Ok(None) };
        }
        let latency_s = latency_s + std::mem::take(&mut self.repeated_latency_s);
        if let Some(t) = &mut self.timestamps {
            let mut ticks = [0u64; 2 * PASSES.len()];
            self.gpu.read_staging(&t.staging, &mut ticks)?;
            t.last_ms.clear();
            t.last_ms.extend(
                PASSES.iter().enumerate().map(|(k, name)| (*name, ticks[2 * k + 1].saturating_sub(ticks[2 * k]) as f64 * t.period_ns as f64 * 1e-6)),
            );
        }
        let flag = self.partials[3 * self.c.chunks.len()][0].to_bits();
        let most = self.partials[3 * self.c.chunks.len() + 1][0].to_bits() as u64;
        if self.binds.lists.is_some() && most > LIST_CAPACITY {
            return Err(GpuError::Limit {
                limit: "neighbour list capacity (GpuOptions::neighbor_lists)",
                value: LIST_CAPACITY,
                needed: most,
                largest_particles: 0,
            });
        }
        if steps > 1 {
            // The device integrated the rigid bodies after the first step (rigid.wgsl): its state.
            let at = 3 * self.c.chunks.len() + 2;
            for (k, rb) in self.model.rigids().iter().enumerate() {
                let d = |v: [f32; 4]| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
                let v = &self.partials[at + 4 * k..at + 4 * k + 4];
                let rs = &mut self.state.rigids[k];
                rs.position = d(v[0]);
                rs.orientation = glam::DQuat::from_xyzw(v[1][0] as f64, v[1][1] as f64, v[1][2] as f64, v[1][3] as f64).normalize();
                rs.linear_momentum = d(v[2]);
                rs.angular_momentum = d(v[3]);
                tactus_core::backend::host::update_velocities(rb, rs);
                // The last step's sums were taken about the centre the device wrote (this position).
                self.refs[slot][rb.body] = d(v[0]);
            }
        }
        if let Some(d) = &self.dfsph {
            let at = 3 * self.c.chunks.len() + 2 + 4 * self.c.rigid_count;
            let words: &[u32] = bytemuck::cast_slice(&self.partials[at..at + 4]);
            let recent = self.state.dfsph.report.recent_density_iterations;
            self.state.dfsph.report = d.report(words);
            // The density counts behind the floor come back with the whole state only (`download`).
            self.state.dfsph.report.recent_density_iterations = recent;
        }
        let partials = &self.partials[..3 * self.c.chunks.len()];
        upload::finish_body_sums(&self.c, &mut self.state, partials, &self.refs[slot], &mut self.centroids, &mut self.sums);
        self.host_stale = true;
        if steps == 0 {
            // Forces only (evaluate_forces): no kick, no clock.
            return Ok(Some(false));
        }
        let half_dt = 0.5 * self.model.solver().dt;
        upload::rigid_kick(&self.model, &mut self.state, &self.pending_inputs, half_dt);
        for _ in 0..steps {
            upload::advance_clock(&self.model, &mut self.state);
        }
        let l = &mut self.latency;
        let ms = latency_s * 1e3;
        l.mean_ms = (l.mean_ms * l.submissions as f64 + ms) / (l.submissions + 1) as f64;
        l.max_ms = l.max_ms.max(ms);
        l.submissions += 1;
        l.steps += steps;
        Ok(Some(flag != u32::MAX || upload::rigid_suspect(&self.model, &self.c, &self.state)))
    }

    /// Wait for every submission in flight; then, if one was suspect, the CPU's check on the read-back
    /// state (the same error, body, step and particle as the CPU).
    pub(super) fn settle_all(&mut self) -> Result<Result<(), StepError>, GpuError> {
        while self.ring.in_flight() > 0 {
            let suspect = self.take_result(true)?.unwrap_or(false);
            self.suspect |= suspect;
        }
        if std::mem::take(&mut self.suspect) {
            self.read_particles()?;
            return Ok(check_divergence(&self.model, &self.state));
        }
        Ok(Ok(()))
    }

    /// Forces at the current positions (the CPU step does this before its first step). Nothing may be in
    /// flight (the callers settle first).
    pub(super) fn evaluate_forces(&mut self) -> Result<(), GpuError> {
        debug_assert_eq!(self.ring.in_flight(), 0);
        self.write_refs();
        // The density diffusion only sets ρ and P from s at the start (the CPU's dt = 0); DFSPH's
        // pressure acts over the first half kick alone.
        self.write_diffusion_scale(0.0);
        if let Some(d) = &self.dfsph {
            d.set_kick(&self.gpu, 0.5);
        }
        // The current poses (friction turns rigid bodies' normals with them).
        upload::rigid_poses(&self.state, &mut self.poses);
        if !self.poses.is_empty() {
            self.gpu.queue.write_buffer(&self.bufs.poses, 0, bytemuck::cast_slice(&self.poses));
        }
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode_start(&mut enc, Start::Save);
        self.encode_evaluation(&mut enc);
        self.submit_into_ring(enc, 0);
        self.take_result(true)?;
        // As the CPU's compute_forces: a state over the thresholds tears before its first step.
        self.tear()?;
        self.forces_ready = true;
        Ok(())
    }

    /// The commands of `evaluate_forces` (after `encode_start`).
    pub(super) fn encode_evaluation(&self, enc: &mut wgpu::CommandEncoder) {
        {
            // No kick or drift: pass 0 is empty (keeps the timestamps' indices).
            let _ = self.pass(enc, 0);
        }
        self.encode_forces(enc);
        {
            let _ = self.pass(enc, 6);
        }
        if let Some(f) = &self.fracture {
            f.encode_readback(enc, &self.bufs.pos, &self.bufs.rot);
        }
    }

    /// The rigid bodies' constants (with gravity and the external wrench of `inputs`, held over the
    /// submission) and their state after the first step's drift, for rigid.wgsl.
    pub(super) fn write_rigid_device_state(&mut self, inputs: &Inputs) {
        let gravity = self.model.solver().gravity.as_dvec3();
        let f = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
        for (k, rb) in self.model.rigids().iter().enumerate() {
            // A body's chunks are consecutive (upload::constants).
            let first = self.c.chunks.iter().position(|ch| ch[0] as usize == rb.body).unwrap_or(0);
            let count = self.c.chunks.iter().filter(|ch| ch[0] as usize == rb.body).count();
            let (fe, te) = inputs.wrenches.iter().filter(|w| w.body == rb.body).fold((DVec3::ZERO, DVec3::ZERO), |(a, b), w| (a + w.force, b + w.torque));
            let ii = rb.inv_inertia;
            let c = &mut self.rigid_const[7 * k..7 * k + 7];
            c[0] = [f32::from_bits(rb.body as u32), f32::from_bits(first as u32), f32::from_bits(count as u32), 0.0];
            c[1] = [rb.mass as f32, 0.0, 0.0, 0.0];
            c[2] = f(ii.x_axis);
            c[3] = f(ii.y_axis);
            c[4] = f(ii.z_axis);
            c[5] = f(gravity * rb.mass + fe);
            c[6] = f(te);
            let rs = &self.state.rigids[k];
            let q = rs.orientation.as_quat();
            let st = &mut self.rigid_state[4 * k..4 * k + 4];
            st[0] = f(rs.position);
            st[1] = [q.x, q.y, q.z, q.w];
            st[2] = f(rs.linear_momentum);
            st[3] = f(rs.angular_momentum);
        }
        self.gpu.queue.write_buffer(&self.bufs.rigid_const, 0, bytemuck::cast_slice(&self.rigid_const));
        self.gpu.queue.write_buffer(&self.bufs.rigid_state, 0, bytemuck::cast_slice(&self.rigid_state));
    }

    /// Submit `steps` steps with `inputs` (at most [`MAX_STEPS_PER_SUBMISSION`]) in one command buffer,
    /// without waiting for them. The host integrates the rigid bodies' first step (kick and drift with
    /// the body wrench of the last step read back, exactly as the synchronous step); the later steps of
    /// the submission integrate them on the device (rigid.wgsl) from their own body sums, with the
    /// external wrench held. A scene with rigid bodies has one submission in flight at a time (the next
    /// one's first step needs this one's last body wrench); one without may have the whole ring in flight.
    pub(super) fn submit_steps(&mut self, inputs: &Inputs, steps: u32) -> Result<Result<(), StepError>, GpuError> {
        // Tearing runs the CPU's tear on the host after every step, before the next is encoded (fracture.rs).
        let steps = if self.fracture.is_some() { 1 } else { steps.clamp(1, MAX_STEPS_PER_SUBMISSION) };
        // With DFSPH's snapshot (retry.rs) a submission may have to be done again from its start.
        let most_in_flight = if self.c.rigid_count > 0 || self.timestamps.is_some() || self.snapshot.is_some() { 1 } else { ring::DEPTH };
        // Take what is back without waiting, then wait only for what must be back first.
        while !self.suspect && self.ring.in_flight() > 0 {
            match self.take_result(self.ring.in_flight() >= most_in_flight)? {
                Some(s) => self.suspect |= s,
                None => break,
            }
        }
        if self.suspect {
            return self.settle_all();
        }
        self.upload_if_pending();
        if !self.forces_ready {
            self.evaluate_forces()?;
        }
        // The first step's rigid kick and drift on the host (f64), as the synchronous step.
        let half_dt = 0.5 * self.model.solver().dt;
        let r = self.c.rigid_count;
        upload::rigid_kick(&self.model, &mut self.state, inputs, half_dt);
        upload::rigid_drift(&self.model, &mut self.state, &mut self.poses);
        if r > 0 {
            self.gpu.queue.write_buffer(&self.bufs.poses, 0, bytemuck::cast_slice(&self.poses));
        }
        if r > 0 && steps > 1 {
            self.write_rigid_device_state(inputs);
        }
        self.write_refs();
        self.write_diffusion_scale(self.c.diffusion_scale);
        if let Some(d) = &self.dfsph {
            d.set_kick(&self.gpu, 1.0);
        }
        self.pending_inputs.wrenches.clone_from(&inputs.wrenches);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode_start(&mut enc, Start::Save);
        self.encode_steps(&mut enc, steps);
        self.submit_into_ring(enc, steps);
        if self.fracture.is_some() {
            // A tearing scene is synchronous: this step's tear (at its end positions) before the next
            // step; the broken bonds act from the next step's stress pass.
            let suspect = self.take_result(true)?.unwrap_or(false);
            self.suspect |= suspect;
            self.tear()?;
        }
        Ok(Ok(()))
    }

    /// The commands of a submission of `steps` steps (after `encode_start`; the host's uploads for it
    /// are made by `submit_steps`).
    pub(super) fn encode_steps(&self, enc: &mut wgpu::CommandEncoder, steps: u32) {
        let n = self.c.n as u32;
        let r = self.c.rigid_count;
        enc.copy_buffer_to_buffer(&self.bufs.flag_reset, 0, &self.bufs.flag, 0, 4);
        for j in 0..steps as u64 {
            // Only the last step of a submission writes the timestamps (each pass writes its own pair).
            self.untimed.set(j + 1 < steps as u64);
            if r > 0 && j > 0 {
                // The previous step's last half kick, this one's first, and the drift, on the device.
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rigid"), timestamp_writes: None });
                pass.set_pipeline(&self.pipes.rigid_step);
                pass.set_bind_group(0, &self.binds.rigid_step, &[]);
                pass.dispatch_workgroups((r as u32).div_ceil(64), 1, 1);
            }
            {
                let mut pass = self.pass(enc, 0);
                self.dispatch(&mut pass, &self.pipes.kick_drift, &self.binds.kick_drift, n);
            }
            self.encode_forces(enc);
            {
                let mut pass = self.pass(enc, 6);
                self.dispatch(&mut pass, &self.pipes.kick_check, &self.binds.kick_check, n);
            }
        }
        self.untimed.set(false);
        if let Some(f) = &self.fracture {
            f.encode_readback(enc, &self.bufs.pos, &self.bufs.rot);
        }
    }

    /// The CPU's tear at the positions of the step just read back (nothing in flight), and the live
    /// bonds uploaded when one broke (fracture.rs).
    fn tear(&mut self) -> Result<(), GpuError> {
        if let Some(f) = &mut self.fracture {
            f.tear(&self.gpu, &self.model, &mut self.state, &mut self.c, &super::live_buffers(&self.bufs))?;
        }
        Ok(())
    }

    /// The particle arrays of the device's current state into the host state (steps in flight are
    /// settled first).
    pub(super) fn try_sync(&mut self) -> Result<(), GpuError> {
        if self.ring.in_flight() > 0 {
            // A divergence found here is the next step's to report.
            if let Err(e) = self.settle_all()? {
                self.failure_step = Some(e);
            }
        }
        self.read_particles()
    }

    pub(super) fn read_particles(&mut self) -> Result<(), GpuError> {
        if !self.host_stale {
            return Ok(());
        }
        let n = self.c.n;
        let bytes = 16 * n as u64;
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        for (k, b) in [&self.bufs.pos, &self.bufs.vel, &self.bufs.force, &self.bufs.fluid, &self.bufs.rot].into_iter().enumerate() {
            enc.copy_buffer_to_buffer(b, 0, &self.bufs.sync_staging, k as u64 * bytes, bytes);
        }
        if self.c.diffusion {
            enc.copy_buffer_to_buffer(&self.bufs.diffused, 0, &self.bufs.sync_staging, 5 * bytes, (4 * n as u64).next_multiple_of(4));
        }
        self.gpu.queue.submit([enc.finish()]);
        // Kept between syncs (a frame read-back allocates once).
        let mut all = std::mem::take(&mut self.readback);
        all.resize(5 * n + n.div_ceil(4), [0.0; 4]);
        let r = self.gpu.read_staging(&self.bufs.sync_staging, &mut all);
        if r.is_err() {
            self.readback = all;
            return r;
        }
        let (pos, rest) = all.split_at(n);
        let (vel, rest) = rest.split_at(n);
        let (force, rest) = rest.split_at(n);
        let (fluid, rest) = rest.split_at(n);
        let (rot, diffused) = rest.split_at(n);
        let diffused: &[f32] = bytemuck::cast_slice(diffused);
        upload::write_back(&self.model, &mut self.state, pos, vel, force, fluid, rot, self.c.diffusion.then_some(&diffused[..n]));
        self.readback = all;
        if let Some(d) = &mut self.dfsph {
            d.download(&self.gpu, &mut self.state)?;
        }
        self.host_stale = false;
        Ok(())
    }

    pub(super) fn step_sync(&mut self, inputs: &Inputs) -> Result<Result<(), StepError>, GpuError> {
        if let Err(e) = self.settle_all()? {
            return Ok(Err(e));
        }
        if let Err(e) = self.submit_steps(inputs, 1)? {
            return Ok(Err(e));
        }
        self.settle_all()
    }

    /// A failure found outside a step (`compute_forces`, a read-back), for the next step to report.
    pub(super) fn take_failure(&mut self) -> Result<(), StepError> {
        if let Some(e) = self.failure.take() {
            return Err(self.fail(e));
        }
        match self.failure_step.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
