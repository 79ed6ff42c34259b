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
pub(crate) mod rollback;
pub(crate) mod shared;
mod stages;

use crate::error::{Error, Result};
use crate::model::Model;
pub(crate) use kernel::CHUNK;
pub use rollback::{FailureReason, StepFailure};
pub(crate) use stages::ChunkWork;
use std::sync::Arc;

/// A particle whose displacement grows by more than this fraction of the spacing in one step
/// marks the run unstable (a stable explicit run moves particles far less per step).
pub(crate) const UNSTABLE_STEP_FRACTION: f64 = 0.1;

impl Model {
    /// Advance `n` steps. As soon as a step goes unstable (a particle moves more than
    /// `UNSTABLE_STEP_FRACTION` of the spacing in it, or a displacement, velocity or energy of
    /// it turns NaN or infinite) the call stops, puts the lattice back exactly at its state
    /// before the call (`rollback`: every field a step changes, bit for bit, the steps of the
    /// call before the failed one included), records the failure (`last_failure`) and returns
    /// Err(Numerical) naming the failed step. A further call is then refused (InvalidState)
    /// until a setter changes something (`state_changed`): the same steps from the same state
    /// would fail the same way.
    pub fn step(&mut self, n: u64) -> Result<()> {
        if let Some(f) = self.last_failure.filter(|_| self.step_blocked) {
            return Err(Error::state(format!(
                "the last step call failed at step {} (t = {:.6e} s): {}; the lattice was put back at its \
                 state before that call (step {}). The same steps would fail again: change something first \
                 (a smaller time step, damping, the material, loads or prescriptions; any setter clears this)",
                f.step,
                f.time,
                f.reason.describe(),
                self.steps
            )));
        }
        if self.fracture_on {
            self.check_law_stiffness()?;
        }
        if n == 0 {
            return Ok(());
        }
        self.save_state();
        for _ in 0..n {
            if let Some(reason) = self.step_once() {
                let f = StepFailure {
                    step: self.steps + 1,
                    time: self.time,
                    reason,
                };
                self.restore_state();
                self.last_failure = Some(f);
                self.step_blocked = true;
                return Err(Error::numerical(format!(
                    "instability detected at step {} (t = {:.6e} s): {}; the lattice is back at its state \
                     before this call (step {}, t = {:.6e} s) and a further step is refused until a setting \
                     changes (a smaller time step: the critical one is {:.4e} s; damping; loads)",
                    f.step,
                    f.time,
                    reason.describe(),
                    self.steps,
                    self.time,
                    self.dt_crit
                )));
            }
        }
        self.last_failure = None;
        Ok(())
    }

    /// The failed step of the last `step` call (None when the last call succeeded or none
    /// was made): its number, the time at its start and why it was found unstable.
    pub fn last_failure(&self) -> Option<StepFailure> {
        self.last_failure
    }

    /// What every setter calls once it has changed the state: a step refused after a failure
    /// is allowed again.
    pub(crate) fn state_changed(&mut self) {
        self.step_blocked = false;
    }

    /// One step from t_n to t_n+1, stage by stage: plan, fit, law, force and integrate (the
    /// parallel stages, in the model's thread pool), then commit, record the breaks and
    /// advance the clock; or, when the step went unstable, why (the caller rolls back).
    fn step_once(&mut self) -> Option<FailureReason> {
        let plan = self.plan_step();
        let pool = Arc::clone(&self.pool);
        let (law, mut chunks) = pool.install(|| {
            self.fit_stage(&plan);
            let law = self.law_stage(&plan);
            let chunks = self.force_and_integrate_stage(&plan);
            (law, chunks)
        });
        // A distributed lattice: each rank stepped its own chunks; every rank now gets the
        // others' new u and v and chunk work (on the calling thread, outside the pool).
        if let Some(d) = self.dist.0.as_deref_mut() {
            let paid = plan.payback.then_some(&mut self.scratch.paid[..]);
            d.exchange_step(&mut self.scratch.u_new, &mut self.v_prev, paid, &mut chunks);
        }
        let created_ok = law.created.is_finite();
        if let Some(reason) = self.commit(chunks, &plan, created_ok) {
            return Some(reason);
        }
        self.record_breaks_stage(law, plan.t);
        self.advance_clock();
        None
    }
}
