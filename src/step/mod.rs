//! One time step of a `Model`, as named stages (`stages`), with the passes they run: the
//! per-particle force kernel of the multi-body lattice (`kernel`), the per-bond reference
//! passes of the other shear models (`reference`), and the central-difference update
//! (`integrate`). Every parallel pass runs over fixed chunks and writes only its own slots
//! (`shared::SharedMut` where a pass writes through a raw pointer), so a step gives the same
//! bits for any number of threads. The table of stages, with what each reads and writes, is in
//! docs/architecture.md.

pub(crate) mod integrate;
pub(crate) mod kernel;
pub(crate) mod reference;
pub(crate) mod shared;
mod stages;

use crate::error::Result;
use crate::model::Model;
use std::sync::Arc;

/// A particle whose displacement grows by more than this fraction of the spacing in one step
/// marks the run unstable (a stable explicit run moves particles far less per step).
pub(crate) const UNSTABLE_STEP_FRACTION: f64 = 0.1;

impl Model {
    /// Advance `n` steps. Returns Err(Numerical) and stops, with the state finite, as soon as a
    /// particle moves more than `UNSTABLE_STEP_FRACTION` of the spacing in a step or any value
    /// turns non-finite. The displacements, velocities, time and step count of the offending
    /// step are not applied; its law records, breaks and work counters are (for inspection: a
    /// run should stop there).
    pub fn step(&mut self, n: u64) -> Result<()> {
        if self.fracture_on {
            self.check_law_stiffness()?;
        }
        for _ in 0..n {
            self.step_once()?;
        }
        Ok(())
    }

    /// One step from t_n to t_n+1, stage by stage: plan, fit, law, force and integrate (the
    /// parallel stages, in the model's thread pool), then commit or roll back, record the
    /// breaks, and advance the clock.
    fn step_once(&mut self) -> Result<()> {
        let plan = self.plan_step();
        let pool = Arc::clone(&self.pool);
        let (law, chunks) = pool.install(|| {
            self.fit_stage(&plan);
            let law = self.law_stage(&plan);
            let chunks = self.force_and_integrate_stage(&plan);
            (law, chunks)
        });
        let bad = self.commit_or_roll_back(chunks, &plan);
        self.record_breaks_stage(law, bad, plan.t);
        self.advance_clock(bad)
    }
}
