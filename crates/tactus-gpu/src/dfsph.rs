//! DFSPH on the device (`world.solver.pressure = "dfsph"`): the CPU's formulation (tactus-core
//! `solver/dfsph.rs`: divergence-free then constant-density solve, projected relaxed Jacobi in κ = P V²
//! with the Chebyshev acceleration (its weights uploaded from the CPU's table), the same factors, warm
//! start, bounds and iteration limits), in `shaders/dfsph.wgsl`.
//!
//! Inside the step's submission, with no read-back: after the density pass, `prepare` (fluid pressure
//! zero for the non-pressure forces, solids' contact pressure and boundary density); after the force
//! passes, the two solves and the pressure forces, before the body sums. Each solve encodes
//! a number of rounds of (residual with per-workgroup error sums, error, update, apply); the particle
//! passes are dispatched indirectly from a small buffer of dispatch arguments, which the error pass (one
//! workgroup, a fixed-order tree over the workgroup sums: deterministic, no float atomics) sets to zero
//! workgroups once the CPU's stopping rule holds. So a converged solve's later rounds cost only their
//! (empty) dispatches and a one-workgroup pass that returns at once. The control buffer also
//! accumulates the report (`tactus_core::DfsphReport`), which comes back with the step's small result
//! through the ring.
//!
//! **Rounds.** All `MAX_ITERATIONS` + 1 rounds always suffice, but most of them are empty dispatches
//! (cheap on lavapipe, docs/gpu.md; a launch and a barrier each on a GPU). So [`Rounds`] encodes fewer: twice the most iterations of the last
//! submissions plus a margin. A solve that has not stopped after its encoded rounds marks the
//! submission incomplete (`end_solve`), and the host then does that submission again from a copy of
//! its starting state, with all rounds (`retry.rs`): the results are those of the full encoding, bit
//! for bit, since every pass is deterministic and a stopped solve's later rounds change nothing.

use tactus_core::dfsph::{chebyshev_weights, factor_floor, RECENT, BOUNDARY_RELAXATION, MAX_ITERATIONS, MIN_DIVERGENCE_NEIGHBORS, MIN_ITERATIONS, RELAXATION, WARM_START};
use tactus_core::{DfsphReport, MatterState, Model, State};

use crate::gpu::{groups, Gpu};

const DFSPH_WGSL: &str = include_str!("shaders/dfsph.wgsl");
const RUNS_WGSL: &str = include_str!("shaders/runs.wgsl");

/// Bytes of the report in the control buffer (words 8-23), read back with every step's result.
pub(crate) const REPORT_BYTES: u64 = 64;
const REPORT_OFFSET: u64 = 32;
/// The words of the submission's own record (dfsph.wgsl `S_MAX_DIV`, `S_MAX_DEN`, `S_INCOMPLETE`),
/// cleared at the start of every submission: inside the report, so they come back with it.
const SUBMISSION_OFFSET: u64 = 4 * 17;
const SUBMISSION_BYTES: u64 = 12;
/// The control word of the density solve's floor (dfsph.wgsl `R_FLOOR`), inside the report, and of the
/// last `RECENT` full-step density counts it is taken from (`H_RECENT`), outside it: they come back only
/// with the whole state (`download`).
const FLOOR_WORD: usize = 20;
const RECENT_WORD: usize = 24;
/// The rounds a solve needs at most: the CPU's rule stops it at `MAX_ITERATIONS`.
pub(crate) const ALL_ROUNDS: u32 = MAX_ITERATIONS + 1;
/// Submissions whose iteration counts set the rounds of the next one.
const HISTORY: usize = 8;

/// What one submission's solves did (words 17-19 of the control buffer).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct SubmissionRecord {
    /// The most iterations of any divergence / density solve in the submission.
    pub most: [u32; 2],
    /// Solves that had not stopped when their encoded rounds ran out.
    pub incomplete: u32,
}

/// The rounds each solve encodes (divergence, density), from the iterations of the last [`HISTORY`]
/// submissions: 2 m + 4 iterations (m the most of them; at least the CPU's `MIN_ITERATIONS`, at most its
/// `MAX_ITERATIONS`) plus the round whose error check stops the solve. Before any history: m = 0.
#[derive(Clone, Debug)]
pub struct Rounds {
    /// Encode every round always (`GpuOptions::dfsph_all_rounds`): no history, no repetition.
    pub all: bool,
    /// The rounds the next submission encodes per solve.
    pub next: [u32; 2],
    recent: [[u32; 2]; HISTORY],
    at: usize,
    /// Submissions done again with all rounds because a solve had not stopped within its rounds.
    pub repeated: u64,
    /// Submissions whose solves all stopped within their encoded rounds.
    pub completed: u64,
}

impl Rounds {
    fn new(all: bool) -> Self {
        let mut r = Rounds { all, next: [0; 2], recent: [[0; 2]; HISTORY], at: 0, repeated: 0, completed: 0 };
        r.next = r.rounds_from_history();
        r
    }

    fn rounds_from_history(&self) -> [u32; 2] {
        if self.all {
            return [ALL_ROUNDS; 2];
        }
        let mut next = [0; 2];
        for (s, n) in next.iter_mut().enumerate() {
            let most = self.recent.iter().map(|r| r[s]).max().unwrap_or(0);
            *n = (2 * most + 4).clamp(MIN_ITERATIONS, MAX_ITERATIONS) + 1;
        }
        next
    }

    /// A submission came back complete: its iterations join the history.
    fn completed(&mut self, record: &SubmissionRecord) {
        self.completed += 1;
        self.recent[self.at] = record.most;
        self.at = (self.at + 1) % HISTORY;
        self.next = self.rounds_from_history();
    }
}

/// `Dfsph` in dfsph.wgsl (same layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    kick_dt: f32,
    divergence_bound: f32,
    density_bound: f32,
    floor: f32,
    fluid_count: f32,
    relaxation: f32,
    boundary_relaxation: f32,
    warm_start: f32,
    groups_x: u32,
    groups_y: u32,
    min_iterations: u32,
    max_iterations: u32,
    min_neighbors: u32,
    partial_count: u32,
    rest: f32,
    /// 1 when the density solve's count raises the floor (a full step's kick; the CPU's ratchet,
    /// `tactus_core::DfsphReport::density_floor`), 0 at the first evaluation.
    ratchet: u32,
}

/// The buffers of the step that the DFSPH passes read or write (owned by the backend).
pub(crate) struct StepBuffers<'a> {
    pub params: &'a wgpu::Buffer,
    pub sorted_xp: &'a wgpu::Buffer,
    pub sorted_gb: &'a wgpu::Buffer,
    pub cell_start: &'a wgpu::Buffer,
    pub hdr: &'a wgpu::Buffer,
    pub mat: &'a wgpu::Buffer,
    pub fluid: &'a wgpu::Buffer,
    pub sorted_pv: &'a wgpu::Buffer,
    pub sorted_vv: &'a wgpu::Buffer,
    pub force: &'a wgpu::Buffer,
}

/// One solve's pipelines and bind groups (divergence or density).
struct Solve {
    residual: (wgpu::ComputePipeline, wgpu::BindGroup),
    error: (wgpu::ComputePipeline, wgpu::BindGroup),
    warm: (wgpu::ComputePipeline, wgpu::BindGroup),
    update: (wgpu::ComputePipeline, wgpu::BindGroup),
    store: (wgpu::ComputePipeline, wgpu::BindGroup),
}

pub(crate) struct Dfsph {
    params: Params,
    uniform: wgpu::Buffer,
    warm: wgpu::Buffer,
    control: wgpu::Buffer,
    args: wgpu::Buffer,
    prepare: (wgpu::ComputePipeline, wgpu::BindGroup),
    factors: (wgpu::ComputePipeline, wgpu::BindGroup),
    predict_forces: (wgpu::ComputePipeline, wgpu::BindGroup),
    begin: (wgpu::ComputePipeline, wgpu::BindGroup),
    apply: (wgpu::ComputePipeline, wgpu::BindGroup),
    total: (wgpu::ComputePipeline, wgpu::BindGroup),
    pressure_forces: (wgpu::ComputePipeline, wgpu::BindGroup),
    divergence: Solve,
    density: Solve,
    /// The host report when the device's counters were last reset (they count from there).
    base: DfsphReport,
    /// Scratch of the warm-start read-back.
    warm_host: Vec<[f32; 2]>,
    end_solve: (wgpu::ComputePipeline, wgpu::BindGroup),
    /// The rounds encoded per solve (read while encoding, through `&self`).
    rounds: std::cell::RefCell<Rounds>,
}

impl Dfsph {
    /// The passes for `model` (None without DFSPH or without fluid), with the state's warm-start pressures.
    pub(crate) fn new(gpu: &Gpu, model: &Model, state: &State, b: &StepBuffers, all_rounds: bool) -> Option<Self> {
        let settings = model.solver().dfsph?;
        let fluid_count = model.particles_per_state()[MatterState::Fluid.code() as usize];
        if fluid_count == 0 {
            return None;
        }
        let n = model.particle_count() as u64;
        let (gx, gy) = groups(n as u32, gpu.limits.max_compute_workgroups_per_dimension);
        let s = model.solver();
        let params = Params {
            kick_dt: s.dt,
            divergence_bound: settings.max_divergence_error,
            density_bound: settings.max_density_error,
            floor: factor_floor(&s.kernel, s.spacing),
            fluid_count: fluid_count as f32,
            relaxation: RELAXATION,
            boundary_relaxation: BOUNDARY_RELAXATION,
            warm_start: WARM_START,
            groups_x: gx,
            groups_y: gy,
            min_iterations: MIN_ITERATIONS,
            max_iterations: MAX_ITERATIONS,
            min_neighbors: MIN_DIVERGENCE_NEIGHBORS,
            partial_count: gx * gy,
            rest: s.rest_number_density,
            ratchet: 1,
        };
        let uniform = gpu.uniform("dfsph", &params);
        let vstar = gpu.storage_zeroed("dfsph_vstar", 16 * n);
        let kappa = gpu.storage_zeroed("dfsph_kappa", 4 * n);
        let kappa_before = gpu.storage_zeroed("dfsph_kappa_before", 4 * n);
        let weights = gpu.storage("dfsph_weights", &chebyshev_weights());
        let inc = gpu.storage_zeroed("dfsph_inc", 4 * n);
        let residual = gpu.storage_zeroed("dfsph_residual", 4 * n);
        let factor = gpu.storage_zeroed("dfsph_factor", 16 * n);
        let warm = gpu.storage_zeroed("dfsph_warm", 8 * n);
        let partial = gpu.storage_zeroed("dfsph_partial", 4 * (gx * gy) as u64);
        let control = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dfsph_control"),
            size: 4 * 32,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let args = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dfsph_args"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
            mapped_at_creation: false,
        });
        let entries = [
            "prepare", "factors", "predict_forces", "begin_solve", "apply", "total", "pressure_forces",
            "residual_divergence", "error_divergence", "warm_divergence", "update_divergence", "store_divergence",
            "residual_density", "error_density", "warm_density", "update_density", "store_density", "end_solve",
        ];
        let mut p = gpu.pipelines("dfsph", &format!("{DFSPH_WGSL}\n{RUNS_WGSL}"), &entries).into_iter();
        let mut make = |bindings: &[(u32, &wgpu::Buffer)]| {
            let pipe = p.next().unwrap();
            let bind = gpu.bind(&pipe, bindings);
            (pipe, bind)
        };
        let u = &uniform;
        let prepare = make(&[(0, b.params), (1, b.sorted_xp), (2, b.sorted_gb), (3, b.cell_start), (4, b.mat), (6, b.fluid), (7, b.sorted_pv), (11, b.hdr), (25, &factor)]);
        let factors = make(&[(0, b.params), (1, b.sorted_xp), (2, b.sorted_gb), (3, b.cell_start), (4, b.mat), (8, b.sorted_vv), (11, b.hdr), (20, u), (21, &vstar), (25, &factor)]);
        let predict_forces = make(&[(0, b.params), (2, b.sorted_gb), (4, b.mat), (9, b.force), (20, u), (21, &vstar)]);
        let begin = make(&[(20, u), (29, &control), (30, &args)]);
        let apply = make(&[(0, b.params), (1, b.sorted_xp), (2, b.sorted_gb), (3, b.cell_start), (4, b.mat), (11, b.hdr), (20, u), (21, &vstar), (23, &inc)]);
        let total = make(&[(0, b.params), (2, b.sorted_gb), (6, b.fluid), (8, b.sorted_vv), (22, &kappa), (27, &warm)]);
        let pressure_forces = make(&[(0, b.params), (1, b.sorted_xp), (2, b.sorted_gb), (3, b.cell_start), (9, b.force), (11, b.hdr), (22, &kappa)]);
        let mut solve = || Solve {
            residual: make(&[(0, b.params), (1, b.sorted_xp), (2, b.sorted_gb), (3, b.cell_start), (11, b.hdr), (20, u), (21, &vstar), (24, &residual), (25, &factor), (28, &partial)]),
            error: make(&[(20, u), (28, &partial), (29, &control), (30, &args)]),
            warm: make(&[(0, b.params), (2, b.sorted_gb), (8, b.sorted_vv), (20, u), (22, &kappa), (23, &inc), (24, &residual), (25, &factor), (27, &warm)]),
            update: make(&[(0, b.params), (20, u), (22, &kappa), (23, &inc), (24, &residual), (25, &factor), (26, &kappa_before), (29, &control), (31, &weights)]),
            store: make(&[(0, b.params), (2, b.sorted_gb), (6, b.fluid), (22, &kappa), (27, &warm)]),
        };
        let divergence = solve();
        let density = solve();
        let end_solve = make(&[(29, &control), (30, &args)]);
        let mut d = Dfsph {
            params,
            uniform,
            warm,
            control,
            args,
            prepare,
            factors,
            predict_forces,
            begin,
            apply,
            total,
            pressure_forces,
            divergence,
            density,
            base: DfsphReport::default(),
            warm_host: vec![[0.0; 2]; n as usize],
            end_solve,
            rounds: std::cell::RefCell::new(Rounds::new(all_rounds)),
        };
        d.upload(gpu, state);
        Some(d)
    }

    /// The state's warm-start pressures up, and the report's counters reset (they count from its report).
    pub(crate) fn upload(&mut self, gpu: &Gpu, state: &State) {
        let sv = &state.dfsph;
        for (i, w) in self.warm_host.iter_mut().enumerate() {
            *w = [sv.divergence_pressure[i], sv.density_pressure[i]];
        }
        gpu.queue.write_buffer(&self.warm, 0, bytemuck::cast_slice(&self.warm_host));
        let mut control = [0u32; 32];
        control[12] = (sv.report.worst_density_error as f32).to_bits();
        control[FLOOR_WORD] = sv.report.density_floor;
        control[RECENT_WORD..RECENT_WORD + RECENT].copy_from_slice(&sv.report.recent_density_iterations);
        gpu.queue.write_buffer(&self.control, 0, bytemuck::cast_slice(&control));
        self.base = sv.report;
    }

    /// The kick the pressure acts over: 1 in a step, ½ at the first evaluation (as the CPU's `solve`,
    /// whose density count raises the floor only in a step).
    pub(crate) fn set_kick(&self, gpu: &Gpu, kick: f32) {
        let kick_dt = kick * self.params.kick_dt;
        let offset = std::mem::offset_of!(Params, kick_dt) as u64;
        gpu.queue.write_buffer(&self.uniform, offset, bytemuck::bytes_of(&kick_dt));
        let ratchet = (kick == 1.0) as u32;
        let offset = std::mem::offset_of!(Params, ratchet) as u64;
        gpu.queue.write_buffer(&self.uniform, offset, bytemuck::bytes_of(&ratchet));
    }

    fn run(&self, pass: &mut wgpu::ComputePass, (pipe, bind): &(wgpu::ComputePipeline, wgpu::BindGroup), indirect: Option<u64>) {
        pass.set_pipeline(pipe);
        pass.set_bind_group(0, bind, &[]);
        match indirect {
            Some(offset) => pass.dispatch_workgroups_indirect(&self.args, offset),
            None => pass.dispatch_workgroups(self.params.groups_x, self.params.groups_y, 1),
        }
    }

    /// After the density pass.
    pub(crate) fn encode_prepare(&self, pass: &mut wgpu::ComputePass) {
        self.run(pass, &self.prepare, None);
    }

    /// After the non-pressure forces, before the body sums: both solves and the pressure forces.
    pub(crate) fn encode_solve(&self, pass: &mut wgpu::ComputePass) {
        self.run(pass, &self.factors, None);
        self.encode_one(pass, &self.divergence, 0);
        self.run(pass, &self.predict_forces, None);
        self.encode_one(pass, &self.density, 1);
        self.run(pass, &self.total, None);
        self.run(pass, &self.pressure_forces, None);
    }

    /// One solve (`which`: 0 divergence, 1 density).
    fn encode_one(&self, pass: &mut wgpu::ComputePass, s: &Solve, which: usize) {
        let one = |pass: &mut wgpu::ComputePass, (pipe, bind): &(wgpu::ComputePipeline, wgpu::BindGroup)| {
            pass.set_pipeline(pipe);
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        };
        let rounds = self.rounds.borrow().next[which];
        one(pass, &self.begin);
        self.run(pass, &s.residual, None);
        self.run(pass, &s.warm, None);
        self.run(pass, &self.apply, None);
        // Round k checks the error after k iterations; the last encoded round has no iteration after
        // it (with all rounds: the CPU's limit, MAX_ITERATIONS iterations).
        for k in 0..rounds {
            self.run(pass, &s.residual, Some(0));
            one(pass, &s.error);
            if k + 1 < rounds {
                self.run(pass, &s.update, Some(0));
                self.run(pass, &self.apply, Some(0));
            }
        }
        if rounds < ALL_ROUNDS {
            // Not stopped yet: the submission is incomplete (done again with all rounds, retry.rs).
            one(pass, &self.end_solve);
        }
        self.run(pass, &s.store, None);
    }

    /// At the start of a submission: its own record cleared.
    pub(crate) fn clear_record(&self, enc: &mut wgpu::CommandEncoder) {
        enc.clear_buffer(&self.control, SUBMISSION_OFFSET, Some(SUBMISSION_BYTES));
    }

    /// The submission's record in the words of `copy_report`.
    pub(crate) fn record(words: &[u32]) -> SubmissionRecord {
        SubmissionRecord { most: [words[9], words[10]], incomplete: words[11] }
    }

    /// A submission's result came back: its record feeds the rounds of the next ones. Returns whether it
    /// must be done again with all rounds (a solve had not stopped within its rounds); the rounds are
    /// then all, for that repetition.
    pub(crate) fn take_record(&self, words: &[u32]) -> bool {
        let record = Self::record(words);
        let mut r = self.rounds.borrow_mut();
        if record.incomplete > 0 {
            r.repeated += 1;
            r.next = [ALL_ROUNDS; 2];
            return true;
        }
        r.completed(&record);
        false
    }

    /// The rounds and how often a submission was done again.
    pub(crate) fn rounds(&self) -> Rounds {
        self.rounds.borrow().clone()
    }

    /// The buffers a submission changes and reads again (its starting state, retry.rs).
    pub(crate) fn state_buffers(&self) -> [&wgpu::Buffer; 2] {
        [&self.warm, &self.control]
    }

    /// Copy the report into a read-back buffer at `offset`.
    pub(crate) fn copy_report(&self, enc: &mut wgpu::CommandEncoder, to: &wgpu::Buffer, offset: u64) {
        enc.copy_buffer_to_buffer(&self.control, REPORT_OFFSET, to, offset, REPORT_BYTES);
    }

    /// The report of the state whose read-back holds `words` (the 16 words of `copy_report`).
    pub(crate) fn report(&self, words: &[u32]) -> DfsphReport {
        let b = &self.base;
        let err = |w: u32| f32::from_bits(w) as f64;
        DfsphReport {
            divergence_iterations: words[0],
            density_iterations: words[1],
            divergence_error: err(words[2]),
            density_error: err(words[3]),
            worst_density_error: b.worst_density_error.max(err(words[4])),
            capped_solves: b.capped_solves + words[5] as u64,
            solves: b.solves + words[6] as u64,
            total_divergence_iterations: b.total_divergence_iterations + words[7] as u64,
            total_density_iterations: b.total_density_iterations + words[8] as u64,
            density_floor: words[FLOOR_WORD - 8],
            // Read back with the whole state (`download`); the caller keeps the host's until then.
            recent_density_iterations: b.recent_density_iterations,
        }
    }

    /// The device's warm-start pressures into the host state (for a read-back of the whole state).
    pub(crate) fn download(&mut self, gpu: &Gpu, state: &mut State) -> Result<(), crate::GpuError> {
        gpu.read_buffer(&self.warm, &mut self.warm_host)?;
        let mut control = [0u32; 32];
        gpu.read_buffer(&self.control, &mut control)?;
        let sv = &mut state.dfsph;
        sv.report.recent_density_iterations.copy_from_slice(&control[RECENT_WORD..RECENT_WORD + RECENT]);
        for (i, w) in self.warm_host.iter().enumerate() {
            sv.divergence_pressure[i] = w[0];
            sv.density_pressure[i] = w[1];
        }
        Ok(())
    }
}
