//! dlsm: the Distinct Lattice Spring Method for dynamic fracture of brittle solids, with the
//! rate-dependent cohesive bond law of Kazerani, Zhao & Zhao. SI units throughout.
#![allow(non_camel_case_types)]
// Only `capi` (and `law`, which defines the C struct dlsm_bond_state) feed the C header:
// every other module is marked `cbindgen:ignore`.

pub mod capi;
pub mod dist;
/// cbindgen:ignore
pub mod error;
pub mod law;

pub use error::{Error, ErrorKind, Result};
/// cbindgen:ignore
pub mod boundary;
/// cbindgen:ignore
pub mod fracture;
/// cbindgen:ignore
pub mod integrator {
    // The public part of the time stepping (damping, the critical time step, the update of a
    // free DOF), which lives in `step::integrate`.
    pub use crate::step::integrate::{critical_dt, free_velocity, Damping};
}
/// cbindgen:ignore
pub mod lattice;
/// cbindgen:ignore
pub mod material;
/// cbindgen:ignore
pub mod model;
/// cbindgen:ignore
pub mod plate;
/// cbindgen:ignore
pub mod pmma;
/// cbindgen:ignore
pub mod springs;
/// cbindgen:ignore
mod step;
/// cbindgen:ignore
pub mod strain;
/// cbindgen:ignore
pub mod vtk;

pub use boundary::Prescribed;
pub use fracture::{BondRecord, Breakable, BrokenBond, DamagedShear, LawVariable};
pub use integrator::Damping;
pub use lattice::Lattice;
pub use law::{CohesiveLaw, LawKind, MaterialLawInputs, RateParams};
pub use material::{AlphaConvention, Material, MicroParams};
pub use model::{Energies, FitUpdate, FitWeight, Model, SolveInfo};
pub use springs::ShearModel;
