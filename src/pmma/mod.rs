//! The paper's PMMA strip test (Sect. 4-6): a pre-strained plate with an edge crack, a static
//! preload with fracture off, then a dynamic run with fracture on, measuring the crack tip.
//!
//! Geometry: plate 32 x 16 mm, `layers` particle layers thick, spacing d; a 4 mm edge crack on the
//! centre plane from the left edge (bonds crossing it cut); Delta prescribed in y on the top and
//! bottom rows (x and z free). A single-layer plate has no out-of-plane stiffness but k_s < 0, so
//! its z displacements are held at zero (plane stress in 2-D).
//!
//! One file per part: `paper` (the paper's constants, Eqs. 1 and 17), `config` (`PmmaConfig`, its
//! option enums and the command line's `defaults`), `build` (the loaded plate), `perturbation`
//! (a seeded perturbation of the preload), `front` (the crack front and its branches), `run`
//! (the run itself and the static cache), `analysis` (the speed fits and the branching) and
//! `result` (what a run hands back). docs/formulation.md describes the model, and
//! docs/validation.md what the runs give.

mod analysis;
mod build;
mod config;
mod front;
mod paper;
mod perturbation;
mod result;
mod run;

pub use analysis::{fit_speed, front_speed};
pub use build::{build, set_affine_preload};
pub use config::{defaults, BreakableSet, PmmaConfig, Precrack, RateWindow, Springs, TimeStep};
pub use front::{BranchRun, BranchSample, BranchTip};
pub use paper::*;
pub use perturbation::Perturbation;
pub use result::{Branching, Event, PmmaResult, PmmaStatus, TipSample};
pub use run::{
    result_bytes, result_from_bytes, run, run_cached, run_checkpointed, run_prepared,
    set_distribute_runs, Checkpoints, StaticCache,
};
