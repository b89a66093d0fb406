//! What the simulation thread publishes for the window: the [`Snapshot`] and its parts (materials, the
//! proxy, the felt wrench's history), and [`Sim::publish`], which copies the world into it.

use std::time::Instant;

use glam::Vec3;
use tactus_core::MatterState;
use tactus_haptics::{Pose, Wrench};

use super::Sim;

/// One body's material as the panel shows it, with the stable ranges at the world's dt.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyMaterial {
    pub name: String,
    pub state: MatterState,
    pub particles: usize,
    pub viscosity: f32,
    pub max_viscosity: f32,
    pub young_modulus: f32,
    pub poisson_ratio: f32,
    pub max_young_modulus: f32,
}

/// The proxy as the panel shows it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProxyView {
    pub body: usize,
    pub pose: Pose,
    /// Where the device (or the mouse's handle) holds it, world frame.
    pub device_pose: Pose,
    /// The wrench the user feels (sent to the device), N and N·m.
    pub felt: Wrench,
}

/// One sample of the felt wrench for the panel's plots.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WrenchSample {
    pub time: f64,
    pub force: Vec3,
    pub torque: Vec3,
}

/// Samples of the felt wrench kept for the plots (about 4 s at one per 1 ms step).
pub const HISTORY: usize = 4096;

/// A fixed-capacity ring of the newest samples (no allocation once full).
#[derive(Clone, Debug, Default)]
pub struct History {
    samples: Vec<WrenchSample>,
    next: usize,
    /// Samples pushed since the last clear (what [`History::copy_from`] has to bring over).
    pushed: u64,
}

impl History {
    pub fn push(&mut self, s: WrenchSample) {
        if self.samples.len() < HISTORY {
            self.samples.push(s);
        } else {
            self.samples[self.next] = s;
        }
        self.next = (self.next + 1) % HISTORY;
        self.pushed += 1;
    }

    pub fn clear(&mut self) {
        self.samples.clear();
        self.next = 0;
        self.pushed = 0;
    }

    /// Samples oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &WrenchSample> {
        let (a, b) = if self.samples.len() < HISTORY { (&self.samples[..], &self.samples[..0]) } else { (&self.samples[self.next..], &self.samples[..self.next]) };
        a.iter().chain(b.iter())
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Copies `other` into `self`, reusing the storage. When `self` is an earlier copy of `other` (the
    /// snapshot's copy of the simulation's history, published every 15 ms), only the samples pushed since
    /// are copied; else (`other` was cleared since, or is too far ahead) all of them.
    pub fn copy_from(&mut self, other: &History) {
        let new = other.pushed.wrapping_sub(self.pushed);
        let earlier = other.pushed >= self.pushed && new < HISTORY as u64 && self.samples.len() <= other.samples.len();
        if earlier && other.samples.len() < HISTORY {
            // Not full yet: `other` is `self` with samples appended.
            self.samples.extend_from_slice(&other.samples[self.samples.len()..]);
        } else if earlier && self.samples.len() == HISTORY {
            // Both full: the ring slots written since, from `self.next` on.
            let mut i = self.next;
            for _ in 0..new {
                self.samples[i] = other.samples[i];
                i = (i + 1) % HISTORY;
            }
        } else {
            self.samples.clear();
            self.samples.extend_from_slice(&other.samples);
        }
        self.next = other.next;
        self.pushed = other.pushed;
    }
}

/// What the simulation publishes for the window.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    /// Incremented at every reset (the window re-reads the materials then).
    pub generation: u64,
    /// Incremented at every publication.
    pub serial: u64,
    /// Empty when the window draws from the GPU backend's buffers ([`Snapshot::draw`]).
    pub positions: Vec<Vec3>,
    /// With `tactus view --backend gpu`: the backend's device buffers, on the window's device, which the
    /// window draws the particles from (the particle arrays are then not copied, nor read back).
    pub draw: Option<tactus_gpu::DrawSource>,
    /// Per particle: the corotation R_i (identity but for deformable particles), for skinned surfaces.
    pub rotations: Vec<glam::Quat>,
    /// Per rigid body: centre of mass and orientation, for the surfaces of rigid bodies.
    pub rigid_poses: Vec<(Vec3, glam::Quat)>,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub paused: bool,
    /// Measured over the last half second of running.
    pub steps_per_second: f64,
    pub real_time_factor: f64,
    /// Share of the last half second's wall time spent stepping (the window's frame pacing reads it:
    /// [`crate::view::pacing`]).
    pub busy: f64,
    /// Rate windows measured so far (a new value: new rates).
    pub rate_window: u64,
    /// Haptic ticks per second over the last half second; 0 without haptics.
    pub haptic_rate_hz: f64,
    pub haptic_ticks: u64,
    pub device: Option<String>,
    /// The haptic thread's scheduling and its deadline misses so far (`fifo 70, cpu 3; 0 missed`).
    pub haptic_scheduling: Option<String>,
    /// The deadline misses `haptic_scheduling` was written with.
    pub haptic_misses: Option<u64>,
    pub proxy: Option<ProxyView>,
    pub materials: Vec<BodyMaterial>,
    /// Particles per state: fluid, deformable, rigid, static.
    pub counts: [usize; 4],
    /// Why the simulation stopped (divergence, device error); it stays paused until a reset.
    pub error: Option<String>,
    /// The answer to the last material change that was refused.
    pub refused: Option<String>,
    pub history: History,
}

impl Sim {
    fn materials(&self) -> Vec<BodyMaterial> {
        let model = self.driver.model();
        model
            .bodies()
            .iter()
            .enumerate()
            .map(|(i, b)| BodyMaterial {
                name: b.name.clone(),
                state: b.state,
                particles: b.particles.len(),
                viscosity: b.material.viscosity,
                max_viscosity: model.max_stable_viscosity(i),
                young_modulus: b.material.young_modulus,
                poisson_ratio: b.material.poisson_ratio,
                max_young_modulus: model.max_stable_young_modulus(i, b.material.poisson_ratio),
            })
            .collect()
    }

    /// Copies the world into the shared snapshot. `force`: wait for the lock (at start and reset);
    /// otherwise skip when the window holds it.
    pub(super) fn publish(&mut self, force: bool) {
        let mut guard = if force {
            self.shared.lock().unwrap_or_else(|e| e.into_inner())
        } else {
            match self.shared.try_lock() {
                Ok(g) => g,
                Err(_) => return,
            }
        };
        self.serial += 1;
        // The particle arrays are drawn: bring them up to date, unless the window draws them from the GPU
        // backend's buffers (then they are not copied at all).
        if self.draw.is_none() {
            self.driver.sync();
        }
        let (model, state) = (self.driver.model(), self.driver.state());
        let s = &mut *guard;
        // The same world's arrays already there: static particles never move, only the others are copied
        // (in the surgery scene 5,752 of 7,344 particles are static).
        let same_world = !force && s.generation == self.generation && s.draw.is_none() && s.positions.len() == state.position.len() && s.rotations.len() == state.rotation.len();
        s.generation = self.generation;
        s.serial = self.serial;
        match &self.draw {
            Some(d) => {
                s.positions.clear();
                s.rotations.clear();
                if !s.draw.as_ref().is_some_and(|old| old.same_buffers(d)) {
                    s.draw = Some(d.clone());
                }
            }
            None if same_world => {
                for b in model.bodies().iter().filter(|b| b.state != MatterState::Static) {
                    let r = b.particles.clone();
                    s.positions[r.clone()].copy_from_slice(&state.position[r.clone()]);
                    s.rotations[r.clone()].copy_from_slice(&state.rotation[r]);
                }
            }
            None => {
                s.draw = None;
                s.positions.clear();
                s.rotations.clear();
                s.positions.extend_from_slice(&state.position);
                s.rotations.extend_from_slice(&state.rotation);
            }
        }
        s.rigid_poses.clear();
        s.rigid_poses.extend(state.rigids.iter().map(|r| (r.position.as_vec3(), r.orientation.as_quat().normalize())));
        s.time = state.time;
        s.step = state.step;
        s.dt = model.solver().dt as f64;
        s.paused = self.paused;
        s.steps_per_second = self.clock.steps_per_second;
        s.real_time_factor = self.clock.real_time_factor;
        s.busy = self.clock.busy;
        s.rate_window = self.clock.windows;
        s.haptic_rate_hz = self.clock.haptic_rate_hz;
        s.haptic_ticks = self.totals.haptic_ticks + self.record.haptic_ticks;
        // The device's name and scheduling line are rewritten only when they change (no formatting at
        // every publication).
        let name = self.driver.haptics().map(|h| h.device_name());
        if s.device.as_deref() != name {
            s.device = name.map(str::to_string);
        }
        let sched = self.driver.haptics().and_then(|h| Some((h.scheduling()?, h.deadline_misses())));
        if force || sched.map(|(_, m)| m) != s.haptic_misses || sched.is_some() != s.haptic_scheduling.is_some() {
            s.haptic_scheduling = sched.map(|(sc, m)| format!("{}; {m} missed", sc.short()));
            s.haptic_misses = sched.map(|(_, m)| m);
        }
        s.proxy = self.record.proxy_view.or_else(|| self.initial_proxy_view());
        if force || s.materials.len() != model.bodies().len() || s.materials.iter().zip(model.bodies()).any(|(m, b)| m.viscosity != b.material.viscosity || m.young_modulus != b.material.young_modulus) {
            s.materials = self.materials();
        }
        s.counts = model.particles_per_state();
        s.error = self.error.clone();
        s.refused = self.refused.clone();
        s.history.copy_from(&self.record.history);
        self.last_publish = Instant::now();
    }

    /// The proxy before the first step (at rest where the scene puts it).
    fn initial_proxy_view(&self) -> Option<ProxyView> {
        let h = self.driver.haptics()?;
        let b = h.proxy_body();
        let rs = &self.driver.state().rigids[self.driver.model().bodies()[b].rigid?];
        let pose = Pose::from(rs);
        Some(ProxyView { body: b, pose, device_pose: pose, felt: Wrench::default() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: u64) -> WrenchSample {
        WrenchSample { time: k as f64, force: Vec3::splat(k as f32), torque: Vec3::ZERO }
    }

    /// A copy kept up to date sample batch by batch holds what a full copy would: before the ring is
    /// full, across its wrap-around, after a batch larger than the ring and after a clear.
    #[test]
    fn an_incremental_copy_of_the_history_equals_the_history() {
        let (mut h, mut copy) = (History::default(), History::default());
        let mut k = 0;
        for batch in [1, 15, 1000, 3000, 200, 4096, 5000, 7, 0, 333] {
            for _ in 0..batch {
                h.push(sample(k));
                k += 1;
            }
            copy.copy_from(&h);
            assert_eq!(copy.len(), h.len());
            assert!(copy.iter().eq(h.iter()), "after {k} samples");
        }
        assert_eq!(copy.iter().next().unwrap().time, (k - HISTORY as u64) as f64, "the oldest kept");
        h.clear();
        h.push(sample(1));
        copy.copy_from(&h);
        assert!(copy.iter().eq(h.iter()) && copy.len() == 1, "a cleared history is copied whole");
    }
}
