//! In-plane elasticity of a thin lattice plate, and springs matched to it.
//!
//! Eq. 2 gives k_n and k_s that reproduce E and nu in the bulk of the SC-18 lattice. A plate a
//! few layers thick is mostly surface, where particles lack their out-of-plane bonds, so its
//! in-plane moduli are not PMMA's: with the paper's model-wide alpha a PMMA plate of two layers
//! is stiffer in plane, above all in shear, so its shear-wave and Rayleigh speeds exceed
//! PMMA's (the values: docs/validation.md). A crack whose speed is bounded by the Rayleigh
//! speed sees the lattice's, not the continuum's.
//!
//! [`PlateModuli::measure`](crate::plate::PlateModuli::measure) measures the moduli of an
//! infinite plate of given springs and
//! [`PlateModuli::rayleigh_speed`](crate::plate::PlateModuli::rayleigh_speed) the speed of its
//! surface waves along x (a crack face); [`matched_springs`](crate::plate::matched_springs)
//! finds the k_n and k_s that give the plate E and nu, as Eq. 2 does for the bulk.

use crate::boundary::Prescribed;
use crate::error::{Error, Result};
use crate::lattice::Lattice;
use crate::material::{AlphaConvention, Material};
use crate::model::Model;

/// Plane-stress in-plane moduli of a plate (Pa; stress per unit of the modelled thickness
/// layers x d), axes x and y of the lattice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateModuli {
    pub c11: f64,
    pub c22: f64,
    pub c12: f64,
    pub c66: f64,
}

/// Block size for the measurement, and the central cells whose bonds are counted.
const BLOCK: usize = 24;
const INNER: (usize, usize) = (8, 16);

impl PlateModuli {
    /// An isotropic continuum in plane stress.
    pub fn isotropic(e: f64, nu: f64) -> Self {
        let c11 = e / (1.0 - nu * nu);
        PlateModuli {
            c11,
            c22: c11,
            c12: nu * c11,
            c66: e / (2.0 * (1.0 + nu)),
        }
    }

    /// The moduli of an infinite plate of `layers` layers at spacing d with springs (k_n, k_s)
    /// (N/m). Every particle of a 24 x 24 x layers block is moved affinely in x and y (exact for
    /// a lattice of one particle per cell: under in-plane strain the layers stay mirror images
    /// through the mid-plane), z is relaxed by a static solve (held at one layer, as the PMMA
    /// scene holds it), and the stored energy of the bonds whose midpoints lie in the central
    /// 8 x 8 cells gives the energy density, so the block's own edges do not count.
    pub fn measure(layers: usize, spacing: f64, kn: f64, ks: f64) -> Result<Self> {
        if layers == 0 {
            return Err(Error::invalid("layers must be >= 1"));
        }
        let e = 1e-4;
        let density = |s: [f64; 3]| -> Result<f64> {
            let lat = Lattice::new_box(BLOCK, BLOCK, layers, spacing)?;
            // The material only sets the mass; the springs are overridden.
            let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Bulk)?;
            m.set_stiffness(kn, ks)?;
            let x = m.positions().to_vec();
            for (p, xp) in x.iter().enumerate() {
                let ux = s[0] * xp[0] + 0.5 * s[2] * xp[1];
                let uy = s[1] * xp[1] + 0.5 * s[2] * xp[0];
                m.prescribe(p, 0, Prescribed::Value(ux))?;
                m.prescribe(p, 1, Prescribed::Value(uy))?;
                if layers == 1 {
                    m.prescribe(p, 2, Prescribed::Value(0.0))?;
                }
            }
            if layers > 1 && (s[0] != 0.0 || s[1] != 0.0) {
                m.static_solve(1e-12, 20_000)?;
            }
            let energies = m.bond_energies();
            let lat = m.lattice();
            let lo = INNER.0 as f64 * spacing - 1e-3 * spacing;
            let hi = INNER.1 as f64 * spacing - 1e-3 * spacing;
            let mut sum = 0.0;
            for (b, eb) in energies.iter().enumerate() {
                let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
                let mx = 0.5 * (x[i][0] + x[j][0]);
                let my = 0.5 * (x[i][1] + x[j][1]);
                if mx >= lo && mx < hi && my >= lo && my < hi {
                    sum += eb[0];
                }
            }
            Ok(sum / ((hi - lo) * (hi - lo) * layers as f64 * spacing))
        };
        let w = |s: [f64; 3]| -> Result<f64> { Ok(2.0 * density(s)? / (e * e)) };
        let c11 = w([e, 0.0, 0.0])?;
        let c22 = w([0.0, e, 0.0])?;
        let c12 = 0.5 * (w([e, e, 0.0])? - c11 - c22);
        let c66 = w([0.0, 0.0, e])?;
        Ok(PlateModuli { c11, c22, c12, c66 })
    }

    /// Young's modulus for uniaxial stress along y (the PMMA plate's load).
    pub fn youngs_y(&self) -> f64 {
        self.c22 - self.c12 * self.c12 / self.c11
    }

    /// Poisson's ratio -eps_x / eps_y under uniaxial stress along y.
    pub fn poisson_yx(&self) -> f64 {
        self.c12 / self.c11
    }

    /// Shear-wave speed sqrt(C66 / rho) (m/s).
    pub fn s_wave_speed(&self, rho: f64) -> f64 {
        (self.c66 / rho).sqrt()
    }

    /// Speed of a Rayleigh wave along x on a free face normal to y (m/s): the root in
    /// 0 < rho v^2 < C66 of the traction determinant of the two decaying partial waves of an
    /// orthotropic medium. None when the moduli admit no root there.
    pub fn rayleigh_speed(&self, rho: f64) -> Option<f64> {
        let (c11, c22, c12, c66) = (self.c11, self.c22, self.c12, self.c66);
        if !(c66 > 0.0 && c22 > 0.0 && c11 > 0.0 && rho > 0.0) {
            return None;
        }
        let det = |x: f64| -> f64 {
            // Partial waves exp(ik(x + p y)): c66 c22 q^2 + b q + (c11 - X)(c66 - X) = 0, q = p^2.
            let a = c66 * c22;
            let b = (c11 - x) * c22 + c66 * (c66 - x) - (c12 + c66).powi(2);
            let c = (c11 - x) * (c66 - x);
            let root = csqrt(Cx(b * b - 4.0 * a * c, 0.0));
            let mut cols = [(Cx(0.0, 0.0), Cx(0.0, 0.0)); 2];
            for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
                let q = Cx((-b + sign * root.0) / (2.0 * a), sign * root.1 / (2.0 * a));
                let mut p = csqrt(q);
                if p.1 < 0.0 {
                    p = Cx(-p.0, -p.1);
                }
                // Polarisation from the first row of the Christoffel matrix.
                let u1 = p.scale(c12 + c66);
                let u2 = Cx(x - c11, 0.0).add(p.mul(p).scale(-c66));
                // Tractions on the y face: sigma_xy / (i k c66) and sigma_yy / (i k).
                cols[k] = (p.mul(u1).add(u2), u1.scale(c12).add(p.mul(u2).scale(c22)));
            }
            let d = cols[0]
                .0
                .mul(cols[1].1)
                .add(cols[1].0.mul(cols[0].1).scale(-1.0));
            // Real or imaginary up to a common phase: the larger part carries the sign.
            if d.0.abs() > d.1.abs() {
                d.0
            } else {
                d.1
            }
        };
        // Scan up from just above 0 for the sign change, then bisect.
        let n = 4000;
        let at = |k: usize| c66 * (k as f64 + 1e-6) / n as f64;
        let mut prev = det(at(0));
        for k in 1..n {
            let v = det(at(k));
            if v.signum() != prev.signum() {
                let (mut a, mut b) = (at(k - 1), at(k));
                let fa = det(a).signum();
                for _ in 0..100 {
                    let mid = 0.5 * (a + b);
                    if det(mid).signum() == fa {
                        a = mid;
                    } else {
                        b = mid;
                    }
                }
                return Some((0.5 * (a + b) / rho).sqrt());
            }
            prev = v;
        }
        None
    }
}

#[derive(Clone, Copy)]
struct Cx(f64, f64);
impl Cx {
    fn add(self, o: Cx) -> Cx {
        Cx(self.0 + o.0, self.1 + o.1)
    }
    fn mul(self, o: Cx) -> Cx {
        Cx(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn scale(self, s: f64) -> Cx {
        Cx(self.0 * s, self.1 * s)
    }
}
fn csqrt(a: Cx) -> Cx {
    let r = a.0.hypot(a.1).sqrt();
    let t = 0.5 * a.1.atan2(a.0);
    Cx(r * t.cos(), r * t.sin())
}

/// Springs (k_n, k_s) (N/m) that give a plate of `layers` layers at spacing d the material's
/// E and nu in plane stress, loaded along y (E_y and nu_yx): Eq. 2's two conditions, taken on
/// the plate instead of the bulk. The moduli are homogeneous of degree one in (k_n, k_s) and
/// nu_yx falls as k_s / k_n rises, so the ratio is found by bisection on nu_yx and k_n then
/// scales E_y to E. What is left is the plate's anisotropy: its C66 is not (C11 - C12) / 2,
/// though nearer G than with Eq. 2's springs (the values: docs/validation.md).
/// Err when no ratio in (-0.5, 1) matches.
pub fn matched_springs(mat: &Material, layers: usize, spacing: f64) -> Result<(f64, f64)> {
    mat.validate()?;
    let (e, nu) = (mat.youngs_modulus, mat.poisson_ratio);
    // Eq. 2 with the bulk alpha 15 / d: a starting scale only.
    let kn0 = e * spacing / (5.0 * (1.0 - 2.0 * nu));
    let poisson = |r: f64| -> Result<f64> {
        Ok(PlateModuli::measure(layers, spacing, kn0, r * kn0)?.poisson_yx())
    };
    let (mut lo, mut hi) = (-0.5, 1.0);
    let (flo, fhi) = (poisson(lo)?, poisson(hi)?);
    // Written so that a NaN also fails.
    let brackets = ((flo - nu) * (fhi - nu)).partial_cmp(&0.0) == Some(std::cmp::Ordering::Less);
    if !brackets {
        return Err(Error::invalid(format!(
            "no k_s / k_n in (-0.5, 1) gives a {layers}-layer plate nu = {nu} (from {flo:.3} \
             to {fhi:.3})"
        )));
    }
    while hi - lo > 1e-9 {
        let mid = 0.5 * (lo + hi);
        if (poisson(mid)? - nu) * (flo - nu) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let r = 0.5 * (lo + hi);
    let c = PlateModuli::measure(layers, spacing, kn0, r * kn0)?;
    let kn = kn0 * e / c.youngs_y();
    Ok((kn, r * kn))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The determinant solver against the closed-form secular equation of an orthotropic
    /// half-space (wave along x1, free face normal to x2; Chadwick 1976):
    /// c22 c66 (c11 - X) X^2 = (c66 - X)(c11 c22 - c12^2 - c22 X)^2, X = rho v^2. Its sign must
    /// change across the returned speed, for moduli with C11 != C22 and C66 != (C11 - C12) / 2,
    /// so swapped axes or a wrong polarisation fail.
    #[test]
    fn rayleigh_speed_solves_the_orthotropic_secular_equation() {
        let rho = 1180.0;
        let secular = |c: &PlateModuli, v: f64| {
            let x = rho * v * v;
            c.c22 * c.c66 * (c.c11 - x) * x * x
                - (c.c66 - x) * (c.c11 * c.c22 - c.c12 * c.c12 - c.c22 * x).powi(2)
        };
        for c in [
            PlateModuli::isotropic(3.09e9, 0.35),
            PlateModuli {
                c11: 5.054e9,
                c22: 5.054e9,
                c12: 2.805e9,
                c66: 2.084e9,
            },
            PlateModuli {
                c11: 4.0e9,
                c22: 6.0e9,
                c12: 1.5e9,
                c66: 1.2e9,
            },
            PlateModuli {
                c11: 6.0e9,
                c22: 4.0e9,
                c12: 2.5e9,
                c66: 0.9e9,
            },
        ] {
            let v = c.rayleigh_speed(rho).unwrap();
            assert!(v < c.s_wave_speed(rho), "{c:?}: {v}");
            let (a, b) = (secular(&c, v * (1.0 - 1e-4)), secular(&c, v * (1.0 + 1e-4)));
            assert!(a * b < 0.0, "{c:?}: v = {v}, secular {a} / {b}");
        }
    }

    #[test]
    fn continuum_rayleigh_speed() {
        // PMMA in plane stress: the continuum Rayleigh speed, 906 m/s (docs/validation.md).
        let c = PlateModuli::isotropic(3.09e9, 0.35);
        let v = c.rayleigh_speed(1180.0).unwrap();
        assert!((v - 906.0).abs() < 1.5, "{v}");
    }
}
