//! Where the intestine of a surgery scene is stretched most: runs the scene's script (as `tactus validate
//! surgery` does: the `sim` device in lockstep) to a time and reports, for every bond of the intestine, its
//! largest strain |x_ij| / |x⁰_ij| − 1 so far, the worst bonds with where they lie, and the largest strain
//! over time. Run a copy of the scene whose `tear_strain` is out of reach (say 5) to see the strains the wall
//! reaches with nothing broken (docs/validation.md, "Surgery", tear window): up to the first broken bond a
//! run with a real threshold is this run, so for each threshold it prints when the first bond would break
//! and the blood outside the cavity before then (`validate surgery`'s leak check), by the bond rule and by
//! rules that ignore single bonds (tried for the tear window and not adopted): the neighbourhood's
//! stretch |F_i x⁰_ij| / |x⁰_ij| − 1 at both ends ("F rule"), and a bond over the threshold whose two ends
//! each have k = 2, 3, 4 bonds over it.
//! `target/release/examples/surgery_strain SCENE.toml T_END [CSV]` (CSV, sampled every 4 steps, against
//! time: the largest and the mean positive strain, the largest normal stress along a live bond, n⁰ᵀσn⁰ as
//! `tear_stress` tests it, the F rule's and the k rules' largest strains, the blood outside, the blood's
//! mean and largest pressure and its mean density, and δ-SPH's diffused density ratio d of the blood next
//! to the wall (a wall particle within 1.2 spacings) and of the rest). `SURGERY_STRAIN_DUMP=FILE` writes
//! the rest positions of the wall and the blood, `SURGERY_STRAIN_END=FILE` their rest and final positions.
use tactus::driver::{from_fn, make_backend, BackendChoice, Driver, DriverOptions};
use tactus::driver::schedule::step_count;
use tactus_haptics::DeviceSpec;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = std::path::PathBuf::from(args.first().ok_or("usage: surgery_strain SCENE T_END [CSV]")?);
    let t_end: f64 = args.get(1).map_or(Ok(3.3), |s| s.parse()).map_err(|e| format!("T_END: {e}"))?;
    let csv = args.get(2).cloned();
    let scene = tactus_scene::load(&path).map_err(|e| e.to_string())?;
    let desc = scene.haptics.clone().ok_or("no [haptics]")?;
    tactus::run::in_pool(|| {
        let (model, state) = scene.build().map_err(|e| e.to_string())?;
        let wall = model.body_index("intestine").ok_or("no intestine")?;
        let body = model.bodies()[wall].clone();
        // Without blood (a variant to see what the blood's weight does) the depths are all zero.
        let blood = model.body_index("blood");
        let wr = model.bodies()[wall].particles.clone();
        let br = blood.map_or(0..0, |b| model.bodies()[b].particles.clone());
        let rest = model.particles().rest_position.to_vec();
        let start = model.bonds().start.to_vec();
        // The bonds i < j of the wall: (i, j, |x⁰_ij|).
        let mut pairs = Vec::new();
        for i in wr.clone() {
            for b in &model.bonds().bonds[start[i] as usize..start[i + 1] as usize] {
                if (b.j as usize) > i {
                    pairs.push((i, b.j as usize, (rest[b.j as usize] - rest[i]).length()));
                }
            }
        }
        // Each wall particle's depth: its rest distance to the nearest blood particle, in spacings.
        let h = model.solver().spacing;
        let depth: Vec<f32> = wr
            .clone()
            .map(|i| if br.is_empty() { 0.0 } else { br.clone().map(|k| (rest[k] - rest[i]).length()).fold(f32::MAX, f32::min) / h })
            .collect();
        if let Ok(dump) = std::env::var("SURGERY_STRAIN_DUMP") {
            // The rest positions of the wall (body 0) and the blood (body 1), to look at the sampling.
            let mut s = String::from("body,x,y,z\n");
            for (b, r) in [(0, wr.clone()), (1, br.clone())] {
                for i in r {
                    s.push_str(&format!("{b},{:.4},{:.4},{:.4}\n", rest[i].x, rest[i].y, rest[i].z));
                }
            }
            std::fs::write(dump, s).map_err(|e| e.to_string())?;
        }
        let mut worst = vec![(0.0f32, 0.0f64, glam::Vec3::ZERO, glam::Vec3::ZERO); pairs.len()];
        // Per sample: (t, largest bond strain, mean positive strain, largest bond-normal stress,
        // largest bond strain seen by the neighbourhood rule, blood outside, blood mean and max pressure,
        // blood mean density).
        let mut series: Vec<(f64, f32, f32, f32, f32, f64, f32, f32, f32, [f32; 3], [f32; 3])> = Vec::new();
        // Each wall particle's four largest bond strains (the k-of-a-particle rules below).
        let mut top4 = vec![[f32::MIN; 4]; wr.len()];
        let mut cavity = blood.map(|b| tactus::validate_surgery::Cavity::new(&model, wall, b));
        let mut moments = vec![glam::Mat3::ZERO; wr.len()];
        let steps = step_count(t_end, model.solver().dt)?;
        let mut driver = Driver::new(make_backend(model, state, BackendChoice::chosen())?, DriverOptions::until(steps));
        driver.start(&mut [])?;
        let session = tactus_haptics::setup::open(driver.model(), driver.state(), Some(&desc), &DeviceSpec::Sim { realtime: false }).map_err(|e| e.to_string())?;
        driver.attach_haptics(session);
        let mut obs = from_fn(|tick| {
            if !tick.stepped() || tick.state().step % 4 != 0 {
                return Ok(());
            }
            tick.sync();
            let st = tick.state();
            let mut top = 0.0f32;
            let mut sum = 0.0f32;
            for (k, &(i, j, l0)) in pairs.iter().enumerate() {
                let e = (st.position[j] - st.position[i]).length() / l0 - 1.0;
                top = top.max(e);
                sum += e.max(0.0);
                if e > worst[k].0 {
                    worst[k] = (e, st.time, st.position[i], st.position[j]);
                }
            }
            // The largest normal stress n⁰ᵀ σ_i n⁰ along a live bond (what `tear_stress` tests), σ_i the
            // corotated linear stress of eq. 4-5 from the live bonds' weights and the particle's rotation.
            let (lambda, mu) = body.lame();
            let (lb, le) = (st.bonds.bonds(), st.bonds.end());
            let mut smax = 0.0f32;
            for i in wr.clone() {
                let live = &lb[start[i] as usize..le[i] as usize];
                let mut f = glam::Mat3::ZERO;
                for b in live {
                    f += tactus_core::math::outer(st.position[b.j as usize] - st.position[i], b.g_ij);
                }
                let g = glam::Mat3::from_quat(st.rotation[i]).transpose() * f - glam::Mat3::IDENTITY;
                let e = (g + g.transpose() + g.transpose() * g) * 0.5;
                let sigma = glam::Mat3::from_diagonal(glam::Vec3::splat(lambda * (e.x_axis.x + e.y_axis.y + e.z_axis.z))) + e * (2.0 * mu);
                for b in live {
                    let n = (rest[b.j as usize] - rest[i]).normalize();
                    smax = smax.max(n.dot(sigma * n));
                }
                moments[i - wr.start] = f;
            }
            // The neighbourhood rule: a bond counts as strained by the least of its own strain and the
            // stretch |F x⁰_ij| / |x⁰_ij| − 1 of the moment matrix of each of its ends.
            for t in top4.iter_mut() {
                *t = [f32::MIN; 4];
            }
            for &(i, j, l0) in &pairs {
                let e = (st.position[j] - st.position[i]).length() / l0 - 1.0;
                for p in [i - wr.start, j - wr.start] {
                    let t = &mut top4[p];
                    if e > t[3] {
                        t[3] = e;
                        t.sort_by(|a, b| b.total_cmp(a));
                    }
                }
            }
            // The k-of-a-particle rule: a bond counts as strained by the least of its own strain and the
            // k-th largest bond strain of each of its ends (k = 2, 3, 4; k = 1 is the bond's own).
            let mut kmax = [0.0f32; 3];
            let mut nmax = 0.0f32;
            for &(i, j, l0) in &pairs {
                let e = (st.position[j] - st.position[i]).length() / l0 - 1.0;
                for k in 0..3 {
                    kmax[k] = kmax[k].max(e.min(top4[i - wr.start][k + 1]).min(top4[j - wr.start][k + 1]));
                }
                let x0 = rest[j] - rest[i];
                let e = (st.position[j] - st.position[i]).length() / l0 - 1.0;
                let ei = (moments[i - wr.start] * x0).length() / l0 - 1.0;
                let ej = (moments[j - wr.start] * x0).length() / l0 - 1.0;
                nmax = nmax.max(e.min(ei).min(ej));
            }
            let out = cavity.as_mut().map_or(0.0, |c| c.sampled(tick.model(), st));
            let (mut pm, mut px, mut rm) = (0.0f32, 0.0f32, 0.0f32);
            for k in br.clone() {
                pm += st.pressure[k];
                px = px.max(st.pressure[k]);
                rm += st.density[k];
            }
            let nb = br.len().max(1) as f32;
            // δ-SPH's diffused density ratio d (ρ = ρ0 (δ/δ0 + d)) of the blood next to the wall (a wall particle
            // within 1.2 spacings) and of the rest, and the number next to it.
            let (mut dw, mut nw, mut di) = (0.0f32, 0usize, 0.0f32);
            for k in br.clone() {
                let near = wr.clone().any(|w| (st.position[w] - st.position[k]).length_squared() < (1.2 * h) * (1.2 * h));
                if near {
                    dw += st.density_diffusion[k];
                    nw += 1;
                } else {
                    di += st.density_diffusion[k];
                }
            }
            let near_wall = [dw / nw.max(1) as f32, di / (br.len() - nw).max(1) as f32, nw as f32];
            series.push((st.time, top, sum / pairs.len() as f32, smax, nmax, out, pm / nb, px, rm / nb, kmax, near_wall));
            Ok(())
        });
        driver.run(&mut [&mut obs]).map_err(|e| e.to_string())?;
        drop(obs);
        if let Ok(dump) = std::env::var("SURGERY_STRAIN_END") {
            // Rest and final positions of the wall (body 0) and the blood (body 1).
            driver.sync();
            let st = driver.state();
            let mut s = String::from("body,x0,y0,z0,x,y,z\n");
            for (b, r) in [(0, wr.clone()), (1, br.clone())] {
                for i in r {
                    let p = st.position[i];
                    s.push_str(&format!("{b},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5}\n", rest[i].x, rest[i].y, rest[i].z, p.x, p.y, p.z));
                }
            }
            std::fs::write(dump, s).map_err(|e| e.to_string())?;
        }
        let mut order: Vec<usize> = (0..pairs.len()).collect();
        order.sort_by(|&a, &b| worst[b].0.total_cmp(&worst[a].0));
        println!("{} wall bonds, {} wall particles; t_end {t_end} s", pairs.len(), wr.len());
        for thr in [0.25f32, 0.28, 0.30, 0.33, 0.35, 0.37, 0.38, 0.40, 0.45, 0.50] {
            let n = worst.iter().filter(|w| w.0 > thr).count();
            // The blood outside before a threshold is first passed: what `validate surgery`'s leak check
            // sees when the first bond breaks there (the run is the same up to that step).
            let leak = |k: usize| series[..k].iter().map(|s| s.5).fold(0.0, f64::max);
            match series.iter().position(|s| s.1 > thr) {
                Some(k) => print!("bonds over {thr:.2}: {n}, the first at t = {:.3} s (blood out before {:.2}%)", series[k].0, 100.0 * leak(k)),
                None => print!("bonds over {thr:.2}: none (blood out by the end {:.2}%)", 100.0 * leak(series.len())),
            }
            match series.iter().position(|s| s.4 > thr) {
                Some(k) => print!("; F rule {:.3} s ({:.2}%)", series[k].0, 100.0 * leak(k)),
                None => print!("; F rule: none"),
            }
            for m in 0..3 {
                match series.iter().position(|s| s.9[m] > thr) {
                    Some(k) => print!("; k={} {:.3} s ({:.2}%)", m + 2, series[k].0, 100.0 * leak(k)),
                    None => print!("; k={}: none", m + 2),
                }
            }
            println!();
        }
        println!("rank strain t_s | rest_i (x y z) depth_i | rest_j depth_j | rest len | now_i (x y z) now_j");
        for (rank, &k) in order.iter().take(40).enumerate() {
            let (i, j, l0) = pairs[k];
            let (e, t, xi, xj) = worst[k];
            let (di, dj) = (depth[i - wr.start], depth[j - wr.start]);
            println!(
                "{rank:3} {e:.3} {t:.3} | {:+.3} {:+.3} {:+.3} {di:.2} | {:+.3} {:+.3} {:+.3} {dj:.2} | {l0:.4} | {:+.3} {:+.3} {:+.3} | {:+.3} {:+.3} {:+.3}",
                rest[i].x, rest[i].y, rest[i].z, rest[j].x, rest[j].y, rest[j].z, xi.x, xi.y, xi.z, xj.x, xj.y, xj.z
            );
        }
        if let Some(csv) = csv {
            let mut s = String::from(
                "time_s,max_strain,mean_positive_strain,max_bond_normal_stress_pa,max_neighbourhood_strain,blood_outside,blood_mean_pressure_pa,blood_max_pressure_pa,blood_mean_density,max_k2,max_k3,max_k4,d_blood_by_wall,d_blood_inside,blood_by_wall\n",
            );
            for (t, m, a, sn, nm, o, pm, px, rm, km, dd) in &series {
                s.push_str(&format!(
                    "{t:.5},{m:.5},{a:.6},{sn:.1},{nm:.5},{o:.5},{pm:.2},{px:.2},{rm:.3},{:.5},{:.5},{:.5},{:.6},{:.6},{}\n",
                    km[0], km[1], km[2], dd[0], dd[1], dd[2]
                ));
            }
            std::fs::write(&csv, s).map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}
