//! Reports of the PMMA strip runs (`dlsm pmma`, and the chart of `dlsm sweep`): the CSV files
//! and the PNG charts. Only the command line draws charts, so they live here and the library
//! does not depend on plotters.
//!
//! Charts use the `plotters` crate with its bitmap backend: it is well kept, and beats
//! hand-writing a rasteriser, axes and text layout here. Text goes through plotters' pure-Rust
//! `ab_glyph` renderer with a TrueType font registered at run time ([`init_fonts`]); where no font
//! file is found the charts are still drawn, without any text, and a warning goes to stderr.

use dlsm::pmma::{
    eq1_speed, BranchSample, BranchTip, Perturbation, PmmaResult, PmmaStatus, TipSample,
};
use dlsm::LawKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::OnceLock;

/// The header of `pmma.csv` (a contract: keep it exactly).
pub const PMMA_HEADER: &str =
    "law,delta_mm,W_N_per_m,v_exp_m_s,v_sim_m_s,error_pct,arrested,branched,particles,bonds,steps,wall_s,status,energy_error_pct";

/// The header of `pmma_extra.csv`: names carry their units.
pub const PMMA_EXTRA_HEADER: &str = "law,delta_mm,w_eq17_N_per_m,w_lattice_N_per_m,w_ratio,g_lattice_N_per_m,static_iterations,\
static_wall_s,dt_s,final_tip_mm,split_length_mm,onset_x_mm,onset_t_us,speed_before_m_s,spacing_mm,layers,law_variable,\
fit_weight,fit_update,breakable,v_front_m_s,precrack,negative_dissipation_pct,damaged_shear,energy_created_pct,springs,c_rayleigh_m_s,rate_window_s,v_path_m_s,v_path_front_m_s,final_path_mm,\
branch_above_mm,branch_above_v_m_s,branch_below_mm,branch_below_v_m_s,branch_above_from_x_mm,\
branch_above_main_mm,branch_below_from_x_mm,branch_below_main_mm,energy_payback,energy_paid_pct,energy_unpaid_pct,\
poisson_ratio,perturbation_seed,perturbation_m";

/// The header of `tip_<law>_<delta>.csv`.
pub const TIP_HEADER: &str = "t_us,tip_mm";

/// The header of `branches_<law>_<delta>.csv` (runs with every bond breakable): the crack's
/// tip and the tips of the longest branch on the main crack's left (above) and right (below),
/// each with its length along its path beyond its junction and the junction's x (empty fields
/// while that side has no branch).
pub const BRANCHES_HEADER: &str =
    "t_us,tip_mm,above_x_mm,above_y_mm,above_length_mm,above_from_x_mm,\
below_x_mm,below_y_mm,below_length_mm,below_from_x_mm";

/// Rayleigh speed of PMMA (plane stress) the paper quotes (m/s).
pub const RAYLEIGH_SPEED: f64 = 906.0;

/// `ri`, `rdp`, `rdf` (`elastic` for the reference law).
pub fn law_name(law: LawKind) -> &'static str {
    match law {
        LawKind::Ri => "ri",
        LawKind::RdP => "rdp",
        LawKind::RdF => "rdf",
        LawKind::Elastic => "elastic",
    }
}

/// Label of a law in charts and tables.
pub fn law_label(law: LawKind) -> &'static str {
    match law {
        LawKind::Ri => "RI",
        LawKind::RdP => "RD-P",
        LawKind::RdF => "RD-F",
        LawKind::Elastic => "elastic",
    }
}

/// A decimal with at least `min_dec` decimals and no more than needed (up to 6): 0.1 -> `0.10`.
pub fn fmt_decimal(x: f64, min_dec: usize) -> String {
    let mut s = format!("{x:.6}");
    if s.contains('.') {
        let keep = s.find('.').unwrap() + 1 + min_dec;
        while s.len() > keep && s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    s
}

/// A load in mm as file names and the CSV write it: `0.10`, `0.06`, `0.125`.
pub fn fmt_delta_mm(delta_m: f64) -> String {
    fmt_decimal(delta_m * 1e3, 2)
}

/// A number for the CSV files: `nan` for NaN, `inf`/`-inf`, else Rust's shortest round-trip form.
pub fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        }
    } else if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e15) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A number rounded to `dec` decimals (`nan` kept).
pub fn fmt_fixed(x: f64, dec: usize) -> String {
    if x.is_finite() {
        format!("{x:.dec$}")
    } else {
        fmt_num(x)
    }
}

/// 100 (v_sim / v_exp - 1); NaN where either is NaN or v_exp is 0.
pub fn error_pct(v_sim: f64, v_exp: f64) -> f64 {
    if v_exp > 0.0 {
        100.0 * (v_sim / v_exp - 1.0)
    } else {
        f64::NAN
    }
}

/// One finished run with the settings that are not in its result.
#[derive(Clone, Debug)]
pub struct Run {
    pub law: LawKind,
    /// m.
    pub delta: f64,
    pub result: PmmaResult,
    /// The run failed with an error: `result` holds no numbers, and its status is `error`.
    pub failed: bool,
    /// Settings echoed into `pmma_extra.csv`.
    pub spacing: f64,
    pub layers: usize,
    pub law_variable: String,
    pub fit_weight: String,
    pub fit_update: String,
    pub breakable: String,
    pub precrack: String,
    pub damaged_shear: String,
    /// `on` or `off` (`PmmaConfig::energy_payback`).
    pub energy_payback: String,
    /// `eq2` or `plate` (`dlsm::pmma::Springs`).
    pub springs: String,
    /// Time constant of the bonds' rate filter (s; 0: the instantaneous backward difference).
    pub rate_window_s: f64,
    /// The material's Poisson ratio (`--poisson`; 0.25 makes k_s = 0).
    pub poisson_ratio: f64,
    /// The seeded perturbation of the preloaded plate (`--seed`), if any: written as its seed
    /// and amplitude (m), `0,0` without one.
    pub perturbation: Option<Perturbation>,
}

impl Run {
    /// The status written in the CSV files and the table: the run's (`PmmaStatus::as_str`), or
    /// `error` for a run that failed with an error.
    pub fn status(&self) -> &'static str {
        if self.failed {
            "error"
        } else {
            self.result.status.as_str()
        }
    }
}

/// One line of `pmma.csv` (no newline).
pub fn pmma_row(run: &Run) -> String {
    let r = &run.result;
    let cols = [
        law_name(run.law).to_string(),
        fmt_delta_mm(run.delta),
        fmt_num(r.w_eq17),
        fmt_num(r.v_exp),
        fmt_num(r.v_sim),
        fmt_num(error_pct(r.v_sim, r.v_exp)),
        r.arrested.to_string(),
        r.branched.to_string(),
        r.particles.to_string(),
        r.bonds.to_string(),
        r.steps.to_string(),
        fmt_fixed(r.wall_s, 3),
        run.status().to_string(),
        fmt_num(r.energy_error_pct),
    ];
    cols.join(",")
}

/// One line of `pmma_extra.csv` (no newline).
pub fn extra_row(run: &Run) -> String {
    let r = &run.result;
    let b = &r.branching;
    let ratio = if r.w_eq17 > 0.0 {
        r.w_lattice / r.w_eq17
    } else {
        f64::NAN
    };
    let cols = [
        law_name(run.law).to_string(),
        fmt_delta_mm(run.delta),
        fmt_num(r.w_eq17),
        fmt_num(r.w_lattice),
        fmt_num(ratio),
        fmt_num(r.g_lattice),
        r.static_iterations.to_string(),
        fmt_fixed(r.static_wall_s, 3),
        fmt_num(r.dt),
        fmt_num(r.final_tip * 1e3),
        fmt_num(b.split_length * 1e3),
        fmt_num(b.onset_x * 1e3),
        fmt_num(b.onset_t * 1e6),
        fmt_num(b.speed_before),
        fmt_num(run.spacing * 1e3),
        run.layers.to_string(),
        run.law_variable.clone(),
        run.fit_weight.clone(),
        run.fit_update.clone(),
        run.breakable.clone(),
        fmt_num(r.v_front),
        run.precrack.clone(),
        fmt_num(r.negative_dissipation_pct),
        run.damaged_shear.clone(),
        fmt_num(r.energy_created_pct),
        run.springs.clone(),
        fmt_num(r.c_rayleigh),
        fmt_num(run.rate_window_s),
        fmt_num(r.v_path),
        fmt_num(r.v_path_front),
        fmt_num(r.final_path * 1e3),
        fmt_num(r.branches[0].length * 1e3),
        fmt_num(r.branches[0].speed),
        fmt_num(r.branches[1].length * 1e3),
        fmt_num(r.branches[1].speed),
        fmt_num(r.branches[0].from_x * 1e3),
        fmt_num(r.branches[0].main_beyond * 1e3),
        fmt_num(r.branches[1].from_x * 1e3),
        fmt_num(r.branches[1].main_beyond * 1e3),
        run.energy_payback.clone(),
        fmt_num(r.energy_paid_pct),
        fmt_num(r.energy_unpaid_pct),
        fmt_num(run.poisson_ratio),
        run.perturbation.map_or(0, |p| p.seed).to_string(),
        fmt_num(run.perturbation.map_or(0.0, |p| p.amplitude)),
    ];
    cols.join(",")
}

/// The header of `pmma_ensemble.csv` (`dlsm pmma --seed` with several seeds): one row per
/// (law, load) over its seeds.
pub const ENSEMBLE_HEADER: &str = "law,delta_mm,runs,ok_runs,v_exp_m_s,v_mean_m_s,v_sd_m_s,\
v_se_m_s,error_pct,error_se_pct,v_front_mean_m_s,v_front_sd_m_s,v_front_runs,v_path_mean_m_s,\
v_path_sd_m_s,v_path_runs";

/// Mean, sample standard deviation and count of the finite values (NaN for the mean without
/// any, for the deviation below two).
fn mean_sd(x: impl Iterator<Item = f64>) -> (f64, f64, usize) {
    let v: Vec<f64> = x.filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    (mean, sd, n)
}

/// One (law, load) of an ensemble: its runs' speeds summarised.
#[derive(Clone, Debug)]
pub struct EnsembleRow {
    pub law: LawKind,
    pub delta: f64,
    /// Runs of this (law, load), and those among them that ended `ok`: only these count.
    pub runs: usize,
    pub ok_runs: usize,
    pub v_exp: f64,
    /// Mean, sample standard deviation and standard error of the mean of `v_sim` (m/s).
    pub v_mean: f64,
    pub v_sd: f64,
    pub v_se: f64,
    /// The mean against Eq. 1 (%), and its standard error (percentage points).
    pub error_pct: f64,
    pub error_se_pct: f64,
    /// Mean and deviation of `v_front` and `v_path` over the runs where they are finite, and
    /// how many those are.
    pub front: (f64, f64, usize),
    pub path: (f64, f64, usize),
}

/// The ensembles of `runs`, one per (law, load) in the order they first appear.
pub fn ensembles(runs: &[Run]) -> Vec<EnsembleRow> {
    let mut keys: Vec<(LawKind, u64)> = Vec::new();
    for r in runs {
        let k = (r.law, r.delta.to_bits());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(law, bits)| {
            let all: Vec<&Run> = runs
                .iter()
                .filter(|r| r.law == law && r.delta.to_bits() == bits)
                .collect();
            let ok: Vec<&PmmaResult> = all
                .iter()
                .filter(|r| !r.failed && r.result.status == PmmaStatus::Ok)
                .map(|r| &r.result)
                .collect();
            let v_exp = all[0].result.v_exp;
            let (v_mean, v_sd, n) = mean_sd(ok.iter().map(|r| r.v_sim));
            let v_se = v_sd / (n as f64).sqrt();
            EnsembleRow {
                law,
                delta: all[0].delta,
                runs: all.len(),
                ok_runs: ok.len(),
                v_exp,
                v_mean,
                v_sd,
                v_se,
                error_pct: error_pct(v_mean, v_exp),
                error_se_pct: 100.0 * v_se / v_exp,
                front: mean_sd(ok.iter().map(|r| r.v_front)),
                path: mean_sd(ok.iter().map(|r| r.v_path)),
            }
        })
        .collect()
}

/// One line of `pmma_ensemble.csv` (no newline).
pub fn ensemble_row(e: &EnsembleRow) -> String {
    [
        law_name(e.law).to_string(),
        fmt_delta_mm(e.delta),
        e.runs.to_string(),
        e.ok_runs.to_string(),
        fmt_num(e.v_exp),
        fmt_num(e.v_mean),
        fmt_num(e.v_sd),
        fmt_num(e.v_se),
        fmt_num(e.error_pct),
        fmt_num(e.error_se_pct),
        fmt_num(e.front.0),
        fmt_num(e.front.1),
        e.front.2.to_string(),
        fmt_num(e.path.0),
        fmt_num(e.path.1),
        e.path.2.to_string(),
    ]
    .join(",")
}

fn io_err(path: &Path, e: std::io::Error) -> String {
    format!("cannot write {}: {e}", path.display())
}

/// Write `path` whole or not at all: `write` writes a temporary file in the same folder (named
/// `.<stem>.tmp<pid>.<extension>`, so that an encoder that picks its format by extension still
/// sees it), which is renamed to `path` once `write` returned Ok; on an error it is removed.
/// Every CSV and PNG file the command line writes goes through here, so a killed run never
/// leaves a half-written one.
pub fn write_atomically<T>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<T, String>,
) -> Result<T, String> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("out");
    let mut name = format!(".{stem}.tmp{}", std::process::id());
    if let Some(ext) = path.extension().and_then(|s| s.to_str()) {
        name = format!("{name}.{ext}");
    }
    let tmp = path.with_file_name(name);
    match write(&tmp) {
        Ok(v) => {
            std::fs::rename(&tmp, path).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                io_err(path, e)
            })?;
            Ok(v)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// Write a CSV file from a header and rows (atomically: `write_atomically`).
pub fn write_csv(
    path: &Path,
    header: &str,
    rows: impl IntoIterator<Item = String>,
) -> Result<(), String> {
    write_atomically(path, |tmp| write_csv_at(tmp, path, header, rows))
}

fn write_csv_at(
    tmp: &Path,
    path: &Path,
    header: &str,
    rows: impl IntoIterator<Item = String>,
) -> Result<(), String> {
    let f = File::create(tmp).map_err(|e| io_err(path, e))?;
    let mut w = BufWriter::new(f);
    let go = || -> std::io::Result<()> {
        writeln!(w, "{header}")?;
        for r in rows {
            writeln!(w, "{r}")?;
        }
        w.flush()
    };
    go().map_err(|e| io_err(path, e))
}

/// `tip_<law>_<delta>.csv`: the tip history, t in us and tip in mm from the left edge.
pub fn write_tip_csv(path: &Path, tip: &[TipSample]) -> Result<(), String> {
    write_csv(
        path,
        TIP_HEADER,
        tip.iter()
            .map(|s| format!("{},{}", fmt_num(s.t * 1e6), fmt_num(s.tip * 1e3))),
    )
}

/// `branches_<law>_<delta>.csv`: the branch tips' history (t in us, lengths and positions in
/// mm, y from the bottom edge), a row whenever cells joined the crack.
pub fn write_branches_csv(path: &Path, samples: &[BranchSample]) -> Result<(), String> {
    let tip = |b: Option<BranchTip>| match b {
        Some(b) => format!(
            "{},{},{},{}",
            fmt_num(b.x * 1e3),
            fmt_num(b.y * 1e3),
            fmt_num(b.length * 1e3),
            fmt_num(b.from_x * 1e3)
        ),
        None => ",,,".into(),
    };
    write_csv(
        path,
        BRANCHES_HEADER,
        samples.iter().map(|s| {
            format!(
                "{},{},{},{}",
                fmt_num(s.t * 1e6),
                fmt_num(s.tip * 1e3),
                tip(s.above),
                tip(s.below)
            )
        }),
    )
}

// ---- charts ------------------------------------------------------------------------------

const FONT: &str = "sans-serif";

/// Font files tried in order (the first that parses wins); the file named by the environment
/// variable `DLSM_FONT` is tried first (`DLSM_FONT=none`: no text).
pub const FONT_CANDIDATES: [&str; 5] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
];

static FONT_OK: OnceLock<bool> = OnceLock::new();

/// Register a TrueType font for the charts' text, once. Returns whether text can be drawn; warns
/// on stderr (once) when no font file was found.
pub fn init_fonts() -> bool {
    *FONT_OK.get_or_init(|| {
        let mut paths: Vec<String> = Vec::new();
        match std::env::var("DLSM_FONT") {
            // `DLSM_FONT=none` draws without text (the path taken where no font exists).
            Ok(p) if p == "none" => {}
            Ok(p) => {
                paths.push(p);
                paths.extend(FONT_CANDIDATES.iter().map(|s| s.to_string()));
            }
            Err(_) => paths.extend(FONT_CANDIDATES.iter().map(|s| s.to_string())),
        }
        for p in &paths {
            if let Ok(bytes) = std::fs::read(p) {
                // plotters keeps a 'static reference: the font lives as long as the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        if paths.is_empty() {
            eprintln!("dlsm: warning: DLSM_FONT=none: charts are drawn without text");
        } else {
            eprintln!("dlsm: warning: no font file found (tried {}; set DLSM_FONT): charts are drawn without text", paths.join(", "));
        }
        false
    })
}

type DrawResult = Result<(), String>;

fn de<E: std::fmt::Display>(e: E) -> String {
    format!("chart: {e}")
}

/// The axes of a chart: a light grid (or none, over a field map), and with `text` the axis
/// titles and tick labels (without it, bare axes: the test images compare geometry only).
fn draw_axes<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    text: bool,
    grid: bool,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), String>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let mut mesh = chart.configure_mesh();
    if grid {
        mesh.light_line_style(RGBColor(235, 235, 235));
    } else {
        mesh.disable_x_mesh().disable_y_mesh();
    }
    if text {
        mesh.x_desc(x_desc)
            .y_desc(y_desc)
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(de)
}

const SERIES_COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn law_color(law: LawKind) -> RGBColor {
    match law {
        LawKind::Ri => SERIES_COLORS[0],
        LawKind::RdP => SERIES_COLORS[3],
        LawKind::RdF => SERIES_COLORS[1],
        LawKind::Elastic => SERIES_COLORS[4],
    }
}

/// An axis tick: at most 3 decimals, no trailing zeros (`2.5`, `25`, `0.125`).
fn tick(v: f64) -> String {
    let s = fmt_decimal((v * 1e3).round() / 1e3, 0);
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

fn nice_max(x: f64) -> f64 {
    if !(x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    for m in [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0] {
        if m * p >= x {
            return m * p;
        }
    }
    10.0 * p
}

/// `v_vs_W.png`: simulated speed against W (Eq. 17) per law, with Eq. 1 and the Rayleigh speed
/// (the paper's Figs. 7 and 8).
pub fn chart_v_vs_w(path: &Path, runs: &[Run]) -> DrawResult {
    write_atomically(path, |tmp| draw_v_vs_w(tmp, runs))
}

fn draw_v_vs_w(path: &Path, runs: &[Run]) -> DrawResult {
    let text = init_fonts();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(de)?;
    let w_max = runs
        .iter()
        .map(|r| r.result.w_eq17)
        .filter(|w| w.is_finite())
        .fold(10500.0, f64::max);
    let v_max = runs
        .iter()
        .map(|r| r.result.v_sim)
        .filter(|v| v.is_finite())
        .fold(RAYLEIGH_SPEED, f64::max);
    let (x_hi, y_hi) = (nice_max(w_max * 1.03), nice_max(v_max * 1.1));
    let mut b = ChartBuilder::on(&root);
    b.margin(20)
        .margin_right(40)
        .x_label_area_size(if text { 60 } else { 10 })
        .y_label_area_size(if text { 80 } else { 10 });
    if text {
        b.caption("Crack speed against stored energy (Figs. 7, 8)", (FONT, 28));
    }
    let mut chart = b.build_cartesian_2d(0.0..x_hi, 0.0..y_hi).map_err(de)?;
    draw_axes(
        &mut chart,
        text,
        true,
        "W, Eq. 17 (N/m)",
        "crack speed v (m/s)",
    )?;
    let eq1: Vec<(f64, f64)> = (0..=200)
        .map(|k| 1000.0 + k as f64 * (10500.0 - 1000.0) / 200.0)
        .map(|w| (w, eq1_speed(w)))
        .collect();
    let s = chart
        .draw_series(LineSeries::new(eq1, BLACK.stroke_width(3)))
        .map_err(de)?;
    if text {
        s.label("Eq. 1, experiments: v = 675 (1 - 1000/W)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], BLACK.stroke_width(3)));
    }
    let grey = RGBColor(90, 90, 90);
    let s = chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, RAYLEIGH_SPEED), (x_hi, RAYLEIGH_SPEED)],
            12,
            8,
            grey.stroke_width(2),
        ))
        .map_err(de)?;
    if text {
        s.label("Rayleigh speed c_R = 906 m/s")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], grey.stroke_width(2))
            });
    }
    for law in [LawKind::Ri, LawKind::RdP, LawKind::RdF, LawKind::Elastic] {
        let mut pts: Vec<(f64, f64)> = runs
            .iter()
            .filter(|r| r.law == law && r.result.v_sim.is_finite() && r.result.w_eq17.is_finite())
            .map(|r| (r.result.w_eq17, r.result.v_sim))
            .collect();
        if pts.is_empty() {
            continue;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = law_color(law);
        // Several runs at one load (`--seed`): the line joins the means, and each mean carries
        // a bar of +- one standard error; one run per load is drawn as it is.
        let means: Vec<(f64, f64, f64, usize)> = pts
            .chunk_by(|a, b| a.0.to_bits() == b.0.to_bits())
            .map(|load| {
                let (mean, sd, n) = mean_sd(load.iter().map(|p| p.1));
                (load[0].0, mean, sd / (n as f64).sqrt(), n)
            })
            .collect();
        chart
            .draw_series(LineSeries::new(
                means.iter().map(|m| (m.0, m.1)),
                c.stroke_width(2),
            ))
            .map_err(de)?;
        for &(w, mean, se, _) in means.iter().filter(|m| m.3 > 1) {
            let cap = 0.006 * x_hi;
            let bar =
                |a: (f64, f64), b: (f64, f64)| PathElement::new(vec![a, b], c.stroke_width(2));
            chart
                .draw_series([
                    bar((w, mean - se), (w, mean + se)),
                    bar((w - cap, mean - se), (w + cap, mean - se)),
                    bar((w - cap, mean + se), (w + cap, mean + se)),
                ])
                .map_err(de)?;
            chart
                .draw_series([Circle::new((w, mean), 10, c.stroke_width(3))])
                .map_err(de)?;
        }
        let size = if means.len() < pts.len() { 3 } else { 6 };
        let s = chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, size, c.filled())))
            .map_err(de)?;
        if text {
            let label = if size == 3 {
                format!(
                    "{} (simulated; ring: mean, bar: +-1 std. error)",
                    law_label(law)
                )
            } else {
                format!("{} (simulated)", law_label(law))
            };
            s.label(label).legend(move |(x, y)| {
                EmptyElement::at((x + 15, y))
                    + Circle::new((0, 0), 6, c.filled())
                    + PathElement::new(vec![(-15, 0), (15, 0)], c.stroke_width(2))
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .margin(12)
            .legend_area_size(45)
            .label_font((FONT, 18))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(de)?;
    }
    root.present().map_err(de)
}

/// `tip_<law>.png`: tip position (mm) against time (us), one line per load (Fig. 6).
pub fn chart_tip(path: &Path, law: LawKind, runs: &[&Run], plate_length: f64) -> DrawResult {
    write_atomically(path, |tmp| draw_tip(tmp, law, runs, plate_length))
}

fn draw_tip(path: &Path, law: LawKind, runs: &[&Run], plate_length: f64) -> DrawResult {
    let text = init_fonts();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(de)?;
    let t_max = runs
        .iter()
        .flat_map(|r| r.result.tip.iter().map(|s| s.t))
        .fold(1e-6, f64::max)
        * 1e6;
    let mut b = ChartBuilder::on(&root);
    b.margin(20)
        .margin_right(40)
        .x_label_area_size(if text { 60 } else { 10 })
        .y_label_area_size(if text { 80 } else { 10 });
    if text {
        b.caption(
            format!("Crack tip position, {} law (Fig. 6)", law_label(law)),
            (FONT, 28),
        );
    }
    let mut chart = b
        .build_cartesian_2d(0.0..nice_max(t_max * 1.02), 0.0..plate_length * 1e3)
        .map_err(de)?;
    draw_axes(
        &mut chart,
        text,
        true,
        "time t (us)",
        "crack tip position x (mm)",
    )?;
    // One colour per load; with several runs at a load (`--seed`) they share it, and the
    // legend names the load once, with its runs' count and mean speed.
    let mut loads: Vec<u64> = Vec::new();
    for r in runs {
        if !loads.contains(&r.delta.to_bits()) {
            loads.push(r.delta.to_bits());
        }
    }
    let of_load = |bits: u64| runs.iter().filter(move |q| q.delta.to_bits() == bits);
    let mut labelled = vec![false; loads.len()];
    for r in runs {
        let k = loads
            .iter()
            .position(|&b| b == r.delta.to_bits())
            .unwrap_or(0);
        let c = SERIES_COLORS[k % SERIES_COLORS.len()];
        // A staircase: the tip holds its position until the next bond breaks.
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(2 * r.result.tip.len());
        for (i, s) in r.result.tip.iter().enumerate() {
            if i > 0 {
                pts.push((s.t * 1e6, r.result.tip[i - 1].tip * 1e3));
            }
            pts.push((s.t * 1e6, s.tip * 1e3));
        }
        if let Some(last) = r.result.tip.last() {
            // Hold the last position to the end of the run.
            let t_end = r.result.steps as f64 * r.result.dt * 1e6;
            if t_end > last.t * 1e6 {
                pts.push((t_end, last.tip * 1e3));
            }
        }
        let s = chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(de)?;
        if text && !labelled[k] {
            labelled[k] = true;
            let count = of_load(r.delta.to_bits()).count();
            let v = if count > 1 {
                let (mean, _, n) = mean_sd(of_load(r.delta.to_bits()).map(|q| q.result.v_sim));
                format!("{count} runs, mean of {n}: {mean:.0} m/s")
            } else if r.result.v_sim.is_finite() {
                format!("{:.0} m/s", r.result.v_sim)
            } else {
                r.status().to_string()
            };
            s.label(format!("Delta = {} mm ({v})", fmt_delta_mm(r.delta)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], c.stroke_width(3))
                });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .margin(12)
            .legend_area_size(45)
            .label_font((FONT, 18))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(de)?;
    }
    root.present().map_err(de)
}

/// A scalar field on a regular grid of cells of size `d` (m): `values[j * nx + i]` is the cell
/// at x = i d, y = j d; NaN where there is none.
#[derive(Clone, Debug)]
pub struct FieldGrid {
    pub nx: usize,
    pub ny: usize,
    pub d: f64,
    pub values: Vec<f64>,
    /// Simulated time (s) of the snapshot.
    pub time: f64,
}

impl FieldGrid {
    /// The layer of particles nearest z (m) from particle positions and per-particle values.
    pub fn from_layer(positions: &[[f64; 3]], values: &[f64], d: f64, z: f64, time: f64) -> Self {
        let (mut nx, mut ny) = (0usize, 0usize);
        for x in positions {
            nx = nx.max((x[0] / d).round() as usize + 1);
            ny = ny.max((x[1] / d).round() as usize + 1);
        }
        let mut g = FieldGrid {
            nx,
            ny,
            d,
            values: vec![f64::NAN; nx * ny],
            time,
        };
        for (x, v) in positions.iter().zip(values) {
            if (x[2] - z).abs() < 0.5 * d {
                let (i, j) = ((x[0] / d).round() as usize, (x[1] / d).round() as usize);
                g.values[j * nx + i] = *v;
            }
        }
        g
    }

    /// The `lo` and `hi` quantiles of the finite values (None when there are none).
    pub fn quantiles(&self, lo: f64, hi: f64) -> Option<(f64, f64)> {
        let mut v: Vec<f64> = self
            .values
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        Some((q(lo), q(hi)))
    }
}

/// The "jet" colour map (blue - cyan - yellow - red) of the paper's figures, t in [0, 1].
pub fn jet(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let stops: [(f64, [f64; 3]); 6] = [
        (0.0, [0.0, 0.0, 0.5]),
        (0.125, [0.0, 0.0, 1.0]),
        (0.375, [0.0, 1.0, 1.0]),
        (0.625, [1.0, 1.0, 0.0]),
        (0.875, [1.0, 0.0, 0.0]),
        (1.0, [0.5, 0.0, 0.0]),
    ];
    let k = stops.iter().position(|s| s.0 >= t).unwrap_or(5).max(1);
    let (a, b) = (stops[k - 1], stops[k]);
    let f = (t - a.0) / (b.0 - a.0);
    let c = |i: usize| ((a.1[i] + f * (b.1[i] - a.1[i])) * 255.0).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

fn colour_bar(
    area: &DrawingArea<BitMapBackend, Shift>,
    range: (f64, f64),
    label: &str,
    text: bool,
) -> DrawResult {
    let (lo, hi) = range;
    let mut b = ChartBuilder::on(area);
    b.margin_top(60)
        .margin_bottom(70)
        .margin_right(10)
        .y_label_area_size(if text { 90 } else { 5 });
    let mut chart = b.build_cartesian_2d(0.0..1.0, lo..hi).map_err(de)?;
    let mut mesh = chart.configure_mesh();
    mesh.disable_x_mesh().disable_y_mesh().disable_x_axis();
    if text {
        mesh.y_desc(label)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 20))
            .y_label_formatter(&|v| tick(v * 100.0));
    } else {
        mesh.y_labels(0);
    }
    mesh.draw().map_err(de)?;
    let n = 200;
    chart
        .draw_series((0..n).map(|k| {
            let (a, b) = (
                lo + (hi - lo) * k as f64 / n as f64,
                lo + (hi - lo) * (k + 1) as f64 / n as f64,
            );
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                jet((k as f64 + 0.5) / n as f64).filled(),
            )
        }))
        .map_err(de)?;
    Ok(())
}

/// A map of a field over the plate (x across, y up, mm) with a colour bar (Fig. 9). `range` is
/// the colour scale; values outside are clamped. `bar_label` names the bar (its ticks are
/// printed x 100, i.e. in %).
pub fn chart_field(
    path: &Path,
    title: &str,
    g: &FieldGrid,
    range: (f64, f64),
    bar_label: &str,
) -> DrawResult {
    write_atomically(path, |tmp| draw_field(tmp, title, g, range, bar_label))
}

fn draw_field(
    path: &Path,
    title: &str,
    g: &FieldGrid,
    range: (f64, f64),
    bar_label: &str,
) -> DrawResult {
    let text = init_fonts();
    let (lx, ly) = (g.nx as f64 * g.d * 1e3, g.ny as f64 * g.d * 1e3);
    // Plot area about 900 px wide, its height from the plate's aspect ratio.
    let pw = 900u32;
    let ph = ((pw as f64) * ly / lx).round().clamp(150.0, 900.0) as u32;
    let (w, h) = (pw + 80 + 40 + 150, ph + 60 + 70 + 20);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(de)?;
    let (left, right) = root.split_horizontally(w - 150);
    let mut b = ChartBuilder::on(&left);
    b.margin(20)
        .margin_right(20)
        .x_label_area_size(if text { 60 } else { 10 })
        .y_label_area_size(if text { 80 } else { 10 });
    if text {
        b.caption(title, (FONT, 26));
    }
    let mut chart = b.build_cartesian_2d(0.0..lx, 0.0..ly).map_err(de)?;
    let (lo, hi) = range;
    let span = if hi > lo { hi - lo } else { 1.0 };
    let dmm = g.d * 1e3;
    chart
        .draw_series(
            (0..g.ny)
                .flat_map(|j| (0..g.nx).map(move |i| (i, j)))
                .filter_map(|(i, j)| {
                    let v = g.values[j * g.nx + i];
                    if !v.is_finite() {
                        return None;
                    }
                    let (x, y) = (i as f64 * dmm, j as f64 * dmm);
                    Some(Rectangle::new(
                        [(x, y), (x + dmm, y + dmm)],
                        jet((v - lo) / span).filled(),
                    ))
                }),
        )
        .map_err(de)?;
    draw_axes(&mut chart, text, false, "x (mm)", "y (mm)")?;
    colour_bar(&right, (lo, hi), bar_label, text)?;
    root.present().map_err(de)
}

/// One point of the speed-accuracy sweep chart.
#[derive(Clone, Debug)]
pub struct SweepPoint {
    /// Series (one per load), e.g. "Delta = 0.10 mm".
    pub series: String,
    pub label: String,
    pub wall_s: f64,
    /// |crack-speed error| against the finest run (%).
    pub err_pct: f64,
}

/// `sweep.png`: |speed error against the finest run| against wall time, log-log, one colour per
/// load, each load's Pareto front (no other run both cheaper and more accurate) joined.
pub fn chart_pareto(path: &Path, title: &str, pts: &[SweepPoint]) -> DrawResult {
    write_atomically(path, |tmp| draw_pareto(tmp, title, pts))
}

fn draw_pareto(path: &Path, title: &str, pts: &[SweepPoint]) -> DrawResult {
    let text = init_fonts();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(de)?;
    let ok: Vec<&SweepPoint> = pts
        .iter()
        .filter(|p| p.wall_s.is_finite() && p.wall_s > 0.0 && p.err_pct.is_finite())
        .collect();
    // The finest run has error 0: draw errors below 0.01 % at 0.01 %.
    const FLOOR: f64 = 0.01;
    let (mut x_lo, mut x_hi) = (f64::INFINITY, 0.0f64);
    let mut y_hi = 10.0f64;
    for p in &ok {
        x_lo = x_lo.min(p.wall_s);
        x_hi = x_hi.max(p.wall_s);
        y_hi = y_hi.max(p.err_pct.abs());
    }
    if ok.is_empty() {
        (x_lo, x_hi) = (1.0, 10.0);
    }
    let mut b = ChartBuilder::on(&root);
    b.margin(20)
        .margin_right(40)
        .x_label_area_size(if text { 60 } else { 10 })
        .y_label_area_size(if text { 80 } else { 10 });
    if text {
        b.caption(title, (FONT, 26));
    }
    let mut chart = b
        .build_cartesian_2d(
            (x_lo / 1.5..x_hi * 1.5).log_scale(),
            (FLOOR / 1.5..y_hi * 1.5).log_scale(),
        )
        .map_err(de)?;
    draw_axes(
        &mut chart,
        text,
        true,
        "wall time per run, one thread (s)",
        "|crack-speed error| vs the finest run (%)",
    )?;
    let grey = RGBColor(90, 90, 90);
    let s = chart
        .draw_series(DashedLineSeries::new(
            vec![(x_lo / 1.5, 3.0), (x_hi * 1.5, 3.0)],
            12,
            8,
            grey.stroke_width(2),
        ))
        .map_err(de)?;
    if text {
        s.label("3 % of the finest run").legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 30, y)], grey.stroke_width(2))
        });
    }
    let mut series: Vec<&str> = Vec::new();
    for p in &ok {
        if !series.contains(&p.series.as_str()) {
            series.push(&p.series);
        }
    }
    for (k, name) in series.iter().enumerate() {
        let c = SERIES_COLORS[k % SERIES_COLORS.len()];
        let mut sp: Vec<(f64, f64, &str)> = ok
            .iter()
            .filter(|p| p.series == *name)
            .map(|p| (p.wall_s, p.err_pct.abs().max(FLOOR), p.label.as_str()))
            .collect();
        sp.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut front: Vec<(f64, f64)> = Vec::new();
        for &(x, y, _) in &sp {
            if front.last().is_none_or(|l| y < l.1) {
                front.push((x, y));
            }
        }
        chart
            .draw_series(LineSeries::new(front, c.stroke_width(2)))
            .map_err(de)?;
        let s = chart
            .draw_series(
                sp.iter()
                    .map(|&(x, y, _)| Circle::new((x, y), 6, c.filled())),
            )
            .map_err(de)?;
        if text {
            s.label(format!("{name} (line: Pareto front)"))
                .legend(move |(x, y)| {
                    EmptyElement::at((x + 15, y))
                        + Circle::new((0, 0), 6, c.filled())
                        + PathElement::new(vec![(-15, 0), (15, 0)], c.stroke_width(2))
                });
            chart
                .draw_series(sp.iter().map(|&(x, y, l)| {
                    EmptyElement::at((x, y))
                        + Text::new(l.to_string(), (9, -4), (FONT, 13).into_font().color(&grey))
                }))
                .map_err(de)?;
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .margin(12)
            .label_font((FONT, 18))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(de)?;
    }
    root.present().map_err(de)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats() {
        assert_eq!(fmt_delta_mm(0.1e-3), "0.10");
        assert_eq!(fmt_delta_mm(0.06e-3), "0.06");
        assert_eq!(fmt_delta_mm(0.125e-3), "0.125");
        assert_eq!(fmt_delta_mm(1e-3), "1.00");
        assert_eq!(fmt_num(f64::NAN), "nan");
        assert_eq!(fmt_num(1.5), "1.5");
        assert_eq!(fmt_num(1.25e-8), "1.25e-8");
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_decimal(5.0, 0), "5");
        assert_eq!(fmt_decimal(12.5, 0), "12.5");
        assert!(error_pct(f64::NAN, 500.0).is_nan());
        assert!((error_pct(550.0, 500.0) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn field_map_is_a_png() {
        let (nx, ny, d) = (40usize, 20usize, 1e-4);
        let mut pos = Vec::new();
        let mut val = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                pos.push([i as f64 * d, j as f64 * d, 0.0]);
                val.push(0.01 * (i as f64 / nx as f64) + 0.005 * (j as f64 / ny as f64));
            }
        }
        let g = FieldGrid::from_layer(&pos, &val, d, 0.0, 5e-6);
        assert_eq!((g.nx, g.ny), (nx, ny));
        let (lo, hi) = g.quantiles(0.0, 1.0).unwrap();
        assert!(lo == 0.0 && hi > 0.014);
        let dir = std::env::temp_dir().join(format!("dlsm_report_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("map.png");
        chart_field(&path, "test map", &g, (lo, hi), "eps_yy (%)").unwrap();
        let b = std::fs::read(&path).unwrap();
        assert_eq!(&b[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn jet_ends() {
        assert_eq!(jet(0.0), RGBColor(0, 0, 128));
        assert_eq!(jet(1.0), RGBColor(128, 0, 0));
        assert_eq!(jet(0.5), RGBColor(128, 255, 128));
    }
}
