//! `tactus bench --mixed` measures a haptic session: a resting pool through which the simulated user
//! sweeps the probe at hand speed (not the collapse of a fluid cuboid, which the bench timed until
//! 2026-12-22: particles at 1.5-2.6 m/s and a neighbour rebuild every second step).

use tactus::bench::{mixed_driver, MixedSolver, MIXED_PROBE_SPEED};
use tactus::driver::BackendChoice;
use tactus_core::MatterState;

#[test]
fn the_mixed_case_sweeps_the_probe_at_hand_speed_through_a_resting_pool() {
    let (mut driver, warmup) = mixed_driver(978, 0.02, MixedSolver::default(), BackendChoice::Cpu).unwrap();
    tactus::run::in_pool(|| {
        for _ in 0..warmup {
            driver.advance(&mut []).unwrap();
        }
        let probe = driver.model().body_index("probe").unwrap();
        let k = driver.model().bodies()[probe].rigid.unwrap();
        let (x0, t0, r0) = (driver.state().rigids[k].position, driver.state().time, driver.state().neighbor_rebuilds);
        let fluid: Vec<usize> = driver.model().bodies().iter().filter(|b| b.state == MatterState::Fluid).flat_map(|b| b.particles.clone()).collect();
        let (mut far_fastest, steps) = (0.0f32, 300);
        for _ in 0..steps {
            driver.advance(&mut []).unwrap();
            let (state, p) = (driver.state(), driver.state().rigids[k].position.as_vec3());
            // The pool away from the probe (more than 10 cm from its axis) is at rest.
            for &i in &fluid {
                let d = state.position[i] - p;
                if (d.x * d.x + d.z * d.z).sqrt() > 0.1 {
                    far_fastest = far_fastest.max(state.velocity[i].length());
                }
            }
        }
        let state = driver.state();
        let (x1, t1) = (state.rigids[k].position, state.time);
        let speed = (x1 - x0).length() / (t1 - t0);
        let rebuilds = (state.neighbor_rebuilds - r0) as f64 / steps as f64;
        println!("probe {speed:.3} m/s, fluid beyond 10 cm at most {far_fastest:.4} m/s, {rebuilds:.3} rebuilds a step");
        // Along the first leg (0.3 m at 0.2 m/s) the probe follows the user's hand, in the pool.
        assert!((speed - MIXED_PROBE_SPEED).abs() < 0.2 * MIXED_PROBE_SPEED, "the probe moves at {speed} m/s");
        assert!(x1.y < 0.09 && (x1.y - x0.y).abs() < 0.005, "the probe stays at its depth: y {} → {}", x0.y, x1.y);
        // Away from the probe the fluid moves only with the waves the probe stirs (0.07 m/s in this
        // 2 cm deep pool), far slower than the probe itself; a collapsing cuboid moves at 1.5-2.6 m/s.
        assert!(far_fastest < 0.5 * MIXED_PROBE_SPEED as f32, "the pool away from the probe moves at {far_fastest} m/s: not at rest");
        assert!(rebuilds < 0.2, "{rebuilds} rebuilds a step: the pool is not at rest");
    });
    let report = driver.take_haptics().unwrap().finish();
    assert!(report.stats.ticks >= 300 && report.stats.nonfinite_wrenches == 0, "{:?}", report.stats);
    assert!(report.stats.passivity_energy_min_j >= 0.0, "passivity energy {}", report.stats.passivity_energy_min_j);
    assert!(report.log.iter().all(|r| r.wrench.force.is_finite()), "every felt wrench is finite");
}
