//! The rollback of a failed `Model::step` call: the state a step can change, saved at the
//! start of each call and put back, bit for bit, when one of the call's steps goes unstable,
//! so a failed call leaves the lattice exactly as it found it. The buffers persist between
//! calls (`clone_from` reuses their allocations: no allocation per call after the first).
//!
//! What a step changes, and so what is saved: u, v and v_prev; the law records (each intact
//! law bond's, every step); the payback debts; the broken flags, the strain fit (weights,
//! frozen parts, fit flags, inverses) and the broken-bond log (only when a bond leaves the
//! fit: saved at the call's first such event, before which a step leaves them as they were;
//! the log is only appended to, so its length is enough); the energy and work accounts, the
//! time and the step count. The kernel's classification follows the bonds and is rebuilt
//! after a rollback.

use crate::fracture::BondRecord;
use crate::model::Model;
use crate::strain::Sym3;

/// Why a step was found unstable (`Model::last_failure`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailureReason {
    /// A displacement, velocity or energy of the step turned NaN or infinite.
    NonFinite,
    /// A particle moved more than `UNSTABLE_STEP_FRACTION` of the spacing in the step (the
    /// kinetic-energy runaway of a step above the critical one).
    DisplacementJump,
}

impl FailureReason {
    pub fn describe(self) -> &'static str {
        match self {
            FailureReason::NonFinite => "a displacement, velocity or energy turned NaN or infinite",
            FailureReason::DisplacementJump => {
                "a particle moved more than 0.1 spacing in one step (kinetic-energy runaway)"
            }
        }
    }
}

/// The step of a `Model::step` call that went unstable (`Model::last_failure`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepFailure {
    /// The failed step's number: the steps taken before it, plus one.
    pub step: u64,
    /// The time at the start of the failed step (s).
    pub time: f64,
    pub reason: FailureReason,
}

/// The saved state (see the module doc).
#[derive(Clone, Default)]
pub(crate) struct Backup {
    u: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    v_prev: Vec<[f64; 3]>,
    recs: Vec<BondRecord>,
    debt: Vec<f64>,
    /// The fit, broken flags and log below were saved in this call.
    pub fit_saved: bool,
    broken: Vec<u8>,
    fit_w: Vec<f64>,
    fit_flags: Vec<u8>,
    fit_frozen: Vec<[f64; 3]>,
    fit_inv: Vec<Sym3>,
    fit_ok: Vec<bool>,
    log_len: usize,
    energy_created: f64,
    energy_paid: f64,
    work_ext: f64,
    work_damp: f64,
    time: f64,
    steps: u64,
}

impl Backup {
    /// Heap bytes of the saved buffers.
    pub fn bytes(&self) -> usize {
        fn v<T>(x: &Vec<T>) -> usize {
            x.capacity() * std::mem::size_of::<T>()
        }
        v(&self.u)
            + v(&self.v)
            + v(&self.v_prev)
            + v(&self.recs)
            + v(&self.debt)
            + v(&self.broken)
            + v(&self.fit_w)
            + v(&self.fit_flags)
            + v(&self.fit_frozen)
            + v(&self.fit_inv)
            + v(&self.fit_ok)
    }
}

impl Model {
    /// Save the state a step changes every step (at the start of a `step` call); the fit's
    /// part waits for the call's first fit event (`save_fit`).
    pub(super) fn save_state(&mut self) {
        let b = &mut self.backup;
        b.u.clone_from(&self.u);
        b.v.clone_from(&self.v);
        b.v_prev.clone_from(&self.v_prev);
        // Only the records of intact law bonds change in a step; they are all saved (a plain
        // copy of the Vec), and not at all while fracture is off.
        if self.fracture_on {
            b.recs.clone_from(&self.recs);
        }
        b.debt.clone_from(&self.debt);
        b.fit_saved = false;
        b.log_len = self.log.len();
        b.energy_created = self.energy_created;
        b.energy_paid = self.energy_paid;
        b.work_ext = self.work_ext;
        b.work_damp = self.work_damp;
        b.time = self.time;
        b.steps = self.steps;
    }

    /// Save the broken flags and the strain fit before the first fit event of the call
    /// changes them (until then they are as at the start of the call).
    pub(super) fn save_fit(&mut self) {
        let b = &mut self.backup;
        if b.fit_saved {
            return;
        }
        b.broken.clone_from(&self.broken);
        b.fit_w.clone_from(&self.fit_w);
        b.fit_flags.clone_from(&self.fit_flags);
        b.fit_frozen.clone_from(&self.fit_frozen);
        b.fit_inv.clone_from(&self.fit_inv);
        b.fit_ok.clone_from(&self.fit_ok);
        b.fit_saved = true;
    }

    /// Put back the state saved at the start of the call, bit for bit.
    pub(super) fn restore_state(&mut self) {
        let b = &self.backup;
        self.u.clone_from(&b.u);
        self.v.clone_from(&b.v);
        self.v_prev.clone_from(&b.v_prev);
        if self.fracture_on {
            self.recs.clone_from(&b.recs);
        }
        self.debt.clone_from(&b.debt);
        if b.fit_saved {
            self.broken.clone_from(&b.broken);
            self.fit_w.clone_from(&b.fit_w);
            self.fit_flags.clone_from(&b.fit_flags);
            self.fit_frozen.clone_from(&b.fit_frozen);
            self.fit_inv.clone_from(&b.fit_inv);
            self.fit_ok.clone_from(&b.fit_ok);
        }
        self.log.truncate(b.log_len);
        self.energy_created = b.energy_created;
        self.energy_paid = b.energy_paid;
        self.work_ext = b.work_ext;
        self.work_damp = b.work_damp;
        self.time = b.time;
        self.steps = b.steps;
        // The classification followed the bonds of the failed steps.
        self.kern.dirty = true;
    }
}
