//! `dlsm calibrate`: fit the RD-F rate parameters (u-dot_ref^u, u-dot_ref^k, eta, xi) of Eq. 15 to
//! the six measured crack speeds of Eq. 1, by Nelder-Mead on their logarithms, each evaluation a
//! full set of PMMA runs at the chosen resolution.

use crate::opts::{self, parse_list, Opts, LAW_OPTIONS, PLATE_OPTIONS, R};
use crate::progress::Progress;
use crate::report;
use dlsm::pmma::{self, defaults, Event, PmmaConfig, PmmaStatus, StaticCache, TimeStep};
use dlsm::{LawKind, RateParams};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const USAGE: &str = "usage: dlsm calibrate [options]

Fits the four RD-F rate parameters of Eq. 15 (u-dot_ref^u, u-dot_ref^k, eta, xi) to the crack
speeds of Eq. 1 at the given loads: Nelder-Mead on their logarithms, starting from the paper's
values (40 m/s, 5 m/s, 4.0, 0.2). Each evaluation runs every load once at the given resolution (the
static stage is solved once and reused). The speed is the fitted tip speed, or the front's own
speed (v_front) where every bond may break (Delta = 0.16 mm). The residual is the root mean square of the relative
speed errors over the loads, in %; a run without a measured speed (arrest, timeout, instability)
counts as -100 %. Prints every evaluation, then the best parameters, their residual and table.

options:
  --delta MM[,MM...]          loads (default 0.06,0.08,0.10,0.12,0.14,0.16)
  --spacing-mm D              spacing (default 0.1)
  --layers N                  layers (default 2, as dlsm pmma)
  --dt-frac F                 time step as a fraction of critical (default 0.9)
  --law-variable norm|normal|tensile-norm
                              the law's u (default tensile-norm, as dlsm pmma)
  --fit-weight binary|fade|ultimate   a damaged bond's weight in the strain fit (default
                              ultimate, as dlsm pmma)
  --damaged-shear same|squared|off    a softening bond's shear spring (default off, as dlsm pmma)
  --energy-payback off|on     take the energy the law bonds create back out (default off;
                              dlsm pmma)
  --springs eq2|plate         k_n, k_s from Eq. 2 (default) or matched to the plate (dlsm pmma)
  --rate-window shear|instant|US
                              the bonds' rate filter (default shear: d / c_S; dlsm pmma)
  --evals N                   evaluation budget (default 40)
  --start U,K,ETA,XI          starting point (default 40,5,4,0.2)
  --threads N                 threads per run (default 1)
  --max-time-us T             longest simulated time per run (default 250)
  --out DIR                   output folder (default out/calibrate)
  --length-mm L --height-mm H --crack-mm C   a smaller plate, for quick checks only
  --quiet                     no progress on stderr (else a bar per run on a terminal, a
                              line at every tenth of a run where stderr is not one)

writes DIR/calibrate.csv: one row per evaluation.
";

struct Eval {
    x: [f64; 4],
    residual: f64,
    speeds: Vec<f64>,
}

struct Problem {
    /// The starting parameters and their logarithms: the start is evaluated with the given
    /// values exactly (exp(ln x) is not always x, and the runs are sensitive to the last bit).
    start: [f64; 4],
    x0: [f64; 4],
    base: PmmaConfig,
    deltas: Vec<f64>,
    cache: StaticCache,
    progress: Progress,
    evals: Vec<Eval>,
}

impl Problem {
    /// Rate parameters of the log-parameters `x`.
    fn params(&self, x: &[f64; 4]) -> RateParams {
        let v: [f64; 4] = if *x == self.x0 {
            self.start
        } else {
            x.map(f64::exp)
        };
        let mut r = RateParams::paper_rdf();
        r.udot_ref_u = v[0];
        r.udot_ref_k = v[1];
        r.eta = v[2];
        r.xi = v[3];
        r
    }

    /// Residual (%) of the log-parameters `x`; every evaluation is recorded.
    fn residual(&mut self, x: &[f64; 4]) -> f64 {
        let rp = self.params(x);
        let mut sum = 0.0;
        let mut speeds = Vec::new();
        for &delta in &self.deltas {
            let mut cfg = self.base.clone();
            cfg.delta = delta;
            cfg.rate_rdf.udot_ref_u = rp.udot_ref_u;
            cfg.rate_rdf.udot_ref_k = rp.udot_ref_k;
            cfg.rate_rdf.eta = rp.eta;
            cfg.rate_rdf.xi = rp.xi;
            let v_exp = pmma::eq1_speed(pmma::eq17_energy(
                cfg.material.youngs_modulus,
                delta,
                cfg.height,
            ));
            let tag = format!(
                "eval {} {} mm",
                self.evals.len() + 1,
                report::fmt_delta_mm(delta)
            );
            let mut bar = self.progress.run(&tag, &cfg);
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
            let got = pmma::run_cached(&cfg, &mut self.cache, &mut observer);
            bar.finish();
            let ok = PmmaStatus::Ok;
            let v = match got {
                // With every bond breakable the fitted speed includes link-ups with cracks that
                // broke ahead: the front's own speed is what Eq. 1 describes.
                Ok(r) if r.status == ok && cfg.all_breakable() && r.v_front.is_finite() => {
                    r.v_front
                }
                Ok(r) if r.status == ok && r.v_sim.is_finite() => r.v_sim,
                Ok(_) => f64::NAN,
                Err(e) => {
                    self.progress.note(&format!(
                        "dlsm calibrate: run at {} mm failed: {e}",
                        delta * 1e3
                    ));
                    f64::NAN
                }
            };
            let err = if v.is_finite() { v / v_exp - 1.0 } else { -1.0 };
            sum += err * err;
            speeds.push(v);
        }
        let residual = 100.0 * (sum / self.deltas.len() as f64).sqrt();
        let n = self.evals.len() + 1;
        self.progress.suspend(|| println!(
            "eval {n:3}: u_ref^u {:8.3} m/s  u_ref^k {:8.3} m/s  eta {:6.3}  xi {:6.3}  residual {:6.2} %  v = {}",
            rp.udot_ref_u,
            rp.udot_ref_k,
            rp.eta,
            rp.xi,
            residual,
            speeds
                .iter()
                .map(|v| if v.is_finite() { format!("{v:.0}") } else { "-".into() })
                .collect::<Vec<_>>()
                .join(" ")
        ));
        let _ = std::io::stdout().flush();
        self.evals.push(Eval {
            x: *x,
            residual,
            speeds,
        });
        residual
    }
}

/// Nelder-Mead (standard coefficients) from `x0` with initial steps `step`, at most `budget`
/// evaluations of `f`.
fn nelder_mead(p: &mut Problem, x0: [f64; 4], step: f64, budget: usize) {
    let mut simplex: Vec<([f64; 4], f64)> = Vec::new();
    let f0 = p.residual(&x0);
    simplex.push((x0, f0));
    for i in 0..4 {
        if p.evals.len() >= budget {
            return;
        }
        let mut x = x0;
        x[i] += step;
        let fx = p.residual(&x);
        simplex.push((x, fx));
    }
    while p.evals.len() < budget {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let worst = simplex[4];
        let mut c = [0.0; 4];
        for s in &simplex[..4] {
            for (ck, sk) in c.iter_mut().zip(&s.0) {
                *ck += sk / 4.0;
            }
        }
        let along =
            |t: f64| -> [f64; 4] { std::array::from_fn(|k| c[k] + t * (worst.0[k] - c[k])) };
        let xr = along(-1.0);
        let fr = p.residual(&xr);
        if fr < simplex[0].1 {
            if p.evals.len() >= budget {
                simplex[4] = (xr, fr);
                break;
            }
            let xe = along(-2.0);
            let fe = p.residual(&xe);
            simplex[4] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[3].1 {
            simplex[4] = (xr, fr);
        } else {
            if p.evals.len() >= budget {
                break;
            }
            let (xc, fc) = if fr < worst.1 {
                let x = along(-0.5);
                (x, p.residual(&x))
            } else {
                let x = along(0.5);
                (x, p.residual(&x))
            };
            if fc < worst.1.min(fr) {
                simplex[4] = (xc, fc);
            } else {
                // Shrink towards the best point.
                let best = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    if p.evals.len() >= budget {
                        return;
                    }
                    let x: [f64; 4] = std::array::from_fn(|k| best[k] + 0.5 * (s.0[k] - best[k]));
                    *s = (x, p.residual(&x));
                }
            }
        }
    }
}

pub fn main(args: &[String]) -> R<()> {
    let mut known = vec!["delta", "spacing-mm", "layers", "dt-frac", "evals", "start"];
    known.extend(["threads", "max-time-us", "out"]);
    known.extend(LAW_OPTIONS);
    known.extend(PLATE_OPTIONS);
    let o = Opts::parse_with_flags(args, &known, &["quiet"])?;
    let deltas = match o.get("delta") {
        Some(v) => parse_list("delta", v)?,
        None => opts::default_deltas_mm(),
    };
    let start = parse_list("start", o.str("start", "40,5,4,0.2"))?;
    if start.len() != 4 || start.iter().any(|x| !(*x > 0.0 && x.is_finite())) {
        return Err("--start needs four positive numbers U,K,ETA,XI".into());
    }
    let mut base = PmmaConfig::paper(LawKind::RdF, 1e-4);
    base.spacing = o.f64("spacing-mm", defaults::SPACING_MM)? * 1e-3;
    base.layers = o.usize("layers", defaults::LAYERS)?;
    let frac = o.f64("dt-frac", defaults::DT_FRAC)?;
    if !(frac > 0.0 && frac <= 1.0) {
        return Err("--dt-frac must lie in (0, 1]".into());
    }
    base.dt = TimeStep::FractionOfCritical(frac);
    opts::law_options(&o, &mut base)?;
    base.threads = o.usize("threads", 1)?;
    base.max_time = o.f64("max-time-us", defaults::MAX_TIME_US)? * 1e-6;
    opts::plate_options(&o, &mut base)?;
    let budget = o.usize("evals", 40)?;
    if deltas.is_empty() || deltas.iter().any(|d| !(*d > 0.0)) || base.layers == 0 || budget < 1 {
        return Err("loads must be positive, layers and evals at least 1".into());
    }
    let out = PathBuf::from(o.str("out", "out/calibrate"));
    fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let x0: [f64; 4] = std::array::from_fn(|k| start[k].ln());
    let mut p = Problem {
        start: std::array::from_fn(|k| start[k]),
        x0,
        base,
        deltas: deltas.iter().map(|d| d * 1e-3).collect(),
        cache: StaticCache::default(),
        progress: Progress::new(o.flag("quiet")),
        evals: Vec::new(),
    };
    // Initial steps of 0.2 in the logarithms: factors of 1.22 on each parameter.
    nelder_mead(&mut p, x0, 0.2, budget);
    print_best(&p)?;
    write_evals(&p, &out)
}

/// The best evaluation: its parameters and residual, and its speeds against the start's.
fn print_best(p: &Problem) -> R<()> {
    let best = p
        .evals
        .iter()
        .min_by(|a, b| a.residual.total_cmp(&b.residual))
        .ok_or("no evaluation ran")?;
    let rp = p.params(&best.x);
    println!(
        "best of {} evaluations: u_ref^u = {:.4} m/s, u_ref^k = {:.4} m/s, eta = {:.4}, xi = {:.4}; \
         residual {:.2} % (start: {:.2} %)",
        p.evals.len(),
        rp.udot_ref_u,
        rp.udot_ref_k,
        rp.eta,
        rp.xi,
        best.residual,
        p.evals[0].residual
    );
    println!(
        "delta_mm  W_N_per_m  v_exp_m_s  v_start_m_s  v_best_m_s  error_start_pct  error_best_pct"
    );
    for (k, &delta) in p.deltas.iter().enumerate() {
        let w = pmma::eq17_energy(p.base.material.youngs_modulus, delta, p.base.height);
        let v_exp = pmma::eq1_speed(w);
        let (v0, v1) = (p.evals[0].speeds[k], best.speeds[k]);
        println!(
            "{:>8}  {:>9.0}  {:>9.1}  {:>11.1}  {:>10.1}  {:>15.1}  {:>14.1}",
            report::fmt_delta_mm(delta),
            w,
            v_exp,
            v0,
            v1,
            report::error_pct(v0, v_exp),
            report::error_pct(v1, v_exp)
        );
    }
    Ok(())
}

/// calibrate.csv: one row per evaluation.
fn write_evals(p: &Problem, out: &Path) -> R<()> {
    let header = format!(
        "eval,udot_ref_u_m_s,udot_ref_k_m_s,eta,xi,residual_pct,{}",
        p.deltas
            .iter()
            .map(|d| format!("v_{}_m_s", report::fmt_delta_mm(*d)))
            .collect::<Vec<_>>()
            .join(",")
    );
    let rows = p.evals.iter().enumerate().map(|(i, e)| {
        let r = p.params(&e.x);
        format!(
            "{},{},{},{},{},{:.3},{}",
            i + 1,
            r.udot_ref_u,
            r.udot_ref_k,
            r.eta,
            r.xi,
            e.residual,
            e.speeds
                .iter()
                .map(|v| format!("{v:.2}"))
                .collect::<Vec<_>>()
                .join(",")
        )
    });
    let csv = out.join("calibrate.csv");
    report::write_csv(&csv, &header, rows)?;
    eprintln!("dlsm calibrate: wrote {}", csv.display());
    Ok(())
}
