//! The stages of one time step (`Model::step_once`). Each says what it reads and writes; the
//! parallel ones (fit, law, force and integrate) run over fixed chunks and write only their
//! own slots, the others run in order on one thread. An unstable step is not committed: the
//! caller (`Model::step`) puts back the state of the start of its call (`rollback`).

use super::integrate::{Integrate, Payback};
use super::kernel;
use super::reference::{bond_pass, fit_strains, gather, LawCtx, PassMode};
use super::rollback::FailureReason;
use super::shared::SharedMut;
use super::UNSTABLE_STEP_FRACTION;
use crate::fracture::{FitEvent, FitUpdate, LawStep};
use crate::lattice::Lattice;
use crate::model::Model;
use crate::model::{fit_data, rec_index};
use rayon::prelude::*;

/// What a step does, decided before its first pass.
pub(super) struct StepPlan {
    /// The multi-body step through the per-particle kernel (else the reference passes).
    pub kernel: bool,
    /// Fracture is on with a law: the breakable intact bonds follow it.
    pub law_on: bool,
    /// The payback of created energy is on (and so is the law).
    pub payback: bool,
    /// The time t_n at the start of the step (s).
    pub t: f64,
}

/// What the law stage found: the bonds' fit events (breaks, weight drops) in bond order, and
/// the energy the law bonds created (J).
pub(super) struct StepLaw {
    pub events: Vec<FitEvent>,
    pub created: f64,
}

/// Per chunk of particles: (external work, damping work, energy paid back, unstable).
pub(crate) type ChunkWork = Vec<(f64, f64, f64, bool)>;

impl Model {
    /// Plan. Reads the shear model, the law and the switches. Writes the kernel's
    /// classification (rebuilt when the bonds changed or the law's activity did) and sizes the
    /// scratch of the new displacements and of what each particle pays back.
    pub(super) fn plan_step(&mut self) -> StepPlan {
        let kernel = self.uses_kernel();
        let law_on = self.law.is_some() && self.fracture_on;
        if kernel {
            self.ensure_kernel(law_on);
        }
        self.scratch.u_new.resize(self.u.len(), [0.0; 3]);
        let payback = self.payback && law_on;
        if payback {
            self.scratch.paid.resize(self.u.len(), 0.0);
        }
        StepPlan {
            kernel,
            law_on,
            payback,
            t: self.time,
        }
    }

    /// Fit. Reads u and the strain fit (weights, frozen parts, inverses). Writes the particle
    /// strains: the kernel's (kernel path) or `eps` (reference path; none for two-body shear).
    pub(super) fn fit_stage(&mut self, plan: &StepPlan) {
        let fit = fit_data!(self);
        let (lat, inv, ok, u) = (&self.lat, &self.fit_inv, &self.fit_ok, &self.u);
        if plan.kernel {
            kernel::strains(&mut self.kern, lat, fit, inv, ok, u);
        } else {
            let eps = self.kern.eps_scratch_mut(lat.num_particles());
            fit_strains(lat, self.shear, fit, inv, ok, u, eps);
        }
    }

    /// Law. Reads u, the strains of the fit stage, the broken and breakable flags and the fit
    /// weights. Writes each intact law bond's record and its normal force and shear scale into
    /// `rec_f` (kernel path: `kernel::law_pass`, which also sends the particles of newly
    /// damaged bonds down the generic path), or every bond's force into `bond_f` (reference
    /// path: `bond_pass`, which also writes its scratch M_p), and with payback on, the
    /// particles' debts. Returns the fit events and the energy created.
    pub(super) fn law_stage(&mut self, plan: &StepPlan) -> StepLaw {
        let (lat, u, kn, ks) = (&self.lat, &self.u, self.micro.kn, self.micro.ks);
        let (broken, fit_w) = (&self.broken, &self.fit_w);
        let step = self
            .law
            .as_ref()
            .filter(|_| plan.law_on)
            .map(|law| LawStep {
                law,
                var: self.law_var,
                shear_damage: self.damaged_shear,
                fit: self.fit_mode,
                dt: self.dt,
            });
        let (events, created, owed_by) = match (plan.kernel, &step) {
            (true, Some(lp)) => {
                let (recs, out) = (&mut self.recs, &mut self.rec_f);
                let out =
                    kernel::law_pass(&self.kern, lat, lp, kn, ks, u, broken, fit_w, recs, out);
                for &b in &out.damaged_now {
                    self.kern.mark_generic(lat.bond_i[b as usize] as usize);
                    self.kern.mark_generic(lat.bond_j[b as usize] as usize);
                }
                (out.events, out.created, out.owed_by)
            }
            (true, None) => (Vec::new(), 0.0, Vec::new()),
            (false, _) => {
                self.bond_f.resize(lat.num_bonds(), [0.0; 3]);
                let law = step.map(|step| LawCtx {
                    step,
                    breakable: &self.breakable,
                    nrec: self.recs.len(),
                    recs: SharedMut::of(&mut self.recs),
                    rec: rec_index!(self),
                });
                let (eps, inv, shear) = (self.kern.eps_scratch(), &self.fit_inv, self.shear);
                let (scratch, out) = (&mut self.scratch, &mut self.bond_f);
                let mode = PassMode::Dynamic { law };
                bond_pass(
                    lat, shear, kn, ks, u, eps, fit_w, inv, broken, &mode, scratch, out,
                )
            }
        };
        if plan.payback {
            owe(lat, &mut self.debt, &owed_by);
        }
        StepLaw { events, created }
    }

    /// Force and integrate. Reads u, v, the boundary conditions, external forces, damping,
    /// the debts and what the law stage wrote (the kernel path first writes M_p, its stress
    /// pass). Writes the new displacements into `scratch.u_new`, the new velocities into
    /// `v_prev`, and what each particle paid back into `scratch.paid`. Returns each chunk's
    /// work and whether it went unstable.
    pub(super) fn force_and_integrate_stage(&mut self, plan: &StepPlan) -> ChunkWork {
        let (lat, u, v, kn, ks) = (&self.lat, &self.u, &self.v, self.micro.kn, self.micro.ks);
        let paid = SharedMut::of(&mut self.scratch.paid);
        let integ = Integrate {
            chunks: self.own_chunks(),
            bc: &self.bc,
            f_ext: &self.f_ext,
            f_ext_zero: self.f_ext_zero,
            fast: self.fast_integration,
            avx2: self.kern.avx2(),
            mass: self.micro.mass,
            dt: self.dt,
            t: plan.t,
            limit: UNSTABLE_STEP_FRACTION * lat.spacing,
            damping: self.damping,
            payback: plan.payback.then_some(Payback {
                lat,
                debt: &self.debt,
                paid,
            }),
        };
        let (u_new, v_new) = (&mut self.scratch.u_new, &mut self.v_prev);
        let bond_f = &self.bond_f;
        if !plan.kernel {
            return integ.run(u, u_new, v, v_new, |first, len, out| {
                for (i, o) in out[..len].iter_mut().enumerate() {
                    *o = gather(lat, bond_f, first + i);
                }
            });
        }
        let bonds = kernel::Bonds {
            broken: &self.broken,
            fit: fit_data!(self),
            law_breakable: plan.law_on.then_some(&self.breakable[..]),
            law_out: &self.rec_f,
            rec: rec_index!(self),
            contact: true,
        };
        kernel::stress(&mut self.kern, lat, &bonds, ks, &self.fit_inv);
        let kern = &self.kern;
        integ.run(u, u_new, v, v_new, |first, len, out| {
            kernel::force_chunk(kern, lat, &bonds, kn, u, first, len, out)
        })
    }

    /// Commit. Reads the chunks' work, in chunk order, and whether the law stage's created
    /// energy is finite. When the step is stable and its work finite, writes the work
    /// counters, the payback's account and debts and the new u and v (swapped in: the old v
    /// becomes v_prev), and returns None; otherwise writes nothing and returns why the step is
    /// unstable (read from the new u and v the integrator left in `scratch.u_new`, `v_prev`).
    pub(super) fn commit(
        &mut self,
        chunks: ChunkWork,
        plan: &StepPlan,
        created_ok: bool,
    ) -> Option<FailureReason> {
        // Each chunk's work added to the counters in chunk order (kept aside until committed).
        let (mut work_ext, mut work_damp, mut paid) = (self.work_ext, self.work_damp, 0.0);
        let mut bad = false;
        for (we, wd, wp, b) in chunks {
            work_ext += we;
            work_damp += wd;
            paid += wp;
            bad |= b;
        }
        if bad {
            let finite = |x: &[[f64; 3]]| x.iter().flatten().all(|c| c.is_finite());
            return Some(if finite(&self.scratch.u_new) && finite(&self.v_prev) {
                FailureReason::DisplacementJump
            } else {
                FailureReason::NonFinite
            });
        }
        if !(created_ok && work_ext.is_finite() && work_damp.is_finite() && paid.is_finite()) {
            return Some(FailureReason::NonFinite);
        }
        self.work_ext = work_ext;
        self.work_damp = work_damp;
        if plan.payback {
            self.work_damp += paid;
            self.energy_paid += paid;
            let paid = &self.scratch.paid;
            self.debt
                .par_iter_mut()
                .zip(paid.par_iter())
                .with_min_len(4096)
                .for_each(|(d, p)| *d -= *p);
        }
        std::mem::swap(&mut self.u, &mut self.scratch.u_new);
        // v_prev holds the new velocities: swapped in, the old ones become v_prev.
        std::mem::swap(&mut self.v, &mut self.v_prev);
        None
    }

    /// Record breaks. Reads the law stage's events and, under `FitUpdate::FreezeMidstep`, the
    /// new u. Writes the energy created, and for each event the bond's fit weight, frozen
    /// part or fit inverses, broken flag and the broken-bond log (`record_breaks`, after
    /// `journal_fit` noted what they were, for a rollback): bonds that broke at t_n leave the strain
    /// fit from the next step on.
    pub(super) fn record_breaks_stage(&mut self, law: StepLaw, t: f64) {
        let StepLaw {
            mut events,
            created,
        } = law;
        self.energy_created += created;
        if events.is_empty() {
            return;
        }
        self.journal_fit(&events);
        if self.fit_update == FitUpdate::FreezeMidstep {
            // The weight dropped in the step from t_n to t_n+1: freeze the mean of the
            // relative displacements at the two levels (u is now at t_n+1), see
            // `FitUpdate::FreezeMidstep`.
            for ev in events.iter_mut() {
                let b = ev.bond as usize;
                let (i, j) = (self.lat.bond_i[b] as usize, self.lat.bond_j[b] as usize);
                for a in 0..3 {
                    ev.du[a] = 0.5 * (ev.du[a] + (self.u[j][a] - self.u[i][a]));
                }
            }
        }
        self.record_breaks(&events, t);
    }

    /// Advance the clock: the time and the step count of a committed step.
    pub(super) fn advance_clock(&mut self) {
        self.time += self.dt;
        self.steps += 1;
    }
}

/// The change of each bond's net creation is a debt (or a credit) of its two particles, half
/// each, added in bond order (the same bits for any thread count).
fn owe(lat: &Lattice, debt: &mut [f64], owed_by: &[(u32, f64)]) {
    for &(b, c) in owed_by {
        debt[lat.bond_i[b as usize] as usize] += 0.5 * c;
        debt[lat.bond_j[b as usize] as usize] += 0.5 * c;
    }
}
