//! dlsm: the Distinct Lattice Spring Method for dynamic fracture of brittle solids, with the
//! rate-dependent cohesive bond law of Kazerani, Zhao & Zhao. SI units throughout.
#![allow(non_camel_case_types)]

pub mod capi;
pub mod error;
pub mod law;

pub use error::{Error, ErrorKind, Result};
