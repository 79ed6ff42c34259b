//! Elastic material and the DLSM micro-parameters of Eq. 2.

use crate::error::{check_finite, check_positive, Error, Result};
use crate::lattice::Lattice;

/// Isotropic elastic material (SI: Pa, -, kg/m^3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub density: f64,
}

impl Material {
    /// PMMA as in the paper (Sect. 4.1): E = 3090 MPa, nu = 0.35, rho = 1180 kg/m^3.
    pub fn pmma() -> Self {
        Material {
            youngs_modulus: 3.09e9,
            poisson_ratio: 0.35,
            density: 1180.0,
        }
    }

    pub fn validate(&self) -> Result<()> {
        check_positive("Young's modulus E", self.youngs_modulus)?;
        check_positive("density rho", self.density)?;
        check_finite("Poisson ratio nu", self.poisson_ratio)?;
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(Error::invalid(format!(
                "Poisson ratio must lie in (-1, 0.5), got {}",
                self.poisson_ratio
            )));
        }
        Ok(())
    }

    /// 3-D P-wave speed sqrt(E (1-nu) / (rho (1+nu)(1-2nu))) (m/s).
    pub fn p_wave_speed(&self) -> f64 {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        (e * (1.0 - nu) / (self.density * (1.0 + nu) * (1.0 - 2.0 * nu))).sqrt()
    }

    /// S-wave speed sqrt(E / (2 rho (1+nu))) (m/s).
    pub fn s_wave_speed(&self) -> f64 {
        (self.youngs_modulus / (2.0 * self.density * (1.0 + self.poisson_ratio))).sqrt()
    }
}

/// How alpha^3D = sum(l^2)/V (Eq. 3) is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlphaConvention {
    /// Over the model's own bonds with V = N d^3, surfaces included: the paper's convention
    /// (alpha = 140.19 /mm for the 320 x 160 x 10 block). Surface particles lack bonds, so
    /// this stiffens a thin model a little relative to E.
    Model,
    /// The bulk value of the SC-18 lattice, 15 / d: the interior reproduces E and nu exactly.
    Bulk,
}

/// Micro-parameters derived from a material on a lattice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MicroParams {
    /// alpha^3D (1/m).
    pub alpha: f64,
    /// Normal spring stiffness (N/m).
    pub kn: f64,
    /// Shear spring stiffness (N/m); negative for nu > 0.25.
    pub ks: f64,
    /// Particle mass rho d^3 (kg).
    pub mass: f64,
}

impl MicroParams {
    /// Eq. 2: k_n = 3E / (alpha (1 - 2 nu)), k_s = 3 (1 - 4 nu) E / (alpha (1 + nu)(1 - 2 nu)).
    pub fn compute(mat: &Material, lattice: &Lattice, conv: AlphaConvention) -> Result<Self> {
        mat.validate()?;
        let d = lattice.spacing;
        let alpha = match conv {
            AlphaConvention::Model => {
                lattice.sum_len_sq() / (lattice.num_particles() as f64 * d * d * d)
            }
            AlphaConvention::Bulk => 15.0 / d,
        };
        if alpha.is_nan() || alpha <= 0.0 {
            return Err(Error::invalid("lattice has no bonds: alpha = 0"));
        }
        let (e, nu) = (mat.youngs_modulus, mat.poisson_ratio);
        let kn = 3.0 * e / (alpha * (1.0 - 2.0 * nu));
        let ks = 3.0 * (1.0 - 4.0 * nu) * e / (alpha * (1.0 + nu) * (1.0 - 2.0 * nu));
        Ok(MicroParams {
            alpha,
            kn,
            ks,
            mass: mat.density * d * d * d,
        })
    }
}
