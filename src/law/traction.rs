//! The law as a traction-separation law for cohesive elements: a normal opening `dn` and two
//! tangential openings `dt1`, `dt2` in, the traction vector and its 3x3 tangent out.
//!
//! - **Opening** (`dn >= 0`): the law variable is the effective opening
//!   `lambda = sqrt(dn^2 + dt1^2 + dt2^2)`, the lattice's `norm` reading
//!   (`LawVariable::Norm`: `sqrt(u_n^2 + |u_s|^2)` in tension), and the traction is central,
//!   `T = (f(lambda) / lambda) (dn, dt1, dt2)`, with `f` the scalar law. The shear penalty is
//!   the normal one (the lattice's separate `k_s` has no counterpart), so the work to separate
//!   is the same in every mode: the integral of `f` to `u*-hat`, `G_f` for a law built with
//!   `k_n = E / l*` (traction per opening) by Eqs. 12-14. `dn = 0` counts as opening, so pure
//!   mode II separates.
//! - **Compression** (`dn < 0`): the scalar law is evaluated at `u = dn` (its contact branch:
//!   no damage, the history kept), `T_n = k_n dn`, and the tangential traction is carried by
//!   the damaged secant of the history, `T_t = d k_n dt` with `d = (f_max / u_max) / k_n`
//!   (1 undamaged, 0 broken): shear while pressed neither damages nor heals. As in the
//!   lattice's `norm` reading, the tangential traction jumps from `d k_n dt` to
//!   `(f(|dt|) / |dt|) dt` as `dn` crosses 0 while sheared.

use super::{BondState, CohesiveLaw, PointEval, TangentKind};
use crate::error::{check_finite, Error, Result};

/// Outcome of [`CohesiveLaw::eval_traction`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TractionEval {
    /// Traction (force per area if `k_n` is per area; N for a bond law): normal, tangential 1,
    /// tangential 2.
    pub traction: [f64; 3],
    /// `tangent[i][j]` = the stiffness of the kind asked for, `d T_i / d delta_j` for the
    /// consistent one.
    pub tangent: [[f64; 3]; 3],
    /// The law variable: `lambda` when opening, `dn` in compression (m).
    pub opening: f64,
    /// The scalar evaluation at `opening` (force, history, phase, warnings).
    pub point: PointEval,
}

impl CohesiveLaw {
    /// Evaluate the traction at the openings `delta = (dn, dt1, dt2)` (m) after the step `dt`
    /// (s) from `old` (see the module's rules). The history and the warnings are those of
    /// [`eval_point`](Self::eval_point) at the law variable, which refuses what it refuses;
    /// openings that are not finite, whose `k_n delta_i` or whose effective opening overflows
    /// are refused too.
    ///
    /// Tangents: elastic `k_n I`; secant `(f / lambda) I` (compression: `diag(k_n, d k_n,
    /// d k_n)`); consistent `(f / lambda) I + (f' - f / lambda) n n^T` with `n = delta /
    /// lambda` and `f'` the scalar consistent tangent (compression: as the secant, which is
    /// then exact). At `lambda = 0` the secant and consistent tangents are the scalar law's
    /// stiffness of that kind times `I`.
    pub fn eval_traction(
        &self,
        old: &BondState,
        delta: [f64; 3],
        dt: f64,
        kind: TangentKind,
        max_rate_jump: f64,
    ) -> Result<TractionEval> {
        let kn = self.params.kn;
        for (name, v) in ["dn", "dt1", "dt2"].iter().zip(delta) {
            check_finite(name, v)?;
            if !(kn * v).is_finite() {
                return Err(Error::invalid(format!(
                    "{name} = {v:e} m: the traction k_n {name} = {} would overflow",
                    kn * v
                )));
            }
        }
        let [dn, t1, t2] = delta;
        let diag = |a: f64, b: f64| [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, b]];
        if dn < 0.0 {
            let p = self.eval_point(old, dn, dt, kind, max_rate_jump)?;
            let d = if old.broken != 0 {
                0.0
            } else if old.u_max > 0.0 {
                (old.f_max / old.u_max) / kn
            } else {
                1.0
            };
            let tangent = match kind {
                TangentKind::Elastic => diag(kn, kn),
                TangentKind::Secant | TangentKind::Consistent => diag(kn, d * kn),
            };
            return Ok(TractionEval {
                traction: [p.eval.force, d * kn * t1, d * kn * t2],
                tangent,
                opening: dn,
                point: p,
            });
        }
        // Scaled so that no square overflows before the root does.
        let m = dn.abs().max(t1.abs()).max(t2.abs());
        let lambda = if m > 0.0 {
            let (a, b, c) = (dn / m, t1 / m, t2 / m);
            m * (a * a + b * b + c * c).sqrt()
        } else {
            0.0
        };
        if !lambda.is_finite() {
            return Err(Error::invalid(format!(
                "the effective opening sqrt(dn^2 + dt1^2 + dt2^2) of ({dn:e}, {t1:e}, {t2:e}) m \
                 overflows"
            )));
        }
        let p = self.eval_point(old, lambda, dt, kind, max_rate_jump)?;
        let f = p.eval.force;
        if !(lambda > 0.0) {
            let k = match kind {
                TangentKind::Elastic => kn,
                _ => p.tangent,
            };
            return Ok(TractionEval {
                traction: [0.0; 3],
                tangent: diag(k, k),
                opening: 0.0,
                point: p,
            });
        }
        let s = f / lambda;
        let n = [dn / lambda, t1 / lambda, t2 / lambda];
        let tangent = match kind {
            TangentKind::Elastic => diag(kn, kn),
            TangentKind::Secant => diag(s, s),
            TangentKind::Consistent => {
                let c = p.eval.tangent - s;
                let mut k = diag(s, s);
                for (i, row) in k.iter_mut().enumerate() {
                    for (j, kij) in row.iter_mut().enumerate() {
                        *kij += c * n[i] * n[j];
                    }
                }
                k
            }
        };
        Ok(TractionEval {
            traction: [s * dn, s * t1, s * t2],
            tangent,
            opening: lambda,
            point: p,
        })
    }
}
