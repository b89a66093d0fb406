//! Scene helpers shared by the physics tests.
#![allow(dead_code)]

use glam::Vec3;
use tactus_core::*;

pub fn world(spacing: f32) -> WorldDesc {
    WorldDesc { spacing, domain_min: Vec3::splat(-3.0), domain_max: Vec3::splat(3.0), ..Default::default() }
}

pub fn body(name: &str, state: MatterState, shape: Shape, position: Vec3) -> BodyDesc {
    BodyDesc::new(name, state, shape, position, MaterialDesc::default())
}

pub fn cuboid(size: Vec3) -> Shape {
    Shape::Box { half_extents: size * 0.5 }
}

/// A static ground slab of the given thickness whose top face is at y = 0.
pub fn ground(spacing: f32, width: f32, layers: u32) -> BodyDesc {
    BodyDesc::ground(spacing, width, layers)
}

/// An open-top tank with inner size `inner` and walls `layers` particles thick, inner floor at y = 0.
pub fn tank(spacing: f32, inner: Vec3, layers: u32) -> BodyDesc {
    BodyDesc::open_tank(spacing, inner, layers)
}

pub fn run(model: &Model, state: &mut State, seconds: f64) {
    let steps = (seconds / model.solver().dt as f64).round() as u64;
    let inputs = Inputs::default();
    for _ in 0..steps {
        step(model, state, &inputs).unwrap_or_else(|e| panic!("{e}"));
    }
}

pub fn total_momentum(model: &Model, state: &State) -> glam::DVec3 {
    let mut p = glam::DVec3::ZERO;
    for (b, body) in model.bodies().iter().enumerate() {
        match body.state {
            MatterState::Fluid | MatterState::Deformable => {
                for i in body.particles.clone() {
                    p += state.velocity[i].as_dvec3() * model.particles().mass[i] as f64;
                }
            }
            MatterState::Rigid => p += state.rigids[body.rigid.unwrap()].linear_momentum,
            MatterState::Static => {}
        }
        let _ = b;
    }
    p
}

/// Without gravity or static bodies: a fluid blob, a jelly block of Young's modulus `young` (ρ 1000, ν 0.3,
/// damping 1 Pa·s) and a spinning rigid ball set to collide, in the world `w`.
pub fn colliding_bodies(w: WorldDesc, young: f32) -> SceneDesc {
    let mut fluid = body("blob", MatterState::Fluid, cuboid(Vec3::splat(0.12)), Vec3::new(-0.1, 0.0, 0.0));
    fluid.velocity = Vec3::new(1.0, 0.0, 0.0);
    fluid.material.viscosity = 0.5;
    let mut jel = body("jelly", MatterState::Deformable, cuboid(Vec3::new(0.2, 0.12, 0.16)), Vec3::new(0.1, 0.02, 0.0));
    jel.material = MaterialDesc { density: 1000.0, viscosity: 1.0, young_modulus: young, poisson_ratio: 0.3, ..Default::default() };
    jel.velocity = Vec3::new(-0.5, 0.1, 0.0);
    let mut ball = body("ball", MatterState::Rigid, Shape::Sphere { radius: 0.05 }, Vec3::new(0.0, 0.14, 0.02));
    ball.velocity = Vec3::new(0.0, -1.0, 0.0);
    ball.angular_velocity = Vec3::new(0.0, 0.0, 4.0);
    ball.material.density = 700.0;
    SceneDesc { world: w, bodies: vec![fluid, jel, ball] }
}

/// Runs [`colliding_bodies`] for 0.15 s and asserts that they really collided (an interaction force above
/// 10 N) and that the total momentum stayed within 10⁻⁵ of the momenta's scale.
pub fn assert_collision_keeps_momentum(model: &Model, state: &mut State) {
    let p0 = total_momentum(model, state);
    let scale: f64 = (0..model.particle_count()).map(|i| (state.velocity[i].length() * model.particles().mass[i]) as f64).sum();
    let mut peak = 0.0f64;
    for _ in 0..15 {
        run(model, state, 0.01);
        peak = state.body_force.iter().map(|f| f.length()).fold(peak, f64::max);
    }
    assert!(peak > 10.0, "bodies never really collided (peak interaction force {peak} N)");
    let p = total_momentum(model, state);
    assert!((p - p0).length() < 1e-5 * scale, "momentum {p0} -> {p} (scale {scale})");
}
