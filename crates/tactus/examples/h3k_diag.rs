use tactus::bench::MixedSolver;
use tactus::driver::BackendChoice;
use tactus_core::{MatterState, PressureSolver};
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = a[0].parse().unwrap();
    let dt: f32 = a[1].parse().unwrap();
    let total: u64 = a[2].parse().unwrap();
    let every: u64 = a[3].parse().unwrap();
    let pressure = if a[4] == "dfsph" { PressureSolver::Dfsph } else { PressureSolver::Wcsph };
    let (mut driver, warm) = tactus::bench::mixed_driver(n, 0.02, MixedSolver { pressure, dt }, BackendChoice::Cpu).unwrap();
    println!("warm-up {warm}");
    tactus::run::in_pool(|| {
        let mut last = 0;
        for k in 1..=total {
            driver.advance(&mut []).unwrap();
            if k % every == 0 {
                let (m, s) = (driver.model(), driver.state());
                let mut line = String::new();
                for b in m.bodies().iter().filter(|b| b.state != MatterState::Static) {
                    let (mut vmax, mut ke, mut ymax) = (0f32, 0f64, -9f32);
                    for i in b.particles.clone() { vmax = vmax.max(s.velocity[i].length()); ke += 0.5*8e-3*s.velocity[i].length_squared() as f64; ymax = ymax.max(s.position[i].y); }
                    line += &format!(" {}: vmax {:.3} KE {:.2e} ytop {:.3} |", b.name, vmax, ke, ymax);
                }
                println!("step {k:5} t {:.3} rebuilds {:3}{line} probe {:.3?}", s.time, s.neighbor_rebuilds - last, s.rigids[0].position);
                last = s.neighbor_rebuilds;
            }
        }
    });
}
