//! The law at an integration point, as an implicit host uses it: one evaluation from a fixed
//! history record and step, the stiffness the host asked for (elastic, damaged secant or the
//! consistent tangent), the phase the point ended in, and a warning with a suggested time-step
//! ratio when the step cannot be integrated reliably (the rate jumped, or the opening crossed
//! more than one kink of the law in one step).
//!
//! The force and the history are those of [`CohesiveLaw::eval`], bit for bit.

// `!(a < b)` is used on purpose: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{check_state, BondState, CohesiveLaw, Eval, LawKind};
use crate::error::{Error, Result};

/// Which stiffness [`CohesiveLaw::eval_point`] returns as its tangent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TangentKind {
    /// `k_n`, whatever the state: the stiffness of the undamaged bond (a modified Newton
    /// iteration that never sees a zero or negative stiffness; converges linearly at best).
    Elastic,
    /// The damaged secant `force / u` (`Eval::secant`): positive or zero, never the negative
    /// slope of softening.
    Secant,
    /// `d force / d u` at the same history and step, the rate's dependence on `u` included
    /// (`Eval::tangent`): what makes a Newton iteration converge quadratically.
    Consistent,
}

/// Where on the law an evaluation ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// `u < 0`: contact, `k_n u`, no damage.
    Compression,
    /// The linear phase I, or an undamaged bond below its history maximum (the same line), or
    /// the `Elastic` law.
    Linear,
    /// Phase II of Eq. 16 (`delta1 u* < u <= delta2 u*` on the loading envelope).
    Hardening,
    /// Phase III of Eq. 16 (`delta2 u* < u < u*-hat` on the loading envelope).
    Softening,
    /// Below the history maximum of a damaged bond: the secant to the origin.
    Unloading,
    /// Broken (now or before), `u >= 0`: no force.
    Broken,
}

/// The warnings of [`PointEval::flags`], a bit set.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PointFlags(pub u32);

impl PointFlags {
    /// The rate changed by more than the host's limit relative to the previous one, where the
    /// rate sets the force (see [`CohesiveLaw::eval_point`]).
    pub const RATE_JUMP: u32 = 1;
    /// The opening crossed more than one kink of the law in this step.
    pub const PHASES_CROSSED: u32 = 2;

    pub fn has(self, bit: u32) -> bool {
        self.0 & bit != 0
    }
}

/// The smallest suggested time-step ratio [`CohesiveLaw::eval_point`] returns.
pub const MIN_DT_RATIO: f64 = 0.1;

/// Outcome of [`CohesiveLaw::eval_point`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointEval {
    /// The evaluation itself (force, secant, consistent tangent, new history, rate).
    pub eval: Eval,
    /// The stiffness of the kind asked for (N/m).
    pub tangent: f64,
    /// Where the evaluation ended.
    pub phase: Phase,
    /// Warnings ([`PointFlags`]); 0 when the step is fine.
    pub flags: PointFlags,
    /// Suggested ratio of the next (or the retried) step to this one: 1 without a warning,
    /// else in [[`MIN_DT_RATIO`], 1).
    pub dt_ratio: f64,
    /// How many kinks of the law (at this history) lie between `old.u_prev` and `u`.
    pub phases_crossed: usize,
    /// `|rate - old.rate| / max(old.rate, r_ref)` with `r_ref` the law's smallest reference
    /// rate (0 for the rate-independent laws).
    pub rate_jump: f64,
}

impl CohesiveLaw {
    /// The rate at which Eq. 15 changes the law by order one: `udot_ref_u` (RD-P), the smaller
    /// of `udot_ref_u` and `udot_ref_k` (RD-F); `None` for the rate-independent laws.
    fn reference_rate(&self) -> Option<f64> {
        let r = &self.params.rate;
        match self.params.kind {
            LawKind::Elastic | LawKind::Ri => None,
            LawKind::RdP => Some(r.udot_ref_u),
            LawKind::RdF => Some(r.udot_ref_u.min(r.udot_ref_k)),
        }
    }

    /// The points where the force at history `old` and rate `rate` has a kink in `u`:
    /// for a broken bond the origin; for a damaged one (`u_max > delta1 u*`) the origin and
    /// `u_max`; then the envelope's phase limits above `u_max` and `u*-hat` (where it breaks).
    fn kinks(&self, old: &BondState, rate: f64) -> ([f64; 5], usize) {
        let mut k = [0.0; 5];
        let mut n = 0;
        if self.params.kind == LawKind::Elastic {
            return (k, 0);
        }
        let mut push = |v: f64| {
            k[n] = v;
            n += 1;
        };
        if old.broken != 0 {
            push(0.0);
            return (k, n);
        }
        if old.u_max > self.u1 {
            push(0.0);
            push(old.u_max);
        }
        for v in [self.u1, self.u2] {
            if v > old.u_max {
                push(v);
            }
        }
        push(self.u_ult_hat(rate));
        (k, n)
    }

    /// The phase an evaluation `e` at `u` from `old` ended in.
    fn phase_of(&self, old: &BondState, u: f64, e: &Eval) -> Phase {
        if u < 0.0 {
            Phase::Compression
        } else if self.params.kind == LawKind::Elastic {
            Phase::Linear
        } else if e.state.broken != 0 {
            Phase::Broken
        } else if u < old.u_max && old.u_max > self.u1 {
            Phase::Unloading
        } else if u <= self.u1 {
            Phase::Linear
        } else if u <= self.u2 {
            Phase::Hardening
        } else {
            Phase::Softening
        }
    }

    /// Evaluate at `u` (m) after the step `dt` (s) from `old`, as [`eval`](Self::eval) (the
    /// same force and history, bit for bit), returning the stiffness `tangent` asks for and the
    /// step's warnings.
    ///
    /// Warnings, each giving a suggested step ratio (the smallest is returned, never below
    /// [`MIN_DT_RATIO`]):
    /// - [`PointFlags::RATE_JUMP`]: for RD-P and RD-F, where the rate sets the force (softening,
    ///   RD-F hardening, or the evaluation that breaks the bond at `u*-hat`), when
    ///   `|rate - old.rate| / max(old.rate, r_ref) > max_rate_jump` (`r_ref` as in
    ///   [`PointEval::rate_jump`]); ratio `max_rate_jump / jump`. `max_rate_jump = inf` turns it
    ///   off.
    /// - [`PointFlags::PHASES_CROSSED`]: more than one kink of the force at this history (see
    ///   `kinks`) lies in `(min(u_prev, u), max(u_prev, u)]`; ratio `1 / count`.
    ///
    /// Refused (nothing evaluated): `dt` not finite, `<= 0` or subnormal, `u` not finite or
    /// with an overflowing `k_n u`, a rate beyond [`max_rate`](Self::max_rate), a record the
    /// law cannot produce, `max_rate_jump` NaN or `<= 0`, and a consistent tangent that
    /// overflows (a `dt` so small that `1 / dt` does).
    pub fn eval_point(
        &self,
        old: &BondState,
        u: f64,
        dt: f64,
        tangent: TangentKind,
        max_rate_jump: f64,
    ) -> Result<PointEval> {
        if !(max_rate_jump > 0.0) {
            return Err(Error::invalid(format!(
                "max_rate_jump must be > 0 (inf: no rate warning), got {max_rate_jump}"
            )));
        }
        check_state(old, "old")?;
        self.check_eval(old, u, dt)?;
        let e = self.eval(old, u, dt);
        if !e.tangent.is_finite() {
            return Err(Error::invalid(format!(
                "the consistent tangent at u = {u:e} m, dt = {dt:e} s overflows ({}): the \
                 step is too small for the rate's derivative (1 / dt)",
                e.tangent
            )));
        }
        let phase = self.phase_of(old, u, &e);
        let mut flags = PointFlags::default();
        let mut dt_ratio: f64 = 1.0;

        let (kinks, nk) = self.kinks(old, e.rate);
        let crossed = kinks[..nk]
            .iter()
            .filter(|&&p| (old.u_prev < p) != (u < p))
            .count();
        if crossed > 1 {
            flags.0 |= PointFlags::PHASES_CROSSED;
            dt_ratio = dt_ratio.min(1.0 / crossed as f64);
        }

        let rate_jump = match self.reference_rate() {
            Some(r_ref) => (e.rate - old.rate).abs() / old.rate.max(r_ref),
            None => 0.0,
        };
        let rate_sets_force = match phase {
            Phase::Softening => true,
            Phase::Hardening => self.params.kind == LawKind::RdF,
            _ => e.broke_now,
        };
        if rate_sets_force && rate_jump > max_rate_jump {
            flags.0 |= PointFlags::RATE_JUMP;
            dt_ratio = dt_ratio.min(max_rate_jump / rate_jump);
        }
        if flags.0 != 0 {
            dt_ratio = dt_ratio.max(MIN_DT_RATIO);
        }
        let k = match tangent {
            TangentKind::Elastic => self.params.kn,
            TangentKind::Secant => e.secant,
            TangentKind::Consistent => e.tangent,
        };
        Ok(PointEval {
            eval: e,
            tangent: k,
            phase,
            flags,
            dt_ratio,
            phases_crossed: crossed,
            rate_jump,
        })
    }
}
