//! The plate of a PMMA run, built and loaded, its static stage not yet run.

use super::{PmmaConfig, Precrack, Springs};
use crate::boundary::Prescribed;
use crate::error::{check_positive, Error, Result};
use crate::fracture::Breakable;
use crate::lattice::Lattice;
use crate::law::{LawKind, MaterialLawInputs};
use crate::model::Model;
use crate::plate;

/// The pre-crack: bonds crossing the centre plane from the left edge to crack_length.
pub(super) fn crack_rectangle(cfg: &PmmaConfig) -> ([f64; 3], [f64; 3]) {
    (
        [-1.0, 0.0, -1.0],
        [cfg.crack_length - 0.25 * cfg.spacing, 0.0, 1.0],
    )
}

/// Build the plate (static stage not run): the lattice, material, pre-crack, loads and law.
pub fn build(cfg: &PmmaConfig) -> Result<(Model, f64)> {
    check_positive("spacing", cfg.spacing)?;
    check_positive("Delta", cfg.delta)?;
    if cfg.layers == 0 {
        return Err(Error::invalid("layers must be >= 1"));
    }
    if let Some(p) = &cfg.perturbation {
        p.check(cfg.spacing)?;
    }
    let d = cfg.spacing;
    let nx = (cfg.length / d).round() as usize;
    let ny = (cfg.height / d).round() as usize;
    if nx < 8 || ny < 4 {
        return Err(Error::invalid(format!(
            "spacing {d} m is too coarse for the plate"
        )));
    }
    let lat = Lattice::new_box(nx, ny, cfg.layers, d)?;
    let mut m = Model::new(lat, cfg.material, cfg.alpha)?;
    if cfg.springs == Springs::Plate {
        let (kn, ks) = plate::matched_springs(&cfg.material, cfg.layers, d)?;
        m.set_stiffness(kn, ks)?;
    }
    m.set_threads(cfg.threads)?;
    m.set_law_variable(cfg.law_variable);
    m.set_damaged_shear(cfg.damaged_shear);
    m.set_energy_payback(cfg.energy_payback);
    m.set_fit_weight(cfg.fit_weight);
    m.set_fit_update(cfg.fit_update)?;
    let y_mid = 0.5 * (ny - 1) as f64 * d;
    if cfg.precrack == Precrack::Static {
        let (a, b) = crack_rectangle(cfg);
        m.cut_rectangle(1, y_mid, a, b)?;
    }
    if cfg.all_breakable() {
        m.set_breakable(Breakable::All)?;
    } else {
        m.set_breakable(Breakable::CrossingPlane {
            axis: 1,
            value: y_mid,
        })?;
    }
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Value(-cfg.delta))?;
    }
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Value(cfg.delta))?;
    }
    if cfg.layers == 1 {
        for p in 0..m.num_particles() {
            m.prescribe(p, 2, Prescribed::Value(0.0))?;
        }
    }
    // Initial guess for the static solve: the uncracked plate's uniform strain (plane stress).
    let eyy = cfg.delta / y_mid;
    let nu = cfg.material.poisson_ratio;
    let (xc, zc) = (0.5 * (nx - 1) as f64 * d, 0.5 * (cfg.layers - 1) as f64 * d);
    let guess: Vec<[f64; 3]> = m
        .positions()
        .iter()
        .map(|x| {
            let uz = if cfg.layers > 1 {
                -nu * eyy * (x[2] - zc)
            } else {
                0.0
            };
            [-nu * eyy * (x[0] - xc), eyy * (x[1] - y_mid), uz]
        })
        .collect();
    m.set_displacements(&guess)?;
    let mut rate = if cfg.law == LawKind::RdP {
        cfg.rate_rdp
    } else {
        cfg.rate_rdf
    };
    rate.window = cfg.rate_window_seconds();
    let inputs = MaterialLawInputs {
        e: cfg.material.youngs_modulus,
        sigma_max: cfg.sigma_max,
        gf: cfg.gf,
        l_star: d,
        delta2: cfg.delta2,
        delta1: None,
    };
    let law = m.law_from_material(cfg.law, &inputs, rate)?;
    m.set_law(law)?;
    Ok((m, y_mid))
}

/// The affine field of the load: u_y = `delta` (2 (y - y_lo) / (y_hi - y_lo) - 1), u_x = u_z =
/// 0, set as the displacements of `m` (the plate stretched uniformly to its prescribed rows'
/// Delta, the static preload's answer without a crack). Benchmarks and measurements use it in
/// place of the static solve: the step costs the same from it.
pub fn set_affine_preload(m: &mut Model, delta: f64) -> Result<()> {
    let (lo, hi) = m.lattice().bounds();
    let u: Vec<[f64; 3]> = m
        .positions()
        .iter()
        .map(|x| {
            [
                0.0,
                delta * (2.0 * (x[1] - lo[1]) / (hi[1] - lo[1]) - 1.0),
                0.0,
            ]
        })
        .collect();
    m.set_displacements(&u)
}

#[cfg(test)]
mod tests {
    use super::build;
    use crate::law::LawKind;
    use crate::pmma::{PmmaConfig, RateWindow};

    #[test]
    fn the_rate_window_reaches_the_law() {
        let mut cfg = PmmaConfig::paper(LawKind::RdF, 1e-4);
        (cfg.length, cfg.height, cfg.crack_length, cfg.layers) = (2e-3, 1e-3, 0.5e-3, 1);
        let window = |cfg: &PmmaConfig| {
            let (m, _) = build(cfg).unwrap();
            m.law().unwrap().params().rate.window
        };
        // The default: d / c_S = 0.1 mm / 985 m/s.
        let c_s = cfg.material.s_wave_speed();
        assert!((c_s - 985.0).abs() < 1.0, "{c_s}");
        assert_eq!(window(&cfg), 1e-4 / c_s);
        assert_eq!(cfg.rate_window_seconds(), 1e-4 / c_s);
        cfg.rate_window = RateWindow::Instantaneous;
        assert_eq!(window(&cfg), 0.0);
        cfg.rate_window = RateWindow::Seconds(3e-7);
        assert_eq!(window(&cfg), 3e-7);
        cfg.law = LawKind::RdP;
        assert_eq!(window(&cfg), 3e-7);
    }
}
