//! Running the PMMA strip test: the static preload (fracture off, solved once per plate and
//! scaled to each load through `StaticCache`), then the dynamics with fracture on, the crack
//! front followed and measured until the run ends.

use super::analysis::analyse_branching;
use super::build::crack_rectangle;
use super::front::BranchTip;
use super::front::CrackFront;
use super::{
    build, eq17_energy, eq1_speed, fit_speed, front_speed, BranchRun, BranchSample, Branching,
    Event, PmmaConfig, PmmaResult, PmmaStatus, Precrack, TimeStep, TipSample,
};
use crate::error::{Error, Result};
use crate::model::checkpoint::{
    persist_enum, persist_struct, seal, unseal, write_atomic, Persist, Reader, CONTENT_PMMA_RUN,
};
use crate::model::Model;
use crate::plate::PlateModuli;
use std::path::Path;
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
    run_checkpointed(cfg, cache, observer, None)
}

/// Where and how often a run saves its state (`run_checkpointed`).
#[derive(Clone, Debug)]
pub struct Checkpoints<'a> {
    /// The checkpoint file, replaced atomically at each save.
    pub path: &'a Path,
    /// Simulated time between saves (s); 0 or infinite: none.
    pub every: f64,
    /// Continue from `path` when it exists (else start afresh).
    pub resume: bool,
}

/// The state of a run's dynamic stage between two blocks of steps: the model and everything
/// the loop and the final measurements read. Saved whole by `Checkpoints`, so that a resumed
/// run gives the same result as one never interrupted.
struct Dynamics {
    /// `config_key` of the run's configuration (a checkpoint resumes only its own run).
    key: String,
    m: Model,
    y_mid: f64,
    ref_iterations: usize,
    static_iterations: usize,
    static_wall_s: f64,
    stored_total: f64,
    w_lattice: f64,
    w_eq17: f64,
    dt: f64,
    cut_energy: f64,
    created_base: f64,
    paid_base: f64,
    base: f64,
    tip: f64,
    front: CrackFront,
    tips: Vec<TipSample>,
    paths: Vec<TipSample>,
    branch_tips: Vec<BranchSample>,
    joined_seen: usize,
    cursor: usize,
    status: PmmaStatus,
    arrested: bool,
    last_advance_t: f64,
    worst_audit: f64,
    blocks: u64,
    snaps: Vec<f64>,
    /// Wall seconds spent before the last save (a resumed run adds them to its own).
    wall_before: f64,
}

persist_struct!(Dynamics {
    key,
    m,
    y_mid,
    ref_iterations,
    static_iterations,
    static_wall_s,
    stored_total,
    w_lattice,
    w_eq17,
    dt,
    cut_energy,
    created_base,
    paid_base,
    base,
    tip,
    front,
    tips,
    paths,
    branch_tips,
    joined_seen,
    cursor,
    status,
    arrested,
    last_advance_t,
    worst_audit,
    blocks,
    snaps,
    wall_before
});
persist_struct!(TipSample { t, tip });
persist_struct!(BranchTip {
    x,
    y,
    length,
    from_x,
    from_y,
    main_beyond
});
persist_struct!(BranchSample {
    t,
    tip,
    above,
    below
});
persist_struct!(BranchRun {
    length,
    x,
    y,
    from_x,
    main_beyond,
    speed
});
persist_struct!(Branching {
    split_length,
    onset_x,
    onset_t,
    speed_before
});
persist_enum!(PmmaStatus {
    Ok,
    Unstable,
    Runaway,
    Timeout,
    Short
});
persist_struct!(PmmaResult {
    particles,
    bonds,
    steps,
    dt,
    wall_s,
    static_iterations,
    static_wall_s,
    w_eq17,
    w_lattice,
    v_exp,
    v_sim,
    v_front,
    v_path,
    v_path_front,
    final_path,
    arrested,
    branched,
    branching,
    branch_tips,
    branches,
    status,
    energy_error_pct,
    g_lattice,
    negative_dissipation_pct,
    energy_created_pct,
    energy_paid_pct,
    energy_unpaid_pct,
    c_rayleigh,
    tip,
    final_tip
});

impl Persist for [BranchRun; 2] {
    fn put(&self, w: &mut Vec<u8>) {
        self[0].put(w);
        self[1].put(w);
    }
    fn get(r: &mut Reader<'_>) -> Result<Self> {
        Ok([BranchRun::get(r)?, BranchRun::get(r)?])
    }
}

/// What a run's results depend on: its configuration but the thread count.
fn config_key(cfg: &PmmaConfig) -> String {
    let mut c = cfg.clone();
    c.threads = 1;
    format!("{c:?}")
}

/// A finished run's result as bytes (the container of `crate::model::checkpoint`), for a
/// caller that keeps finished runs, such as `dlsm pmma --resume`.
pub fn result_bytes(r: &PmmaResult) -> Vec<u8> {
    let mut w = Vec::new();
    r.put(&mut w);
    seal(CONTENT_PMMA_RUN + 1, &w)
}

/// The result `result_bytes` wrote; refused with a message when the bytes are not one.
pub fn result_from_bytes(bytes: &[u8]) -> Result<PmmaResult> {
    let mut r = Reader::new(unseal(bytes, CONTENT_PMMA_RUN + 1)?);
    let x = PmmaResult::get(&mut r)?;
    r.finish()?;
    Ok(x)
}

/// The saved dynamic stage at `path`, if it is this configuration's.
fn load_dynamics(path: &Path, cfg: &PmmaConfig) -> Result<Dynamics> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::invalid(format!("cannot read {}: {e}", path.display())))?;
    let payload = unseal(&bytes, CONTENT_PMMA_RUN)
        .map_err(|e| Error::invalid(format!("{}: {}", path.display(), e.message)))?;
    let mut r = Reader::new(payload);
    let mut d = Dynamics::get(&mut r)?;
    r.finish()?;
    if d.key != config_key(cfg) {
        return Err(Error::invalid(format!(
            "{} is the checkpoint of another run configuration",
            path.display()
        )));
    }
    d.m.set_threads(cfg.threads)?;
    Ok(d)
}

/// `run_prepared`, saving the dynamic stage's state every `ck.every` of simulated time to
/// `ck.path`, and with `ck.resume` continuing from it: the result is the same, bit for bit, as
/// a run never interrupted (but for the wall-clock times).
pub fn run_checkpointed(
    cfg: &PmmaConfig,
    cache: &StaticCache,
    observer: &mut dyn FnMut(Event),
    ck: Option<&Checkpoints>,
) -> Result<PmmaResult> {
    let t_start = Instant::now();
    let resumed = match ck {
        Some(c) if c.resume && c.path.exists() => Some(load_dynamics(c.path, cfg)?),
        _ => None,
    };
    let mut s = match resumed {
        Some(d) => d,
        None => start_dynamics(cfg, cache)?,
    };
    dynamics(cfg, &mut s, observer, ck, t_start)?;
    Ok(finish(cfg, s, t_start))
}

/// Whether `run` steps each run's dynamics decomposed over the ranks of MPI_COMM_WORLD
/// (`set_distribute_runs`).
static DISTRIBUTE_RUNS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn distribute_runs() -> bool {
    DISTRIBUTE_RUNS.load(std::sync::atomic::Ordering::Relaxed)
}

/// Step every run's dynamics decomposed over the ranks of MPI_COMM_WORLD (`mpirun -np N dlsm
/// pmma`: every rank runs the same runs in the same order, one at a time; the results are the
/// serial build's bits). MPI must be initialised. Refused (Unsupported) in a build without the
/// `mpi` feature.
pub fn set_distribute_runs(on: bool) -> Result<()> {
    if on && !cfg!(feature = "mpi") {
        return Err(crate::dist::unsupported());
    }
    DISTRIBUTE_RUNS.store(on, std::sync::atomic::Ordering::Relaxed);
    Ok(())
}

/// The static stage, the cut, the perturbation, fracture switched on: the dynamic stage at t = 0.
fn start_dynamics(cfg: &PmmaConfig, cache: &StaticCache) -> Result<Dynamics> {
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
    if distribute_runs() {
        // Every rank of the world ran the same static stage (the same bits); the dynamics is
        // stepped decomposed over them (`crate::dist`).
        #[cfg(feature = "mpi")]
        m.distribute(mpi::topology::Communicator::duplicate(
            &mpi::topology::SimpleCommunicator::world(),
        ))?;
    }
    m.set_fracture(true)?;
    let created_base = m.energy_created();
    let paid_base = m.energy_paid_back();
    let e0 = m.energies();
    // The payback damping's work (`Model::set_energy_payback`) is energy dissipated too.
    let base = e0.held() - e0.external_work;
    let (lo, hi) = m.lattice().bounds();
    let front = CrackFront::new(lo, hi, d, y_mid, cfg.crack_length);
    let mut snaps: Vec<f64> = cfg.snapshot_times.clone();
    snaps.sort_by(|a, b| b.total_cmp(a));
    Ok(Dynamics {
        key: config_key(cfg),
        m,
        y_mid,
        ref_iterations,
        static_iterations: info.iterations,
        static_wall_s,
        stored_total,
        w_lattice,
        w_eq17,
        dt,
        cut_energy,
        created_base,
        paid_base,
        base,
        tip: cfg.crack_length,
        front,
        tips: vec![TipSample {
            t: 0.0,
            tip: cfg.crack_length,
        }],
        // The crack's length along its own path beyond the pre-crack (`CrackFront`).
        paths: vec![TipSample { t: 0.0, tip: 0.0 }],
        branch_tips: Vec::new(),
        joined_seen: 0,
        cursor: 0,
        status: PmmaStatus::Ok,
        arrested: false,
        last_advance_t: 0.0,
        worst_audit: 0.0,
        blocks: 0,
        snaps,
        wall_before: 0.0,
    })
}

/// The dynamic stage from where `s` stands until the run ends, saving `s` at block ends
/// every `ck.every` of simulated time.
fn dynamics(
    cfg: &PmmaConfig,
    s: &mut Dynamics,
    observer: &mut dyn FnMut(Event),
    ck: Option<&Checkpoints>,
    t_start: Instant,
) -> Result<()> {
    let d = cfg.spacing;
    let (y_mid, stored_total, base) = (s.y_mid, s.stored_total, s.base);
    let x_end = (s.m.lattice().bounds().1[0]) - 1.5 * d;
    let all = cfg.all_breakable();
    let block = 10u64;
    let audit_every = 20u64;
    let mut last_report = Instant::now();
    let mut steps_at_report = s.m.steps_taken();
    // A crack that has not moved for this long has arrested: many times the time a wave needs
    // to cross the plate height (the plate's own unloading time).
    let arrest_time = (2.0 * cfg.height / cfg.material.s_wave_speed()).max(20e-6);
    let every = ck.map_or(0.0, |c| c.every);
    let saving = every > 0.0 && every.is_finite();
    let mut next_save = if saving {
        ((s.m.time() / every).floor() + 1.0) * every
    } else {
        f64::INFINITY
    };
    loop {
        let t0 = s.m.time();
        if let Err(e) = s.m.step(block) {
            if e.kind == crate::error::ErrorKind::Numerical {
                s.status = PmmaStatus::Unstable;
                break;
            }
            return Err(e);
        }
        s.blocks += 1;
        let t = s.m.time();
        let log = s.m.broken_log();
        let mut new_tip = s.tip;
        s.front.now = t;
        for b in &log[s.cursor..] {
            let on_plane = (b.midpoint[1] - y_mid).abs() < 0.25 * d;
            if on_plane || all {
                new_tip = new_tip.max(s.front.add(b.midpoint[0], b.midpoint[1]));
            }
        }
        s.cursor = log.len();
        if new_tip > s.tip {
            s.tip = new_tip;
            s.last_advance_t = t;
            s.tips.push(TipSample { t, tip: s.tip });
        }
        if s.front.path > s.paths[s.paths.len() - 1].tip {
            s.paths.push(TipSample {
                t,
                tip: s.front.path,
            });
        }
        // The branches change only when cells join (the sweep over the crack is O(its cells)).
        if all && (s.branch_tips.is_empty() || s.front.joined.len() != s.joined_seen) {
            s.joined_seen = s.front.joined.len();
            let [above, below] = s.front.branches();
            s.branch_tips.push(BranchSample {
                t,
                tip: s.tip,
                above,
                below,
            });
        }
        if s.blocks.is_multiple_of(audit_every) {
            let e = s.m.energies();
            let bal = e.external_work - (e.held() - base);
            s.worst_audit = s.worst_audit.max(bal.abs());
            if !(e.kinetic.is_finite()) || e.kinetic > 2.0 * stored_total {
                s.status = PmmaStatus::Runaway;
                break;
            }
        }
        while let Some(&ts) = s.snaps.last() {
            if ts <= t && ts > t0 - 1e-15 {
                observer(Event::Snapshot { t, model: &mut s.m });
                s.snaps.pop();
            } else if ts < t0 {
                s.snaps.pop();
            } else {
                break;
            }
        }
        if last_report.elapsed().as_secs_f64() > 2.0 {
            let sps =
                (s.m.steps_taken() - steps_at_report) as f64 / last_report.elapsed().as_secs_f64();
            observer(Event::Progress {
                t,
                steps: s.m.steps_taken(),
                tip: s.tip,
                steps_per_s: sps,
            });
            last_report = Instant::now();
            steps_at_report = s.m.steps_taken();
        }
        if s.tip >= x_end {
            // Done, unless a requested snapshot (a Fig. 9 map) is still ahead.
            if s.snaps.iter().all(|&ts| ts > cfg.max_time) {
                break;
            }
        } else if t - s.last_advance_t > arrest_time {
            s.arrested = true;
            break;
        }
        if t > cfg.max_time {
            s.status = PmmaStatus::Timeout;
            break;
        }
        if t >= next_save {
            // At a block's end, with the loop's state complete: a resumed run continues here.
            next_save = ((t / every).floor() + 1.0) * every;
            if let Some(c) = ck {
                s.wall_before += t_start.elapsed().as_secs_f64();
                let mut w = Vec::new();
                s.put(&mut w);
                s.wall_before -= t_start.elapsed().as_secs_f64();
                write_atomic(c.path, &seal(CONTENT_PMMA_RUN, &w)).map_err(|e| {
                    Error::invalid(format!("cannot write {}: {e}", c.path.display()))
                })?;
            }
        }
    }
    Ok(())
}

/// The measurements of a finished dynamic stage.
fn finish(cfg: &PmmaConfig, s: Dynamics, t_start: Instant) -> PmmaResult {
    let d = cfg.spacing;
    let thickness = cfg.layers as f64 * d;
    let Dynamics {
        mut m,
        y_mid,
        ref_iterations,
        static_iterations,
        static_wall_s,
        stored_total,
        w_lattice,
        w_eq17,
        dt,
        cut_energy,
        created_base,
        paid_base,
        base,
        tip,
        mut front,
        tips,
        paths,
        branch_tips,
        mut status,
        arrested,
        mut worst_audit,
        wall_before,
        ..
    } = s;
    let all = cfg.all_breakable();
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
    PmmaResult {
        particles: m.num_particles(),
        bonds: m.num_bonds(),
        steps: m.steps_taken(),
        dt,
        wall_s: wall_before + t_start.elapsed().as_secs_f64(),
        // The reference solve's iterations (0 when this run reused a cached solution).
        static_iterations: ref_iterations + static_iterations,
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
    }
}
