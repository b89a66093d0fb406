//! tactus-core: one SPH world for fluid, deformable and rigid media (paper section 3).
//!
//! Pure computation: no files, no clocks, no threads of its own beyond rayon.

pub mod backend;
pub mod build;
pub mod checks;
pub mod density_diffusion;
pub mod desc;
pub mod dfsph;
pub mod elastic;
pub mod fluid;
pub mod friction;
pub mod interaction;
pub mod kernel;
pub mod math;
pub mod model;
pub mod neighbors;
pub mod reorder;
pub mod rigid;
pub mod sampling;
pub mod state;
pub mod step;

pub use backend::{Backend, CpuBackend};
pub use build::{build, build_with};
pub use checks::Limits;
pub use desc::*;
pub use model::Model;
pub use state::{RigidState, State};
pub use step::{step, step_observed, ExternalWrench, Inputs, Stage, StepError};
pub use sampling::{Shape, TriMesh};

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
