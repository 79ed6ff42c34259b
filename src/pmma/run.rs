//! Running the PMMA strip test: the static preload (fracture off, solved once per plate and
//! scaled to each load through `StaticCache`), then the dynamics with fracture on, the crack
//! front followed and measured until the run ends.

use super::analysis::analyse_branching;
use super::build::crack_rectangle;
use super::front::CrackFront;
use super::{
    build, eq17_energy, eq1_speed, fit_speed, front_speed, BranchRun, BranchSample, Branching,
    Event, PmmaConfig, PmmaResult, PmmaStatus, Precrack, TimeStep, TipSample,
};
use crate::error::Result;
use crate::plate::PlateModuli;
use std::time::Instant;

/// Static solutions kept between runs of the same plate. The static stage (fracture off, the
/// pre-crack open) is linear in Delta and does not depend on the law: it is solved once at
/// `DELTA_REF` and each run starts from that field scaled to its load, on which the solve
/// then stops at once (its relative residual scales with it).
#[derive(Default)]
pub struct StaticCache {
    entries: Vec<(String, f64, Vec<[f64; 3]>)>,
}

impl StaticCache {
    /// The load (m) at which the cached solutions are solved.
    pub const DELTA_REF: f64 = 1e-4;

    /// What the static solution depends on besides Delta.
    fn key(cfg: &PmmaConfig) -> String {
        format!(
            "{:?}",
            (
                cfg.spacing,
                cfg.layers,
                cfg.length,
                cfg.height,
                cfg.crack_length,
                cfg.material,
                cfg.alpha,
                cfg.springs,
                cfg.precrack,
            )
        )
    }

    /// The cached solution of `cfg`'s plate: (its load, its displacements).
    fn entry(&self, cfg: &PmmaConfig) -> Option<(f64, &[[f64; 3]])> {
        let key = StaticCache::key(cfg);
        self.entries
            .iter()
            .find(|e| e.0 == key)
            .map(|e| (e.1, &e.2[..]))
    }

    /// Whether the static solution of `cfg`'s plate is cached.
    pub fn contains(&self, cfg: &PmmaConfig) -> bool {
        self.entry(cfg).is_some()
    }

    /// Solve the static stage of `cfg`'s plate at the reference load unless it is cached.
    /// Returns that solve's (iterations, wall seconds), (0, 0) when it was cached. Runs that
    /// share a prepared cache (`run_prepared`, from several threads) give the numbers each
    /// gives alone.
    pub fn prepare(&mut self, cfg: &PmmaConfig) -> Result<(usize, f64)> {
        if self.contains(cfg) {
            return Ok((0, 0.0));
        }
        let ts = Instant::now();
        let (u, iterations) = reference_solution(cfg)?;
        self.entries
            .push((StaticCache::key(cfg), StaticCache::DELTA_REF, u));
        Ok((iterations, ts.elapsed().as_secs_f64()))
    }
}

/// Run one load: static preload (fracture off), then dynamics with fracture on until the tip
/// reaches the far edge, arrests, the run turns unstable, or `max_time` passes.
pub fn run(cfg: &PmmaConfig, observer: &mut dyn FnMut(Event)) -> Result<PmmaResult> {
    run_cached(cfg, &mut StaticCache::default(), observer)
}

/// `run`, starting the static solve from a cached solution of the same plate when there is one
/// (and caching this run's). The reference solve, when this run makes it, counts in its
/// `static_iterations`, `static_wall_s` and `wall_s`.
pub fn run_cached(
    cfg: &PmmaConfig,
    cache: &mut StaticCache,
    observer: &mut dyn FnMut(Event),
) -> Result<PmmaResult> {
    let (iterations, seconds) = cache.prepare(cfg)?;
    let mut r = run_prepared(cfg, cache, observer)?;
    r.static_iterations += iterations;
    r.static_wall_s += seconds;
    r.wall_s += seconds;
    Ok(r)
}

/// The static solution of `cfg`'s plate at `StaticCache::DELTA_REF`, and its CG iterations.
fn reference_solution(cfg: &PmmaConfig) -> Result<(Vec<[f64; 3]>, usize)> {
    // Solved once at the reference load; every load then starts from the same scaled field,
    // so a run gives the same numbers alone or in a batch (runs with every bond breakable are
    // chaotic enough that solver-tolerance differences would show in their speeds).
    let mut rc = cfg.clone();
    rc.delta = StaticCache::DELTA_REF;
    let (mut r, _) = build(&rc)?;
    r.set_fracture(false)?;
    let iterations = r.static_solve(1e-8, 50_000)?.iterations;
    Ok((r.displacements().to_vec(), iterations))
}

/// `run` from a cache that `StaticCache::prepare` filled for this plate (read only, so several
/// runs can share it). Without an entry for the plate, the run solves the reference load
/// itself (counted in its `static_iterations`) and caches nothing.
pub fn run_prepared(
    cfg: &PmmaConfig,
    cache: &StaticCache,
    observer: &mut dyn FnMut(Event),
) -> Result<PmmaResult> {
    let t_start = Instant::now();
    let (mut m, y_mid) = build(cfg)?;
    let d = cfg.spacing;
    let thickness = cfg.layers as f64 * d;
    // Static stage.
    m.set_fracture(false)?;
    let ts = Instant::now();
    let mut ref_iterations = 0;
    let local;
    let (d0, u0) = match cache.entry(cfg) {
        Some(e) => e,
        None => {
            let (u, it) = reference_solution(cfg)?;
            ref_iterations = it;
            local = u;
            (StaticCache::DELTA_REF, &local[..])
        }
    };
    let s = cfg.delta / d0;
    let guess: Vec<[f64; 3]> = u0.iter().map(|u| [s * u[0], s * u[1], s * u[2]]).collect();
    m.set_displacements(&guess)?;
    let info = m.static_solve(1e-8, 50_000)?;
    let static_wall_s = ts.elapsed().as_secs_f64();
    // Stored energy per unit crack area: the far half of the plate, where the crack has no say.
    let x_half = 0.5 * cfg.length;
    let stored_total = m.elastic_energy();
    let w_lattice = m.bond_energy_beyond_x(x_half) / ((cfg.length - x_half) * thickness);
    let w_eq17 = eq17_energy(cfg.material.youngs_modulus, cfg.delta, cfg.height);
    // Dynamic stage.
    let dt = match cfg.dt {
        TimeStep::Fixed(dt) => dt,
        TimeStep::FractionOfCritical(f) => f * m.critical_dt(),
    };
    m.set_dt(dt)?;
    m.set_shear_model(cfg.shear);
    let cut_energy = if cfg.precrack == Precrack::Dynamic {
        let (a, b) = crack_rectangle(cfg);
        m.cut_rectangle_loaded(1, y_mid, a, b)?.1
    } else {
        0.0
    };
    if let Some(p) = &cfg.perturbation {
        // After the static stage and the cut, so that the energy audit starts from the state
        // the dynamics sees; the loaded rows keep their prescribed place.
        let mut loaded = vec![false; m.num_particles()];
        let rows = [m.lattice().face(1, false), m.lattice().face(1, true)];
        for q in rows.into_iter().flatten() {
            loaded[q] = true;
        }
        p.apply(&mut m, &loaded, cfg.layers)?;
    }
    m.set_fracture(true)?;
    let created_base = m.energy_created();
    let paid_base = m.energy_paid_back();
    let e0 = m.energies();
    // The payback damping's work (`Model::set_energy_payback`) is energy dissipated too.
    let base = e0.held() - e0.external_work;
    let x_end = (m.lattice().bounds().1[0]) - 1.5 * d;
    let all = cfg.all_breakable();
    let mut tip = cfg.crack_length;
    let (lo, hi) = m.lattice().bounds();
    let mut front = CrackFront::new(lo, hi, d, y_mid, cfg.crack_length);
    let mut tips = vec![TipSample { t: 0.0, tip }];
    // The crack's length along its own path beyond the pre-crack (`CrackFront`).
    let mut paths = vec![TipSample { t: 0.0, tip: 0.0 }];
    let mut branch_tips: Vec<BranchSample> = Vec::new();
    let mut joined_seen = 0;
    let mut cursor = 0;
    let mut status = PmmaStatus::Ok;
    let mut arrested = false;
    let mut last_advance_t = 0.0;
    let mut worst_audit = 0.0f64;
    let block = 10u64;
    let audit_every = 20u64;
    let mut blocks = 0u64;
    let mut snaps: Vec<f64> = cfg.snapshot_times.clone();
    snaps.sort_by(|a, b| b.total_cmp(a));
    let mut last_report = Instant::now();
    let mut steps_at_report = 0u64;
    // A crack that has not moved for this long has arrested: many times the time a wave needs
    // to cross the plate height (the plate's own unloading time).
    let arrest_time = (2.0 * cfg.height / cfg.material.s_wave_speed()).max(20e-6);
    loop {
        let t0 = m.time();
        if let Err(e) = m.step(block) {
            if e.kind == crate::error::ErrorKind::Numerical {
                status = PmmaStatus::Unstable;
                break;
            }
            return Err(e);
        }
        blocks += 1;
        let t = m.time();
        let log = m.broken_log();
        let mut new_tip = tip;
        front.now = t;
        for b in &log[cursor..] {
            let on_plane = (b.midpoint[1] - y_mid).abs() < 0.25 * d;
            if on_plane || all {
                new_tip = new_tip.max(front.add(b.midpoint[0], b.midpoint[1]));
            }
        }
        cursor = log.len();
        if new_tip > tip {
            tip = new_tip;
            last_advance_t = t;
            tips.push(TipSample { t, tip });
        }
        if front.path > paths[paths.len() - 1].tip {
            paths.push(TipSample { t, tip: front.path });
        }
        // The branches change only when cells join (the sweep over the crack is O(its cells)).
        if all && (branch_tips.is_empty() || front.joined.len() != joined_seen) {
            joined_seen = front.joined.len();
            let [above, below] = front.branches();
            branch_tips.push(BranchSample {
                t,
                tip,
                above,
                below,
            });
        }
        if blocks.is_multiple_of(audit_every) {
            let e = m.energies();
            let bal = e.external_work - (e.held() - base);
            worst_audit = worst_audit.max(bal.abs());
            if !(e.kinetic.is_finite()) || e.kinetic > 2.0 * stored_total {
                status = PmmaStatus::Runaway;
                break;
            }
        }
        while let Some(&ts) = snaps.last() {
            if ts <= t && ts > t0 - 1e-15 {
                observer(Event::Snapshot { t, model: &mut m });
                snaps.pop();
            } else if ts < t0 {
                snaps.pop();
            } else {
                break;
            }
        }
        if last_report.elapsed().as_secs_f64() > 2.0 {
            let sps =
                (m.steps_taken() - steps_at_report) as f64 / last_report.elapsed().as_secs_f64();
            observer(Event::Progress {
                t,
                steps: m.steps_taken(),
                tip,
                steps_per_s: sps,
            });
            last_report = Instant::now();
            steps_at_report = m.steps_taken();
        }
        if tip >= x_end {
            // Done, unless a requested snapshot (a Fig. 9 map) is still ahead.
            if snaps.iter().all(|&ts| ts > cfg.max_time) {
                break;
            }
        } else if t - last_advance_t > arrest_time {
            arrested = true;
            break;
        }
        if t > cfg.max_time {
            status = PmmaStatus::Timeout;
            break;
        }
    }
    let e = m.energies();
    let bal = e.external_work - (e.held() - base);
    worst_audit = worst_audit.max(bal.abs());
    let created: f64 = m.bond_energies().iter().map(|x| (-x[1]).max(0.0)).sum();
    let (a, b) = cfg.window;
    let v = fit_speed(&tips, a, b);
    let v_sim = match v {
        Some(v) => v,
        None if arrested => 0.0,
        None => f64::NAN,
    };
    if v.is_none() && !arrested && status == PmmaStatus::Ok {
        status = PmmaStatus::Short;
    }
    let crack_area = (tip - cfg.crack_length).max(d) * thickness;
    // Link-ups: advances over 5 spacings in one block of steps.
    let v_front = front_speed(&tips, a, b, 5.0 * d).unwrap_or(f64::NAN);
    // The same window, as lengths along the path from the pre-crack tip.
    let (pa, pb) = (a - cfg.crack_length, b - cfg.crack_length);
    let v_path = match fit_speed(&paths, pa, pb) {
        Some(v) => v,
        None if arrested => 0.0,
        None => f64::NAN,
    };
    let v_path_front = front_speed(&paths, pa, pb, 5.0 * d).unwrap_or(f64::NAN);
    let branching = if all {
        analyse_branching(&m, y_mid, &tips)
    } else {
        Branching::default()
    };
    let w_exp = w_eq17;
    // An unstable or runaway run is never averaged into a speed.
    let failed = status.failed();
    let speed = |v: f64| if failed { f64::NAN } else { v };
    // With only the crack plane breakable the crack is a line: no branches.
    let branches = if all {
        front.branch_runs().map(|b| BranchRun {
            speed: speed(b.speed),
            ..b
        })
    } else {
        [BranchRun::NONE; 2]
    };
    Ok(PmmaResult {
        particles: m.num_particles(),
        bonds: m.num_bonds(),
        steps: m.steps_taken(),
        dt,
        wall_s: t_start.elapsed().as_secs_f64(),
        // The reference solve's iterations (0 when this run reused a cached solution).
        static_iterations: ref_iterations + info.iterations,
        static_wall_s,
        w_eq17,
        w_lattice,
        v_exp: eq1_speed(w_exp),
        v_sim: speed(v_sim),
        v_front: speed(v_front),
        v_path: speed(v_path),
        v_path_front: speed(v_path_front),
        final_path: front.path,
        arrested,
        branched: branching.split_length >= 1e-3,
        branching,
        branch_tips,
        branches,
        status,
        energy_error_pct: 100.0 * worst_audit / stored_total,
        // The cut's energy is not the crack's.
        g_lattice: (e.dissipated - cut_energy) / crack_area,
        negative_dissipation_pct: 100.0 * created / stored_total,
        energy_created_pct: 100.0 * (m.energy_created() - created_base) / stored_total,
        energy_paid_pct: 100.0 * (m.energy_paid_back() - paid_base) / stored_total,
        energy_unpaid_pct: 100.0 * m.energy_unpaid() / stored_total,
        // A diagnostic: NaN rather than losing the run if the measurement fails.
        c_rayleigh: PlateModuli::measure(cfg.layers, d, m.micro().kn, m.micro().ks)
            .ok()
            .and_then(|c| c.rayleigh_speed(cfg.material.density))
            .unwrap_or(f64::NAN),
        final_tip: tip,
        tip: tips,
    })
}
