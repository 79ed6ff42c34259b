//! `dlsm sweep`: crack speed against run time over particle spacing, thickness layers and time
//! step, for one law at a few loads: a CSV row per run, a Pareto chart, the cheapest
//! configuration within a tolerance of the finest run, and the observed convergence orders.

use crate::opts::{self, parse_laws, parse_list, Opts, R};
use crate::progress::Progress;
use crate::report::{self, SweepPoint};
use dlsm::pmma::{self, defaults, Event, PmmaConfig, TimeStep};
use dlsm::LawKind;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const USAGE: &str = "usage: dlsm sweep [options]

Speed against accuracy on the PMMA plate: one run per (load, spacing, layers, time step), every
combination of the lists, one thread each, then the error of each run's crack speed against the
finest run (smallest spacing, most layers, smallest time step) of its load and against Eq. 1.

options:
  --law ri|rdp|rdf            the law (default rdf)
  --delta MM[,MM...]          loads (default 0.10,0.16)
  --spacing-mm D[,D...]       spacings (default 0.4,0.2,0.1)
  --layers N[,N...]           layer counts (default 1,2,4,10)
  --dt LIST                   time steps: a number is in us, `Fcrit` a fraction of the critical
                              step (default 0.01,0.02,0.9crit)
  --law-variable norm|normal|tensile-norm
                              the law's u (default tensile-norm, as dlsm pmma)
  --fit-weight binary|fade|ultimate
                              a damaged bond's weight in the strain fit (default ultimate, as
                              dlsm pmma)
  --damaged-shear same|squared|off
                              a softening bond's shear spring (default off, as dlsm pmma)
  --energy-payback off|on     take the energy the law bonds create back out (default off;
                              dlsm pmma)
  --springs eq2|plate         k_n, k_s from Eq. 2 (default) or matched to the plate (dlsm pmma)
  --rate-window shear|instant|US
                              the bonds' rate filter (default shear: d / c_S; dlsm pmma)
  --tolerance-pct P           accuracy asked of the cheapest configuration (default 3)
  --delta2 X                  one delta_2 for every spacing instead of the rule below, so a
                              series in d changes d alone (where Eqs. 12-14 need a larger
                              delta_2 the run is listed `infeasible`)
  --max-particles-all N       skip runs with every bond breakable (Delta = 0.16 mm) above about
                              N particles (default 60000; status `skipped`): the law pass over
                              every bond makes their step 3-4x the cost of a plain one
  --max-time-us T             longest simulated time per run (default 250)
  --out DIR                   output folder (default out/sweep)
  --length-mm L --height-mm H --crack-mm C   a smaller plate, for quick checks only
  --from-csv A.csv[,B.csv]    summarise earlier sweeps (merged) instead of running: errors, the
                              cheapest configuration, orders, CSV and chart anew
  --quiet                     no progress on stderr (else a bar per run on a terminal, a
                              line at every tenth of a run where stderr is not one)

delta_2: the paper's 0.536 where Eqs. 12-14 allow it, else the midpoint between the smallest
feasible value and 1 (0.80 at 0.2 mm); at 0.4 mm no delta_2 < 1 exists: those runs are listed
with status `infeasible`.

The speed compared is the fitted tip speed (v_sim of dlsm pmma), except where every bond may
break: there the crack links up with cracks that broke ahead of it and the front's own speed
(v_front) is compared. Both are in the CSV.

outputs in DIR: sweep.csv, sweep.png (Pareto chart).
";

/// The sweep's CSV header.
pub const HEADER: &str =
    "law,delta_mm,spacing_mm,layers,dt_us,dt_label,delta2,particles,steps,wall_s,static_s,\
v_sim_m_s,v_exp_m_s,err_vs_finest_pct,err_vs_eq1_pct,status,energy_error_pct,v_fit_m_s,v_front_m_s";

#[derive(Clone)]
struct Row {
    delta: f64,
    spacing: f64,
    layers: usize,
    dt_label: String,
    dt: f64,
    delta2: f64,
    particles: usize,
    steps: u64,
    wall_s: f64,
    static_s: f64,
    /// The speed compared: `v_fit`, or `v_front` when every bond may break (see USAGE).
    v_sim: f64,
    v_fit: f64,
    v_front: f64,
    v_exp: f64,
    status: String,
    energy_err: f64,
    err_finest: f64,
}

#[derive(Clone, Copy)]
enum Dt {
    Us(f64),
    Crit(f64),
}

fn parse_dt(v: &str) -> R<Vec<(String, Dt)>> {
    let mut out = Vec::new();
    for s in v.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let d = if let Some(f) = s.strip_suffix("crit") {
            let f: f64 = f
                .parse()
                .map_err(|_| format!("--dt: `{s}` is not a fraction of critical"))?;
            if !(f > 0.0 && f <= 1.0) {
                return Err(format!("--dt: {s}: the fraction must lie in (0, 1]"));
            }
            Dt::Crit(f)
        } else {
            let us: f64 = s
                .parse()
                .map_err(|_| format!("--dt: `{s}` is not a number of us"))?;
            if !(us > 0.0 && us.is_finite()) {
                return Err(format!("--dt: {s} must be positive"));
            }
            Dt::Us(us)
        };
        out.push((s.to_string(), d));
    }
    if out.is_empty() {
        return Err("--dt needs at least one time step".into());
    }
    Ok(out)
}

fn f(x: f64, dec: usize) -> String {
    if x.is_finite() {
        format!("{x:.dec$}")
    } else {
        "nan".into()
    }
}

/// Rows of a sweep.csv written earlier.
fn read_rows(path: &str) -> R<Vec<Row>> {
    let text = fs::read_to_string(path).map_err(|e| format!("--from-csv {path}: {e}"))?;
    let mut lines = text.lines();
    let keys: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |k: &str| {
        keys.iter()
            .position(|x| *x == k)
            .ok_or(format!("{path}: no column {k}"))
    };
    let idx: Vec<usize> = [
        "delta_mm",
        "spacing_mm",
        "layers",
        "dt_us",
        "dt_label",
        "delta2",
        "particles",
        "steps",
        "wall_s",
        "static_s",
        "v_sim_m_s",
        "v_exp_m_s",
        "status",
        "energy_error_pct",
        "v_fit_m_s",
        "v_front_m_s",
    ]
    .iter()
    .map(|k| col(k))
    .collect::<R<_>>()?;
    let mut rows = Vec::new();
    for l in lines.filter(|l| !l.is_empty()) {
        let v: Vec<&str> = l.split(',').collect();
        if v.len() != keys.len() {
            return Err(format!(
                "{path}: row `{l}` has {} fields, the header {}",
                v.len(),
                keys.len()
            ));
        }
        let num = |i: usize| v[idx[i]].parse::<f64>().unwrap_or(f64::NAN);
        rows.push(Row {
            delta: num(0),
            spacing: num(1),
            layers: num(2) as usize,
            dt: num(3) * 1e-6,
            dt_label: v[idx[4]].to_string(),
            delta2: num(5),
            particles: num(6) as usize,
            steps: num(7) as u64,
            wall_s: num(8),
            static_s: num(9),
            v_sim: num(10),
            v_exp: num(11),
            status: v[idx[12]].to_string(),
            energy_err: num(13),
            v_fit: num(14),
            v_front: num(15),
            err_finest: f64::NAN,
        });
    }
    Ok(rows)
}

/// Observed order p of v(h) = v0 + C h^p from three (h, v) samples (h ascending), by bisection
/// on the ratio of successive differences; None when the differences are not monotone.
fn order(s: &[(f64, f64)]) -> Option<f64> {
    if s.len() < 3 {
        return None;
    }
    let (h1, v1) = s[0];
    let (h2, v2) = s[1];
    let (h3, v3) = s[2];
    let r = (v3 - v2) / (v2 - v1);
    if !(r.is_finite() && r > 0.0) {
        return None;
    }
    let g = |p: f64| (h3.powf(p) - h2.powf(p)) / (h2.powf(p) - h1.powf(p)) - r;
    let (mut lo, mut hi) = (0.05, 8.0);
    if g(lo) * g(hi) > 0.0 {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if g(lo) * g(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// What the options ask for.
struct Sweep {
    law: LawKind,
    /// Loads (mm), spacings (mm), layer counts and time steps: every combination runs.
    deltas: Vec<f64>,
    spacings: Vec<f64>,
    layers: Vec<usize>,
    dts: Vec<(String, Dt)>,
    tol: f64,
    /// One delta_2 for every spacing (`--delta2`), instead of `delta2_for_spacing`'s rule.
    delta2: Option<f64>,
    max_time: f64,
    max_all: usize,
    quiet: bool,
    out: PathBuf,
}

const KNOWN: &[&str] = &[
    "law",
    "delta",
    "spacing-mm",
    "layers",
    "dt",
    "law-variable",
    "tolerance-pct",
    "delta2",
    "fit-weight",
    "damaged-shear",
    "energy-payback",
    "springs",
    "rate-window",
    "max-time-us",
    "out",
    "max-particles-all",
    "from-csv",
    "length-mm",
    "height-mm",
    "crack-mm",
];

pub fn main(args: &[String]) -> R<()> {
    let o = Opts::parse_with_flags(args, KNOWN, &["quiet"])?;
    let mut sw = settings(&o)?;
    // Checked before anything runs: a bad option fails at once.
    opts::law_options(&o, &mut PmmaConfig::paper(sw.law, 1e-4))?;
    let progress = Progress::new(sw.quiet);
    fs::create_dir_all(&sw.out).map_err(|e| format!("cannot create {}: {e}", sw.out.display()))?;
    print_header();
    let mut rows = match o.get("from-csv") {
        Some(files) => earlier_rows(files, &mut sw)?,
        None => run_rows(&o, &sw, &progress)?,
    };
    errors_against_finest(&mut rows, &sw.deltas);
    let csv = sw.out.join("sweep.csv");
    write_rows(&csv, sw.law, &rows)?;
    print_cheapest(&rows, &sw.deltas, sw.tol);
    print_orders(&rows, &sw.deltas);
    let png = sw.out.join("sweep.png");
    chart(&png, sw.law, &rows)?;
    eprintln!("dlsm sweep: wrote {} and {}", csv.display(), png.display());
    Ok(())
}

/// The options, checked.
fn settings(o: &Opts) -> R<Sweep> {
    let laws = parse_laws(o.str("law", "rdf"))?;
    if laws.len() != 1 {
        return Err("--law takes one law (ri, rdp or rdf)".into());
    }
    let deltas = parse_list("delta", o.str("delta", "0.10,0.16"))?;
    let spacings = parse_list("spacing-mm", o.str("spacing-mm", "0.4,0.2,0.1"))?;
    let layers: Vec<usize> = o
        .str("layers", "1,2,4,10")
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<usize>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or_else(|| format!("--layers: `{s}` is not a positive count"))
        })
        .collect::<R<_>>()?;
    let dts = parse_dt(o.str("dt", "0.01,0.02,0.9crit"))?;
    let tol = o.f64("tolerance-pct", 3.0)?;
    // One delta_2 for every spacing (where Eqs. 12-14 allow it), so a series in d changes
    // nothing but d.
    let delta2: Option<f64> = if o.has("delta2") {
        let x = o.f64("delta2", f64::NAN)?;
        if !(x > 0.0 && x < 1.0) {
            return Err(format!("--delta2: {x} is not in (0, 1)"));
        }
        Some(x)
    } else {
        None
    };
    let max_time = o.f64("max-time-us", defaults::MAX_TIME_US)? * 1e-6;
    if deltas.iter().chain(&spacings).any(|x| !(*x > 0.0)) || !(tol > 0.0 && max_time > 0.0) {
        return Err("loads, spacings, tolerance and max time must be positive".into());
    }
    Ok(Sweep {
        law: laws[0],
        deltas,
        spacings,
        layers,
        dts,
        tol,
        delta2,
        max_time,
        max_all: o.usize("max-particles-all", 60_000)?,
        quiet: o.flag("quiet"),
        out: PathBuf::from(o.str("out", "out/sweep")),
    })
}

fn print_header() {
    println!(
        "{:>6} {:>7} {:>6} {:>9} {:>9} {:>6} {:>9} {:>8} {:>8} {:>9} {:>11}",
        "delta",
        "d_mm",
        "layers",
        "dt",
        "particles",
        "delta2",
        "v_sim",
        "wall_s",
        "err_eq1%",
        "status",
        "energy_err%"
    );
}

/// `--from-csv`: the rows of earlier sweeps, merged (a configuration run twice counts once,
/// the first file's row), and the sweep's loads, spacings and layers taken from them.
fn earlier_rows(files: &str, sw: &mut Sweep) -> R<Vec<Row>> {
    let mut rows: Vec<Row> = Vec::new();
    for path in files.split(',').filter(|s| !s.is_empty()) {
        for r in read_rows(path)? {
            let same = |q: &Row| {
                (q.delta, q.spacing, q.layers, &q.dt_label)
                    == (r.delta, r.spacing, r.layers, &r.dt_label)
            };
            if !rows.iter().any(same) {
                rows.push(r);
            }
        }
    }
    let uniq = |v: Vec<f64>| {
        let mut v = v;
        v.sort_by(|a, b| a.total_cmp(b));
        v.dedup();
        v
    };
    sw.deltas = uniq(rows.iter().map(|r| r.delta).collect());
    sw.spacings = uniq(rows.iter().map(|r| r.spacing).collect());
    sw.layers = uniq(rows.iter().map(|r| r.layers as f64).collect())
        .into_iter()
        .map(|l| l as usize)
        .collect();
    Ok(rows)
}

/// Every combination, one run each, its row printed as it is done.
fn run_rows(o: &Opts, sw: &Sweep, progress: &Progress) -> R<Vec<Row>> {
    let mut rows: Vec<Row> = Vec::new();
    for &delta_mm in &sw.deltas {
        for &d_mm in &sw.spacings {
            for &nl in &sw.layers {
                for (label, dt) in &sw.dts {
                    let mut cfg = PmmaConfig::paper(sw.law, delta_mm * 1e-3);
                    cfg.spacing = d_mm * 1e-3;
                    cfg.layers = nl;
                    cfg.threads = 1;
                    cfg.max_time = sw.max_time;
                    opts::law_options(o, &mut cfg)?;
                    if let Some(x) = sw.delta2 {
                        cfg.delta2 = x;
                    }
                    opts::plate_options(o, &mut cfg)?;
                    cfg.dt = match *dt {
                        Dt::Us(us) => TimeStep::Fixed(us * 1e-6),
                        Dt::Crit(f) => TimeStep::FractionOfCritical(f),
                    };
                    let row = run_one(sw, &mut cfg, (delta_mm, d_mm, label), progress);
                    print_row(&row);
                    rows.push(row);
                }
            }
        }
    }
    Ok(rows)
}

/// One configuration's row: its run, or why it did not run (`skipped`, `infeasible`, `failed`).
/// `delta_mm` and `d_mm` are the load and spacing as listed.
fn run_one(
    sw: &Sweep,
    cfg: &mut PmmaConfig,
    (delta_mm, d_mm, label): (f64, f64, &str),
    progress: &Progress,
) -> Row {
    let nl = cfg.layers;
    let mut row = Row {
        delta: delta_mm,
        spacing: d_mm,
        layers: nl,
        dt_label: label.to_string(),
        dt: f64::NAN,
        delta2: f64::NAN,
        particles: 0,
        steps: 0,
        wall_s: f64::NAN,
        static_s: f64::NAN,
        v_sim: f64::NAN,
        v_fit: f64::NAN,
        v_front: f64::NAN,
        v_exp: pmma::eq1_speed(pmma::eq17_energy(
            cfg.material.youngs_modulus,
            cfg.delta,
            cfg.height,
        )),
        status: String::new(),
        energy_err: f64::NAN,
        err_finest: f64::NAN,
    };
    // Particles, as pmma::build makes them.
    let nx = (cfg.length / cfg.spacing).round() as usize;
    let ny = (cfg.height / cfg.spacing).round() as usize;
    let estimate = nx * ny * nl;
    match pmma::delta2_for_spacing(cfg, cfg.spacing) {
        _ if cfg.all_breakable() && estimate > sw.max_all => {
            row.status = "skipped".into();
        }
        Err(e) => {
            progress.note(&format!("dlsm sweep: d = {d_mm} mm: {e}"));
            row.status = "infeasible".into();
        }
        Ok(d2) if sw.delta2.is_some_and(|x| x != d2) => {
            progress.note(&format!(
                "dlsm sweep: d = {d_mm} mm: --delta2 {} does not solve Eqs. 12-14 here",
                cfg.delta2
            ));
            row.status = "infeasible".into();
        }
        Ok(d2) => {
            cfg.delta2 = d2;
            row.delta2 = d2;
            let tag = format!("{delta_mm} mm, d {d_mm} mm, {nl} layers, dt {label}");
            let mut bar = progress.run(&tag, cfg);
            let mut observer = |e: Event| {
                if let Event::Progress {
                    t,
                    tip,
                    steps_per_s,
                    ..
                } = e
                {
                    bar.update(t, tip, steps_per_s);
                }
            };
            let got = pmma::run(cfg, &mut observer);
            bar.finish();
            match got {
                Ok(r) => {
                    row.dt = r.dt;
                    row.particles = r.particles;
                    row.steps = r.steps;
                    row.wall_s = r.wall_s;
                    row.static_s = r.static_wall_s;
                    row.v_fit = r.v_sim;
                    row.v_front = r.v_front;
                    row.v_sim = if cfg.all_breakable() {
                        r.v_front
                    } else {
                        r.v_sim
                    };
                    row.status = r.status.to_string();
                    row.energy_err = r.energy_error_pct;
                }
                Err(e) => {
                    progress.warn(&format!("dlsm sweep: [{tag}] failed: {e}"));
                    row.status = "failed".into();
                }
            }
        }
    }
    row
}

/// A row of the table on stdout.
fn print_row(row: &Row) {
    println!(
        "{:>6} {:>7} {:>6} {:>9} {:>9} {:>6} {:>9} {:>8} {:>8} {:>9} {:>11}",
        f(row.delta, 2),
        f(row.spacing, 2),
        row.layers,
        row.dt_label,
        row.particles,
        f(row.delta2, 3),
        f(row.v_sim, 1),
        f(row.wall_s, 1),
        f(report::error_pct(row.v_sim, row.v_exp), 1),
        row.status,
        f(row.energy_err, 2)
    );
    let _ = std::io::stdout().flush();
}

/// Each row's error against the finest run of its load (smallest spacing, then most layers,
/// then smallest step), and a note where a finer configuration has no result.
fn errors_against_finest(rows: &mut [Row], deltas: &[f64]) {
    let finer = |a: &Row, b: &Row| {
        a.spacing
            .total_cmp(&b.spacing)
            .then(b.layers.cmp(&a.layers))
    };
    for &delta_mm in deltas {
        let finest = rows
            .iter()
            .filter(|r| r.delta == delta_mm && r.status == "ok" && r.v_sim.is_finite())
            .min_by(|a, b| finer(a, b).then(a.dt.total_cmp(&b.dt)))
            .cloned();
        if let Some(fr) = finest {
            for r in rows.iter_mut().filter(|r| r.delta == delta_mm) {
                if r.status == "ok" {
                    r.err_finest = report::error_pct(r.v_sim, fr.v_sim);
                }
            }
            println!(
                "finest run at {delta_mm} mm: d {} mm, {} layers, dt {}: v = {:.1} m/s",
                fr.spacing, fr.layers, fr.dt_label, fr.v_sim
            );
            // A finer configuration that was skipped or failed leaves a weaker reference.
            let planned = rows
                .iter()
                .filter(|r| r.delta == delta_mm && r.status != "infeasible")
                .min_by(|a, b| finer(a, b));
            if let Some(p) = planned.filter(|p| (p.spacing, p.layers) != (fr.spacing, fr.layers)) {
                println!(
                    "note: at {delta_mm} mm the finest configuration, d {} mm with {} layers, \
                     has no result (status {}): errors there are against the run above",
                    p.spacing, p.layers, p.status
                );
            }
        }
    }
}

/// sweep.csv.
fn write_rows(csv: &Path, law: LawKind, rows: &[Row]) -> R<()> {
    let lines = rows.iter().map(|r| {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            report::law_name(law),
            report::fmt_decimal(r.delta, 2),
            r.spacing,
            r.layers,
            f(r.dt * 1e6, 5),
            r.dt_label,
            f(r.delta2, 4),
            r.particles,
            r.steps,
            f(r.wall_s, 2),
            f(r.static_s, 2),
            f(r.v_sim, 2),
            f(r.v_exp, 2),
            f(r.err_finest, 2),
            f(report::error_pct(r.v_sim, r.v_exp), 2),
            r.status,
            f(r.energy_err, 3),
            f(r.v_fit, 2),
            f(r.v_front, 2)
        )
    });
    report::write_csv(csv, HEADER, lines)
}

/// A configuration: its spacing's bits, its layers and its time step's label.
type Config = (u64, usize, String);
/// (step or spacing, speed) samples of one convergence series.
type Series = Vec<(f64, f64)>;

/// The cheapest configuration within the tolerance at every load, and load by load.
fn print_cheapest(rows: &[Row], deltas: &[f64], tol: f64) {
    let key = |r: &Row| (r.spacing.to_bits(), r.layers, r.dt_label.clone());
    let mut configs: Vec<Config> = Vec::new();
    for r in rows {
        if !configs.contains(&key(r)) {
            configs.push(key(r));
        }
    }
    // (total run time, configuration, errors at each load).
    let mut best: Option<(f64, Config, Vec<f64>)> = None;
    for c in &configs {
        let of: Vec<&Row> = rows.iter().filter(|r| key(r) == *c).collect();
        if of.len() != deltas.len() || of.iter().any(|r| !(r.err_finest.abs() <= tol)) {
            continue;
        }
        let cost: f64 = of.iter().map(|r| r.wall_s).sum();
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, c.clone(), of.iter().map(|r| r.err_finest).collect()));
        }
    }
    match &best {
        Some((cost, (d, l, dt), errs)) => println!(
            "cheapest within {tol} % of the finest run at every load: d {} mm, {l} layers, dt {dt}: \
             {:.1} s for the {} loads, errors {} %",
            f64::from_bits(*d),
            cost,
            deltas.len(),
            errs.iter().map(|e| format!("{e:+.2}")).collect::<Vec<_>>().join(", ")
        ),
        None => println!("no configuration is within {tol} % of the finest run at every load"),
    }
    // And load by load: at 0.16 mm the runs are chaotic (link-ups), so no configuration may
    // meet the tolerance there while one does at the other loads.
    if deltas.len() > 1 {
        for &delta_mm in deltas {
            let cheapest = rows
                .iter()
                .filter(|r| r.delta == delta_mm && r.err_finest.abs() <= tol)
                .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
            match cheapest {
                Some(r) => println!(
                    "cheapest within {tol} % of the finest run at {delta_mm} mm: d {} mm, {} layers, \
                     dt {}: {:.1} s, error {:+.2} %",
                    r.spacing, r.layers, r.dt_label, r.wall_s, r.err_finest
                ),
                None => println!(
                    "no configuration is within {tol} % of the finest run at {delta_mm} mm"
                ),
            }
        }
    }
}

/// Observed orders, at each load: in dt over the fixed steps of one (d, layers), in d over the
/// spacings of one (layers, dt); of the series with three or more runs, the finest.
fn print_orders(rows: &[Row], deltas: &[f64]) {
    for &delta_mm in deltas {
        let ok: Vec<&Row> = rows
            .iter()
            .filter(|r| r.delta == delta_mm && r.status == "ok" && r.v_sim.is_finite())
            .collect();
        let mut dt_series: Vec<(f64, usize, Series)> = Vec::new();
        let mut d_series: Vec<(usize, f64, Series)> = Vec::new();
        for r in ok.iter().filter(|r| !r.dt_label.ends_with("crit")) {
            match dt_series
                .iter_mut()
                .find(|s| s.0 == r.spacing && s.1 == r.layers)
            {
                Some(s) => s.2.push((r.dt, r.v_sim)),
                None => dt_series.push((r.spacing, r.layers, vec![(r.dt, r.v_sim)])),
            }
            match d_series.iter_mut().find(|s| s.0 == r.layers && s.1 == r.dt) {
                Some(s) => s.2.push((r.spacing, r.v_sim)),
                None => d_series.push((r.layers, r.dt, vec![(r.spacing, r.v_sim)])),
            }
        }
        let dt_best = dt_series
            .iter_mut()
            .filter(|s| s.2.len() >= 3)
            .min_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
        let dt_text = match dt_best {
            Some(s) => {
                s.2.sort_by(|a, b| a.0.total_cmp(&b.0));
                match order(&s.2) {
                    Some(p) => format!("{p:.2} (d {} mm, {} layers)", s.0, s.1),
                    None => format!("not monotone (d {} mm, {} layers)", s.0, s.1),
                }
            }
            None => "not measurable (no series of 3 fixed time steps)".into(),
        };
        let d_best = d_series
            .iter_mut()
            .filter(|s| s.2.len() >= 3)
            .min_by(|a, b| b.0.cmp(&a.0).then(a.1.total_cmp(&b.1)));
        let d_text = match d_best {
            Some(s) => {
                s.2.sort_by(|a, b| a.0.total_cmp(&b.0));
                match order(&s.2) {
                    Some(p) => format!("{p:.2} ({} layers, dt {} us)", s.0, s.1 * 1e6),
                    None => format!("not monotone ({} layers, dt {} us)", s.0, s.1 * 1e6),
                }
            }
            None => "not measurable (no series of 3 feasible spacings)".into(),
        };
        println!("observed order at {delta_mm} mm: in dt {dt_text}; in d {d_text}");
    }
}

/// sweep.png: the Pareto chart of error against run time.
fn chart(png: &Path, law: LawKind, rows: &[Row]) -> R<()> {
    let pts: Vec<SweepPoint> = rows
        .iter()
        .filter(|r| r.err_finest.is_finite())
        .map(|r| SweepPoint {
            series: format!("Delta = {} mm", report::fmt_decimal(r.delta, 2)),
            label: format!("{}/{}L/{}", r.spacing, r.layers, r.dt_label),
            wall_s: r.wall_s,
            err_pct: r.err_finest,
        })
        .collect();
    report::chart_pareto(
        png,
        &format!(
            "{}: crack-speed error against run time",
            report::law_label(law)
        ),
        &pts,
    )
}

#[cfg(test)]
mod tests {
    use super::order;

    #[test]
    fn order_recovers_a_known_power_and_refuses_non_monotone_series() {
        // v(h) = 500 + 3 h^2 at h = 1, 2, 4 (any units): order 2; h^1.5 likewise.
        for p in [1.0f64, 1.5, 2.0] {
            let s: Vec<(f64, f64)> = [1.0f64, 2.0, 4.0]
                .iter()
                .map(|&h| (h, 500.0 + 3.0 * h.powf(p)))
                .collect();
            let got = order(&s).unwrap();
            assert!((got - p).abs() < 1e-6, "{got} vs {p}");
        }
        // Differences that do not shrink with h (the measured one-layer dt series) give none.
        assert!(order(&[(0.005, 497.5), (0.01, 491.7), (0.02, 486.8)]).is_none());
        assert!(order(&[(1.0, 1.0), (2.0, 2.0)]).is_none());
    }
}
