//! dlsm: the Distinct Lattice Spring Method for dynamic fracture of brittle solids, with the
//! rate-dependent cohesive bond law of Kazerani, Zhao & Zhao. SI units throughout.
#![allow(non_camel_case_types)]

pub mod capi;
pub mod error;
pub mod law;

pub use error::{Error, ErrorKind, Result};
pub mod boundary;
pub mod fracture;
pub mod integrator;
pub mod lattice;
pub mod material;
pub mod model;
pub mod scene;
pub mod springs;
pub mod strain;

pub use boundary::Prescribed;
pub use fracture::{Breakable, BrokenBond, LawVariable};
pub use law::{CohesiveLaw, LawKind, MaterialLawInputs, RateParams};
pub use integrator::Damping;
pub use lattice::Lattice;
pub use material::{AlphaConvention, Material, MicroParams};
pub use model::{Energies, FitUpdate, FitWeight, Model, SolveInfo};
pub use springs::ShearModel;
