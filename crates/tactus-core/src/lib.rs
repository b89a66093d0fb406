//! tactus-core: one SPH world for fluid, deformable and rigid media (paper section 3).
//!
//! Pure computation: no files, no clocks, no threads of its own beyond rayon.
//!
//! The public API, as MuJoCo's: descriptions ([`SceneDesc`] and its parts) go into [`build`], which makes
//! a [`Model`] (what does not change while stepping) and a [`State`] (what does); [`step`] advances the
//! state with [`Inputs`], through a [`Backend`] where a driver wants to stay blind to what runs the step.
//! The solver itself (`solver/`) is internal; a second backend reads what it needs of the model through
//! [`Model::particles`], [`Model::bonds`] and [`Model::solver`]. Shapes and their sampling live in
//! [`geometry`].

pub mod backend;
mod build;
pub mod checks;
pub mod desc;
pub mod geometry;
pub mod math;
mod model;
pub mod settle;
mod solver;
mod state;
pub mod step;

pub use backend::{Backend, CpuBackend, ReadbackLatency};
pub use build::{build, build_with};
pub use checks::Limits;
pub use desc::*;
pub use geometry::{Shape, TriMesh};
pub use model::{elastic_limit, fastest_sound, sound_limit, viscous_limit, Body, ACOUSTIC_CFL_MARGIN, ANALYSED_CFL, MAX_CFL, Bond, Bonds, Model, Particles, RigidBody, SolverParams, TimeStepLimits, PAIR_BLOCK};
pub use solver::density_diffusion::FULL_NEIGHBOURHOOD;
pub use solver::dfsph::{Report as DfsphReport, Settings as DfsphSettings, Solver as DfsphSolver};
/// DFSPH's iteration constants and factor floor, for other backends (the GPU's) to run the same solve.
pub mod dfsph {
    pub use crate::solver::dfsph::{chebyshev_weights, factor_floor, BOUNDARY_RELAXATION, CHEBYSHEV_RHO, CHEBYSHEV_START, MAX_ITERATIONS, MIN_DIVERGENCE_NEIGHBORS, MIN_ITERATIONS, RECENT, RELAXATION, WARM_START};
}
pub use solver::elastic::LiveBonds;
pub use solver::kernel::Kernel;
pub use solver::neighbors::{NeighborGrid, NO_GROUP};
pub use state::{RigidState, State};
pub use step::{compute_forces, step, step_observed, ExternalWrench, Inputs, Stage, StepError};

/// Why a description could not be turned into a world. `body` is the index into `SceneDesc::bodies`
/// (None for world-level problems); `field` is the dotted field name as in a scene file
/// (`world.dt`, `material.young_modulus`, `shape.radius`, ...), so a scene loader can point at the line.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildError {
    pub body: Option<usize>,
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.body {
            Some(b) => write!(f, "body #{b}, field `{}`: {}", self.field, self.message),
            None => write!(f, "field `{}`: {}", self.field, self.message),
        }
    }
}

impl std::error::Error for BuildError {}
