//! The GPU step against the CPU step from the same state: neighbour counts, one step's densities and
//! forces per medium and the interaction forces, the same divergence error, and the refusals.

mod common;
use common::*;
use glam::Vec3;
use tactus_core::*;
use tactus_gpu::{GpuBackend, GpuError, GpuOptions};

fn no_stages(_: Stage) {}

#[test]
fn neighbour_counts_equal_the_cpu_lists() {
    if !has_adapter() {
        return;
    }
    let (model, mut state) = build(&sloshing_tank()).unwrap();
    // Off the lattice, so that no pair sits at exactly r = h.
    let mut rng = Rng(99);
    let s = model.solver().spacing;
    for x in &mut state.position {
        *x += Vec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5) * 0.3 * s;
    }
    let mut gpu = backend(model.clone(), state.clone());
    let got = gpu.neighbor_counts().unwrap();
    step::compute_forces(&model, &mut state);
    let h2 = model.solver().kernel.h * model.solver().kernel.h;
    let grid = state.neighbors();
    let mut total = 0usize;
    #[allow(clippy::needless_range_loop)]
    for i in 0..model.particle_count() {
        let want = grid.neighbors(i).iter().filter(|&&j| (state.position[i] - state.position[j as usize]).length_squared() < h2).count();
        assert_eq!(got[i] as usize, want, "particle {i} (body {})", model.particles().body[i]);
        total += want;
    }
    // Most particles are the tank's (static pairs are not used); the moving ones have tens each.
    assert!(total > 2 * model.particle_count(), "a real test: {total} pairs for {} particles", model.particle_count());
}

/// Max |a − b| over `ids` relative to max |b|.
fn rel_err(ids: &[usize], a: impl Fn(usize) -> f64, b: impl Fn(usize) -> f64, scale: impl Fn(usize) -> f64) -> (f64, f64) {
    let max = ids.iter().map(|&i| scale(i)).fold(0.0, f64::max);
    let err = ids.iter().map(|&i| (a(i) - b(i)).abs()).fold(0.0, f64::max);
    (err / max.max(1e-30), max)
}

#[test]
fn one_step_matches_the_cpu_per_medium_and_for_interactions() {
    if !has_adapter() {
        return;
    }
    one_step_matches_the_cpu(&GpuOptions::default(), sloshing_tank());
}

/// The same without δ-SPH density diffusion (on by default, δ = 0.1), and with every fluid particle
/// carrying a diffused density d = 0.2: at the free surface (a deficient neighbourhood) it gives no
/// pressure and takes no part (density_diffusion.rs `FULL_NEIGHBOURHOOD`), on the device as on the CPU.
#[test]
fn one_step_with_and_without_density_diffusion_matches_the_cpu() {
    if !has_adapter() {
        return;
    }
    let mut desc = sloshing_tank();
    desc.world.solver.density_diffusion = 0.0;
    one_step_matches_the_cpu(&GpuOptions::default(), desc);
    let desc = sloshing_tank();
    assert_eq!(desc.world.solver.density_diffusion, DENSITY_DIFFUSION);
    one_step_matches_the_cpu_from(&GpuOptions::default(), desc, &|model, state| {
        for b in model.bodies().iter().filter(|b| b.state == MatterState::Fluid) {
            state.density_diffusion[b.particles.clone()].fill(0.2);
        }
    });
}

/// The same over stored neighbour lists (the measurement option), with friction.
#[test]
fn one_step_over_neighbour_lists_matches_the_cpu() {
    if !has_adapter() {
        return;
    }
    one_step_matches_the_cpu(&GpuOptions { neighbor_lists: true, ..Default::default() }, sloshing_tank());
    one_step_matches_the_cpu(&GpuOptions { neighbor_lists: true, ..Default::default() }, sliding_solids());
}

/// The same with Coulomb friction between solids (a box and a jelly sliding on the ground, a box at rest).
#[test]
fn one_step_with_friction_matches_the_cpu() {
    if !has_adapter() {
        return;
    }
    one_step_matches_the_cpu(&GpuOptions::default(), sliding_solids());
}

/// The same on the hashed grid (the dense grid over the particles' bounds is the default).
#[test]
fn one_step_matches_the_cpu_on_the_hashed_grid() {
    if !has_adapter() {
        return;
    }
    one_step_matches_the_cpu(&GpuOptions { hashed_grid: true, ..Default::default() }, sloshing_tank());
}

fn one_step_matches_the_cpu(options: &GpuOptions, desc: SceneDesc) {
    one_step_matches_the_cpu_from(options, desc, &|_, _| {});
}

/// As `one_step_matches_the_cpu`, with `prepare` editing the state after the CPU's first steps.
fn one_step_matches_the_cpu_from(options: &GpuOptions, desc: SceneDesc, prepare: &dyn Fn(&Model, &mut State)) {
    let (model, mut state) = build(&desc).unwrap();
    // Some motion first (water sloshing, the box falling onto it), on the CPU.
    for _ in 0..40 {
        step(&model, &mut state, &Inputs::default()).unwrap();
    }
    prepare(&model, &mut state);
    let mut cpu = CpuBackend::new(model.clone(), state.clone());
    let mut gpu = backend_with(model.clone(), state.clone(), options);
    cpu.step(&Inputs::default(), &mut no_stages).unwrap();
    gpu.step(&Inputs::default(), &mut no_stages).unwrap();
    gpu.sync();
    let (c, g) = (cpu.state(), gpu.state());
    if model.solver().density_diffusion > 0.0 && model.bodies().iter().any(|b| b.state == MatterState::Fluid) {
        let dmax = c.density_diffusion.iter().fold(0.0f32, |m, d| m.max(d.abs()));
        let err = c.density_diffusion.iter().zip(&g.density_diffusion).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        println!("diffused density ratio: max {dmax:.3e}, error {err:.2e}");
        assert!(dmax > 0.0 && err <= 1e-3 * dmax, "diffused density {err} of {dmax}");
    }
    for st in MatterState::ALL {
        let ids: Vec<usize> = (0..model.particle_count()).filter(|&i| model.particles().state[i] == st).collect();
        if ids.is_empty() {
            continue;
        }
        let (d, dmax) = rel_err(&ids, |i| g.density[i] as f64, |i| c.density[i] as f64, |i| c.density[i] as f64);
        println!("{}: {} particles, density error {:.2e} of {dmax:.1} kg/m³", st.name(), ids.len(), d);
        assert!(d <= 1e-4, "{}: density error {d:.2e}", st.name());
        if st == MatterState::Static {
            assert!(ids.iter().all(|&i| g.force[i] == Vec3::ZERO && c.force[i] == Vec3::ZERO));
            continue;
        }
        let (f, fmax) = rel_err(&ids, |i| (g.force[i] - c.force[i]).length() as f64, |_| 0.0, |i| c.force[i].length() as f64);
        println!("{}: force error {:.2e} of {fmax:.3e} N", st.name(), f);
        assert!(fmax > 0.0 && f <= 1e-3, "{}: force error {f:.2e}", st.name());
    }
    // The interaction forces: each body's sum (internal pairs cancel).
    let fmax = c.body_force.iter().map(|f| f.length()).fold(0.0, f64::max);
    for (b, body) in model.bodies().iter().enumerate() {
        let e = (g.body_force[b] - c.body_force[b]).length() / fmax;
        let t = (g.body_torque[b] - c.body_torque[b]).length() / c.body_torque.iter().map(|t| t.length()).fold(1e-30, f64::max);
        println!("{}: interaction force {:?} N, error {e:.2e}, torque error {t:.2e}", body.name, c.body_force[b]);
        assert!(e <= 1e-3 && t <= 1e-3, "{}: force error {e:.2e}, torque error {t:.2e}", body.name);
    }
    // The contacts are real: each moving body is pushed.
    for (b, body) in model.bodies().iter().enumerate() {
        assert!(body.state == MatterState::Static || c.body_force[b].length() > 0.0, "{} feels nothing", body.name);
    }
    // The rigid bodies' poses after the step.
    for (rc, rg) in c.rigids.iter().zip(&g.rigids) {
        assert!((rc.position - rg.position).length() < 1e-6, "{:?} vs {:?}", rc.position, rg.position);
    }
}

#[test]
fn divergence_gives_the_cpus_error() {
    if !has_adapter() {
        return;
    }
    let (model, mut state) = build(&sloshing_tank()).unwrap();
    let i = model.bodies()[1].particles.start + 17;
    state.velocity[i] = Vec3::new(0.0, 0.0, 50.0);
    let mut cpu = CpuBackend::new(model.clone(), state.clone());
    let mut gpu = backend(model, state);
    let e_cpu = cpu.step(&Inputs::default(), &mut no_stages).unwrap_err();
    let e_gpu = gpu.step(&Inputs::default(), &mut no_stages).unwrap_err();
    println!("{e_gpu}");
    assert!(matches!(&e_gpu, StepError::Diverged { body, step: 1, particle: Some(_), .. } if body == "water"));
    // Same body, step, particle and reason (speeds agree to the printed digits).
    assert_eq!(e_gpu, e_cpu);
}

fn fluid_block(count_per_side: u32) -> SceneDesc {
    let s = 0.02;
    let side = s * count_per_side as f32;
    let water = BodyDesc::new("water", MatterState::Fluid, cuboid(Vec3::splat(side)), Vec3::new(0.0, 0.5 * side, 0.0), MaterialDesc::default());
    SceneDesc { world: world(s), bodies: vec![water] }
}

#[test]
fn a_scene_over_the_limits_is_refused_naming_the_limit() {
    if !has_adapter() {
        return;
    }
    let cap = wgpu::Limits { max_storage_buffer_binding_size: 64 * 1024, ..wgpu::Limits::default() };
    let options = GpuOptions { cap_limits: Some(cap), ..Default::default() };
    let (model, state) = build(&fluid_block(13)).unwrap();
    let n = model.particle_count() as u64;
    let err = GpuBackend::with_options(model, state, &options).err().expect("over the limit");
    println!("{err}");
    let GpuError::Limit { limit, value, largest_particles, .. } = err.clone() else { panic!("{err}") };
    assert_eq!(limit, "max_storage_buffer_binding_size");
    assert_eq!(value, 64 * 1024);
    assert!(largest_particles > 0 && largest_particles < n);
    assert!(err.to_string().contains("max_storage_buffer_binding_size") && err.to_string().contains(&largest_particles.to_string()));
    // A block of at most that many particles runs under the same cap.
    let side = (largest_particles as f64).cbrt().floor() as u32;
    let (model, state) = build(&fluid_block(side)).unwrap();
    assert!(model.particle_count() as u64 <= largest_particles);
    let mut gpu = GpuBackend::with_options(model, state, &options).unwrap();
    gpu.step(&Inputs::default(), &mut no_stages).unwrap();
}

/// The same with one particle far from the others: the particles' bounds then hold more cells than the
/// grid has buckets, and the cells are hashed (the other tests run on the dense grid).
#[test]
fn neighbour_counts_equal_the_cpu_lists_on_the_hashed_grid() {
    if !has_adapter() {
        return;
    }
    let (model, mut state) = build(&sloshing_tank()).unwrap();
    let mut rng = Rng(5);
    let s = model.solver().spacing;
    for x in &mut state.position {
        *x += Vec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5) * 0.3 * s;
    }
    let far = model.bodies()[1].particles.start;
    state.position[far] = Vec3::new(0.9, 0.9, -0.9);
    let mut gpu = backend(model.clone(), state.clone());
    let got = gpu.neighbor_counts().unwrap();
    step::compute_forces(&model, &mut state);
    let h2 = model.solver().kernel.h * model.solver().kernel.h;
    #[allow(clippy::needless_range_loop)]
    for i in 0..model.particle_count() {
        let want = state.neighbors().neighbors(i).iter().filter(|&&j| (state.position[i] - state.position[j as usize]).length_squared() < h2).count();
        assert_eq!(got[i] as usize, want, "particle {i}");
    }
    assert_eq!(got[far], 0);
}

/// The haptic coupling's input: an external wrench on the rigid box moves it as on the CPU; a wrench on
/// a body that is not rigid is refused with the CPU's error, before anything runs.
#[test]
fn external_wrenches_act_as_on_the_cpu() {
    if !has_adapter() {
        return;
    }
    let (model, state) = build(&sloshing_tank()).unwrap();
    let mut cpu = CpuBackend::new(model.clone(), state.clone());
    let mut gpu = backend(model.clone(), state.clone());
    let bad = Inputs { wrenches: vec![ExternalWrench { body: 1, force: glam::DVec3::X, torque: glam::DVec3::ZERO }] };
    let (ec, eg) = (cpu.step(&bad, &mut no_stages).unwrap_err(), gpu.step(&bad, &mut no_stages).unwrap_err());
    assert_eq!(ec, eg);
    assert_eq!(gpu.state().step, 0);
    let push = Inputs { wrenches: vec![ExternalWrench { body: 3, force: glam::DVec3::new(0.5, 0.0, 0.0), torque: glam::DVec3::new(0.0, 0.0, 0.002) }] };
    for _ in 0..50 {
        cpu.step(&push, &mut no_stages).unwrap();
        gpu.step(&push, &mut no_stages).unwrap();
    }
    let (rc, rg) = (cpu.state().rigids[0], gpu.state().rigids[0]);
    let moved = (rc.position - state.rigids[0].position).length();
    println!("box pushed {moved:.4} m, cpu and gpu {:.2e} m apart, ω {:?} vs {:?}", (rc.position - rg.position).length(), rc.angular_velocity, rg.angular_velocity);
    assert!(moved > 0.005 && (rc.position - rg.position).length() < 1e-3 * moved);
    assert!((rc.angular_velocity - rg.angular_velocity).length() < 1e-3 * rc.angular_velocity.length().max(1e-3));
}

/// A static body whose force is asked for (a probe on the ground: `Model::static_force`) gets its
/// particle forces and its body wrench as on the CPU; the others stay without.
#[test]
fn static_force_is_computed_where_asked() {
    if !has_adapter() {
        return;
    }
    let (mut model, mut state) = build(&sloshing_tank()).unwrap();
    model.set_probe(0);
    for _ in 0..20 {
        step(&model, &mut state, &Inputs::default()).unwrap();
    }
    let mut cpu = CpuBackend::new(model.clone(), state.clone());
    let mut gpu = backend(model.clone(), state);
    cpu.step(&Inputs::default(), &mut no_stages).unwrap();
    gpu.step(&Inputs::default(), &mut no_stages).unwrap();
    gpu.sync();
    let (c, g) = (cpu.state(), gpu.state());
    let tank = model.bodies()[0].particles.clone();
    let fmax = tank.clone().map(|i| c.force[i].length()).fold(0.0f32, f32::max);
    let err = tank.clone().map(|i| (c.force[i] - g.force[i]).length()).fold(0.0f32, f32::max);
    println!("tank: max particle force {fmax:.3e} N, error {:.2e}; body force cpu {:?} gpu {:?}", err / fmax, c.body_force[0], g.body_force[0]);
    assert!(fmax > 0.0 && err <= 1e-3 * fmax);
    // The tank carries the water, the jelly and the box: they push it down, equally on both backends.
    assert!(c.body_force[0].y < 0.0 && (c.body_force[0] - g.body_force[0]).length() <= 1e-3 * c.body_force[0].length());
}

/// The particle buffers a renderer can draw from hold what `sync()` reads back.
#[test]
fn particle_buffers_hold_the_state() {
    if !has_adapter() {
        return;
    }
    let (model, state) = build(&sloshing_tank()).unwrap();
    let mut gpu = backend(model.clone(), state);
    for _ in 0..5 {
        gpu.step(&Inputs::default(), &mut no_stages).unwrap();
    }
    let b = gpu.particle_buffers();
    let mut pos = vec![[0f32; 4]; b.count];
    let mut dens = vec![[0f32; 4]; b.count];
    gpu.gpu().read_buffer(b.position, &mut pos).unwrap();
    gpu.gpu().read_buffer(b.density, &mut dens).unwrap();
    gpu.sync();
    let st = gpu.state();
    for i in 0..model.particle_count() {
        let x = Vec3::new(pos[i][0], pos[i][1], pos[i][2]);
        assert!((x - st.position[i]).length() <= 1e-6, "particle {i}: {x} vs {}", st.position[i]);
        assert_eq!(dens[i][1], st.density[i]);
    }
}

/// Elastic sub-steps (`world.solver.elastic_substeps` > 1) are not run on the device: the backend refuses
/// them at construction, before it opens a device, naming the feature and the key; one sub-step runs.
#[test]
fn elastic_substeps_are_refused_naming_the_key() {
    let mut desc = sloshing_tank();
    desc.world.solver.elastic_substeps = 2;
    let (model, state) = build(&desc).unwrap();
    let err = GpuBackend::new(model, state).err().expect("elastic sub-steps refused");
    let GpuError::Unsupported { feature, .. } = &err else { panic!("{err}") };
    assert_eq!(feature, "elastic sub-steps");
    assert!(err.to_string().contains("world.solver.elastic_substeps = 2") && err.to_string().contains("--backend cpu"), "{err}");
    if has_adapter() {
        let (model, state) = build(&sloshing_tank()).unwrap();
        assert_eq!(model.solver().elastic_substeps, 1);
        assert!(GpuBackend::new(model, state).is_ok());
    }
}
