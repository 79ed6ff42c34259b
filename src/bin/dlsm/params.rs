//! `dlsm params`: the micro-parameters of a box lattice and its cohesive law, as `name = value`
//! lines (SI), with the modelled plate's in-plane moduli and Rayleigh speed.

use crate::opts::{Opts, R, SPRINGS};
use dlsm::pmma::{defaults, Springs, PAPER_DELTA2, PAPER_GF, PAPER_LAYERS, PAPER_SIGMA_MAX};
use dlsm::{
    integrator, AlphaConvention, CohesiveLaw, Lattice, LawKind, Material, MaterialLawInputs,
    MicroParams, RateParams,
};

pub const USAGE: &str = "usage: dlsm params [options]

Micro-parameters of a box lattice and its cohesive law, as `name = value` lines (SI), with the
in-plane moduli and Rayleigh speed of the modelled plate (plate_* lines).

options:
  --nx N --ny N --nz N       lattice size (default 320 160 10: the paper's PMMA plate)
  --spacing-mm D             particle spacing in mm (default 0.1)
  --E PA --nu X --rho KG_M3  material (default PMMA: 3.09e9, 0.35, 1180)
  --alpha model|bulk         alpha of Eq. 3 over the model (paper) or the bulk 15/d
  --springs eq2|plate        Eq. 2 (default) or springs matched to an nz-layer plate
  --sigma-max PA --gf N_PER_M --delta2 X   law inputs (default 75e6, 300, 0.536)
";

const ALPHAS: &[(&str, AlphaConvention)] = &[
    ("model", AlphaConvention::Model),
    ("bulk", AlphaConvention::Bulk),
];

pub fn main(args: &[String]) -> R<()> {
    let o = Opts::parse(
        args,
        &[
            "nx",
            "ny",
            "nz",
            "spacing-mm",
            "E",
            "nu",
            "rho",
            "alpha",
            "sigma-max",
            "gf",
            "delta2",
            "springs",
        ],
    )?;
    // The paper's plate: 32 x 16 mm at 0.1 mm, ten layers.
    let (nx, ny, nz) = (
        o.usize("nx", 320)?,
        o.usize("ny", 160)?,
        o.usize("nz", PAPER_LAYERS)?,
    );
    let d = o.f64("spacing-mm", defaults::SPACING_MM)? * 1e-3;
    let pmma = Material::pmma();
    let mat = Material {
        youngs_modulus: o.f64("E", pmma.youngs_modulus)?,
        poisson_ratio: o.f64("nu", pmma.poisson_ratio)?,
        density: o.f64("rho", pmma.density)?,
    };
    let conv = o.choice("alpha", ALPHAS, AlphaConvention::Model)?;
    let lat = Lattice::new_box(nx, ny, nz, d).map_err(|e| e.to_string())?;
    let mut micro = MicroParams::compute(&mat, &lat, conv).map_err(|e| e.to_string())?;
    if o.choice("springs", SPRINGS, defaults::SPRINGS)? == Springs::Plate {
        let (kn, ks) = dlsm::plate::matched_springs(&mat, nz, d).map_err(|e| e.to_string())?;
        micro.kn = kn;
        micro.ks = ks;
    }
    let dt_crit = integrator::critical_dt(&lat, micro.kn, micro.ks, micro.mass);
    println!("particles = {}", lat.num_particles());
    println!("bonds = {}", lat.num_bonds());
    println!("spacing_m = {:e}", d);
    println!("alpha_per_m = {:.6e}", micro.alpha);
    println!("kn_N_per_m = {:.6e}", micro.kn);
    println!("ks_N_per_m = {:.6e}", micro.ks);
    println!("mass_kg = {:.6e}", micro.mass);
    println!("dt_crit_s = {:.6e}", dt_crit);
    println!("c_p_m_s = {:.2}", mat.p_wave_speed());
    println!("c_s_m_s = {:.2}", mat.s_wave_speed());
    // The modelled plate (nz layers, infinite in x and y) against the material in plane stress.
    let iso = dlsm::plate::PlateModuli::isotropic(mat.youngs_modulus, mat.poisson_ratio);
    println!(
        "c_rayleigh_plane_stress_m_s = {:.2}",
        iso.rayleigh_speed(mat.density).unwrap_or(f64::NAN)
    );
    let pm =
        dlsm::plate::PlateModuli::measure(nz, d, micro.kn, micro.ks).map_err(|e| e.to_string())?;
    println!("plate_c11_Pa = {:.6e}", pm.c11);
    println!("plate_c22_Pa = {:.6e}", pm.c22);
    println!("plate_c12_Pa = {:.6e}", pm.c12);
    println!("plate_c66_Pa = {:.6e}", pm.c66);
    println!("plate_youngs_y_Pa = {:.6e}", pm.youngs_y());
    println!("plate_poisson = {:.6}", pm.poisson_yx());
    println!("plate_c_s_m_s = {:.2}", pm.s_wave_speed(mat.density));
    println!(
        "plate_c_rayleigh_m_s = {:.2}",
        pm.rayleigh_speed(mat.density).unwrap_or(f64::NAN)
    );
    let inputs = MaterialLawInputs {
        e: mat.youngs_modulus,
        sigma_max: o.f64("sigma-max", PAPER_SIGMA_MAX)?,
        gf: o.f64("gf", PAPER_GF)?,
        l_star: d,
        delta2: o.f64("delta2", PAPER_DELTA2)?,
        delta1: None,
    };
    let law = CohesiveLaw::from_material(LawKind::Ri, micro.kn, &inputs, RateParams::paper_rdf())
        .map_err(|e| e.to_string())?;
    let p = law.params();
    println!("u_ult_m = {:.6e}", p.u_ult);
    println!("delta1 = {:.6}", p.delta1);
    println!("delta2 = {:.6}", p.delta2);
    println!("kred_over_kn = {:.6}", p.kred / p.kn);
    println!("alpha_eq13 = {:.6}", law.alpha_eq13());
    println!("gf_N_per_m = {:.6}", law.gf_eq12(inputs.e, inputs.l_star));
    println!("peak_force_N = {:.6e}", law.peak_force(0.0));
    // The default time constant of the bonds' rate filter in `dlsm pmma` (--rate-window shear).
    println!("rate_window_s = {:.6e}", d / mat.s_wave_speed());
    Ok(())
}
