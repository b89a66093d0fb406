// Temporary: run one sphere-drop medium and print its features.
use tactus::validate::*;
use tactus_core::MatterState;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let medium = MatterState::from_name(&a[0]).unwrap();
    let mut p = SphereDrop::default();
    p.spacing = a[1].parse().unwrap();
    for kv in &a[2..] {
        let (k, v) = kv.split_once('=').unwrap();
        let v: f64 = v.parse().unwrap();
        match k {
            "E" => p.jelly_young_modulus = v as f32,
            "jv" => p.jelly_viscosity = v as f32,
            "fv" => p.fluid_viscosity = v as f32,
            "c" => p.speed_of_sound = v as f32,
            "drop" => p.drop_height = v as f32,
            "rho" => p.sphere_density = v as f32,
            "dur" => { let i = MEDIA.iter().position(|&m| m == medium).unwrap(); p.durations[i] = v; }
            _ => panic!("{k}"),
        }
    }
    let t0 = std::time::Instant::now();
    let tr = p.simulate(medium, |_, _| {}).unwrap();
    let f = features(&tr, p.sphere_radius as f64, p.settle_window);
    println!("{:?} wall {:.1}s steps {}", f, t0.elapsed().as_secs_f64(), tr.samples.len());
    println!("submerged {:?} surface {:?}", tr.submerged_fraction, tr.surface);
    let n = tr.samples.len();
    for k in (0..n).step_by(n / 30) {
        let s = tr.samples[k];
        println!("t {:.3} Fy {:8.1} y {:.4}", s.time, s.force.y, s.sphere_y);
    }
}
