//! Cache-coherent particle order for fluids: fluid particles are interchangeable, so each fluid body's
//! particles are periodically sorted by the Morton (z-order) key of their grid cell. Neighbours then sit
//! close in memory, whatever the flow has mixed. Other bodies keep their order (their particles carry
//! rest shapes and offsets, and they do not mix).
//!
//! Only positions, velocities, the diffused density and particle ids are permuted: everything else per particle is either uniform within a
//! fluid body or recomputed before it is read. Particle indices of fluid particles therefore change over
//! a run (`Model::rest_position` of a fluid particle is where some particle of that body started).

use glam::Vec3;
use rayon::prelude::*;

use crate::desc::MatterState;
use crate::math::morton_encode;
use crate::model::Model;
use crate::state::State;

/// Sort every fluid body's particles by the Morton key of their cell (cells of `cell` m).
pub fn reorder_fluids(model: &Model, state: &mut State, cell: f32) {
    for body in model.bodies.iter().filter(|b| b.state == MatterState::Fluid) {
        let r = body.particles.clone();
        let pos = &state.position[r.clone()];
        let lo = pos.iter().filter(|p| p.is_finite()).fold(Vec3::splat(f32::MAX), |a, &p| a.min(p));
        if lo.x > 1.0e30 {
            continue;
        }
        let keys = &mut state.reorder_keys[..r.len()];
        keys.par_iter_mut().zip(pos.par_iter()).enumerate().with_min_len(4096).for_each(|(k, (key, &p))| {
            let c = ((p - lo) / cell).max(Vec3::ZERO);
            let m = if c.is_finite() { morton_encode(c.x as u32 as u64, c.y as u32 as u64, c.z as u32 as u64) } else { u64::MAX };
            *key = (m, k as u32);
        });
        keys.par_sort_unstable();
        let keys = &state.reorder_keys[..r.len()];
        let tmp = &mut state.reorder_scratch[..r.len()];
        for data in [&mut state.position, &mut state.velocity] {
            let src = &data[r.clone()];
            tmp.par_iter_mut().zip(keys.par_iter()).for_each(|(t, &(_, k))| *t = src[k as usize]);
            data[r.clone()].copy_from_slice(tmp);
        }
        // The diffused density (δ-SPH) moves with its particle.
        let d = &mut state.diffusion_scratch[..r.len()];
        let src = &state.density_diffusion[r.clone()];
        d.par_iter_mut().zip(keys.par_iter()).for_each(|(t, &(_, k))| *t = src[k as usize]);
        state.density_diffusion[r.clone()].copy_from_slice(d);
        // So do DFSPH's warm-start pressures.
        crate::solver::dfsph::permute(&mut state.dfsph, keys, r.clone());
        // The ids, through the same permutation.
        let ids = &mut state.particle_id[r.clone()];
        let old: &mut [u32] = &mut state.reorder_ids[..r.len()];
        old.copy_from_slice(ids);
        ids.par_iter_mut().zip(keys.par_iter()).for_each(|(id, &(_, k))| *id = old[k as usize]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reorder_permutes_fluid_particles_into_cell_order() {
        use crate::*;
        let mut water = BodyDesc {
            name: "water".into(),
            state: MatterState::Fluid,
            shape: Shape::Box { half_extents: Vec3::splat(0.1) },
            fill: FillDesc::default(),
            position: Vec3::ZERO,
            rotation: glam::Quat::IDENTITY,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            material: MaterialDesc::default(),
            color: [0.0; 3],
            probe: false,
        };
        water.material.viscosity = 0.1;
        let (model, mut state) = build(&SceneDesc { world: WorldDesc::default(), bodies: vec![water] }).unwrap();
        // Scramble: reverse the order and tag each particle by its velocity.
        state.position.reverse();
        for (i, v) in state.velocity.iter_mut().enumerate() {
            *v = Vec3::new(i as f32, 0.0, 0.0);
        }
        state.particle_id.reverse();
        let pairs = |s: &State| {
            let mut v: Vec<(u32, [u32; 3], u32)> = s
                .position
                .iter()
                .zip(&s.velocity)
                .zip(&s.particle_id)
                .map(|((p, v), &id)| (v.x as u32, [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()], id))
                .collect();
            v.sort();
            v
        };
        let before = pairs(&state);
        reorder_fluids(&model, &mut state, model.solver.kernel.h);
        assert_eq!(pairs(&state), before, "positions, velocities and ids must move together");
        let lo = state.position.iter().fold(Vec3::splat(f32::MAX), |a, &p| a.min(p));
        let key = |p: Vec3| {
            let c = (p - lo) / model.solver.kernel.h;
            morton_encode(c.x as u32 as u64, c.y as u32 as u64, c.z as u32 as u64)
        };
        assert!(state.position.windows(2).all(|w| key(w[0]) <= key(w[1])), "not in Morton order");
    }
}
