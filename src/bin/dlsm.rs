//! The `dlsm` command line: `dlsm params` prints micro-parameters (more subcommands grow here).

use dlsm::*;
use std::collections::HashMap;
use std::process::ExitCode;

const USAGE: &str = "usage: dlsm <command> [options]

commands:
  params   micro-parameters of a box lattice and its cohesive law, as `name = value` lines (SI)
           --nx N --ny N --nz N       lattice size (default 320 160 10: the paper's PMMA plate)
           --spacing-mm D             particle spacing in mm (default 0.1)
           --E PA --nu X --rho KG_M3  material (default PMMA: 3.09e9, 0.35, 1180)
           --alpha model|bulk         alpha of Eq. 3 over the model (paper) or the bulk 15/d
           --sigma-max PA --gf N_PER_M --delta2 X   law inputs (default 75e6, 300, 0.536)
";

/// `--key value` options after the subcommand.
struct Opts(HashMap<String, String>);

impl Opts {
    fn parse(args: &[String], known: &[&str]) -> std::result::Result<Self, String> {
        let mut m = HashMap::new();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let key = a.strip_prefix("--").ok_or_else(|| format!("unexpected argument `{a}`"))?;
            if !known.contains(&key) {
                return Err(format!("unknown option `--{key}`"));
            }
            let v = it.next().ok_or_else(|| format!("option `--{key}` needs a value"))?;
            m.insert(key.to_string(), v.clone());
        }
        Ok(Opts(m))
    }
    fn f64(&self, key: &str, default: f64) -> std::result::Result<f64, String> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v.parse::<f64>().map_err(|_| format!("--{key}: `{v}` is not a number")),
        }
    }
    fn usize(&self, key: &str, default: usize) -> std::result::Result<usize, String> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v.parse::<usize>().map_err(|_| format!("--{key}: `{v}` is not a count")),
        }
    }
    fn str<'a>(&'a self, key: &str, default: &'a str) -> &'a str {
        self.0.get(key).map(|s| s.as_str()).unwrap_or(default)
    }
}

fn params(args: &[String]) -> std::result::Result<(), String> {
    let o = Opts::parse(args, &["nx", "ny", "nz", "spacing-mm", "E", "nu", "rho", "alpha", "sigma-max", "gf", "delta2"])?;
    let (nx, ny, nz) = (o.usize("nx", 320)?, o.usize("ny", 160)?, o.usize("nz", 10)?);
    let d = o.f64("spacing-mm", 0.1)? * 1e-3;
    let mat = Material { youngs_modulus: o.f64("E", 3.09e9)?, poisson_ratio: o.f64("nu", 0.35)?, density: o.f64("rho", 1180.0)? };
    let conv = match o.str("alpha", "model") {
        "model" => AlphaConvention::Model,
        "bulk" => AlphaConvention::Bulk,
        other => return Err(format!("--alpha must be model or bulk, got `{other}`")),
    };
    let lat = Lattice::new_box(nx, ny, nz, d).map_err(|e| e.to_string())?;
    let micro = MicroParams::compute(&mat, &lat, conv).map_err(|e| e.to_string())?;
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
    let inputs = MaterialLawInputs {
        e: mat.youngs_modulus,
        sigma_max: o.f64("sigma-max", 75e6)?,
        gf: o.f64("gf", 300.0)?,
        l_star: d,
        delta2: o.f64("delta2", 0.536)?,
        delta1: None,
    };
    let law = CohesiveLaw::from_material(LawKind::Ri, micro.kn, &inputs, RateParams::paper_rdf()).map_err(|e| e.to_string())?;
    let p = law.params();
    println!("u_ult_m = {:.6e}", p.u_ult);
    println!("delta1 = {:.6}", p.delta1);
    println!("delta2 = {:.6}", p.delta2);
    println!("kred_over_kn = {:.6}", p.kred / p.kn);
    println!("alpha_eq13 = {:.6}", law.alpha_eq13());
    println!("gf_N_per_m = {:.6}", law.gf_eq12(inputs.e, inputs.l_star));
    println!("peak_force_N = {:.6e}", law.peak_force(0.0));
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(|s| s.as_str()) {
        Some("params") => params(&args[1..]),
        Some("-h") | Some("--help") | Some("help") => {
            print!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Some(other) => Err(format!("unknown command `{other}`\n\n{USAGE}")),
        None => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dlsm: {e}");
            ExitCode::from(2)
        }
    }
}
