//! The `dlsm` command line: `dlsm params` prints micro-parameters; `dlsm pmma` runs the paper's
//! PMMA strip tests and writes their tables and charts.

use dlsm::*;
use std::collections::{HashMap, HashSet};
use std::process::ExitCode;

const USAGE: &str = "usage: dlsm <command> [options]

commands:
  params   micro-parameters of a box lattice and its cohesive law, as `name = value` lines (SI)
           --nx N --ny N --nz N       lattice size (default 320 160 10: the paper's PMMA plate)
           --spacing-mm D             particle spacing in mm (default 0.1)
           --E PA --nu X --rho KG_M3  material (default PMMA: 3.09e9, 0.35, 1180)
           --alpha model|bulk         alpha of Eq. 3 over the model (paper) or the bulk 15/d
           --springs eq2|plate        Eq. 2 (default) or springs matched to an nz-layer plate
           (also the plate's in-plane moduli and Rayleigh speed, plate_* lines)
           --sigma-max PA --gf N_PER_M --delta2 X   law inputs (default 75e6, 300, 0.536)
  bench    ms per step of the full step (normal + multi-body shear + RD-F law, fracture on) on
           the PMMA plate at given sizes and thread counts, interleaved; static preload time
           --sizes NXxNYxNZ[,...] (default 320x160x1,320x160x10) --threads N[,...] (default 1,2)
           --steps N (default 20) --rounds R (default 3) --csv FILE --no-static (skip the preload)
  sweep    crack-speed error against run time over spacing, layers and time step (RD-F at
           0.10 and 0.16 mm by default): sweep.csv, a Pareto chart, the cheapest configuration
           within 3 % of the finest run (`dlsm sweep --help` for the options)
  calibrate  fit the RD-F rate parameters of Eq. 15 to the six speeds of Eq. 1 (Nelder-Mead,
           each evaluation a set of PMMA runs; `dlsm calibrate --help`)
  pmma     the paper's PMMA strip tests: crack speed against stored energy for each law and load;
           prints a table, writes DIR/pmma.csv, DIR/pmma_extra.csv, DIR/tip_<law>_<delta>.csv,
           DIR/branches_<law>_<delta>.csv (every bond breakable) and PNG charts (`dlsm pmma
           --help` for the options)
";

const PMMA_USAGE: &str = "usage: dlsm pmma [options]

The PMMA strip fracture tests of Kazerani, Zhao & Zhao: a 32 x 16 mm plate with a 4 mm edge
crack, pre-strained by Delta on its top and bottom rows, then released to crack. One run per
(law, load), one after the other, or --jobs at once (the numbers are the same bit for bit for
any --jobs and --threads); the table and the CSV files keep law-by-law, load-by-load order,
each row printed as soon as it and the rows above it are done. Progress goes to stderr, the
table to stdout.

options:
  --law ri|rdp|rdf|all        cohesive law(s) (comma list allowed; default all)
  --delta MM[,MM...]          loads Delta in mm (default 0.06,0.08,0.10,0.12,0.14,0.16)
  --spacing-mm D              particle spacing (default 0.1)
  --layers N                  particle layers through the thickness (default 2: within 3 % of
                              the paper's 10 for RD-F, see the README; the paper: 10)
  --out DIR                   output folder (default out)
  --jobs N                    runs at once (default 1; runs with every bond breakable, the
                              longest, then start first)
  --threads N                 threads per run (default: all cores, or the cores / jobs)
  --quiet                     no progress on stderr
  --dt-us X | --dt-frac F     time step in us, or as a fraction of the critical step (default 0.9)
  --max-time-us T             longest simulated time per run (default 250)
  --law-variable norm|normal|tensile-norm
                              the law's u ('u represents the norm of u', the paper says):
                              |tensile normal + shear deformation| in tension and compression
                              alike (tensile-norm, default: a pressed bond is damaged by its
                              shear), the same in tension but the normal elongation in
                              compression (norm, the library's default), or the normal
                              elongation (normal)
  --damaged-shear same|squared|off
                              a softening bond's shear spring: scaled like its normal one
                              (same: the paper's), once more by its damage when k_s < 0
                              (squared), or none once the bond leaves phase I when k_s < 0
                              (off, default: keeps several layers stable; with only the crack
                              plane breakable the breaking bonds pay back the energy it
                              releases, with every bond breakable they do not, nor with same:
                              see the README)
  --energy-payback off|on     take the energy the law bonds create back out as kinetic energy,
                              by damping the particles of each creating bond relative to their
                              neighbours (on; a numerical remedy, not the paper's), or not (off,
                              default); energy_paid_pct in pmma_extra.csv says how much
  --springs eq2|plate         k_n and k_s from Eq. 2 with the model-wide alpha (eq2, default,
                              the paper's), or matched so that the modelled plate has PMMA's
                              E and nu in plane stress (plate; two layers: k_s > 0). A thin
                              plate with Eq. 2 is stiffer than PMMA, and its Rayleigh speed
                              (c_rayleigh_m_s in pmma_extra.csv) is above 906 m/s: README
  --rate-rdf U,K,ETA,XI        RD-F's Eq. 15 parameters u-dot_ref^u (m/s), u-dot_ref^k (m/s),
                              eta, xi (default the paper's 40,5,4,0.2; `dlsm calibrate` fits them)
  --rate-window shear|instant|US
                              time constant of the bonds' deformation-rate filter (Eq. 15's
                              rate): d / c_S, the time a shear wave takes to cross a spacing
                              (shear, default), none (instant: the backward difference of one
                              step, as the paper; speeds then depend on dt), or US microseconds
  --breakable paper|plane|all bonds that may break: the paper's choice (crack plane up to 0.14 mm,
                              all at 0.16 mm), the crack plane, or all (default paper)
  --precrack static|dynamic   when the pre-crack is cut: before the static preload (static,
                              default), or at t = 0 in the preloaded intact plate, as a strip
                              experiment seeds its crack (dynamic)
  --poisson NU                PMMA's Poisson ratio (default 0.35; 0.25 makes k_s = 0, a check of
                              what the negative shear stiffness does; poisson_ratio in
                              pmma_extra.csv)
  --seed N[,N|A-B...]         perturb the preloaded plate by a draw seeded with N (>= 1): every
                              displacement off the loaded rows moves by up to --perturb (default
                              none). Runs with every bond breakable are chaotic: with several
                              seeds each load runs once per seed (files end in _s<seed>), and
                              pmma_ensemble.csv and a second table give each load's mean speed,
                              its spread and its standard error (perturbation_seed and
                              perturbation_m in pmma_extra.csv)
  --perturb F                 the largest displacement --seed adds, as a fraction of the spacing
                              (default 1e-9, at most 0.01)
  --shear multibody|literal|twobody
                              the shear spring of the dynamic stage: energy-consistent multi-body
                              (default), the paper's Eq. 8 as printed, or the two-body spring
  --fit-weight binary|fade|ultimate
                              a damaged bond's weight in the strain fit: 1 until it breaks
                              (binary: the paper's), its damaged-secant ratio (fade), or 1
                              until it passes the static u*, where only the rate boost holds
                              it (ultimate, default)
  --fit-update refit|freeze|freeze-mid
                              what the fit does when a weight drops: refit without the bond
                              (the literal rule, creates energy), keep the bond's lost part
                              frozen at the start of that step (freeze: an energy error of
                              order dt), or at the mean of the step's two ends (freeze-mid,
                              default: of order dt^2)
  --window-mm A,B             tip window of the speed fit, mm from the left edge
                              (default 0.25 and 0.875 of the length: 8,28 on the paper's plate)
  --vtk-every US              write DIR/vtk/<law>_<delta>_<t_us>.vtk every US of simulated time
  --vtk-format binary|ascii   legacy VTK encoding (default binary)
for quick checks only (the paper's plate is 32 x 16 mm with a 4 mm crack):
  --length-mm L --height-mm H --crack-mm C

outputs in DIR: pmma.csv, pmma_extra.csv, tip_<law>_<delta>.csv, v_vs_W.png, tip_<law>.png,
for a run with every bond breakable branches_<law>_<delta>.csv (the tips of the longest branch
on each side of the main crack, with their lengths along their paths), and for an RD-F run at
Delta = 0.16 mm eps_yy_5us.png and eps_yy_25us.png (Fig. 9); with several seeds
pmma_ensemble.csv.
";

/// `--key value` options (and `--flag`s without a value) after the subcommand.
struct Opts(HashMap<String, String>, HashSet<String>);

impl Opts {
    fn parse(args: &[String], known: &[&str]) -> std::result::Result<Self, String> {
        Self::parse_with_flags(args, known, &[])
    }
    fn parse_with_flags(
        args: &[String],
        known: &[&str],
        flags: &[&str],
    ) -> std::result::Result<Self, String> {
        let mut m = HashMap::new();
        let mut f = HashSet::new();
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let key = a
                .strip_prefix("--")
                .ok_or_else(|| format!("unexpected argument `{a}`"))?;
            if flags.contains(&key) {
                f.insert(key.to_string());
                continue;
            }
            if !known.contains(&key) {
                return Err(format!("unknown option `--{key}`"));
            }
            let v = it
                .next()
                .ok_or_else(|| format!("option `--{key}` needs a value"))?;
            m.insert(key.to_string(), v.clone());
        }
        Ok(Opts(m, f))
    }
    fn flag(&self, key: &str) -> bool {
        self.1.contains(key)
    }
    fn has(&self, key: &str) -> bool {
        self.0.contains_key(key)
    }
    fn f64(&self, key: &str, default: f64) -> std::result::Result<f64, String> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse::<f64>()
                .map_err(|_| format!("--{key}: `{v}` is not a number")),
        }
    }
    fn usize(&self, key: &str, default: usize) -> std::result::Result<usize, String> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse::<usize>()
                .map_err(|_| format!("--{key}: `{v}` is not a count")),
        }
    }
    fn str<'a>(&'a self, key: &str, default: &'a str) -> &'a str {
        self.0.get(key).map(|s| s.as_str()).unwrap_or(default)
    }
}

/// `dlsm bench`: the full step on the PMMA plate (RD-F, fracture on, after the static stage).
fn bench(args: &[String]) -> std::result::Result<(), String> {
    use std::io::Write;
    let o = Opts::parse_with_flags(
        args,
        &["sizes", "threads", "steps", "rounds", "csv", "breakable"],
        &["no-static"],
    )?;
    let sizes: Vec<[usize; 3]> = o
        .str("sizes", "320x160x1,320x160x10")
        .split(',')
        .map(|t| {
            let v: Vec<usize> = t.split('x').filter_map(|x| x.parse().ok()).collect();
            if v.len() == 3 {
                Ok([v[0], v[1], v[2]])
            } else {
                Err(format!("--sizes: `{t}` is not NXxNYxNZ"))
            }
        })
        .collect::<std::result::Result<_, _>>()?;
    let threads: Vec<usize> = o
        .str("threads", "1,2")
        .split(',')
        .map(|t| {
            t.parse()
                .map_err(|_| format!("--threads: `{t}` is not a count"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let steps = o.usize("steps", 20)? as u64;
    let rounds = o.usize("rounds", 3)?;
    let mut rows = Vec::new();
    println!(
        "{:>9} {:>9} {:>7} {:>11} {:>15} {:>10} {:>9}",
        "particles",
        "bonds",
        "threads",
        "ms_per_step",
        "bond_steps_per_s",
        "B/particle",
        "static_s"
    );
    for n in sizes {
        let mut cfg = scene::PmmaConfig::paper(LawKind::RdF, 0.1e-3);
        // Spacing 0.1 mm; the plate is as large as the size asks (the paper's is 320 x 160).
        cfg.length = cfg.spacing * n[0] as f64;
        cfg.height = cfg.spacing * n[1] as f64;
        cfg.crack_length = cfg.length / 8.0;
        cfg.layers = n[2];
        // The strain of the paper's Delta = 0.10 mm load on its 16 mm plate, whatever the size.
        cfg.delta = 0.1e-3 * cfg.height / 16e-3;
        cfg.breakable = breakable_option(&o)?;
        let (mut m, _) = scene::build(&cfg).map_err(|e| e.to_string())?;
        let t = std::time::Instant::now();
        m.set_fracture(false).map_err(|e| e.to_string())?;
        // Without the preload the plate starts from the affine field (u_y linear from -Delta to
        // +Delta between the loaded rows), so the rows do not jump by Delta in the first step;
        // the step costs the same.
        let static_s = if o.flag("no-static") {
            let (lo, hi) = m.lattice().bounds();
            let u: Vec<[f64; 3]> = m
                .positions()
                .iter()
                .map(|x| {
                    [
                        0.0,
                        cfg.delta * (2.0 * (x[1] - lo[1]) / (hi[1] - lo[1]) - 1.0),
                        0.0,
                    ]
                })
                .collect();
            m.set_displacements(&u).map_err(|e| e.to_string())?;
            f64::NAN
        } else {
            m.static_solve(1e-8, 50_000).map_err(|e| e.to_string())?;
            t.elapsed().as_secs_f64()
        };
        m.set_dt(0.9 * m.critical_dt()).map_err(|e| e.to_string())?;
        m.set_fracture(true).map_err(|e| e.to_string())?;
        m.step(2).map_err(|e| e.to_string())?;
        // Interleave thread counts round by round (the second core comes and goes); keep the best.
        let mut best = vec![f64::INFINITY; threads.len()];
        for _ in 0..rounds {
            for (k, &th) in threads.iter().enumerate() {
                m.set_threads(th).map_err(|e| e.to_string())?;
                let t = std::time::Instant::now();
                m.step(steps).map_err(|e| e.to_string())?;
                best[k] = best[k].min(t.elapsed().as_secs_f64() * 1e3 / steps as f64);
            }
        }
        let bpp = m.memory_bytes() as f64 / m.num_particles() as f64;
        for (k, &th) in threads.iter().enumerate() {
            let bsps = m.num_bonds() as f64 / (best[k] * 1e-3);
            println!(
                "{:>9} {:>9} {:>7} {:>11.2} {:>15.3e} {:>10.0} {:>9.2}",
                m.num_particles(),
                m.num_bonds(),
                th,
                best[k],
                bsps,
                bpp,
                static_s
            );
            rows.push(format!(
                "{},{},{},{:.4},{:.6e},{:.1}",
                m.num_particles(),
                m.num_bonds(),
                th,
                best[k],
                bsps,
                bpp
            ));
        }
    }
    if o.has("csv") {
        let path = o.str("csv", "");
        let mut f = std::fs::File::create(path).map_err(|e| format!("{path}: {e}"))?;
        writeln!(
            f,
            "particles,bonds,threads,ms_per_step,bond_steps_per_s,bytes_per_particle"
        )
        .map_err(|e| e.to_string())?;
        for r in rows {
            writeln!(f, "{r}").map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

fn params(args: &[String]) -> std::result::Result<(), String> {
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
    let (nx, ny, nz) = (o.usize("nx", 320)?, o.usize("ny", 160)?, o.usize("nz", 10)?);
    let d = o.f64("spacing-mm", 0.1)? * 1e-3;
    let mat = Material {
        youngs_modulus: o.f64("E", 3.09e9)?,
        poisson_ratio: o.f64("nu", 0.35)?,
        density: o.f64("rho", 1180.0)?,
    };
    let conv = match o.str("alpha", "model") {
        "model" => AlphaConvention::Model,
        "bulk" => AlphaConvention::Bulk,
        other => return Err(format!("--alpha must be model or bulk, got `{other}`")),
    };
    let lat = Lattice::new_box(nx, ny, nz, d).map_err(|e| e.to_string())?;
    let mut micro = MicroParams::compute(&mat, &lat, conv).map_err(|e| e.to_string())?;
    if springs_option(&o)? == scene::Springs::Plate {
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
        sigma_max: o.f64("sigma-max", 75e6)?,
        gf: o.f64("gf", 300.0)?,
        l_star: d,
        delta2: o.f64("delta2", 0.536)?,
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

/// `dlsm pmma`: the paper's PMMA strip tests (Sect. 4-6).
/// `--law-variable norm|normal|tensile-norm` (default `pmma::DEFAULT_LAW_VARIABLE`).
fn law_variable_option(o: &Opts) -> std::result::Result<LawVariable, String> {
    match o.str("law-variable", pmma::DEFAULT_LAW_VARIABLE) {
        "norm" => Ok(LawVariable::Norm),
        "normal" => Ok(LawVariable::Normal),
        "tensile-norm" => Ok(LawVariable::TensileNorm),
        other => Err(format!(
            "--law-variable must be norm, normal or tensile-norm, got `{other}`"
        )),
    }
}

/// `--fit-weight binary|fade|ultimate` (default `pmma::DEFAULT_FIT_WEIGHT`).
fn fit_weight_option(o: &Opts) -> std::result::Result<dlsm::FitWeight, String> {
    match o.str("fit-weight", pmma::DEFAULT_FIT_WEIGHT) {
        "binary" => Ok(dlsm::FitWeight::Binary),
        "fade" => Ok(dlsm::FitWeight::Fade),
        "ultimate" => Ok(dlsm::FitWeight::Ultimate),
        other => Err(format!(
            "--fit-weight must be binary, fade or ultimate, got `{other}`"
        )),
    }
}

/// `--damaged-shear same|squared|off` (default `pmma::DEFAULT_DAMAGED_SHEAR`).
fn damaged_shear_option(o: &Opts) -> std::result::Result<DamagedShear, String> {
    match o.str("damaged-shear", pmma::DEFAULT_DAMAGED_SHEAR) {
        "same" => Ok(DamagedShear::SameRatio),
        "squared" => Ok(DamagedShear::NegativeSquared),
        "off" => Ok(DamagedShear::NegativeOff),
        other => Err(format!(
            "--damaged-shear must be same, squared or off, got `{other}`"
        )),
    }
}

/// `--energy-payback off|on` (default off).
fn energy_payback_option(o: &Opts) -> std::result::Result<bool, String> {
    match o.str("energy-payback", "off") {
        "off" => Ok(false),
        "on" => Ok(true),
        other => Err(format!("--energy-payback must be off or on, got `{other}`")),
    }
}

/// `--springs eq2|plate` (default eq2).
fn springs_option(o: &Opts) -> std::result::Result<scene::Springs, String> {
    match o.str("springs", "eq2") {
        "eq2" => Ok(scene::Springs::Eq2),
        "plate" => Ok(scene::Springs::Plate),
        other => Err(format!("--springs must be eq2 or plate, got `{other}`")),
    }
}

/// `--rate-window shear|instant|US` (default shear: d / c_S).
fn rate_window_option(o: &Opts) -> std::result::Result<scene::RateWindow, String> {
    match o.str("rate-window", "shear") {
        "shear" => Ok(scene::RateWindow::ShearCrossing),
        "instant" => Ok(scene::RateWindow::Instantaneous),
        v => match v.parse::<f64>() {
            Ok(x) if x > 0.0 && x.is_finite() => Ok(scene::RateWindow::Seconds(x * 1e-6)),
            _ => Err(format!(
                "--rate-window must be shear, instant or a time in us > 0, got `{v}`"
            )),
        },
    }
}

/// `--breakable paper|plane|all` (default paper).
fn breakable_option(o: &Opts) -> std::result::Result<scene::BreakableSet, String> {
    match o.str("breakable", "paper") {
        "paper" => Ok(scene::BreakableSet::Paper),
        "plane" => Ok(scene::BreakableSet::Plane),
        "all" => Ok(scene::BreakableSet::All),
        other => Err(format!(
            "--breakable must be paper, plane or all, got `{other}`"
        )),
    }
}

/// `--precrack static|dynamic` (default static).
fn precrack_option(o: &Opts) -> std::result::Result<scene::Precrack, String> {
    match o.str("precrack", "static") {
        "static" => Ok(scene::Precrack::Static),
        "dynamic" => Ok(scene::Precrack::Dynamic),
        other => Err(format!(
            "--precrack must be static or dynamic, got `{other}`"
        )),
    }
}

/// `--length-mm`, `--height-mm`, `--crack-mm` (a smaller plate for quick checks) onto `cfg`,
/// with the speed-fit window at 0.25 and 0.875 of the length (8 and 28 mm on the paper's plate).
fn plate_options(o: &Opts, cfg: &mut scene::PmmaConfig) -> std::result::Result<(), String> {
    cfg.length = o.f64("length-mm", cfg.length * 1e3)? * 1e-3;
    cfg.height = o.f64("height-mm", cfg.height * 1e3)? * 1e-3;
    cfg.crack_length = o.f64("crack-mm", cfg.crack_length * 1e3)? * 1e-3;
    if !(cfg.length > 0.0 && cfg.height > 0.0 && cfg.crack_length > 0.0)
        || cfg.crack_length >= 0.25 * cfg.length
    {
        return Err(
            "the plate needs positive --length-mm and --height-mm, and 0 < --crack-mm < a quarter of the length"
                .into(),
        );
    }
    cfg.window = (0.25 * cfg.length, 0.875 * cfg.length);
    Ok(())
}

#[path = "dlsm/calibrate.rs"]
mod calibrate;
#[path = "dlsm/sweep.rs"]
mod sweep;

mod pmma {
    use super::{Opts, PMMA_USAGE};
    use dlsm::report::{self, FieldGrid, Run};
    use dlsm::scene::{self, Event, PmmaConfig, PmmaResult, TimeStep};
    use dlsm::vtk;
    use dlsm::{ErrorKind, FitUpdate, LawKind};
    use std::fs::{self, OpenOptions};
    use std::io::Write;
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::mpsc;

    // ---- defaults, from `dlsm sweep` (README, Performance) ----------------------------------
    /// Particle spacing (mm). 0.2 mm is not possible with the paper's delta2 (Eqs. 12-14 have
    /// no solution); with the sweep's delta2 rule RD-F runs 80-100 % faster there.
    pub const DEFAULT_SPACING_MM: f64 = 0.1;
    /// Particle layers through the thickness: the cheapest within 3 % of the paper's 10 for
    /// RD-F at Delta = 0.10 mm, with the fit and shear rules below (README, `dlsm sweep`). One
    /// layer, with z held, is a different, stiffer lattice: it agrees with Eq. 1 only by a
    /// cancellation.
    pub const DEFAULT_LAYERS: usize = 2;
    /// A damaged bond's weight in the strain fit: `ultimate` takes it out once it passes the
    /// static u* (only the rate boost holds it then); with the paper's `binary` an opening of
    /// several u* counts as strain and more than one layer runs away (README).
    pub const DEFAULT_FIT_WEIGHT: &str = "ultimate";
    /// The law's u: `tensile-norm` counts a bond's shear in compression too. With `norm` (the
    /// library's default) a bond pressed a micrometre and sheared a millimetre stays in
    /// phase I, and with every bond breakable at ten layers (RD-F, 0.10 mm) such bonds pushed
    /// a torn-out surface fibre off with their negative shear springs until the run went
    /// unstable; crack-plane speeds move by at most 1 % between the two (README).
    pub const DEFAULT_LAW_VARIABLE: &str = "tensile-norm";
    /// `--fit-update`'s default, the library's own (`FitUpdate::FreezeMidstep`).
    pub const DEFAULT_FIT_UPDATE: &str = "freeze-mid";
    /// A softening bond's negative shear spring: `off` drops it when the bond leaves phase I.
    /// With the paper's `same` it turns the bond's shear stiffness negative and more than one
    /// layer runs away at the highest loads (README). The energy dropping it releases (0.5-4 %
    /// of the stored energy with only the crack plane breakable) is paid back by the breaking
    /// bonds; with every bond breakable it is not, nor with `same`.
    pub const DEFAULT_DAMAGED_SHEAR: &str = "off";
    /// Time step as a fraction of the lattice's critical step.
    pub const DEFAULT_DT_FRAC: f64 = 0.9;
    /// The paper's six loads (mm).
    pub const DEFAULT_DELTAS_MM: &str = "0.06,0.08,0.10,0.12,0.14,0.16";
    pub const DEFAULT_OUT: &str = "out";
    /// Longest simulated time per run (us).
    pub const DEFAULT_MAX_TIME_US: f64 = 250.0;
    /// Times (us) of the eps_yy maps of the RD-F run at Delta = 0.16 mm (Fig. 9).
    pub const EPS_MAP_TIMES_US: [f64; 2] = [5.0, 25.0];
    /// The load of Fig. 9 (mm).
    pub const EPS_MAP_DELTA_MM: f64 = 0.16;
    /// `--perturb`'s default, as a fraction of the spacing: far below any physical scale, and
    /// enough to send a chaotic run down another path.
    pub const DEFAULT_PERTURB: f64 = 1e-9;
    /// The most seeds one `--seed` may list (a typing error such as 1-100000 is refused).
    pub const MAX_SEEDS: usize = 1000;

    const KNOWN: &[&str] = &[
        "law",
        "delta",
        "spacing-mm",
        "layers",
        "out",
        "jobs",
        "threads",
        "dt-us",
        "dt-frac",
        "max-time-us",
        "law-variable",
        "damaged-shear",
        "energy-payback",
        "springs",
        "rate-rdf",
        "rate-window",
        "breakable",
        "precrack",
        "poisson",
        "seed",
        "perturb",
        "shear",
        "fit-weight",
        "fit-update",
        "window-mm",
        "vtk-every",
        "vtk-format",
        "length-mm",
        "height-mm",
        "crack-mm",
    ];

    type R<T> = std::result::Result<T, String>;

    pub(super) fn parse_list(key: &str, v: &str) -> R<Vec<f64>> {
        v.split(',')
            .map(|s| s.trim())
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| format!("--{key}: `{s}` is not a number"))
            })
            .collect()
    }

    /// `--seed LIST` (whole numbers >= 1, and ranges A-B, comma separated) and `--perturb F`
    /// (a fraction of the spacing, default 1e-9): one perturbation per seed, in the order
    /// given, or none without `--seed`.
    fn perturbation_option(o: &Opts, spacing: f64) -> R<Vec<Option<scene::Perturbation>>> {
        if !o.has("seed") {
            if o.has("perturb") {
                return Err("--perturb needs --seed".into());
            }
            return Ok(vec![None]);
        }
        let list = o.str("seed", "");
        let bad = || format!("--seed needs whole numbers >= 1 or ranges A-B, got `{list}`");
        let one = |w: &str| match w.trim().parse::<u64>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(bad()),
        };
        let mut seeds: Vec<u64> = Vec::new();
        for w in list.split(',') {
            match w.split_once('-') {
                Some((a, b)) => {
                    let (a, b) = (one(a)?, one(b)?);
                    if a > b || b - a >= MAX_SEEDS as u64 {
                        return Err(bad());
                    }
                    seeds.extend(a..=b);
                }
                None => seeds.push(one(w)?),
            }
        }
        let mut seen = std::collections::HashSet::new();
        if let Some(n) = seeds.iter().find(|n| !seen.insert(**n)) {
            return Err(format!("--seed lists {n} twice"));
        }
        if seeds.len() > MAX_SEEDS {
            return Err(format!("--seed lists more than {MAX_SEEDS} seeds"));
        }
        let f = o.f64("perturb", DEFAULT_PERTURB)?;
        if !(f.is_finite() && f > 0.0 && f <= 0.01) {
            return Err(format!(
                "--perturb must be a fraction of the spacing in (0, 0.01], got {f}"
            ));
        }
        Ok(seeds
            .into_iter()
            .map(|seed| {
                Some(scene::Perturbation {
                    seed,
                    amplitude: f * spacing,
                })
            })
            .collect())
    }

    pub(super) fn parse_laws(v: &str) -> R<Vec<LawKind>> {
        let mut out = Vec::new();
        for w in v.split(',').map(|s| s.trim()) {
            let add: &[LawKind] = match w {
                "all" => &[LawKind::Ri, LawKind::RdP, LawKind::RdF],
                "ri" => &[LawKind::Ri],
                "rdp" => &[LawKind::RdP],
                "rdf" => &[LawKind::RdF],
                other => return Err(format!("--law must be ri, rdp, rdf or all, got `{other}`")),
            };
            for l in add {
                if !out.contains(l) {
                    out.push(*l);
                }
            }
        }
        Ok(out)
    }

    /// One snapshot request: its time (s) and what to do with it.
    struct Request {
        t: f64,
        vtk: bool,
        eps_map: bool,
    }

    fn requests(vtk_every: Option<f64>, max_time: f64, eps_map: bool) -> Vec<Request> {
        let mut r: Vec<Request> = Vec::new();
        if let Some(every) = vtk_every {
            let n = (max_time / every + 1e-9).floor() as usize;
            r.extend((0..=n).map(|k| Request {
                t: k as f64 * every,
                vtk: true,
                eps_map: false,
            }));
        }
        if eps_map {
            for t in EPS_MAP_TIMES_US {
                r.push(Request {
                    t: t * 1e-6,
                    vtk: false,
                    eps_map: true,
                });
            }
        }
        r.sort_by(|a, b| a.t.total_cmp(&b.t));
        // Merge requests at the same time: the scene hands one snapshot per requested time.
        let mut out: Vec<Request> = Vec::new();
        for q in r {
            match out.last_mut() {
                Some(last) if (q.t - last.t).abs() < 1e-12 => {
                    last.vtk |= q.vtk;
                    last.eps_map |= q.eps_map;
                }
                _ => out.push(q),
            }
        }
        out
    }

    fn row_table(run: &Run) -> String {
        let r = &run.result;
        let b = |x: bool| if x { "yes" } else { "no" };
        let err = report::error_pct(r.v_sim, r.v_exp);
        format!(
            "{:<5} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8} {:>8} {:>9} {:>10} {:>8}",
            report::law_name(run.law),
            report::fmt_delta_mm(run.delta),
            report::fmt_fixed(r.w_eq17, 0),
            report::fmt_fixed(r.v_exp, 1),
            report::fmt_fixed(r.v_sim, 1),
            if err.is_finite() {
                format!("{err:+.1}")
            } else {
                "nan".into()
            },
            b(r.arrested),
            b(r.branched),
            r.status,
            report::fmt_fixed(r.energy_error_pct, 2),
            report::fmt_fixed(r.wall_s, 1),
        )
    }

    const ENSEMBLE_TABLE_HEADER: &str =
        "law   delta_mm  runs  ok  v_exp_m/s v_mean_m/s  v_sd_m/s  v_se_m/s  error_%  error_se_%";

    /// One line of the ensemble table (`--seed` with several seeds).
    fn ensemble_table_row(e: &report::EnsembleRow) -> String {
        let signed = if e.error_pct.is_finite() {
            format!("{:+.1}", e.error_pct)
        } else {
            "nan".into()
        };
        format!(
            "{:<5} {:>8} {:>5} {:>3} {:>10} {:>10} {:>9} {:>9} {:>8} {:>11}",
            report::law_name(e.law),
            report::fmt_delta_mm(e.delta),
            e.runs,
            e.ok_runs,
            report::fmt_fixed(e.v_exp, 1),
            report::fmt_fixed(e.v_mean, 1),
            report::fmt_fixed(e.v_sd, 1),
            report::fmt_fixed(e.v_se, 1),
            signed,
            report::fmt_fixed(e.error_se_pct, 1),
        )
    }

    const TABLE_HEADER: &str =
        "law   delta_mm   W_N/m  v_exp_m/s v_sim_m/s  error_% arrested branched    status energy_err%   wall_s";

    /// A result for a run that failed with an error (no numbers).
    fn failed(cfg: &PmmaConfig) -> PmmaResult {
        let w = scene::eq17_energy(cfg.material.youngs_modulus, cfg.delta, cfg.height);
        PmmaResult {
            particles: 0,
            bonds: 0,
            steps: 0,
            dt: f64::NAN,
            wall_s: 0.0,
            static_iterations: 0,
            static_wall_s: f64::NAN,
            w_eq17: w,
            w_lattice: f64::NAN,
            v_exp: scene::eq1_speed(w),
            v_sim: f64::NAN,
            v_front: f64::NAN,
            v_path: f64::NAN,
            v_path_front: f64::NAN,
            final_path: f64::NAN,
            arrested: false,
            branched: false,
            branching: Default::default(),
            branch_tips: Vec::new(),
            branches: [scene::BranchRun {
                length: f64::NAN,
                ..scene::BranchRun::NONE
            }; 2],
            status: "error".into(),
            energy_error_pct: f64::NAN,
            g_lattice: f64::NAN,
            negative_dissipation_pct: f64::NAN,
            energy_created_pct: f64::NAN,
            energy_paid_pct: f64::NAN,
            energy_unpaid_pct: f64::NAN,
            c_rayleigh: f64::NAN,
            tip: Vec::new(),
            final_tip: f64::NAN,
        }
    }

    fn append(path: &Path, line: &str) -> R<()> {
        let mut f = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        writeln!(f, "{line}").map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    /// One (law, load) run of `dlsm pmma`.
    struct Job {
        tag: String,
        file_stem: String,
        law: LawKind,
        delta: f64,
        cfg: PmmaConfig,
        /// The Fig. 9 run: keep its eps_yy maps.
        want_map: bool,
        reqs: Vec<Request>,
    }

    /// What every run shares.
    struct JobCtx<'a> {
        quiet: bool,
        spacing: f64,
        layers: usize,
        threads: usize,
        vtk_dir: &'a Path,
        vtk_format: vtk::Format,
        cache: &'a scene::StaticCache,
    }

    /// What one run hands back to the thread that writes the outputs.
    struct Outcome {
        result: dlsm::Result<PmmaResult>,
        maps: Vec<(f64, FieldGrid)>,
        snap_err: Option<String>,
    }

    /// One run, its VTK snapshots written as they come (its own files).
    fn run_job(job: &Job, ctx: &JobCtx) -> Outcome {
        let tag = &job.tag;
        let mut cfg = job.cfg.clone();
        cfg.threads = ctx.threads;
        if !ctx.quiet {
            eprintln!(
                "[{tag}] static preload, then dynamics (spacing {} mm, {} layer(s), {} thread(s))",
                ctx.spacing * 1e3,
                ctx.layers,
                ctx.threads
            );
        }
        let mut next = 0usize;
        let mut maps: Vec<(f64, FieldGrid)> = Vec::new();
        let mut snap_err: Option<String> = None;
        let mut observer = |ev: Event| match ev {
            Event::Progress {
                t,
                steps,
                tip,
                steps_per_s,
            } => {
                if !ctx.quiet {
                    eprintln!(
                        "[{tag}] t = {:8.2} us  tip = {:6.2} mm  {:8.0} steps/s  ({steps} steps)",
                        t * 1e6,
                        tip * 1e3,
                        steps_per_s
                    );
                }
            }
            Event::Snapshot { t, model } => {
                // The scene hands one snapshot per requested time, in ascending order.
                let Some(q) = job.reqs.get(next) else { return };
                next += 1;
                if q.vtk && snap_err.is_none() {
                    let path = ctx.vtk_dir.join(format!(
                        "{}_{}.vtk",
                        job.file_stem,
                        report::fmt_decimal(q.t * 1e6, 0)
                    ));
                    let strain = model.strains().to_vec();
                    let damage = model.damage();
                    let p = vtk::Particles {
                        time: t,
                        positions: model.positions(),
                        displacement: model.displacements(),
                        velocity: model.velocities(),
                        strain: &strain,
                        damage: &damage,
                    };
                    let title = format!("dlsm pmma {tag} t = {:.3} us", t * 1e6);
                    if let Err(e) = vtk::write_particles(&path, &title, &p, ctx.vtk_format) {
                        snap_err = Some(e.to_string());
                    }
                }
                if q.eps_map {
                    maps.push((q.t, mid_layer_eps_yy(model, t)));
                }
            }
        };
        let result = scene::run_prepared(&cfg, ctx.cache, &mut observer);
        Outcome {
            result,
            maps,
            snap_err,
        }
    }

    fn mid_layer_eps_yy(m: &mut dlsm::Model, t: f64) -> FieldGrid {
        let d = m.lattice().spacing;
        let nz = m.lattice().dims.map(|x| x[2]).unwrap_or(1);
        let z = ((nz - 1) / 2) as f64 * d;
        let eyy: Vec<f64> = m.strains().iter().map(|e| e[1]).collect();
        FieldGrid::from_layer(m.positions(), &eyy, d, z, t)
    }

    pub fn main(args: &[String]) -> R<()> {
        if args.iter().any(|a| a == "--help" || a == "-h") {
            print!("{PMMA_USAGE}");
            return Ok(());
        }
        let o = Opts::parse_with_flags(args, KNOWN, &["quiet"])?;
        let quiet = o.flag("quiet");
        let laws = parse_laws(o.str("law", "all"))?;
        let deltas: Vec<f64> = parse_list("delta", o.str("delta", DEFAULT_DELTAS_MM))?
            .iter()
            .map(|d| d * 1e-3)
            .collect();
        if deltas.is_empty() || deltas.iter().any(|d| !(*d > 0.0) || !d.is_finite()) {
            return Err("--delta needs one or more positive loads in mm".into());
        }
        let spacing = o.f64("spacing-mm", DEFAULT_SPACING_MM)? * 1e-3;
        let layers = o.usize("layers", DEFAULT_LAYERS)?;
        let out = PathBuf::from(o.str("out", DEFAULT_OUT));
        // Runs at once and threads per run. Default: one run at a time on every core. On the
        // 2-core host of the README, two runs at once on one thread each took as long as one
        // at a time on two threads (12 min 15 s against 12 min 14 s for the 18 runs); with
        // many cores and small lattices, runs at once scale where one run's threads do not.
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let n_runs = laws.len() * deltas.len();
        let (jobs, threads) = match (o.has("jobs"), o.has("threads")) {
            (false, _) => (1, o.usize("threads", cores)?),
            (true, false) => {
                let j = o.usize("jobs", 1)?;
                (j, (cores / j.max(1)).max(1))
            }
            (true, true) => (o.usize("jobs", 1)?, o.usize("threads", 1)?),
        };
        if jobs == 0 || threads == 0 {
            return Err("--jobs and --threads need at least 1".into());
        }
        let jobs = jobs.min(n_runs);
        let dt = match (o.has("dt-us"), o.has("dt-frac")) {
            (true, true) => return Err("give --dt-us or --dt-frac, not both".into()),
            (true, false) => TimeStep::Fixed(o.f64("dt-us", 0.0)? * 1e-6),
            (false, _) => TimeStep::FractionOfCritical(o.f64("dt-frac", DEFAULT_DT_FRAC)?),
        };
        match dt {
            TimeStep::Fixed(x) | TimeStep::FractionOfCritical(x) if !(x > 0.0 && x.is_finite()) => {
                return Err("the time step must be positive".into())
            }
            TimeStep::FractionOfCritical(f) if f > 1.0 => {
                return Err(format!("--dt-frac {f} is above the critical step"))
            }
            _ => {}
        }
        let max_time = o.f64("max-time-us", DEFAULT_MAX_TIME_US)? * 1e-6;
        if !(max_time > 0.0) {
            return Err("--max-time-us must be positive".into());
        }
        let law_variable = super::law_variable_option(&o)?;
        let damaged_shear = super::damaged_shear_option(&o)?;
        let breakable = super::breakable_option(&o)?;
        let precrack = super::precrack_option(&o)?;
        let fit_weight = super::fit_weight_option(&o)?;
        let fit_update = match o.str("fit-update", DEFAULT_FIT_UPDATE) {
            "refit" => FitUpdate::Refit,
            "freeze" => FitUpdate::Freeze,
            "freeze-mid" => FitUpdate::FreezeMidstep,
            other => {
                return Err(format!(
                    "--fit-update must be refit, freeze or freeze-mid, got `{other}`"
                ))
            }
        };
        let vtk_every = match o.has("vtk-every") {
            true => {
                let v = o.f64("vtk-every", 0.0)? * 1e-6;
                if !(v > 0.0) {
                    return Err("--vtk-every must be positive".into());
                }
                Some(v)
            }
            false => None,
        };
        let vtk_format = match o.str("vtk-format", "binary") {
            "binary" => vtk::Format::Binary,
            "ascii" => vtk::Format::Ascii,
            other => {
                return Err(format!(
                    "--vtk-format must be binary or ascii, got `{other}`"
                ))
            }
        };
        let mut base = PmmaConfig::paper(laws[0], deltas[0]);
        base.spacing = spacing;
        base.layers = layers;
        base.length = o.f64("length-mm", base.length * 1e3)? * 1e-3;
        base.height = o.f64("height-mm", base.height * 1e3)? * 1e-3;
        base.crack_length = o.f64("crack-mm", base.crack_length * 1e3)? * 1e-3;
        if !(base.length > 0.0
            && base.height > 0.0
            && base.crack_length > 0.0
            && base.crack_length < base.length)
        {
            return Err(
                "the plate needs positive --length-mm and --height-mm, and 0 < --crack-mm < length"
                    .into(),
            );
        }
        base.window = match o.0.get("window-mm") {
            Some(v) => {
                let w = parse_list("window-mm", v)?;
                if w.len() != 2 || !(w[0] < w[1]) {
                    return Err("--window-mm needs two distances A,B in mm with A < B".into());
                }
                (w[0] * 1e-3, w[1] * 1e-3)
            }
            None => (0.25 * base.length, 0.875 * base.length),
        };
        if base.window.0 < base.crack_length || base.window.1 > base.length {
            return Err(format!(
                "--window-mm {},{} must lie between the crack tip ({} mm) and the far edge ({} mm)",
                base.window.0 * 1e3,
                base.window.1 * 1e3,
                base.crack_length * 1e3,
                base.length * 1e3
            ));
        }
        base.material = dlsm::Material::pmma();
        base.material.poisson_ratio = o.f64("poisson", base.material.poisson_ratio)?;
        if !(base.material.poisson_ratio > -1.0 && base.material.poisson_ratio < 0.5) {
            return Err("--poisson must lie in (-1, 0.5)".into());
        }
        let perturbations = perturbation_option(&o, base.spacing)?;
        let several = perturbations.len() > 1;
        base.law_variable = law_variable;
        base.damaged_shear = damaged_shear;
        base.energy_payback = super::energy_payback_option(&o)?;
        base.springs = super::springs_option(&o)?;
        base.rate_window = super::rate_window_option(&o)?;
        if o.has("rate-rdf") {
            let r = parse_list("rate-rdf", o.str("rate-rdf", ""))?;
            if r.len() != 4 || r.iter().any(|x| !(*x > 0.0 && x.is_finite())) {
                return Err("--rate-rdf needs four positive numbers U,K,ETA,XI".into());
            }
            base.rate_rdf.udot_ref_u = r[0];
            base.rate_rdf.udot_ref_k = r[1];
            base.rate_rdf.eta = r[2];
            base.rate_rdf.xi = r[3];
        }
        base.fit_weight = fit_weight;
        base.fit_update = fit_update;
        base.breakable = breakable;
        base.precrack = precrack;
        base.shear = match o.str("shear", "multibody") {
            "multibody" => dlsm::ShearModel::MultiBody,
            "literal" => dlsm::ShearModel::MultiBodyLiteral,
            "twobody" => dlsm::ShearModel::TwoBody,
            other => {
                return Err(format!(
                    "--shear must be multibody, literal or twobody, got `{other}`"
                ))
            }
        };
        base.dt = dt;
        base.max_time = max_time;
        base.threads = threads;

        fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let vtk_dir = out.join("vtk");
        if vtk_every.is_some() {
            fs::create_dir_all(&vtk_dir)
                .map_err(|e| format!("cannot create {}: {e}", vtk_dir.display()))?;
        }
        let csv = out.join("pmma.csv");
        let extra = out.join("pmma_extra.csv");
        report::write_csv(&csv, report::PMMA_HEADER, std::iter::empty())?;
        report::write_csv(&extra, report::PMMA_EXTRA_HEADER, std::iter::empty())?;
        let names = (
            o.str("law-variable", DEFAULT_LAW_VARIABLE).to_string(),
            o.str("fit-weight", DEFAULT_FIT_WEIGHT).to_string(),
            o.str("fit-update", DEFAULT_FIT_UPDATE).to_string(),
            o.str("breakable", "paper").to_string(),
            o.str("precrack", "static").to_string(),
            o.str("damaged-shear", DEFAULT_DAMAGED_SHEAR).to_string(),
            o.str("springs", "eq2").to_string(),
        );

        // The runs in the table's order (law by law, load by load).
        let mut list: Vec<Job> = Vec::new();
        // With several seeds, each load runs once per seed (seed by seed), and the files of
        // each run end in _s<seed>; the eps_yy maps are the first seed's.
        for &law in &laws {
            for &delta in &deltas {
                for (n, &perturbation) in perturbations.iter().enumerate() {
                    let mut cfg = base.clone();
                    cfg.law = law;
                    cfg.delta = delta;
                    cfg.perturbation = perturbation;
                    let want_map = n == 0
                        && law == LawKind::RdF
                        && (delta * 1e3 - EPS_MAP_DELTA_MM).abs() < 1e-9;
                    let reqs = requests(vtk_every, max_time, want_map);
                    cfg.snapshot_times = reqs.iter().map(|q| q.t).collect();
                    let mut tag =
                        format!("{} {}", report::law_name(law), report::fmt_delta_mm(delta));
                    let mut file_stem =
                        format!("{}_{}", report::law_name(law), report::fmt_delta_mm(delta));
                    if let (true, Some(p)) = (several, perturbation) {
                        tag += &format!(" seed {}", p.seed);
                        file_stem += &format!("_s{}", p.seed);
                    }
                    list.push(Job {
                        tag,
                        file_stem,
                        law,
                        delta,
                        cfg,
                        want_map,
                        reqs,
                    });
                }
            }
        }
        // The static stage is linear in Delta: solved once per plate at a reference load, then
        // scaled to every load. The solve counts in the first run of the table that needs it,
        // as when the runs went one after the other.
        let mut cache = scene::StaticCache::default();
        let mut prepared = vec![(0usize, 0.0f64); list.len()];
        for (k, job) in list.iter().enumerate() {
            if !quiet && !cache.contains(&job.cfg) {
                eprintln!(
                    "[{}] static preload of the plate at the reference load",
                    job.tag
                );
            }
            match cache.prepare(&job.cfg) {
                Ok(x) => prepared[k] = x,
                Err(e) if e.kind == ErrorKind::InvalidArgument => {
                    return Err(format!("{}: {e}", job.tag))
                }
                // The run then solves the reference load itself, and reports what went wrong.
                Err(_) => {}
            }
        }
        // With several runs at once, those with every bond breakable (several times as long as
        // the others) start first, so that the last runs to finish are short ones; one at a
        // time, the table's order (its rows appear as they are done).
        let mut order: Vec<usize> = (0..list.len()).collect();
        if jobs > 1 {
            order.sort_by_key(|&k| !list[k].cfg.all_breakable());
        }
        let ctx = JobCtx {
            quiet,
            spacing,
            layers,
            threads,
            vtk_dir: &vtk_dir,
            vtk_format,
            cache: &cache,
        };

        println!("{TABLE_HEADER}");
        let _ = std::io::stdout().flush();
        let next = AtomicUsize::new(0);
        let stop = AtomicBool::new(false);
        let mut failures = 0usize;
        let outcome: R<()> = std::thread::scope(|sc| {
            let (tx, rx) = mpsc::channel::<(usize, Outcome)>();
            for _ in 0..jobs {
                let tx = tx.clone();
                let (next, stop, order, list, ctx) = (&next, &stop, &order, &list, &ctx);
                sc.spawn(move || loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&k) = order.get(i) else { break };
                    if tx.send((k, run_job(&list[k], ctx))).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            let mut done: Vec<Option<Run>> = vec![None; list.len()];
            let mut printed = 0usize;
            let mut first_err: Option<String> = None;
            for (k, got) in rx {
                if first_err.is_some() {
                    continue;
                }
                let job = &list[k];
                let res = (|| -> R<()> {
                    if let Some(e) = got.snap_err {
                        return Err(e);
                    }
                    let mut result = match got.result {
                        Ok(r) => r,
                        Err(e) if e.kind == ErrorKind::InvalidArgument => {
                            return Err(format!("{}: {e}", job.tag))
                        }
                        Err(e) => {
                            eprintln!("dlsm: [{}] failed: {e}", job.tag);
                            failures += 1;
                            failed(&job.cfg)
                        }
                    };
                    let (iterations, seconds) = prepared[k];
                    result.static_iterations += iterations;
                    result.static_wall_s += seconds;
                    result.wall_s += seconds;
                    let run = Run {
                        law: job.law,
                        delta: job.delta,
                        result,
                        spacing,
                        layers,
                        law_variable: names.0.clone(),
                        fit_weight: names.1.clone(),
                        fit_update: names.2.clone(),
                        breakable: names.3.clone(),
                        precrack: names.4.clone(),
                        damaged_shear: names.5.clone(),
                        energy_payback: if job.cfg.energy_payback { "on" } else { "off" }.into(),
                        springs: names.6.clone(),
                        rate_window_s: job.cfg.rate_window_seconds(),
                        poisson_ratio: job.cfg.material.poisson_ratio,
                        perturbation: job.cfg.perturbation,
                    };
                    report::write_tip_csv(
                        &out.join(format!("tip_{}.csv", job.file_stem)),
                        &run.result.tip,
                    )?;
                    if job.cfg.all_breakable() {
                        report::write_branches_csv(
                            &out.join(format!("branches_{}.csv", job.file_stem)),
                            &run.result.branch_tips,
                        )?;
                    }
                    if job.want_map {
                        write_maps(&out, &got.maps, &job.tag)?;
                    }
                    done[k] = Some(run);
                    // Rows in the table's order, each as soon as the rows above it are done.
                    while let Some(Some(r)) = done.get(printed) {
                        println!("{}", row_table(r));
                        let _ = std::io::stdout().flush();
                        append(&csv, &report::pmma_row(r))?;
                        append(&extra, &report::extra_row(r))?;
                        printed += 1;
                    }
                    // Charts after every run, so partial results can be looked at.
                    let runs: Vec<Run> = done.iter().flatten().cloned().collect();
                    report::chart_v_vs_w(&out.join("v_vs_W.png"), &runs)?;
                    let of_law: Vec<&Run> = runs.iter().filter(|r| r.law == job.law).collect();
                    report::chart_tip(
                        &out.join(format!("tip_{}.png", report::law_name(job.law))),
                        job.law,
                        &of_law,
                        job.cfg.length,
                    )?;
                    Ok(())
                })();
                if let Err(e) = res {
                    // The runs in progress finish; no new one starts.
                    stop.store(true, Ordering::Relaxed);
                    first_err = Some(e);
                }
            }
            if let (true, None) = (several, &first_err) {
                let runs: Vec<Run> = done.iter().flatten().cloned().collect();
                let ens = report::ensembles(&runs);
                report::write_csv(
                    &out.join("pmma_ensemble.csv"),
                    report::ENSEMBLE_HEADER,
                    ens.iter().map(report::ensemble_row),
                )?;
                println!();
                println!("{ENSEMBLE_TABLE_HEADER}");
                for e in &ens {
                    println!("{}", ensemble_table_row(e));
                }
            }
            match first_err {
                Some(e) => Err(e),
                None => Ok(()),
            }
        });
        outcome?;
        if !quiet {
            eprintln!("dlsm pmma: wrote {}", out.display());
        }
        if failures > 0 {
            return Err(format!("{failures} run(s) failed"));
        }
        Ok(())
    }

    /// eps_yy maps of the Fig. 9 run, on a colour scale common to both times.
    fn write_maps(out: &Path, maps: &[(f64, FieldGrid)], tag: &str) -> R<()> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for (_, g) in maps {
            if let Some((a, b)) = g.quantiles(0.002, 0.998) {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
        if !(hi > lo) {
            lo = 0.0;
            hi = if hi > 0.0 { hi } else { 1e-3 };
        }
        for t_us in EPS_MAP_TIMES_US {
            let path = out.join(format!("eps_yy_{}us.png", report::fmt_decimal(t_us, 0)));
            match maps.iter().find(|(t, _)| (t * 1e6 - t_us).abs() < 1e-6) {
                Some((_, g)) => {
                    let title = format!(
                        "eps_yy (mid layer), RD-F, Delta = 0.16 mm, t = {:.1} us",
                        g.time * 1e6
                    );
                    report::chart_field(&path, &title, g, (lo, hi), "eps_yy (%)")?;
                }
                None => eprintln!(
                    "dlsm: warning: [{tag}] the run ended before t = {t_us} us: no {}",
                    path.display()
                ),
            }
        }
        Ok(())
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(|s| s.as_str()) {
        Some("params") => params(&args[1..]),
        Some("pmma") => pmma::main(&args[1..]),
        Some("bench") => bench(&args[1..]),
        Some("sweep") => sweep::main(&args[1..]),
        Some("calibrate") => calibrate::main(&args[1..]),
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
