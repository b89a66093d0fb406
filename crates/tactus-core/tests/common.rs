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
