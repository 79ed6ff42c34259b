//! The rollback of a failed `Model::step` call: the state a step can change, saved at the
//! start of each call and put back, bit for bit, when one of the call's steps goes unstable,
//! so a failed call leaves the lattice exactly as it found it. The buffers persist between
//! calls (`clone_from` reuses their allocations: no allocation per call after the first).
//!
//! What a step changes, and so what is saved: u, v and v_prev; the law records (each intact
//! law bond's, every step); the payback debts; the broken flags and the strain fit (weights,
//! frozen parts, fit flags, inverses), changed only when a bond leaves the fit: journaled
//! per event, with the values they had (`journal_fit`); the broken-bond log (only appended
//! to, so its length is enough); the energy and work accounts, the
//! time and the step count. The kernel's classification follows the bonds and is rebuilt
//! after a rollback.

use crate::fracture::{BondRecord, FitEvent, FitUpdate};
use crate::model::rec_index;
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

/// A bond's fit state before a fit event changed it.
#[derive(Clone, Copy)]
struct BondUndo {
    bond: u32,
    fit_w: f64,
    flags: u8,
    broken: u8,
    /// Its record slot and frozen part, where `fit_frozen` is allocated.
    frozen: Option<(u32, [f64; 3])>,
}

/// A particle's fit inverse before a refit changed it.
#[derive(Clone, Copy)]
struct ParticleUndo {
    p: u32,
    inv: Sym3,
    ok: bool,
}

/// The saved state (see the module doc).
#[derive(Clone, Default)]
pub(crate) struct Backup {
    u: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    v_prev: Vec<[f64; 3]>,
    recs: Vec<BondRecord>,
    debt: Vec<f64>,
    /// The fit as it was before each change this call made to it, oldest first: undone
    /// newest first, it gives back the fit of the call's start. Fit events are few per step,
    /// so a journal costs far less than copies of the per-bond arrays.
    bonds: Vec<BondUndo>,
    particles: Vec<ParticleUndo>,
    /// Whether `fit_frozen` was still unallocated at the call's first fit event (None: no
    /// event yet in this call).
    frozen_was_empty: Option<bool>,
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
            + v(&self.bonds)
            + v(&self.particles)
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
        b.bonds.clear();
        b.particles.clear();
        b.frozen_was_empty = None;
        b.log_len = self.log.len();
        b.energy_created = self.energy_created;
        b.energy_paid = self.energy_paid;
        b.work_ext = self.work_ext;
        b.work_damp = self.work_damp;
        b.time = self.time;
        b.steps = self.steps;
    }

    /// Journal the fit state that `record_breaks` is about to change for `events`: each
    /// event's bond (weight, flags, broken flag, frozen part) and, under `FitUpdate::Refit`,
    /// the fit inverses of its two particles.
    pub(super) fn journal_fit(&mut self, events: &[FitEvent]) {
        let b = &mut self.backup;
        b.frozen_was_empty.get_or_insert(self.fit_frozen.is_empty());
        let index = rec_index!(self);
        for ev in events {
            let bond = ev.bond as usize;
            let frozen = index
                .get(bond)
                .filter(|_| !self.fit_frozen.is_empty())
                .map(|s| (s as u32, self.fit_frozen[s]));
            b.bonds.push(BondUndo {
                bond: ev.bond,
                fit_w: self.fit_w[bond],
                flags: self.fit_flags[bond],
                broken: self.broken[bond],
                frozen,
            });
            if self.fit_update == FitUpdate::Refit {
                for p in [
                    self.lat.bond_i[bond] as usize,
                    self.lat.bond_j[bond] as usize,
                ] {
                    b.particles.push(ParticleUndo {
                        p: p as u32,
                        inv: self.fit_inv[p],
                        ok: self.fit_ok[p],
                    });
                }
            }
        }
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
        for u in b.particles.iter().rev() {
            self.fit_inv[u.p as usize] = u.inv;
            self.fit_ok[u.p as usize] = u.ok;
        }
        for u in b.bonds.iter().rev() {
            let bond = u.bond as usize;
            self.fit_w[bond] = u.fit_w;
            self.fit_flags[bond] = u.flags;
            self.broken[bond] = u.broken;
            if let Some((s, fz)) = u.frozen {
                self.fit_frozen[s as usize] = fz;
            }
        }
        if b.frozen_was_empty == Some(true) {
            // Allocated by this call's first frozen event: every entry was zero before it.
            self.fit_frozen = Vec::new();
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
