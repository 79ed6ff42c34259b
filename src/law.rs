//! The cohesive bond law of Kazerani, Zhao & Zhao (Eqs. 11-16): a linear phase, a hardening
//! (rate-independent: flat) phase and a linear softening phase, with the softening stiffness and
//! the ultimate deformation raised by the bond deformation rate (Eq. 15). SI units throughout:
//! m for deformations, N for forces, N/m for stiffnesses, m/s for rates, J for work.
//!
//! This module is the law and nothing else: one bond, one scalar law variable `u` (> 0 opening),
//! a small history record ([`BondState`]). How `u` is taken from the lattice (normal elongation
//! or the norm of normal plus shear deformation) is the caller's choice.
//!
//! Choices the paper leaves open, made here:
//! - **Rate.** [`CohesiveLaw::eval`] takes the backward difference `(u - u_prev) / dt` of the law
//!   variable, the natural reading of the paper's "instantaneous" rate. Closing rates are clipped
//!   to zero, so a closing bond sees the static (rate-independent) values of Eq. 15.
//! - **Compression.** `u < 0` gives the contact force `k_n u`, for intact and broken bonds alike:
//!   a broken bond never carries tension but still resists interpenetration.
//! - **Unloading.** The paper gives no unloading branch. Below the history maximum `u_max` the
//!   bond follows the secant to the origin through `(u_max, f_max)`, where `f_max` is the
//!   *rate-independent* envelope (Eq. 11) at `u_max`: damage is a function of `u_max` alone, so
//!   it never heals. Eq. 16 raises the force with the rate at fixed `u` with no work paid for the
//!   boost; treating the boost as the viscous part of the law (it is, with closing rates clipped
//!   to zero, the static law that holds on unloading) keeps the bond's dissipation,
//!   work minus `1/2 (f_max / u_max) u^2`, non-negative. A secant through the boosted force
//!   would return more energy than the loading put in (negative dissipation in
//!   `examples_c/law_bar.c` with RD-F at low pull speeds, before this choice).
//! - **Breaking.** A bond breaks for good once `u >= u*-hat` at the current rate, or when it
//!   unloads after `u_max` passed the static `u*` (its static secant is then zero).

// `!(a < b)` is used on purpose: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::error::{check_finite, check_normal_positive, check_positive, Error, Result};

mod point;
mod traction;
pub use point::{Phase, PointEval, PointFlags, TangentKind};
pub use traction::TractionEval;

/// Refuse an exponent of Eq. 15 outside (0, MAX_RATE_EXPONENT].
fn check_exponent(name: &str, v: f64) -> Result<()> {
    check_positive(name, v)?;
    if v > MAX_RATE_EXPONENT {
        return Err(Error::invalid(format!(
            "{name} = {v:e} is out of range: at most {MAX_RATE_EXPONENT}"
        )));
    }
    Ok(())
}

/// Which version of the law a bond follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LawKind {
    /// Linear spring `k_n u`, never breaks (for reference runs and static stages).
    Elastic,
    /// Rate-independent law, Eq. 11.
    Ri,
    /// Rate-dependent ultimate deformation only (Eq. 15 for `u*`, `k_red` fixed): "RD-P".
    RdP,
    /// Fully rate-dependent law, Eq. 16 with both parts of Eq. 15: "RD-F".
    RdF,
}

/// Parameters of Eq. 15.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateParams {
    /// Reference rate of the ultimate deformation, `u-dot_ref^u` (m/s).
    pub udot_ref_u: f64,
    /// Reference rate of the softening stiffness, `u-dot_ref^k` (m/s).
    pub udot_ref_k: f64,
    /// Exponent of the ultimate deformation, `eta` (dimensionless).
    pub eta: f64,
    /// Exponent of the softening stiffness, `xi` (dimensionless).
    pub xi: f64,
    /// Time constant (s) of the rate filter in [`CohesiveLaw::eval`]: the rate fed to Eq. 15 is an
    /// exponential average of the backward-difference rate over this window. 0: the instantaneous
    /// backward difference (the paper's reading). A lattice crack tip vibrates at the lattice's
    /// highest frequencies, so the instantaneous rate, and with it the crack speed, depends on the
    /// time step; a window of the order of d / c_S makes results converge as dt -> 0.
    pub window: f64,
}

impl RateParams {
    /// The paper's RD-P values: `u-dot_ref^u = 16 m/s`, `eta = 1`. RD-P keeps `k_red` fixed, so
    /// `udot_ref_k` and `xi` are unused; they are set to the RD-F values (5 m/s, 0.2) so the
    /// record is complete.
    pub fn paper_rdp() -> Self {
        RateParams {
            window: 0.0,
            udot_ref_u: 16.0,
            udot_ref_k: 5.0,
            eta: 1.0,
            xi: 0.2,
        }
    }

    /// The paper's RD-F values: `u-dot_ref^u = 40 m/s`, `u-dot_ref^k = 5 m/s`, `eta = 4`,
    /// `xi = 0.2`.
    pub fn paper_rdf() -> Self {
        RateParams {
            window: 0.0,
            udot_ref_u: 40.0,
            udot_ref_k: 5.0,
            eta: 4.0,
            xi: 0.2,
        }
    }
}

/// The law's own parameters (the static ones of Eq. 11 plus the rate parameters of Eq. 15).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawParams {
    pub kind: LawKind,
    /// Normal stiffness `k_n` (N/m).
    pub kn: f64,
    /// Static ultimate deformation `u*` (m).
    pub u_ult: f64,
    /// End of the linear phase as a fraction of `u*`.
    pub delta1: f64,
    /// Start of softening as a fraction of `u*`.
    pub delta2: f64,
    /// Static initial softening stiffness `k_red` (N/m).
    pub kred: f64,
    /// Eq. 15 parameters; read only by `RdP` (the `u` half) and `RdF` (both halves).
    pub rate: RateParams,
}

/// Material inputs from which Eqs. 12-14 give `u*`, `k_red` (and `delta1` unless fixed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialLawInputs {
    /// Young's modulus `E` (Pa).
    pub e: f64,
    /// Tensile strength `sigma_max` (Pa).
    pub sigma_max: f64,
    /// Fracture energy `G_f` (N/m).
    pub gf: f64,
    /// Mean bond length `l*` (m).
    pub l_star: f64,
    /// Start of softening as a fraction of `u*`.
    pub delta2: f64,
    /// End of the linear phase as a fraction of `u*`. `None`: derived from
    /// `delta1 u* = (sigma_max / E) l*`, i.e. phase I ends at the tensile strain `sigma_max / E`
    /// (this is what the paper's numbers imply: 0.3575 against its rounded 0.358).
    pub delta1: Option<f64>,
}

impl MaterialLawInputs {
    /// PMMA as in the paper, Sect. 4: `E = 3.09 GPa`, `sigma_max = 75 MPa`, `G_f = 300 N/m`,
    /// `l* = 0.1 mm`, `delta2 = 0.536`, `delta1` derived.
    pub fn pmma() -> Self {
        MaterialLawInputs {
            e: 3.09e9,
            sigma_max: 75e6,
            gf: 300.0,
            l_star: 1e-4,
            delta2: 0.536,
            delta1: None,
        }
    }
}

/// History of one bond; the same record crosses the C ABI.
///
/// A zeroed record (`dlsm_law_state_init`) is a virgin bond at rest.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct dlsm_bond_state {
    /// Law variable at the previous evaluation (m); the rate is taken from it.
    pub u_prev: f64,
    /// History maximum of `u` (m).
    pub u_max: f64,
    /// Force of the rate-independent envelope at `u_max` (N); the damaged secant stiffness is
    /// `f_max / u_max`.
    pub f_max: f64,
    /// Deformation rate used by the last evaluation (m/s, >= 0): the filter's memory.
    pub rate: f64,
    /// 0 intact, 1 broken for good (a boolean: any other value is refused).
    pub broken: i32,
    /// 1 once the bond has entered softening (phase III, `u_max > delta2 u*`), else 0 (a
    /// boolean: any other value is refused).
    pub past_peak: i32,
}

/// Rust name of [`dlsm_bond_state`].
pub type BondState = dlsm_bond_state;

/// Outcome of one law evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eval {
    /// Bond force (N), > 0 in tension.
    pub force: f64,
    /// Secant stiffness `force / u` (N/m); at `u == 0` the stiffness of the branch taken
    /// (`k_n` for an undamaged bond, `f_max / u_max` for a damaged one, 0 for a broken one).
    pub secant: f64,
    /// Consistent tangent `d force / d u` (N/m) at the same `old` record and step: for
    /// [`CohesiveLaw::eval`] it includes the rate's dependence on `u` through `u_prev`, `dt`
    /// and the rate window (`docs/formulation.md`); for [`CohesiveLaw::eval_with_rate`] the rate
    /// is held fixed. 0 on a broken bond in tension and in the evaluation that breaks it.
    pub tangent: f64,
    /// The bond's history after this evaluation.
    pub state: BondState,
    /// True only in the evaluation in which the bond broke.
    pub broke_now: bool,
    /// The rate used (m/s), after clipping closing rates to zero.
    pub rate: f64,
}

/// The outputs of a batch evaluation (`CohesiveLaw::eval_batch`), each as long as its input.
pub(crate) struct BatchOut<'a> {
    pub new: &'a mut [BondState],
    pub force: &'a mut [f64],
    pub tangent: Option<&'a mut [f64]>,
    pub broke: Option<&'a mut [u8]>,
}

/// A validated cohesive law. Immutable, cheap to copy around by reference, `Send + Sync`.
#[derive(Clone, Debug, PartialEq)]
pub struct CohesiveLaw {
    params: LawParams,
    /// `delta1 u*` (m): end of phase I (static `u*`, as in Eq. 16).
    u1: f64,
    /// `delta2 u*` (m): start of phase III (static `u*`, as in Eq. 16).
    u2: f64,
    /// `k_n delta1 u*` (N): force at the end of phase I.
    f1: f64,
    /// The highest deformation rate the law evaluates (m/s): where Eq. 15 raises `u*` or
    /// `k_red` [`MAX_RATE_BOOST`] times (`f64::MAX` for `Elastic` and `Ri`).
    max_rate: f64,
}

/// The largest factor by which Eq. 15 may raise `u*` or `k_red` (dimensionless): it sets the
/// highest rate a law evaluates, so that no force or rate overflows.
pub const MAX_RATE_BOOST: f64 = 1e12;

/// The largest exponent `eta`, `xi` of Eq. 15 a law accepts (beyond it the rate term is a step
/// function of the rate in all but name).
pub const MAX_RATE_EXPONENT: f64 = 100.0;

/// Closing (negative) rates and NaN give the static values: clip to zero.
#[inline]
fn clip_rate(rate: f64) -> f64 {
    if rate > 0.0 {
        rate
    } else {
        0.0
    }
}

/// Refuse a bond record the law can never have produced (NaN, negative maximum, flag not 0/1).
pub(crate) fn check_state(s: &BondState, what: &str) -> Result<()> {
    if !(s.u_prev.is_finite() && s.u_max.is_finite() && s.f_max.is_finite() && s.rate.is_finite()) {
        return Err(Error::invalid(format!(
            "{what}: u_prev, u_max, f_max and rate must be finite, got {}, {}, {}, {}",
            s.u_prev, s.u_max, s.f_max, s.rate
        )));
    }
    if s.rate < 0.0 {
        return Err(Error::invalid(format!(
            "{what}: rate must be >= 0, got {}",
            s.rate
        )));
    }
    if s.u_max < 0.0 || s.f_max < 0.0 {
        return Err(Error::invalid(format!(
            "{what}: u_max and f_max must be >= 0, got {}, {}",
            s.u_max, s.f_max
        )));
    }
    if !(0..=1).contains(&s.broken) || !(0..=1).contains(&s.past_peak) {
        return Err(Error::invalid(format!(
            "{what}: broken and past_peak must be 0 or 1, got {}, {}",
            s.broken, s.past_peak
        )));
    }
    Ok(())
}

impl CohesiveLaw {
    /// Validate and build. All kinds need a finite `k_n > 0`; `Elastic` reads nothing else.
    /// The others need `u* > 0`, `0 < delta1 < delta2 < 1` and `k_red > 0`; `RdP` needs
    /// `udot_ref_u > 0`, `eta > 0` (its unused `udot_ref_k`, `xi` only finite), `RdF` all four
    /// rate parameters > 0. `Ri` ignores the rate parameters.
    pub fn new(p: LawParams) -> Result<Self> {
        check_positive("kn", p.kn)?;
        if p.kind != LawKind::Elastic {
            check_positive("u_ult", p.u_ult)?;
            check_finite("delta1", p.delta1)?;
            check_finite("delta2", p.delta2)?;
            if !(p.delta1 > 0.0) {
                return Err(Error::invalid(format!(
                    "delta1 must be > 0, got {}",
                    p.delta1
                )));
            }
            if !(p.delta1 < p.delta2) {
                return Err(Error::invalid(format!(
                    "delta1 = {} must be < delta2 = {}",
                    p.delta1, p.delta2
                )));
            }
            if !(p.delta2 < 1.0) {
                return Err(Error::invalid(format!(
                    "delta2 must be < 1, got {}",
                    p.delta2
                )));
            }
            check_positive("kred", p.kred)?;
        }
        let r = &p.rate;
        check_finite("rate.window", r.window)?;
        if r.window < 0.0 {
            return Err(Error::invalid(format!(
                "rate.window must be >= 0 s, got {}",
                r.window
            )));
        }
        match p.kind {
            LawKind::RdP => {
                check_positive("rate.udot_ref_u", r.udot_ref_u)?;
                check_exponent("rate.eta", r.eta)?;
                check_finite("rate.udot_ref_k", r.udot_ref_k)?;
                check_finite("rate.xi", r.xi)?;
            }
            LawKind::RdF => {
                check_positive("rate.udot_ref_u", r.udot_ref_u)?;
                check_positive("rate.udot_ref_k", r.udot_ref_k)?;
                check_exponent("rate.eta", r.eta)?;
                check_exponent("rate.xi", r.xi)?;
            }
            LawKind::Elastic | LawKind::Ri => {}
        }
        // The rate at which u* (RD-P, RD-F) or k_red (RD-F) is raised MAX_RATE_BOOST times.
        let boosted = |reference: f64, exponent: f64| {
            (reference * MAX_RATE_BOOST.powf(1.0 / exponent)).min(f64::MAX)
        };
        let max_rate = match p.kind {
            LawKind::Elastic | LawKind::Ri => f64::MAX,
            LawKind::RdP => boosted(r.udot_ref_u, r.eta),
            LawKind::RdF => boosted(r.udot_ref_u, r.eta).min(boosted(r.udot_ref_k, r.xi)),
        };
        let u1 = p.delta1 * p.u_ult;
        let u2 = p.delta2 * p.u_ult;
        let f1 = p.kn * u1;
        if p.kind != LawKind::Elastic && !(u1.is_finite() && u2.is_finite() && f1.is_finite()) {
            return Err(Error::invalid(format!(
                "k_n delta1 u* overflows (kn = {}, u_ult = {})",
                p.kn, p.u_ult
            )));
        }
        let law = CohesiveLaw {
            params: p,
            u1,
            u2,
            f1,
            max_rate,
        };
        if p.kind != LawKind::Elastic {
            // At the highest rate every force, slope and work of Eq. 16 must stay finite.
            let (uh, kh) = (law.u_ult_hat(max_rate), law.kred_hat(max_rate));
            let top = kh * u2;
            let work = law.work_to_break(max_rate);
            if !(uh.is_finite() && top.is_finite() && (top * uh).is_finite() && work.is_finite()) {
                return Err(Error::invalid(format!(
                    "the law's forces overflow at its highest rate {max_rate:e} m/s (u*-hat = \
                     {uh:e} m, k_red-hat delta2 u* = {top:e} N, work to break {work:e} J): \
                     k_n, u* or k_red are too large"
                )));
            }
        }
        Ok(law)
    }

    /// The highest deformation rate (m/s) the law evaluates: the rate at which Eq. 15 raises
    /// `u*` (RD-P, RD-F) or `k_red` (RD-F) [`MAX_RATE_BOOST`] times; `f64::MAX` for `Elastic`
    /// and `Ri`, which do not depend on the rate.
    pub fn max_rate(&self) -> f64 {
        self.max_rate
    }

    /// Refuse a rate (m/s) that is NaN, Inf or above [`max_rate`](Self::max_rate).
    pub fn check_rate(&self, name: &str, rate: f64) -> Result<()> {
        check_finite(name, rate)?;
        if rate > self.max_rate {
            return Err(Error::invalid(format!(
                "{name} = {rate:e} m/s is beyond the law's range: at most {:e} m/s, where \
                 Eq. 15 raises u* or k_red {MAX_RATE_BOOST:e} times (a higher rate would \
                 overflow the force)",
                self.max_rate
            )));
        }
        Ok(())
    }

    /// Refuse a deformation `u` whose elastic force `k_n u` overflows.
    fn check_u(&self, u: f64) -> Result<()> {
        check_finite("u", u)?;
        let f = self.params.kn * u;
        if !f.is_finite() {
            return Err(Error::invalid(format!(
                "u = {u:e} m: the force k_n u = {f} would overflow"
            )));
        }
        Ok(())
    }

    /// Check the arguments of [`eval`](Self::eval): `dt` finite, > 0 and not subnormal, `u`
    /// finite with a finite force, and the rate it gives within [`max_rate`](Self::max_rate)
    /// (`old` itself is checked by the caller).
    pub fn check_eval(&self, old: &BondState, u: f64, dt: f64) -> Result<()> {
        check_normal_positive("dt", dt)?;
        self.check_u(u)?;
        let rate = self.rate_of(old, u, dt);
        if !(rate <= self.max_rate) {
            return Err(Error::invalid(format!(
                "the rate (u - u_prev) / dt = ({u:e} - {:e}) / {dt:e} gives {rate:e} m/s, beyond \
                 the law's range of at most {:e} m/s: the rate or the force would overflow",
                old.u_prev, self.max_rate
            )));
        }
        Ok(())
    }

    /// Check the arguments of [`eval_with_rate`](Self::eval_with_rate): `u` as for
    /// [`check_eval`](Self::check_eval), `rate` within [`max_rate`](Self::max_rate).
    pub fn check_eval_rate(&self, u: f64, rate: f64) -> Result<()> {
        self.check_u(u)?;
        self.check_rate("rate", rate)
    }

    /// The rate [`eval`](Self::eval) uses (m/s): the backward difference, clipped at 0 and
    /// filtered over the rate window.
    #[inline(always)]
    fn rate_of(&self, old: &BondState, u: f64, dt: f64) -> f64 {
        self.rate_and_slope(old, u, dt).0
    }

    /// The rate [`eval`](Self::eval) uses (m/s) and its derivative `d rate / d u` (1/s) at the
    /// same `old` and `dt`: with `inst = (u - u_prev) / dt` and the filter weight
    /// `w = min(dt / window, 1)` (1 without a window), `rate = old.rate + w (max(inst, 0) -
    /// old.rate)`, so `d rate / d u = w / dt` while `inst > 0` and 0 where it is clipped
    /// (`inst <= 0`: the derivative from the closing side at `inst == 0`).
    #[inline(always)]
    pub(crate) fn rate_and_slope(&self, old: &BondState, u: f64, dt: f64) -> (f64, f64) {
        let raw = (u - old.u_prev) / dt;
        let inst = clip_rate(raw);
        let tau = self.params.rate.window;
        let opening = raw > 0.0;
        if tau > 0.0 {
            let w = (dt / tau).min(1.0);
            let slope = if opening { w / dt } else { 0.0 };
            (old.rate + (inst - old.rate) * w, slope)
        } else {
            (inst, if opening { 1.0 / dt } else { 0.0 })
        }
    }

    /// Build from material properties by Eqs. 12-14, with `s = (sigma_max / E) l*` the bond
    /// elongation at the tensile strength.
    ///
    /// - `delta1 = None`: `delta1 = s / u*`, so Eq. 14 gives `k_red / k_n = delta1 / delta2`
    ///   (flat phase II) and Eq. 13 `alpha = delta1 (1 + delta2 - delta1)`. Eq. 12 is then linear
    ///   in `u*`: `u* = (2 l* G_f / (E s) + s) / (1 + delta2)`.
    /// - `delta1 = Some(d1)`: Eq. 14 `k_red / k_n = s / (delta2 u*)`, Eq. 13
    ///   `alpha = d1 delta2 + (s / u*)(1 - d1)`, and Eq. 12 is the quadratic
    ///   `d1 delta2 u*^2 + s (1 - d1) u* = 2 l* G_f / E`; its positive root is taken.
    ///
    /// Refused when an input is not finite and positive or when the solution has
    /// `delta1 >= delta2` (a bond spacing too large for the strength: `s >= 2 delta2 G_f/sigma_max`).
    pub fn from_material(
        kind: LawKind,
        kn: f64,
        m: &MaterialLawInputs,
        rate: RateParams,
    ) -> Result<Self> {
        check_positive("kn", kn)?;
        check_positive("E", m.e)?;
        check_positive("sigma_max", m.sigma_max)?;
        check_positive("G_f", m.gf)?;
        check_positive("l_star", m.l_star)?;
        check_finite("delta2", m.delta2)?;
        if !(m.delta2 > 0.0 && m.delta2 < 1.0) {
            return Err(Error::invalid(format!(
                "delta2 must lie in (0, 1), got {}",
                m.delta2
            )));
        }
        let d2 = m.delta2;
        let s = m.sigma_max / m.e * m.l_star;
        let (u_ult, delta1) = match m.delta1 {
            None => {
                let u = (2.0 * m.l_star * m.gf / (m.e * s) + s) / (1.0 + d2);
                (u, s / u)
            }
            Some(d1) => {
                check_finite("delta1", d1)?;
                if !(d1 > 0.0) {
                    return Err(Error::invalid(format!("delta1 must be > 0, got {d1}")));
                }
                if !(d1 < d2) {
                    return Err(Error::invalid(format!(
                        "delta1 = {d1} must be < delta2 = {d2}"
                    )));
                }
                // a u^2 + b u - c = 0 with a, b, c > 0; the cancellation-free form of the root.
                let a = d1 * d2;
                let b = s * (1.0 - d1);
                let c = 2.0 * m.l_star * m.gf / m.e;
                let u = 2.0 * c / (b + (b * b + 4.0 * a * c).sqrt());
                (u, d1)
            }
        };
        if !(u_ult.is_finite() && u_ult > 0.0) {
            return Err(Error::invalid(format!(
                "Eqs. 12-14 give no finite u* > 0 (u* = {u_ult}) for these material inputs"
            )));
        }
        if !(delta1 < d2) {
            let l_mm = (m.l_star * 1e3 * 1e6).round() / 1e6;
            return Err(Error::invalid(format!(
                "delta1 = {delta1:.3} >= delta2 = {d2:.3}: no solution of Eqs. 12-14 at \
                 l* = {l_mm} mm; use a smaller spacing or a larger delta2"
            )));
        }
        // Eq. 14.
        let kred = kn * s / (d2 * u_ult);
        CohesiveLaw::new(LawParams {
            kind,
            kn,
            u_ult,
            delta1,
            delta2: d2,
            kred,
            rate,
        })
    }

    /// A linear spring `k_n u` that never breaks. The other parameters are placeholders:
    /// `u_ult = inf`, `delta1 = delta2 = kred = 0`, rate parameters zero.
    pub fn elastic(kn: f64) -> Result<Self> {
        CohesiveLaw::new(LawParams {
            kind: LawKind::Elastic,
            kn,
            u_ult: f64::INFINITY,
            delta1: 0.0,
            delta2: 0.0,
            kred: 0.0,
            rate: RateParams {
                udot_ref_u: 0.0,
                udot_ref_k: 0.0,
                window: 0.0,
                eta: 0.0,
                xi: 0.0,
            },
        })
    }

    pub fn params(&self) -> &LawParams {
        &self.params
    }

    pub fn kind(&self) -> LawKind {
        self.params.kind
    }

    /// Whether a bond with history `s` is undamaged: intact and never past phase I
    /// (`u_max <= delta1 u*`), so its secant is `k_n` and it acts as the linear spring (phase I
    /// does not depend on the rate). A bond leaves this state for good.
    #[inline]
    pub fn undamaged(&self, s: &BondState) -> bool {
        s.broken == 0 && (self.params.kind == LawKind::Elastic || s.u_max <= self.u1)
    }

    /// Eq. 13's `alpha` from the stored `delta1`, `delta2` and `k_red / k_n`
    /// (meaningless for `Elastic`).
    pub fn alpha_eq13(&self) -> f64 {
        let p = &self.params;
        let r = p.kred / p.kn;
        let (d1, d2) = (p.delta1, p.delta2);
        d1 * d1 + (d2 - d1) * (d1 + r * d2) + r * (1.0 - d2) * d2
    }

    /// `G_f` (N/m) recomputed by Eq. 12 from this law's `u*` and `alpha` with Young's modulus
    /// `e` (Pa) and mean bond length `l_star` (m).
    pub fn gf_eq12(&self, e: f64, l_star: f64) -> f64 {
        let x = self.params.u_ult / l_star;
        0.5 * self.alpha_eq13() * e * x * x * l_star
    }

    /// `u*-hat` of Eq. 15 (m). `Ri`: `u*`; `RdP`, `RdF`: `u* (1 + (rate/udot_ref_u)^eta)`;
    /// `Elastic`: infinity. Negative rates count as zero.
    pub fn u_ult_hat(&self, rate: f64) -> f64 {
        let p = &self.params;
        match p.kind {
            LawKind::Elastic => f64::INFINITY,
            LawKind::Ri => p.u_ult,
            LawKind::RdP | LawKind::RdF => {
                p.u_ult * (1.0 + (clip_rate(rate) / p.rate.udot_ref_u).powf(p.rate.eta))
            }
        }
    }

    /// `k_red-hat` of Eq. 15 (N/m). Only `RdF` raises it: `k_red (1 + (rate/udot_ref_k)^xi)`;
    /// every other kind returns the stored `k_red`. Negative rates count as zero.
    pub fn kred_hat(&self, rate: f64) -> f64 {
        let p = &self.params;
        match p.kind {
            LawKind::RdF => p.kred * (1.0 + (clip_rate(rate) / p.rate.udot_ref_k).powf(p.rate.xi)),
            _ => p.kred,
        }
    }

    /// Eq. 16 force and slope at `u >= 0` for given `u*-hat`, `k_red-hat`. The phase limits
    /// `delta1 u*`, `delta2 u*` use the static `u*`; only the end point moves to `u*-hat`.
    #[inline]
    fn env(&self, u: f64, uh: f64, kh: f64) -> (f64, f64) {
        let kn = self.params.kn;
        if u <= self.u1 {
            (kn * u, kn)
        } else if u <= self.u2 {
            let slope = (kh * self.u2 - self.f1) / (self.u2 - self.u1);
            (self.f1 + slope * (u - self.u1), slope)
        } else if u < uh {
            let top = kh * self.u2;
            if uh.is_infinite() {
                // Infinite rate: the softening line is flat (limit of Eq. 16); avoids inf/inf.
                (top, 0.0)
            } else {
                (top * (uh - u) / (uh - self.u2), -top / (uh - self.u2))
            }
        } else {
            (0.0, 0.0)
        }
    }

    /// Eq. 16 envelope force (N) at `u` for a virgin bond at `rate`: 0 beyond `u*-hat`,
    /// `k_n u` for `u < 0` (contact) and for `Elastic`.
    pub fn envelope(&self, u: f64, rate: f64) -> f64 {
        if u < 0.0 || self.params.kind == LawKind::Elastic {
            return self.params.kn * u;
        }
        self.env(u, self.u_ult_hat(rate), self.kred_hat(rate)).0
    }

    /// Slope `d f / d u` (N/m) of [`envelope`](Self::envelope) (at a phase limit: the slope of
    /// the phase that ends there).
    pub fn envelope_slope(&self, u: f64, rate: f64) -> f64 {
        if u < 0.0 || self.params.kind == LawKind::Elastic {
            return self.params.kn;
        }
        self.env(u, self.u_ult_hat(rate), self.kred_hat(rate)).1
    }

    /// Highest envelope force (N) at `rate`: `max(k_n delta1 u*, k_red-hat delta2 u*)`
    /// (the end of phase I or of phase II; infinity for `Elastic`).
    pub fn peak_force(&self, rate: f64) -> f64 {
        if self.params.kind == LawKind::Elastic {
            return f64::INFINITY;
        }
        self.f1.max(self.kred_hat(rate) * self.u2)
    }

    /// Work (J) to break a virgin bond pulled at the fixed `rate`: the integral of Eq. 16 from 0
    /// to `u*-hat`, a triangle, a trapezoid and a triangle. At rate 0 it equals
    /// `alpha k_n u*^2 / 2` (Eq. 12 per bond). Infinity for `Elastic`.
    pub fn work_to_break(&self, rate: f64) -> f64 {
        if self.params.kind == LawKind::Elastic {
            return f64::INFINITY;
        }
        let kh = self.kred_hat(rate);
        let uh = self.u_ult_hat(rate);
        let (u1, u2, f1) = (self.u1, self.u2, self.f1);
        0.5 * self.params.kn * u1 * u1
            + 0.5 * (u2 - u1) * (f1 + kh * u2)
            + 0.5 * kh * u2 * (uh - u2)
    }

    /// Evaluate at `u` (m) after the step `dt` (s, > 0 and finite) from `old`: the rate is the
    /// backward difference `max(0, (u - old.u_prev) / dt)`. `u` must be finite.
    #[inline]
    pub fn eval(&self, old: &BondState, u: f64, dt: f64) -> Eval {
        debug_assert!(dt > 0.0, "dt must be > 0, got {dt}");
        let (rate, drate_du) = self.rate_and_slope(old, u, dt);
        self.eval_core(old, u, rate, drate_du)
    }

    /// Evaluate at `u` (m) with the deformation rate given (m/s; negative and NaN count as 0).
    ///
    /// Branches, in order:
    /// 1. `Elastic`: `k_n u`.
    /// 2. `u < 0`: contact `k_n u`, intact or broken; the history is kept.
    /// 3. broken: no tension, force 0.
    /// 4. `u >= u*-hat(rate)`: the bond breaks now, for good.
    /// 5. `u < u_max`: secant to the origin, `(f_max / u_max) u` (no healing); if `u_max` passed
    ///    the static `u*` the secant is zero and the bond breaks now.
    /// 6. `u >= u_max`: the Eq. 16 envelope at `rate` (the RD-F hardening may make `f/u` exceed
    ///    `k_n` at high rates, as Eq. 16 says).
    ///
    /// `state.u_prev` is always set to `u`; on branch 6 `u_max = u` and `f_max` = the static
    /// envelope at `u`; `past_peak` is set once `u_max > delta2 u*`. The tangent is
    /// `d force / d u` at this fixed rate.
    #[inline(always)]
    pub fn eval_with_rate(&self, old: &BondState, u: f64, rate: f64) -> Eval {
        self.eval_core(old, u, rate, 0.0)
    }

    /// `d force / d rate` (N s/m) on the loading envelope at `u` (phases II and III, `u1 < u <
    /// uh`) for `rate > 0`: Eq. 16 moves with `k_red-hat` (RD-F) and `u*-hat` (RD-P, RD-F).
    /// With `g_k = d k_red-hat / d rate = k_red xi (rate / udot_ref_k)^xi / rate` and
    /// `g_u = d u*-hat / d rate = u* eta (rate / udot_ref_u)^eta / rate`:
    /// phase II `f = f1 + (k_red-hat u2 - f1) (u - u1) / (u2 - u1)` gives
    /// `u2 (u - u1) / (u2 - u1) g_k`; phase III `f = k_red-hat u2 (uh - u) / (uh - u2)` gives
    /// `u2 (uh - u) / (uh - u2) g_k + k_red-hat u2 (u - u2) / (uh - u2)^2 g_u`.
    #[inline(always)]
    fn env_rate_slope(&self, u: f64, rate: f64, uh: f64, kh: f64) -> f64 {
        let p = &self.params;
        if !(rate > 0.0) || !uh.is_finite() {
            return 0.0;
        }
        let g_k = match p.kind {
            LawKind::RdF => p.kred * p.rate.xi * (rate / p.rate.udot_ref_k).powf(p.rate.xi) / rate,
            _ => 0.0,
        };
        let g_u = match p.kind {
            LawKind::RdP | LawKind::RdF => {
                p.u_ult * p.rate.eta * (rate / p.rate.udot_ref_u).powf(p.rate.eta) / rate
            }
            _ => 0.0,
        };
        let (u1, u2) = (self.u1, self.u2);
        if u <= u2 {
            u2 * (u - u1) / (u2 - u1) * g_k
        } else {
            let span = uh - u2;
            u2 * (uh - u) / span * g_k + kh * u2 * (u - u2) / (span * span) * g_u
        }
    }

    /// The body of [`eval`](Self::eval) and [`eval_with_rate`](Self::eval_with_rate):
    /// `drate_du` is `d rate / d u` (1/s; 0 at a given rate), which the tangent includes on the
    /// loading envelope past phase I, the only branch whose force depends on the rate.
    #[inline(always)]
    fn eval_core(&self, old: &BondState, u: f64, rate: f64, drate_du: f64) -> Eval {
        let rate = clip_rate(rate);
        let kn = self.params.kn;
        let mut st = *old;
        st.u_prev = u;
        st.rate = rate;
        let done =
            |force: f64, secant: f64, tangent: f64, state: BondState, broke_now: bool| Eval {
                force,
                secant,
                tangent,
                state,
                broke_now,
                rate,
            };
        if self.params.kind == LawKind::Elastic || u < 0.0 {
            return done(kn * u, kn, kn, st, false);
        }
        if old.broken != 0 {
            return done(0.0, 0.0, 0.0, st, false);
        }
        // Phase I (u <= delta1 u*) does not depend on the rate (u*-hat >= u* > delta1 u*): skip
        // the powers of Eq. 15 there, where most bonds of a lattice are.
        let (uh, kh) = if u <= self.u1 {
            (self.params.u_ult, self.params.kred)
        } else {
            (self.u_ult_hat(rate), self.kred_hat(rate))
        };
        let break_now = |mut st: BondState| {
            st.broken = 1;
            st.past_peak = 1;
            if u > st.u_max {
                st.u_max = u;
            }
            st.f_max = 0.0;
            done(0.0, 0.0, 0.0, st, true)
        };
        if u >= uh {
            return break_now(st);
        }
        if u < old.u_max {
            if old.f_max <= 0.0 {
                return break_now(st);
            }
            let k = old.f_max / old.u_max;
            return done(k * u, k, k, st, false);
        }
        let (force, slope) = self.env(u, uh, kh);
        let tangent = if drate_du != 0.0 && u > self.u1 {
            slope + self.env_rate_slope(u, rate, uh, kh) * drate_du
        } else {
            slope
        };
        st.u_max = u;
        st.f_max = self.env(u, self.params.u_ult, self.params.kred).0;
        if u > self.u2 {
            st.past_peak = 1;
        }
        let secant = if u > 0.0 { force / u } else { kn };
        done(force, secant, tangent, st, false)
    }

    /// [`eval`](Self::eval) over arrays: `new[i]`, `force[i]`, `tangent[i]`, `broke[i]` (1 when
    /// bond `i` broke in this call) from `old[i]`, `u[i]`, bit for bit the same as one call per
    /// bond. All slices must have the length of `old`; `dt` must be finite and > 0, every `u[i]`
    /// finite and every `old[i]` a record the law can produce. Everything is checked before
    /// anything is written, so the outputs are untouched on error. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn eval_batch(
        &self,
        old: &[BondState],
        u: &[f64],
        dt: f64,
        new: &mut [BondState],
        force: &mut [f64],
        tangent: Option<&mut [f64]>,
        broke: &mut [u8],
    ) -> Result<()> {
        let out = BatchOut {
            new,
            force,
            tangent,
            broke: Some(broke),
        };
        self.eval_batch_impl(old, u, dt, out)
    }

    /// [`eval_batch`](Self::eval_batch) on its outputs gathered. (The C layer, whose `new_state`
    /// may alias `old`, runs its own element-by-element loop over the same checks and `eval`.)
    pub(crate) fn eval_batch_impl(
        &self,
        old: &[BondState],
        u: &[f64],
        dt: f64,
        out: BatchOut<'_>,
    ) -> Result<()> {
        let BatchOut {
            new,
            force,
            mut tangent,
            mut broke,
        } = out;
        let n = old.len();
        let len_ok = |name: &str, len: usize| -> Result<()> {
            if len == n {
                Ok(())
            } else {
                Err(Error::invalid(format!(
                    "eval_batch: `{name}` has {len} elements but `old` has {n}"
                )))
            }
        };
        len_ok("u", u.len())?;
        len_ok("new", new.len())?;
        len_ok("force", force.len())?;
        if let Some(t) = tangent.as_deref() {
            len_ok("tangent", t.len())?;
        }
        if let Some(b) = broke.as_deref() {
            len_ok("broke", b.len())?;
        }
        check_normal_positive("dt", dt)?;
        for (i, (s, &ui)) in old.iter().zip(u).enumerate() {
            if !ui.is_finite() {
                return Err(Error::invalid(format!("u[{i}] must be finite, got {ui}")));
            }
            check_state(s, "old")
                .and_then(|()| self.check_eval(s, ui, dt))
                .map_err(|e| Error::invalid(format!("bond {i}: {}", e.message)))?;
        }
        for i in 0..n {
            let e = self.eval(&old[i], u[i], dt);
            new[i] = e.state;
            force[i] = e.force;
            if let Some(t) = tangent.as_deref_mut() {
                t[i] = e.tangent;
            }
            if let Some(b) = broke.as_deref_mut() {
                b[i] = e.broke_now as u8;
            }
        }
        Ok(())
    }
}
