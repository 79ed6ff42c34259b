//! The paper's numbers for the PMMA strip test: the fit of the measured crack speeds (Eq. 1),
//! the stored energy of a load (Eq. 17), the six loads, the plate and the cohesive law's
//! material inputs, and the rule that keeps delta_2 feasible at other spacings.

use super::PmmaConfig;
use crate::error::{Error, Result};

/// The plate's length, height and edge-crack length (m): 32 x 16 mm with a 4 mm crack.
pub const PAPER_LENGTH: f64 = 32e-3;
pub const PAPER_HEIGHT: f64 = 16e-3;
pub const PAPER_CRACK_LENGTH: f64 = 4e-3;
/// The paper's particle spacing (m), layer count and fixed time step (s).
pub const PAPER_SPACING: f64 = 1e-4;
pub const PAPER_LAYERS: usize = 10;
pub const PAPER_DT: f64 = 1e-8;
/// The cohesive law's material inputs: tensile strength sigma_max (Pa), fracture energy G_f
/// (N/m) and delta_2, the end of phase II as a fraction of the ultimate elongation.
pub const PAPER_SIGMA_MAX: f64 = 75e6;
pub const PAPER_GF: f64 = 300.0;
pub const PAPER_DELTA2: f64 = 0.536;
/// The tip window of the speed fit on the paper's plate, from the left edge (m).
pub const PAPER_WINDOW: (f64, f64) = (8e-3, 28e-3);
/// Longest simulated time of a run (s).
pub const PAPER_MAX_TIME: f64 = 250e-6;

/// Eq. 1 fit to the experiments: v = v_L (1 - G_0 / W), v_L = 675 m/s, G_0 = 1000 N/m (0 below G_0).
pub fn eq1_speed(w: f64) -> f64 {
    (675.0 * (1.0 - 1000.0 / w)).max(0.0)
}

/// Eq. 17: stored energy per unit crack area W = 2 E Delta^2 / h (N/m).
pub fn eq17_energy(e: f64, delta: f64, h: f64) -> f64 {
    2.0 * e * delta * delta / h
}

/// The six loads of the paper (m).
pub const PAPER_DELTAS: [f64; 6] = [0.06e-3, 0.08e-3, 0.10e-3, 0.12e-3, 0.14e-3, 0.16e-3];

/// delta_2 for a run at spacing `l_star` (m): the paper's `delta2` where Eqs. 12-14 have a
/// solution with it, else the midpoint between the smallest feasible value and 1.
///
/// With phase II flat (Eq. 14), Eqs. 12-14 give delta_1 = s (1 + delta_2) / (g + s), where
/// s = (sigma_max / E) l* is the elongation at the tensile strength and g = 2 G_f / sigma_max;
/// delta_1 < delta_2 needs delta_2 > s / g. At the paper's 0.1 mm s / g = 0.30 and 0.536
/// works; at 0.2 mm s / g = 0.61 and the rule gives 0.80; at 0.4 mm s / g = 1.21 > 1 and no
/// delta_2 < 1 exists (a bond stores more elastic energy at the strength than G_f allows): Err.
pub fn delta2_for_spacing(cfg: &PmmaConfig, l_star: f64) -> Result<f64> {
    let s = cfg.sigma_max / cfg.material.youngs_modulus * l_star;
    let g = 2.0 * cfg.gf / cfg.sigma_max;
    let lower = s / g;
    if cfg.delta2 > lower {
        Ok(cfg.delta2)
    } else if lower < 1.0 {
        Ok(0.5 * (lower + 1.0))
    } else {
        Err(Error::invalid(format!(
            "no delta_2 < 1 solves Eqs. 12-14 at l* = {} mm: s / g = {lower:.3} >= 1 (the bond's \
             elastic energy at sigma_max exceeds what G_f allows)",
            l_star * 1e3
        )))
    }
}
