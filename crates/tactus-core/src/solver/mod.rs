//! The SPH solver of paper section 3.2, internal to the crate: the public way in is [`crate::step`].
//!
//! - `kernel.rs`: the smoothing kernel W, its gradient and Laplacian;
//! - `neighbors.rs`: neighbour lists on a uniform grid (pair groups, fixed particles, pair blocks);
//! - `reorder.rs`: the Morton re-sorting of fluid particles;
//! - `elastic.rs`: corotation, elastic stress and force (eq. 4-6), tearing;
//! - `density.rs`: density (eq. 1) and the equation of state;
//! - `density_diffusion.rs`: δ-SPH density diffusion;
//! - `fluid.rs`: the pressure and viscosity pair forces (eq. 2-3, and eq. 7 between bodies);
//! - `interaction.rs`: which forces act on a particle, the force gather of stage 3;
//! - `friction.rs`: Coulomb friction between solid bodies (beyond the paper);
//! - `rigid.rs`: rigid body sums and integration (eq. 8-9).

pub(crate) mod density;
pub(crate) mod fluid;
pub(crate) mod density_diffusion;
pub(crate) mod dfsph;
pub(crate) mod elastic;
pub(crate) mod friction;
pub(crate) mod interaction;
pub(crate) mod kernel;
pub(crate) mod neighbors;
pub(crate) mod reorder;
pub(crate) mod rigid;
