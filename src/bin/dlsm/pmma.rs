//! `dlsm pmma`: the paper's PMMA strip tests (Sect. 4-6), one run per (law, load, seed), one
//! after the other or several at once, with the table on stdout, the CSV files and charts in the
//! output folder, and progress on stderr.
//!
//! The steps: the options become `Settings` (a base `PmmaConfig` and the run list's axes); the
//! runs become `Job`s in the table's order; the static preloads are solved once per plate
//! (`StaticCache`); worker threads run the jobs (`run_job`) and hand their `Outcome`s to the
//! main thread, which writes each run's files and prints the table's rows in order (`Table`).

use crate::opts::{
    self, parse_laws, parse_list, Opts, BREAKABLES, DAMAGED_SHEARS, FIT_UPDATES, FIT_WEIGHTS,
    LAW_VARIABLES, ON_OFF, PRECRACKS, R, SHEARS, SPRINGS,
};
use crate::progress::Progress;
use crate::report::{self, FieldGrid, Run};
use dlsm::pmma::{
    self, defaults, eq17_energy, eq1_speed, Event, Perturbation, PmmaConfig, PmmaResult,
    PmmaStatus, StaticCache, TimeStep,
};
use dlsm::{vtk, ErrorKind, LawKind};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

pub const USAGE: &str = "usage: dlsm pmma [options]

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
                              the paper's 10 for RD-F, see docs/validation.md; the paper: 10)
  --out DIR                   output folder (default out)
  --jobs N                    runs at once (default 1; runs with every bond breakable, the
                              longest, then start first)
  --threads N                 threads per run (default: all cores, or the cores / jobs)
  --quiet                     no progress on stderr (else a bar per run on a terminal, a
                              line at every tenth of a run where stderr is not one)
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
                              see docs/validation.md)
  --energy-payback off|on     take the energy the law bonds create back out as kinetic energy,
                              by damping the particles of each creating bond relative to their
                              neighbours (on; a numerical remedy, not the paper's), or not (off,
                              default); energy_paid_pct in pmma_extra.csv says how much
  --springs eq2|plate         k_n and k_s from Eq. 2 with the model-wide alpha (eq2, default,
                              the paper's), or matched so that the modelled plate has PMMA's
                              E and nu in plane stress (plate; two layers: k_s > 0). A thin
                              plate with Eq. 2 is stiffer than PMMA, and its Rayleigh speed
                              (c_rayleigh_m_s in pmma_extra.csv) is above 906 m/s (see
                              docs/validation.md)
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
  --ensemble-ranks            under mpirun (a dlsm built with --features mpi): spread the runs
                              over the ranks, whole runs, one per rank at a time, rank 0 writing
                              every row (without it, `mpirun -np N dlsm pmma` steps each run
                              decomposed over the N ranks; the same rows bit for bit either way)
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
  --checkpoint-every US       save each run's state every US of simulated time to
                              DIR/checkpoints/<law>_<delta>.ckpt (atomically: a kill leaves
                              the last one whole), and each finished run's result to
                              DIR/checkpoints/<law>_<delta>.done
  --resume DIR                continue the runs of DIR (give the options of the interrupted
                              command again): a finished run is read back, not run again; a
                              run with a checkpoint continues from it; the rows come out the
                              same as without the interruption (but for the wall times)
for quick checks only (the paper's plate is 32 x 16 mm with a 4 mm crack):
  --length-mm L --height-mm H --crack-mm C

outputs in DIR: pmma.csv, pmma_extra.csv, tip_<law>_<delta>.csv, v_vs_W.png, tip_<law>.png,
for a run with every bond breakable branches_<law>_<delta>.csv (the tips of the longest branch
on each side of the main crack, with their lengths along their paths), and for an RD-F run at
Delta = 0.16 mm eps_yy_5us.png and eps_yy_25us.png (Fig. 9); with several seeds
pmma_ensemble.csv.
";

/// The output folder without `--out`.
const DEFAULT_OUT: &str = "out";
/// Times (us) of the eps_yy maps of the RD-F run at Delta = 0.16 mm (Fig. 9).
const EPS_MAP_TIMES_US: [f64; 2] = [5.0, 25.0];
/// The load of Fig. 9 (mm).
const EPS_MAP_DELTA_MM: f64 = 0.16;
/// The most seeds one `--seed` may list (a typing error such as 1-100000 is refused).
const MAX_SEEDS: usize = 1000;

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
    "checkpoint-every",
    "resume",
];

const VTK_FORMATS: &[(&str, vtk::Format)] = &[
    ("binary", vtk::Format::Binary),
    ("ascii", vtk::Format::Ascii),
];

const TABLE_HEADER: &str =
    "law   delta_mm   W_N/m  v_exp_m/s v_sim_m/s  error_% arrested branched    status energy_err%   wall_s";

const ENSEMBLE_TABLE_HEADER: &str =
    "law   delta_mm  runs  ok  v_exp_m/s v_mean_m/s  v_sd_m/s  v_se_m/s  error_%  error_se_%";

/// What the options ask for.
struct Settings {
    laws: Vec<LawKind>,
    /// Loads (m).
    deltas: Vec<f64>,
    spacing: f64,
    layers: usize,
    out: PathBuf,
    /// Runs at once, and threads per run.
    jobs: usize,
    threads: usize,
    max_time: f64,
    vtk_every: Option<f64>,
    vtk_format: vtk::Format,
    /// Every run's configuration but its law, load, perturbation and snapshots.
    base: PmmaConfig,
    /// One per seed, or `[None]` without `--seed`.
    perturbations: Vec<Option<Perturbation>>,
    /// `DIR/checkpoints` with `--checkpoint-every` or `--resume`.
    ckpt_dir: Option<PathBuf>,
    /// Simulated time between checkpoints (s; 0: none).
    ckpt_every: f64,
    resume: bool,
}

pub fn main(args: &[String]) -> R<()> {
    let o = Opts::parse_with_flags(args, KNOWN, &["quiet", "ensemble-ranks"])?;
    let ranks = crate::mpi::init()?;
    let ensemble = o.flag("ensemble-ranks");
    if ensemble && !cfg!(feature = "mpi") {
        return Err(
            "--ensemble-ranks needs MPI, and this dlsm was built without it: rebuild \
                    with `cargo build --release --features mpi` and launch it with mpirun"
                .into(),
        );
    }
    let mut s = settings(&o)?;
    if ranks.size > 1 && s.ckpt_dir.is_some() {
        // Every rank would write (or read back) the same checkpoint files.
        return Err(
            "--checkpoint-every and --resume do not run under mpirun with more than one \
                    rank yet"
                .into(),
        );
    }
    // Under mpirun: rank 0 prints and writes the outputs; the other ranks step their share
    // (each run decomposed over every rank, or with --ensemble-ranks whole runs of their own),
    // print nothing and write into a scratch folder they remove at the end.
    let scratch = (ranks.rank > 0).then(|| {
        std::env::temp_dir().join(format!("dlsm-rank{}-{}", ranks.rank, std::process::id()))
    });
    if let Some(dir) = &scratch {
        crate::mpi::silence_stdout();
        s.out = dir.clone();
    }
    if ranks.size > 1 && !ensemble {
        dlsm::pmma::set_distribute_runs(true).map_err(|e| e.to_string())?;
        // Collective steps: one run at a time on every rank.
        s.jobs = 1;
    }
    let progress = Progress::new(o.flag("quiet") || ranks.rank > 0);
    let r = run_main(&s, &progress, &ranks, ensemble);
    if let Some(dir) = &scratch {
        let _ = fs::remove_dir_all(dir);
    }
    r
}

fn run_main(s: &Settings, progress: &Progress, ranks: &crate::mpi::Ranks, ensemble: bool) -> R<()> {
    fs::create_dir_all(&s.out).map_err(|e| format!("cannot create {}: {e}", s.out.display()))?;
    if let Some(dir) = &s.ckpt_dir {
        fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let vtk_dir = s.out.join("vtk");
    if s.vtk_every.is_some() {
        fs::create_dir_all(&vtk_dir)
            .map_err(|e| format!("cannot create {}: {e}", vtk_dir.display()))?;
    }
    let csv = s.out.join("pmma.csv");
    let extra = s.out.join("pmma_extra.csv");
    report::write_csv(&csv, report::PMMA_HEADER, std::iter::empty())?;
    report::write_csv(&extra, report::PMMA_EXTRA_HEADER, std::iter::empty())?;
    let list = jobs(s);
    let (cache, prepared) = prepare(&list, progress)?;
    let ctx = JobCtx {
        progress,
        spacing: s.spacing,
        layers: s.layers,
        threads: s.threads,
        vtk_dir: &vtk_dir,
        vtk_format: s.vtk_format,
        cache: &cache,
        ckpt_dir: s.ckpt_dir.as_deref(),
        ckpt_every: s.ckpt_every,
        resume: s.resume,
    };
    progress.suspend(|| {
        println!("{TABLE_HEADER}");
        let _ = std::io::stdout().flush();
    });
    let mut table = Table {
        s,
        list: &list,
        prepared: &prepared,
        progress,
        csv,
        extra,
        done: vec![None; list.len()],
        printed: 0,
        failures: 0,
    };
    if ensemble && ranks.size > 1 {
        run_ranks(&list, ranks, &ctx, &mut table)?;
    } else {
        run_all(&list, s.jobs, &ctx, &mut table)?;
    }
    progress.note(&format!("dlsm pmma: wrote {}", s.out.display()));
    if table.failures > 0 {
        return Err(format!("{} run(s) failed", table.failures));
    }
    Ok(())
}

/// The options, checked.
fn settings(o: &Opts) -> R<Settings> {
    let laws = parse_laws(o.str("law", "all"))?;
    let deltas: Vec<f64> = match o.get("delta") {
        Some(v) => parse_list("delta", v)?,
        None => opts::default_deltas_mm(),
    }
    .iter()
    .map(|d| d * 1e-3)
    .collect();
    if deltas.is_empty() || deltas.iter().any(|d| !(*d > 0.0) || !d.is_finite()) {
        return Err("--delta needs one or more positive loads in mm".into());
    }
    let spacing = o.f64("spacing-mm", defaults::SPACING_MM)? * 1e-3;
    let layers = o.usize("layers", defaults::LAYERS)?;
    let resume = o.has("resume");
    let out = match (o.get("resume"), o.get("out")) {
        (Some(r), Some(d)) if Path::new(r) != Path::new(d) => {
            return Err(format!(
                "--resume {r} continues the runs of {r}, not of --out {d}"
            ))
        }
        (Some(r), _) => PathBuf::from(r),
        (None, d) => PathBuf::from(d.unwrap_or(DEFAULT_OUT)),
    };
    if resume && !out.join("checkpoints").is_dir() {
        return Err(format!(
            "--resume {}: no checkpoints there (a run with --checkpoint-every writes them)",
            out.display()
        ));
    }
    let ckpt_every = match o.has("checkpoint-every") {
        true => {
            let v = o.f64("checkpoint-every", 0.0)? * 1e-6;
            if !(v > 0.0 && v.is_finite()) {
                return Err("--checkpoint-every must be a positive time in us".into());
            }
            v
        }
        false => 0.0,
    };
    let ckpt_dir = (resume || ckpt_every > 0.0).then(|| out.join("checkpoints"));
    let (jobs, threads) = jobs_and_threads(o, laws.len() * deltas.len())?;
    let dt = time_step(o)?;
    let max_time = o.f64("max-time-us", defaults::MAX_TIME_US)? * 1e-6;
    if !(max_time > 0.0) {
        return Err("--max-time-us must be positive".into());
    }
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
    let vtk_format = o.choice("vtk-format", VTK_FORMATS, vtk::Format::Binary)?;
    let mut base = PmmaConfig::paper(laws[0], deltas[0]);
    base.spacing = spacing;
    base.layers = layers;
    base.dt = dt;
    base.max_time = max_time;
    base.threads = threads;
    plate(o, &mut base)?;
    physics(o, &mut base)?;
    let perturbations = perturbation_option(o, base.spacing)?;
    Ok(Settings {
        laws,
        deltas,
        spacing,
        layers,
        out,
        jobs,
        threads,
        max_time,
        vtk_every,
        vtk_format,
        base,
        perturbations,
        ckpt_dir,
        ckpt_every,
        resume,
    })
}

/// `--jobs` and `--threads`. Default: one run at a time on every core; with `--jobs` alone,
/// the cores shared between the runs. With many cores and small lattices, runs at once scale
/// where one run's threads do not (docs/performance.md).
fn jobs_and_threads(o: &Opts, n_runs: usize) -> R<(usize, usize)> {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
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
    Ok((jobs.min(n_runs), threads))
}

/// `--dt-us X` or `--dt-frac F` (default `defaults::DT_FRAC` of the critical step).
fn time_step(o: &Opts) -> R<TimeStep> {
    let dt = match (o.has("dt-us"), o.has("dt-frac")) {
        (true, true) => return Err("give --dt-us or --dt-frac, not both".into()),
        (true, false) => TimeStep::Fixed(o.f64("dt-us", 0.0)? * 1e-6),
        (false, _) => TimeStep::FractionOfCritical(o.f64("dt-frac", defaults::DT_FRAC)?),
    };
    match dt {
        TimeStep::Fixed(x) | TimeStep::FractionOfCritical(x) if !(x > 0.0 && x.is_finite()) => {
            Err("the time step must be positive".into())
        }
        TimeStep::FractionOfCritical(f) if f > 1.0 => {
            Err(format!("--dt-frac {f} is above the critical step"))
        }
        _ => Ok(dt),
    }
}

/// The plate (`--length-mm`, `--height-mm`, `--crack-mm`) and the speed-fit window
/// (`--window-mm`, default 0.25 and 0.875 of the length) onto `base`.
fn plate(o: &Opts, base: &mut PmmaConfig) -> R<()> {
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
    base.window = match o.get("window-mm") {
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
    Ok(())
}

/// The material, the law, the fit and the springs onto `base`.
fn physics(o: &Opts, base: &mut PmmaConfig) -> R<()> {
    base.material = dlsm::Material::pmma();
    base.material.poisson_ratio = o.f64("poisson", base.material.poisson_ratio)?;
    if !(base.material.poisson_ratio > -1.0 && base.material.poisson_ratio < 0.5) {
        return Err("--poisson must lie in (-1, 0.5)".into());
    }
    opts::law_options(o, base)?;
    if let Some(v) = o.get("rate-rdf") {
        let r = parse_list("rate-rdf", v)?;
        if r.len() != 4 || r.iter().any(|x| !(*x > 0.0 && x.is_finite())) {
            return Err("--rate-rdf needs four positive numbers U,K,ETA,XI".into());
        }
        base.rate_rdf.udot_ref_u = r[0];
        base.rate_rdf.udot_ref_k = r[1];
        base.rate_rdf.eta = r[2];
        base.rate_rdf.xi = r[3];
    }
    base.fit_update = o.choice("fit-update", FIT_UPDATES, defaults::FIT_UPDATE)?;
    base.breakable = o.choice("breakable", BREAKABLES, defaults::BREAKABLE)?;
    base.precrack = o.choice("precrack", PRECRACKS, defaults::PRECRACK)?;
    base.shear = o.choice("shear", SHEARS, defaults::SHEAR)?;
    Ok(())
}

/// `--seed LIST` (whole numbers >= 1, and ranges A-B, comma separated) and `--perturb F`
/// (a fraction of the spacing, default `defaults::PERTURB`): one perturbation per seed, in
/// the order given, or none without `--seed`.
fn perturbation_option(o: &Opts, spacing: f64) -> R<Vec<Option<Perturbation>>> {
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
    let f = o.f64("perturb", defaults::PERTURB)?;
    if !(f.is_finite() && f > 0.0 && f <= 0.01) {
        return Err(format!(
            "--perturb must be a fraction of the spacing in (0, 0.01], got {f}"
        ));
    }
    Ok(seeds
        .into_iter()
        .map(|seed| {
            Some(Perturbation {
                seed,
                amplitude: f * spacing,
            })
        })
        .collect())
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
    // Merge requests at the same time: the run hands one snapshot per requested time.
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

/// One (law, load, seed) run of `dlsm pmma`.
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

/// The runs in the table's order: law by law, load by load, and with several seeds each load
/// once per seed (seed by seed), the files of each run ending in _s<seed>; the eps_yy maps are
/// the first seed's.
fn jobs(s: &Settings) -> Vec<Job> {
    let several = s.perturbations.len() > 1;
    let mut list: Vec<Job> = Vec::new();
    for &law in &s.laws {
        for &delta in &s.deltas {
            for (n, &perturbation) in s.perturbations.iter().enumerate() {
                let mut cfg = s.base.clone();
                cfg.law = law;
                cfg.delta = delta;
                cfg.perturbation = perturbation;
                let want_map =
                    n == 0 && law == LawKind::RdF && (delta * 1e3 - EPS_MAP_DELTA_MM).abs() < 1e-9;
                let reqs = requests(s.vtk_every, s.max_time, want_map);
                cfg.snapshot_times = reqs.iter().map(|q| q.t).collect();
                let mut tag = format!("{} {}", report::law_name(law), report::fmt_delta_mm(delta));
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
    list
}

/// The static stage is linear in Delta: solved once per plate at a reference load, then
/// scaled to every load. The solve counts in the first run of the table that needs it, as
/// when the runs went one after the other: its (iterations, seconds) per job.
fn prepare(list: &[Job], progress: &Progress) -> R<(StaticCache, Vec<(usize, f64)>)> {
    let mut cache = StaticCache::default();
    let mut prepared = vec![(0usize, 0.0f64); list.len()];
    for (k, job) in list.iter().enumerate() {
        if !cache.contains(&job.cfg) {
            progress.note(&format!(
                "[{}] static preload of the plate at the reference load",
                job.tag
            ));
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
    Ok((cache, prepared))
}

/// What every run shares.
struct JobCtx<'a> {
    progress: &'a Progress,
    spacing: f64,
    layers: usize,
    threads: usize,
    vtk_dir: &'a Path,
    vtk_format: vtk::Format,
    cache: &'a StaticCache,
    ckpt_dir: Option<&'a Path>,
    ckpt_every: f64,
    resume: bool,
}

/// What one run hands back to the thread that writes the outputs.
struct Outcome {
    result: dlsm::Result<PmmaResult>,
    /// Read back from a finished run's `.done` file (`--resume`), not run now.
    read_back: bool,
    maps: Vec<(f64, FieldGrid)>,
    snap_err: Option<String>,
}

/// Runs the jobs on `jobs` worker threads and hands each outcome to `table` as it comes. With
/// several runs at once, those with every bond breakable (several times as long as the others)
/// start first, so that the last runs to finish are short ones; one at a time, the table's
/// order (its rows appear as they are done). After an error the runs in progress finish and no
/// new one starts.
fn run_all(list: &[Job], jobs: usize, ctx: &JobCtx, table: &mut Table) -> R<()> {
    let mut order: Vec<usize> = (0..list.len()).collect();
    if jobs > 1 {
        order.sort_by_key(|&k| !list[k].cfg.all_breakable());
    }
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    std::thread::scope(|sc| {
        let (tx, rx) = mpsc::channel::<(usize, Outcome)>();
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, stop, order) = (&next, &stop, &order);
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
        let mut first_err: Option<String> = None;
        for (k, got) in rx {
            if first_err.is_some() {
                continue;
            }
            if let Err(e) = table.take(k, got) {
                stop.store(true, Ordering::Relaxed);
                first_err = Some(e);
            }
        }
        match first_err {
            Some(e) => Err(e),
            None => table.finish(),
        }
    })
}

/// `--ensemble-ranks` under mpirun: rank r runs the jobs k with k mod size = r, one at a time
/// (its eps_yy maps and VTK files stay on that rank and are not written); the others send each
/// result to rank 0, which writes every row in the table's order once all have come.
#[cfg(feature = "mpi")]
fn run_ranks(list: &[Job], ranks: &crate::mpi::Ranks, ctx: &JobCtx, table: &mut Table) -> R<()> {
    let mine = (0..list.len()).filter(|k| k % ranks.size == ranks.rank);
    let encode = |r: &dlsm::Result<PmmaResult>| match r {
        Ok(r) => [&[0u8][..], &pmma::result_bytes(r)].concat(),
        Err(e) => [&[1u8][..], e.message.as_bytes()].concat(),
    };
    let decode = |b: Vec<u8>| match b.split_first() {
        Some((0, rest)) => pmma::result_from_bytes(rest),
        Some((_, rest)) => Err(dlsm::Error::state(
            String::from_utf8_lossy(rest).into_owned(),
        )),
        None => Err(dlsm::Error::state("an empty result message")),
    };
    let mut first_err = None;
    for k in mine {
        let got = run_job(&list[k], ctx);
        if ranks.rank > 0 {
            crate::mpi::send_to_root(&encode(&got.result));
        } else if let Err(e) = table.take(k, got) {
            first_err.get_or_insert(e);
        }
    }
    if ranks.rank == 0 {
        for k in (0..list.len()).filter(|k| k % ranks.size != 0) {
            let got = Outcome {
                result: decode(crate::mpi::receive_from(k % ranks.size)),
                read_back: false,
                maps: Vec::new(),
                snap_err: None,
            };
            if let Err(e) = table.take(k, got) {
                first_err.get_or_insert(e);
            }
        }
    }
    match first_err {
        Some(e) => Err(e),
        None if ranks.rank == 0 => table.finish(),
        None => Ok(()),
    }
}

#[cfg(not(feature = "mpi"))]
fn run_ranks(_: &[Job], _: &crate::mpi::Ranks, _: &JobCtx, _: &mut Table) -> R<()> {
    Err("--ensemble-ranks needs a dlsm built with MPI".into())
}

/// One run, its VTK snapshots written as they come (its own files), its progress reported.
fn run_job(job: &Job, ctx: &JobCtx) -> Outcome {
    let tag = &job.tag;
    let ckpt = ctx
        .ckpt_dir
        .map(|d| d.join(format!("{}.ckpt", job.file_stem)));
    if let (true, Some(dir)) = (ctx.resume, ctx.ckpt_dir) {
        let done = dir.join(format!("{}.done", job.file_stem));
        if done.exists() {
            ctx.progress.note(&format!(
                "[{tag}] finished before: read back from {}",
                done.display()
            ));
            let result = fs::read(&done)
                .map_err(|e| dlsm::Error::invalid(format!("cannot read {}: {e}", done.display())))
                .and_then(|b| pmma::result_from_bytes(&b));
            return Outcome {
                result,
                read_back: true,
                maps: Vec::new(),
                snap_err: None,
            };
        }
        if let Some(p) = ckpt.as_ref().filter(|p| p.exists()) {
            ctx.progress
                .note(&format!("[{tag}] resumed from {}", p.display()));
        }
    }
    let mut cfg = job.cfg.clone();
    cfg.threads = ctx.threads;
    ctx.progress.note(&format!(
        "[{tag}] static preload, then dynamics (spacing {} mm, {} layer(s), {} thread(s))",
        ctx.spacing * 1e3,
        ctx.layers,
        ctx.threads
    ));
    let mut bar = ctx.progress.run(tag, &cfg);
    let mut next = 0usize;
    let mut maps: Vec<(f64, FieldGrid)> = Vec::new();
    let mut snap_err: Option<String> = None;
    let mut observer = |ev: Event| match ev {
        Event::Progress {
            t,
            tip,
            steps_per_s,
            ..
        } => bar.update(t, tip, steps_per_s),
        Event::Snapshot { t, model } => {
            // The run hands one snapshot per requested time, in ascending order, at the end
            // of the first block of 10 steps that reaches it; a resumed run does not hand
            // those before its checkpoint again: requests older than this block are passed.
            while job
                .reqs
                .get(next)
                .is_some_and(|q| q.t < t - 10.5 * model.dt())
            {
                next += 1;
            }
            let Some(q) = job.reqs.get(next) else { return };
            next += 1;
            if q.vtk && snap_err.is_none() {
                let path = ctx.vtk_dir.join(format!(
                    "{}_{}.vtk",
                    job.file_stem,
                    report::fmt_decimal(q.t * 1e6, 0)
                ));
                snap_err = write_vtk(&path, tag, t, model, ctx.vtk_format).err();
            }
            if q.eps_map {
                maps.push((q.t, mid_layer_eps_yy(model, t)));
            }
        }
    };
    let ck = ckpt.as_ref().map(|path| pmma::Checkpoints {
        path,
        every: ctx.ckpt_every,
        resume: ctx.resume,
    });
    let result = pmma::run_checkpointed(&cfg, ctx.cache, &mut observer, ck.as_ref());
    bar.finish();
    Outcome {
        result,
        read_back: false,
        maps,
        snap_err,
    }
}

/// One VTK snapshot of the particles and the broken bonds (`Model::write_vtk`, the writer of
/// the C API's `dlsm_lattice_write_vtk`).
fn write_vtk(
    path: &Path,
    tag: &str,
    t: f64,
    model: &mut dlsm::Model,
    format: vtk::Format,
) -> R<()> {
    let title = format!("dlsm pmma {tag} t = {:.3} us", t * 1e6);
    model
        .write_vtk(path, &title, t, format)
        .map_err(|e| e.to_string())
}

fn mid_layer_eps_yy(m: &mut dlsm::Model, t: f64) -> FieldGrid {
    let d = m.lattice().spacing;
    let nz = m.lattice().dims.map(|x| x[2]).unwrap_or(1);
    let z = ((nz - 1) / 2) as f64 * d;
    let eyy: Vec<f64> = m.strains().iter().map(|e| e[1]).collect();
    FieldGrid::from_layer(m.positions(), &eyy, d, z, t)
}

/// The outputs as the runs finish: each run's files, the table's rows and the CSV rows in the
/// table's order, the charts after every run (so partial results can be looked at).
struct Table<'a> {
    s: &'a Settings,
    list: &'a [Job],
    /// Each job's share of the static reference solve: (iterations, seconds).
    prepared: &'a [(usize, f64)],
    progress: &'a Progress,
    csv: PathBuf,
    extra: PathBuf,
    done: Vec<Option<Run>>,
    /// Rows printed so far.
    printed: usize,
    /// Runs that failed with an error (their rows say `error`).
    failures: usize,
}

impl Table<'_> {
    /// The outcome of job `k`.
    fn take(&mut self, k: usize, got: Outcome) -> R<()> {
        let job = &self.list[k];
        if let Some(e) = got.snap_err {
            return Err(e);
        }
        let (mut result, failed) = match got.result {
            Ok(r) => {
                if let (Some(dir), false) = (&self.s.ckpt_dir, got.read_back) {
                    // The result as the run gave it, before this table adds its share of the
                    // static solve (added again when it is read back); then the run's
                    // checkpoint is no longer needed.
                    let done = dir.join(format!("{}.done", job.file_stem));
                    dlsm::model::checkpoint::write_atomic(&done, &pmma::result_bytes(&r))
                        .map_err(|e| format!("cannot write {}: {e}", done.display()))?;
                    let _ = fs::remove_file(dir.join(format!("{}.ckpt", job.file_stem)));
                }
                (r, false)
            }
            Err(e) if e.kind == ErrorKind::InvalidArgument => {
                return Err(format!("{}: {e}", job.tag))
            }
            Err(e) => {
                self.progress
                    .warn(&format!("dlsm: [{}] failed: {e}", job.tag));
                self.failures += 1;
                (failed_result(&job.cfg), true)
            }
        };
        let (iterations, seconds) = self.prepared[k];
        result.static_iterations += iterations;
        result.static_wall_s += seconds;
        result.wall_s += seconds;
        let run = self.run_of(job, result, failed);
        let out = &self.s.out;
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
            write_maps(out, &got.maps, &job.tag, self.progress)?;
        }
        self.done[k] = Some(run);
        // Rows in the table's order, each as soon as the rows above it are done.
        while let Some(Some(r)) = self.done.get(self.printed) {
            self.progress.suspend(|| {
                println!("{}", row_table(r));
                let _ = std::io::stdout().flush();
            });
            append(&self.csv, &report::pmma_row(r))?;
            append(&self.extra, &report::extra_row(r))?;
            self.printed += 1;
        }
        let runs: Vec<Run> = self.done.iter().flatten().cloned().collect();
        report::chart_v_vs_w(&out.join("v_vs_W.png"), &runs)?;
        let of_law: Vec<&Run> = runs.iter().filter(|r| r.law == job.law).collect();
        report::chart_tip(
            &out.join(format!("tip_{}.png", report::law_name(job.law))),
            job.law,
            &of_law,
            job.cfg.length,
        )?;
        Ok(())
    }

    /// A finished run with the settings the CSV files echo, by their option names.
    fn run_of(&self, job: &Job, result: PmmaResult, failed: bool) -> Run {
        let c = &job.cfg;
        Run {
            law: job.law,
            delta: job.delta,
            result,
            failed,
            spacing: self.s.spacing,
            layers: self.s.layers,
            law_variable: opts::name_of(LAW_VARIABLES, c.law_variable).into(),
            fit_weight: opts::name_of(FIT_WEIGHTS, c.fit_weight).into(),
            fit_update: opts::name_of(FIT_UPDATES, c.fit_update).into(),
            breakable: opts::name_of(BREAKABLES, c.breakable).into(),
            precrack: opts::name_of(PRECRACKS, c.precrack).into(),
            damaged_shear: opts::name_of(DAMAGED_SHEARS, c.damaged_shear).into(),
            energy_payback: opts::name_of(ON_OFF, c.energy_payback).into(),
            springs: opts::name_of(SPRINGS, c.springs).into(),
            rate_window_s: c.rate_window_seconds(),
            poisson_ratio: c.material.poisson_ratio,
            perturbation: c.perturbation,
        }
    }

    /// With several seeds, each load's ensemble: pmma_ensemble.csv and a second table.
    fn finish(&self) -> R<()> {
        if self.s.perturbations.len() < 2 {
            return Ok(());
        }
        let runs: Vec<Run> = self.done.iter().flatten().cloned().collect();
        let ens = report::ensembles(&runs);
        report::write_csv(
            &self.s.out.join("pmma_ensemble.csv"),
            report::ENSEMBLE_HEADER,
            ens.iter().map(report::ensemble_row),
        )?;
        self.progress.suspend(|| {
            println!();
            println!("{ENSEMBLE_TABLE_HEADER}");
            for e in &ens {
                println!("{}", ensemble_table_row(e));
            }
        });
        Ok(())
    }
}

/// A result for a run that failed with an error: no numbers, and its `status` a placeholder
/// (its `Run` is marked `failed`, and the CSV files and the table say `error`).
fn failed_result(cfg: &PmmaConfig) -> PmmaResult {
    let w = eq17_energy(cfg.material.youngs_modulus, cfg.delta, cfg.height);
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
        v_exp: eq1_speed(w),
        v_sim: f64::NAN,
        v_front: f64::NAN,
        v_path: f64::NAN,
        v_path_front: f64::NAN,
        final_path: f64::NAN,
        arrested: false,
        branched: false,
        branching: Default::default(),
        branch_tips: Vec::new(),
        branches: [pmma::BranchRun {
            length: f64::NAN,
            ..pmma::BranchRun::NONE
        }; 2],
        status: PmmaStatus::Ok,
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

/// Add a row to a CSV file: the file is written again whole at a temporary name and renamed
/// (`report::write_atomically`), so a killed run leaves its rows complete.
fn append(path: &Path, line: &str) -> R<()> {
    let mut text =
        fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    text.push_str(line);
    text.push('\n');
    report::write_atomically(path, |tmp| {
        fs::write(tmp, &text).map_err(|e| format!("cannot write {}: {e}", path.display()))
    })
}

/// One line of the table on stdout.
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
        run.status(),
        report::fmt_fixed(r.energy_error_pct, 2),
        report::fmt_fixed(r.wall_s, 1),
    )
}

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

/// eps_yy maps of the Fig. 9 run, on a colour scale common to both times.
fn write_maps(out: &Path, maps: &[(f64, FieldGrid)], tag: &str, progress: &Progress) -> R<()> {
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
            None => progress.warn(&format!(
                "dlsm: warning: [{tag}] the run ended before t = {t_us} us: no {}",
                path.display()
            )),
        }
    }
    Ok(())
}
