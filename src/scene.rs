//! The paper's PMMA strip test (Sect. 4-6): a pre-strained plate with an edge crack, a static
//! preload with fracture off, then a dynamic run with fracture on, measuring the crack tip.
//!
//! Geometry: plate 32 x 16 mm, `layers` particle layers thick, spacing d; a 4 mm edge crack on the
//! centre plane from the left edge (bonds crossing it cut); Delta prescribed in y on the top and
//! bottom rows (x and z free). A single-layer plate has no out-of-plane stiffness but k_s < 0, so
//! its z displacements are held at zero (plane stress in 2-D).

use crate::boundary::Prescribed;
use crate::error::{check_positive, Error, Result};
use crate::fracture::{Breakable, DamagedShear, LawVariable};
use crate::lattice::Lattice;
use crate::law::{LawKind, MaterialLawInputs, RateParams};
use crate::material::{AlphaConvention, Material};
use crate::model::{FitUpdate, FitWeight, Model};
use crate::plate::{self, PlateModuli};
use crate::springs::ShearModel;
use std::time::Instant;

/// Eq. 1 fit to the experiments: v = v_L (1 - G_0 / W), v_L = 675 m/s, G_0 = 1000 N/m (0 below G_0).
pub fn eq1_speed(w: f64) -> f64 {
    (675.0 * (1.0 - 1000.0 / w)).max(0.0)
}

/// Eq. 17: stored energy per unit crack area W = 2 E Delta^2 / h (N/m).
pub fn eq17_energy(e: f64, delta: f64, h: f64) -> f64 {
    2.0 * e * delta * delta / h
}

/// The six loads of the paper (m).
pub const PAPER_DELTAS: [f64; 6] = [0.06e-3, 0.08e-3, 0.10e-3, 0.12e-3, 0.14e-3, 0.16e-3];

/// delta_2 for a run at spacing `l_star` (m): the paper's `delta2` where Eqs. 12-14 have a
/// solution with it, else the midpoint between the smallest feasible value and 1.
///
/// With phase II flat (Eq. 14), Eqs. 12-14 give delta_1 = s (1 + delta_2) / (g + s), where
/// s = (sigma_max / E) l* is the elongation at the tensile strength and g = 2 G_f / sigma_max;
/// delta_1 < delta_2 needs delta_2 > s / g. At the paper's 0.1 mm s / g = 0.30 and 0.536
/// works; at 0.2 mm s / g = 0.61 and the rule gives 0.80; at 0.4 mm s / g = 1.21 > 1 and no
/// delta_2 < 1 exists (a bond stores more elastic energy at the strength than G_f allows): Err.
pub fn delta2_for_spacing(cfg: &PmmaConfig, l_star: f64) -> Result<f64> {
    let s = cfg.sigma_max / cfg.material.youngs_modulus * l_star;
    let g = 2.0 * cfg.gf / cfg.sigma_max;
    let lower = s / g;
    if cfg.delta2 > lower {
        Ok(cfg.delta2)
    } else if lower < 1.0 {
        Ok(0.5 * (lower + 1.0))
    } else {
        Err(Error::invalid(format!(
            "no delta_2 < 1 solves Eqs. 12-14 at l* = {} mm: s / g = {lower:.3} >= 1 (the bond's \
             elastic energy at sigma_max exceeds what G_f allows)",
            l_star * 1e3
        )))
    }
}

/// Which bonds may break.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BreakableSet {
    /// The paper's choice: the crack plane only for Delta <= 0.14 mm, every bond above.
    Paper,
    Plane,
    All,
}

/// When the pre-crack is cut. The paper does not say whether its static stage already sees the
/// crack; a strip experiment strains the intact strip and then seeds the crack.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precrack {
    /// Cut before the static stage (default): the preload meets the crack, so the bonds at its
    /// tip start the dynamic stage loaded as the linear lattice's singular field loads them,
    /// many of them past the law's elastic limit.
    Static,
    /// The intact plate is preloaded and the crack is cut at t = 0, as bonds that break
    /// (`Model::cut_rectangle_loaded`): the tip field then builds up dynamically instead of
    /// starting at the static overload.
    Dynamic,
}

/// A seeded perturbation of the preloaded plate's displacements, to measure how far a run's
/// result depends on its initial state. Runs with every bond breakable at 0.16 mm are chaotic
/// (README, "How chaotic the 0.16 mm run is"): one run is one draw, and an ensemble of seeds
/// gives its mean and scatter at one time step. Each displacement component of every particle
/// off the loaded rows moves by `amplitude` times a number drawn uniformly from [-1, 1) by a
/// hash of (seed, particle, axis), so a seed gives the same plate at any thread count; z is
/// left alone in a one-layer plate (held in its plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// Any value; two seeds give independent draws.
    pub seed: u64,
    /// Largest displacement added (m): finite, at least 0 and at most 1 % of the spacing (a
    /// perturbation, not a new state; 1e-9 of the spacing is plenty to change a chaotic run).
    pub amplitude: f64,
}

impl Perturbation {
    /// The number in [-1, 1) for one (particle, axis): SplitMix64 of the seed and the index,
    /// a stateless hash so that draws need no order.
    fn draw(&self, particle: usize, axis: usize) -> f64 {
        let mut z = self.seed.wrapping_add(
            0x9E37_79B9_7F4A_7C15u64.wrapping_mul(3 * particle as u64 + axis as u64 + 1),
        );
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // The top 53 bits as a fraction in [0, 1), mapped to [-1, 1).
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    fn check(&self, spacing: f64) -> Result<()> {
        if !(self.amplitude.is_finite()
            && self.amplitude >= 0.0
            && self.amplitude <= 0.01 * spacing)
        {
            return Err(Error::invalid(format!(
                "perturbation amplitude must lie in [0, 0.01 spacing] = [0, {} m], got {}",
                0.01 * spacing,
                self.amplitude
            )));
        }
        Ok(())
    }

    /// Add the perturbation to `m`'s displacements, leaving the particles of the loaded rows
    /// (`loaded`) as they are.
    fn apply(&self, m: &mut Model, loaded: &[bool], layers: usize) -> Result<()> {
        let axes = if layers > 1 { 3 } else { 2 };
        let mut u = m.displacements().to_vec();
        for (p, up) in u.iter_mut().enumerate() {
            if loaded[p] {
                continue;
            }
            for (a, ua) in up.iter_mut().enumerate().take(axes) {
                *ua += self.amplitude * self.draw(p, a);
            }
        }
        m.set_displacements(&u)
    }
}

/// The rate filter's time constant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RateWindow {
    /// The paper's instantaneous backward difference (crack speeds then depend on dt).
    Instantaneous,
    /// d / c_S: the time a shear wave needs to cross one spacing (default).
    ShearCrossing,
    /// A given time constant (s).
    Seconds(f64),
}

/// Time step of the dynamic stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeStep {
    /// A fixed step (s); the paper's is 1e-8 s.
    Fixed(f64),
    /// A fraction of the lattice's critical step.
    FractionOfCritical(f64),
}

/// Where the springs k_n, k_s come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Springs {
    /// Eq. 2 with `PmmaConfig::alpha` (the paper's).
    Eq2,
    /// The k_n, k_s that give the modelled plate (its layers, free faces included) PMMA's
    /// E and nu in plane stress (`plate::matched_springs`). With Eq. 2 and the model-wide alpha
    /// a thin plate is stiffer than E and its Rayleigh speed is the lattice's, not PMMA's
    /// (two layers: E_y = 1.13 E, nu 0.55, c_R 1,091 m/s; ten: 1.03 E, 0.39, 948 m/s; PMMA
    /// 906 m/s). Two layers then get k_s > 0 (2.0 N/mm): no negative shear spring.
    Plate,
}

#[derive(Clone, Debug)]
pub struct PmmaConfig {
    pub law: LawKind,
    /// Prescribed displacement of each loaded row (m).
    pub delta: f64,
    pub spacing: f64,
    pub layers: usize,
    pub length: f64,
    pub height: f64,
    pub crack_length: f64,
    pub material: Material,
    pub sigma_max: f64,
    pub gf: f64,
    pub delta2: f64,
    pub rate_rdp: RateParams,
    pub rate_rdf: RateParams,
    /// Time constant of the bonds' rate filter (see `RateParams::window`).
    pub rate_window: RateWindow,
    pub alpha: AlphaConvention,
    /// Eq. 2 (default, the paper's) or springs matched to the plate.
    pub springs: Springs,
    /// What the law reads as u. Default `Norm`: |normal + shear deformation|, the paper's "u
    /// represents the norm of u"; `Normal` (the normal elongation alone) runs RD-F 25-35 %
    /// slower (README).
    pub law_variable: LawVariable,
    pub damaged_shear: DamagedShear,
    /// Pay back the energy the law bonds create by damping the particles that carry it
    /// (`Model::set_energy_payback`; default off).
    pub energy_payback: bool,
    /// The shear spring of the dynamic stage (the static stage always uses the symmetric
    /// `MultiBody`, which has the same elastic constants).
    pub shear: ShearModel,
    pub fit_weight: FitWeight,
    pub fit_update: FitUpdate,
    pub breakable: BreakableSet,
    pub precrack: Precrack,
    pub dt: TimeStep,
    /// Tip window of the speed fit, as distances from the left edge (m).
    pub window: (f64, f64),
    /// Longest simulated time (s).
    pub max_time: f64,
    pub threads: usize,
    /// Simulated times (s) at which to hand a snapshot to the observer.
    pub snapshot_times: Vec<f64>,
    /// A seeded perturbation of the preloaded plate (default none: the paper's run).
    pub perturbation: Option<Perturbation>,
}

impl PmmaConfig {
    /// The paper's set-up at a given law, load, spacing and layer count.
    pub fn paper(law: LawKind, delta: f64) -> Self {
        PmmaConfig {
            law,
            delta,
            spacing: 1e-4,
            layers: 10,
            length: 32e-3,
            height: 16e-3,
            crack_length: 4e-3,
            material: Material::pmma(),
            sigma_max: 75e6,
            gf: 300.0,
            delta2: 0.536,
            rate_rdp: RateParams::paper_rdp(),
            rate_rdf: RateParams::paper_rdf(),
            rate_window: RateWindow::ShearCrossing,
            alpha: AlphaConvention::Model,
            springs: Springs::Eq2,
            law_variable: LawVariable::Norm,
            damaged_shear: DamagedShear::SameRatio,
            energy_payback: false,
            shear: ShearModel::MultiBody,
            fit_weight: FitWeight::Binary,
            fit_update: FitUpdate::FreezeMidstep,
            breakable: BreakableSet::Paper,
            precrack: Precrack::Static,
            dt: TimeStep::Fixed(1e-8),
            window: (8e-3, 28e-3),
            max_time: 250e-6,
            threads: 1,
            snapshot_times: Vec::new(),
            perturbation: None,
        }
    }

    /// The time constant (s) of the bonds' rate filter that `rate_window` gives on this
    /// lattice (0: the instantaneous backward difference).
    pub fn rate_window_seconds(&self) -> f64 {
        match self.rate_window {
            RateWindow::Instantaneous => 0.0,
            RateWindow::ShearCrossing => self.spacing / self.material.s_wave_speed(),
            RateWindow::Seconds(s) => s,
        }
    }

    /// Whether every bond may break in this run.
    pub fn all_breakable(&self) -> bool {
        match self.breakable {
            BreakableSet::Paper => self.delta > 0.15e-3,
            BreakableSet::Plane => false,
            BreakableSet::All => true,
        }
    }
}

/// One (t, tip) sample (s, m from the left edge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipSample {
    pub t: f64,
    pub tip: f64,
}

/// The tips of the longest branches on the main crack's left (above, for a crack running in
/// +x) and right (below) at time t (`PmmaResult::branch_tips`; `CrackFront`), with the crack's
/// tip (largest x).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchSample {
    pub t: f64,
    pub tip: f64,
    pub above: Option<BranchTip>,
    pub below: Option<BranchTip>,
}

/// The longest branch on one side of the main crack at the end of a run (`CrackFront`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchRun {
    /// Length (m) along its path beyond its junction with the main crack; 0 without a branch.
    pub length: f64,
    /// Its tip at the end (m); NaN without a branch.
    pub x: f64,
    pub y: f64,
    /// x (m) of its junction; NaN without a branch.
    pub from_x: f64,
    /// The main crack's length (m) along its path beyond the junction; NaN without a branch.
    pub main_beyond: f64,
    /// Its speed (m/s) along its own path: its advance without the link-ups over the time from
    /// its first to its last join (`CrackFront::branch_runs`); NaN with fewer than 3 join
    /// times, when it grew only by link-ups, and in an unstable or runaway run.
    pub speed: f64,
}

impl BranchRun {
    /// No branch on that side.
    pub const NONE: BranchRun = BranchRun {
        length: 0.0,
        x: f64::NAN,
        y: f64::NAN,
        from_x: f64::NAN,
        main_beyond: f64::NAN,
        speed: f64::NAN,
    };
}

/// Branching found in a run with every bond breakable.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Branching {
    /// Longest x extent (m) over which the broken bonds form two or more separate fronts.
    pub split_length: f64,
    /// x (m) and time (s) where two fronts first appear, and the tip speed just before (m/s).
    pub onset_x: f64,
    pub onset_t: f64,
    pub speed_before: f64,
}

#[derive(Clone, Debug)]
pub struct PmmaResult {
    pub particles: usize,
    pub bonds: usize,
    pub steps: u64,
    pub dt: f64,
    pub wall_s: f64,
    pub static_iterations: usize,
    pub static_wall_s: f64,
    /// Eq. 17 (N/m).
    pub w_eq17: f64,
    /// Strain energy per unit crack area stored after the static stage, from the far half of
    /// the plate (N/m).
    pub w_lattice: f64,
    pub v_exp: f64,
    /// Steady tip speed (m/s); NaN when the tip did not cross the fit window.
    pub v_sim: f64,
    /// The front's own speed in the window (m/s), link-ups with cracks that broke ahead of it
    /// left out (`front_speed`); equals `v_sim` closely for a single steady crack. NaN when
    /// every advance in the window is a link-up.
    pub v_front: f64,
    /// Steady speed (m/s) of the crack along its own path (`CrackFront`): the least-squares
    /// slope of its length beyond the pre-crack tip over the window moved to that tip
    /// (8-28 mm from the left edge is 4-24 mm of path). For a single crack on the centre
    /// plane it is `v_sim`; a branch that runs at an angle is measured along itself.
    pub v_path: f64,
    /// `v_path` without the link-ups, as `v_front` is `v_sim` without them.
    pub v_path_front: f64,
    /// The crack's length (m) along its path beyond the pre-crack tip at the end.
    pub final_path: f64,
    pub arrested: bool,
    pub branched: bool,
    pub branching: Branching,
    /// With every bond breakable: the tips of the longest branch on each side of the main
    /// crack (`CrackFront`), sampled whenever bonds joined the crack; empty with only the
    /// crack plane breakable.
    pub branch_tips: Vec<BranchSample>,
    /// The longest branch on the main crack's left (above) and right (below) at the end.
    pub branches: [BranchRun; 2],
    /// `ok`, `unstable`, `runaway`, `timeout` or `short` (the tip never crossed the window).
    pub status: String,
    /// Largest |external work - (kinetic + stored + dissipated - their start)| over the run as a
    /// percentage of the stored energy after the static stage.
    pub energy_error_pct: f64,
    /// Dissipated energy per unit of new crack area (N/m).
    pub g_lattice: f64,
    /// Sum of the bonds' negative dissipations at the end, as a percentage of the stored
    /// energy after the static stage (>= 0): energy the bond forces created, which the audit
    /// cannot see (a law bond's dissipation is defined as its work less what it stores).
    pub negative_dissipation_pct: f64,
    /// Energy the law bonds created step by step over the run (`Model::energy_created`), as a
    /// percentage of the stored energy after the static stage (>= 0, and >= the net figure
    /// above): it also counts what bonds created and later paid back from their fracture work.
    pub energy_created_pct: f64,
    /// Energy the payback damping removed over the run (`Model::energy_paid_back`), as a
    /// percentage of the stored energy after the static stage (0 with payback off): the net
    /// energy the run created is `negative_dissipation_pct` less this.
    pub energy_paid_pct: f64,
    /// What the particles still owed at the end without their credits
    /// (`Model::energy_unpaid`), as a percentage of the stored energy (0 with payback off).
    pub energy_unpaid_pct: f64,
    /// Rayleigh speed along x of the modelled plate with its springs (m/s), from its in-plane
    /// moduli (`plate::PlateModuli`): the speed limit a crack on this lattice sees, which is not
    /// PMMA's 906 m/s in a thin plate.
    pub c_rayleigh: f64,
    pub tip: Vec<TipSample>,
    pub final_tip: f64,
}

/// What the scene hands to its observer.
pub enum Event<'a> {
    Progress {
        t: f64,
        steps: u64,
        tip: f64,
        steps_per_s: f64,
    },
    Snapshot {
        t: f64,
        model: &'a mut Model,
    },
}

/// The pre-crack: bonds crossing the centre plane from the left edge to crack_length.
fn crack_rectangle(cfg: &PmmaConfig) -> ([f64; 3], [f64; 3]) {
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

/// Speed (m/s) of the front itself between tips a and b: the tip's advance without the
/// link-ups (single advances longer than `jump`, where the crack joins a crack that broke ahead
/// of it) over the time it took. None with fewer than 3 samples in the window, or when every
/// advance in it is a link-up: the front then has no advance of its own to time (0 would read
/// as an arrest).
pub fn front_speed(tip: &[TipSample], a: f64, b: f64, jump: f64) -> Option<f64> {
    let s: Vec<&TipSample> = tip.iter().filter(|s| s.tip >= a && s.tip <= b).collect();
    if s.len() < 3 {
        return None;
    }
    let own: Vec<f64> = s
        .windows(2)
        .map(|w| w[1].tip - w[0].tip)
        .filter(|&dx| dx <= jump)
        .collect();
    // Summed from +0: an empty f64 sum is -0.0, printed `-0`.
    let advance = own.iter().fold(0.0, |a, dx| a + dx);
    let span = s[s.len() - 1].t - s[0].t;
    (span > 0.0 && !own.is_empty()).then(|| advance / span)
}

/// Least-squares slope of tip against time over samples with tip in [a, b].
pub fn fit_speed(tip: &[TipSample], a: f64, b: f64) -> Option<f64> {
    let s: Vec<&TipSample> = tip.iter().filter(|s| s.tip >= a && s.tip <= b).collect();
    if s.len() < 3 {
        return None;
    }
    let n = s.len() as f64;
    let (mt, mx) = (
        s.iter().map(|s| s.t).sum::<f64>() / n,
        s.iter().map(|s| s.tip).sum::<f64>() / n,
    );
    let sxx: f64 = s.iter().map(|s| (s.t - mt) * (s.t - mt)).sum();
    let sxy: f64 = s.iter().map(|s| (s.t - mt) * (s.tip - mx)).sum();
    if sxx > 0.0 {
        Some(sxy / sxx)
    } else {
        None
    }
}

/// Fronts of the broken-bond cloud: for each x column of width d, the y-runs of broken bonds
/// separated by more than 2 d. Returns the branching summary.
fn analyse_branching(m: &Model, y_mid: f64, tip: &[TipSample]) -> Branching {
    let d = m.lattice().spacing;
    let log = m.broken_log();
    if log.is_empty() {
        return Branching::default();
    }
    let nx = (m.lattice().bounds().1[0] / d).round() as usize + 1;
    let mut cols: Vec<Vec<(f64, f64)>> = vec![Vec::new(); nx];
    for b in log {
        let c = ((b.midpoint[0] / d).round() as usize).min(nx - 1);
        cols[c].push((b.midpoint[1], b.time));
    }
    let mut fronts = vec![0usize; nx];
    let mut first_t = vec![f64::INFINITY; nx];
    for (c, v) in cols.iter_mut().enumerate() {
        if v.is_empty() {
            continue;
        }
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut runs = 1;
        for w in v.windows(2) {
            if w[1].0 - w[0].0 > 2.0 * d {
                runs += 1;
            }
        }
        fronts[c] = runs;
        // Only runs away from the centre plane count as branches.
        if runs >= 2 && v.iter().any(|(y, _)| (y - y_mid).abs() > 2.0 * d) {
            first_t[c] = v
                .iter()
                .filter(|(y, _)| (y - y_mid).abs() > 2.0 * d)
                .map(|p| p.1)
                .fold(f64::INFINITY, f64::min);
        } else if runs >= 2 {
            fronts[c] = 1;
        }
    }
    let mut best = (0usize, 0usize);
    let mut c = 0;
    while c < nx {
        if fronts[c] >= 2 {
            let s = c;
            // Allow one-column gaps inside a split.
            while c < nx && (fronts[c] >= 2 || (c + 1 < nx && fronts[c + 1] >= 2)) {
                c += 1;
            }
            if c - s > best.1 - best.0 {
                best = (s, c);
            }
        }
        c += 1;
    }
    let mut out = Branching {
        split_length: (best.1 - best.0) as f64 * d,
        ..Default::default()
    };
    if out.split_length > 0.0 {
        let (cx, ct) = (best.0..best.1)
            .map(|c| (c, first_t[c]))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        out.onset_x = cx as f64 * d;
        out.onset_t = ct;
        let before: Vec<TipSample> = tip
            .iter()
            .copied()
            .filter(|s| s.t <= ct && s.t >= ct - 3e-6)
            .collect();
        out.speed_before = fit_speed(&before, 0.0, f64::INFINITY).unwrap_or(f64::NAN);
    }
    out
}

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

/// The crack grown from the pre-crack: broken-bond midpoints (projected on the x-y plane, in
/// cells of d/2) joined when within 1.5 d of each other, flood-filled from the pre-crack. Its tip
/// is the largest x it reaches; bonds that break away from it (ahead of the tip, at a loaded
/// corner) do not move the tip until the crack joins them.
///
/// It also keeps each joined cell's distance from the pre-crack along the crack (the shortest
/// path through joined cells, set when the cell joins), so a branch that runs at an angle is
/// measured along its own path: `path` is the largest such distance. For a straight crack on
/// the centre plane it is tip - crack length.
///
/// Branches: the shortest paths form a tree rooted at the pre-crack. The main crack is the
/// path to the cell farthest along the crack (`path`); every other joined cell is on a branch
/// that leaves the main crack (or the pre-crack) at the cell where its path meets it, the
/// junction, and its length is its distance along its path beyond the junction. Joined cells
/// within 1.5 d of the main crack's cells are on the main crack (its width: bonds beside its
/// line break too), so a branch's junction is the last cell of its path on that width. A branch is
/// on the main crack's left (above, for a crack running in +x) or right (below), by the side
/// its first cell takes from the main crack's direction at the junction (at the main cell the
/// junction lies beside, towards the main crack's cell 4 cells on; +x on the pre-crack behind
/// the main crack's start). `branches` keeps the longest on each side. Damage beside the crack
/// is on its width or makes short branches, and a single crack that leaves the crack plane is
/// the main crack, not a branch.
struct CrackFront {
    x0: f64,
    y0: f64,
    h: f64,
    nx: usize,
    ny: usize,
    /// 0 empty, 1 broken but not joined, 2 joined to the crack.
    cell: Vec<u8>,
    /// Distance (m) along the crack from the pre-crack of each joined cell (0 on the
    /// pre-crack, infinite where not joined).
    dist: Vec<f64>,
    tip: f64,
    path: f64,
    /// Each joined cell's predecessor on its shortest path (`NONE` on the pre-crack).
    prev: Vec<u32>,
    /// The joined cells beyond the pre-crack, each after its predecessor.
    joined: Vec<u32>,
    /// When each cell joined (s), and the time stamped on the cells joined from now on.
    joined_t: Vec<f64>,
    now: f64,
    /// Scratch of `branches`: the main crack's cells (marked with the call's stamp), each
    /// cell's junction and side.
    stamp: u32,
    main: Vec<u32>,
    /// The main crack's next cell (valid where `main` holds the stamp).
    ahead: Vec<u32>,
    /// Cells on the main crack's width (marked with the stamp), and the main cell each is on.
    near: Vec<u32>,
    anchor: Vec<u32>,
    junction: Vec<u32>,
    side: Vec<u8>,
}

/// The tip of a branch (`CrackFront::branches`): where it is and how far it has run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BranchTip {
    /// Position (m) of the tip on the x-y plane.
    pub x: f64,
    pub y: f64,
    /// Length (m) of the branch along its path beyond its junction with the main crack.
    pub length: f64,
    /// The junction (m): where the branch leaves the main crack or the pre-crack.
    pub from_x: f64,
    pub from_y: f64,
    /// The main crack's length (m) along its path beyond the junction.
    pub main_beyond: f64,
}

/// The longest branch on each side of the main crack, as cells: (tip, junction).
type BranchCells = [Option<(usize, usize)>; 2];

impl CrackFront {
    /// Cells within this many cells (1.5 d) are joined.
    const REACH: i64 = 3;
    const NONE: u32 = u32::MAX;
    /// Cells of the main crack ahead of a junction that give its direction there.
    const DIRECTION_CELLS: usize = 4;

    fn new(lo: [f64; 3], hi: [f64; 3], d: f64, y_mid: f64, crack: f64) -> Self {
        let h = 0.5 * d;
        let nx = ((hi[0] - lo[0]) / h).round() as usize + 1;
        let ny = ((hi[1] - lo[1]) / h).round() as usize + 1;
        let mut f = CrackFront {
            x0: lo[0],
            y0: lo[1],
            h,
            nx,
            ny,
            cell: vec![0; nx * ny],
            dist: vec![f64::INFINITY; nx * ny],
            tip: crack,
            path: 0.0,
            prev: vec![Self::NONE; nx * ny],
            joined: Vec::new(),
            joined_t: vec![0.0; nx * ny],
            now: 0.0,
            stamp: 0,
            main: vec![0; nx * ny],
            ahead: vec![Self::NONE; nx * ny],
            near: vec![0; nx * ny],
            anchor: vec![Self::NONE; nx * ny],
            junction: vec![Self::NONE; nx * ny],
            side: vec![0; nx * ny],
        };
        // The pre-crack: the crack plane from the left edge to its tip.
        let iy = f.iy(y_mid);
        for ix in 0..nx {
            if lo[0] + ix as f64 * h <= crack {
                f.cell[iy * nx + ix] = 2;
                f.dist[iy * nx + ix] = 0.0;
            }
        }
        f
    }

    /// Distance (m) between cells a and b.
    fn span(&self, a: usize, b: usize) -> f64 {
        let dx = (a % self.nx) as f64 - (b % self.nx) as f64;
        let dy = (a / self.nx) as f64 - (b / self.nx) as f64;
        self.h * (dx * dx + dy * dy).sqrt()
    }

    fn ix(&self, x: f64) -> usize {
        (((x - self.x0) / self.h).round().max(0.0) as usize).min(self.nx - 1)
    }
    fn iy(&self, y: f64) -> usize {
        (((y - self.y0) / self.h).round().max(0.0) as usize).min(self.ny - 1)
    }

    /// Record a broken bond at (x, y); returns the tip.
    fn add(&mut self, x: f64, y: f64) -> f64 {
        let (ix, iy) = (self.ix(x), self.iy(y));
        let k = iy * self.nx + ix;
        if self.cell[k] != 0 {
            return self.tip;
        }
        self.cell[k] = 1;
        let joined = self.around(ix, iy).any(|j| self.cell[j] == 2);
        if joined {
            // Join this cell and everything broken it reaches.
            // The cells joined now, in the order reached (the list is its own work queue).
            let mut cluster = vec![k];
            self.cell[k] = 2;
            let mut next_cell = 0;
            while next_cell < cluster.len() {
                let c = cluster[next_cell];
                next_cell += 1;
                let (cx, cy) = (c % self.nx, c / self.nx);
                self.tip = self.tip.max(self.x0 + cx as f64 * self.h);
                let next: Vec<usize> = self.around(cx, cy).filter(|&j| self.cell[j] == 1).collect();
                for j in next {
                    self.cell[j] = 2;
                    cluster.push(j);
                }
            }
            self.measure_paths(&cluster);
        }
        self.tip
    }

    /// Distances along the crack of the cells just joined, from the crack they joined: the
    /// shortest paths through joined cells (relaxed until they no longer change; the cells
    /// joined before keep theirs).
    fn measure_paths(&mut self, cluster: &[usize]) {
        loop {
            let mut changed = false;
            for &c in cluster {
                let (cx, cy) = (c % self.nx, c / self.nx);
                // The first of equal distances wins (`around` visits in a fixed order).
                let mut best = (f64::INFINITY, Self::NONE);
                for j in self.around(cx, cy) {
                    if self.cell[j] == 2 && j != c {
                        let dj = self.dist[j] + self.span(c, j);
                        if dj < best.0 {
                            best = (dj, j as u32);
                        }
                    }
                }
                if best.0 < self.dist[c] {
                    (self.dist[c], self.prev[c]) = best;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for &c in cluster {
            self.path = self.path.max(self.dist[c]);
            self.joined_t[c] = self.now;
        }
        // Each after its predecessor: one nearer the pre-crack joined before, or now.
        let mut order = cluster.to_vec();
        order.sort_by(|&a, &b| self.dist[a].total_cmp(&self.dist[b]).then(a.cmp(&b)));
        self.joined.extend(order.iter().map(|&c| c as u32));
    }

    /// Position (m) of cell c.
    fn at(&self, c: usize) -> (f64, f64) {
        (
            self.x0 + (c % self.nx) as f64 * self.h,
            self.y0 + (c / self.nx) as f64 * self.h,
        )
    }

    /// The longest branch on the main crack's left (0, above) and right (1, below): its tip
    /// cell and junction (see the type's doc). O(joined cells).
    fn branch_cells(&mut self) -> BranchCells {
        // The main crack: the path to the cell farthest along the crack (the first of equals).
        let mut far: Option<usize> = None;
        for &c in &self.joined {
            let c = c as usize;
            if far.is_none_or(|f| self.dist[c] > self.dist[f]) {
                far = Some(c);
            }
        }
        let Some(far) = far else {
            return [None; 2];
        };
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.main.fill(0);
            self.near.fill(0);
            self.stamp = 1;
        }
        // Marked from the tip back to the pre-crack cell it starts from (included).
        let mut c = far;
        self.ahead[c] = Self::NONE;
        let mut main_cells = Vec::new();
        loop {
            self.main[c] = self.stamp;
            main_cells.push(c);
            let p = self.prev[c];
            if p == Self::NONE {
                break;
            }
            self.ahead[p as usize] = c as u32;
            c = p as usize;
        }
        // The main crack's width: joined cells within reach (1.5 d) of it are on it (a crack
        // through a lattice breaks bonds whose midpoints lie beside its line), each anchored
        // to the first main cell that reaches it.
        for &m in &main_cells {
            let (mx, my) = (m % self.nx, m / self.nx);
            for j in self.around(mx, my).collect::<Vec<_>>() {
                if self.cell[j] == 2 && self.near[j] != self.stamp {
                    self.near[j] = self.stamp;
                    self.anchor[j] = m as u32;
                }
            }
        }
        for &m in &main_cells {
            self.anchor[m] = m as u32;
        }
        let mut best: BranchCells = [None; 2];
        for k in 0..self.joined.len() {
            let c = self.joined[k] as usize;
            if self.near[c] == self.stamp {
                continue;
            }
            let p = self.prev[c] as usize;
            // The junction is the predecessor where it is on the main crack or the pre-crack.
            if self.near[p] == self.stamp {
                self.junction[c] = p as u32;
                self.side[c] = self.side_from(self.anchor[p] as usize, c);
            } else if self.prev[p] == Self::NONE {
                self.junction[c] = p as u32;
                self.side[c] = self.side_from(p, c);
            } else {
                self.junction[c] = self.junction[p];
                self.side[c] = self.side[p];
            }
            let j = self.junction[c] as usize;
            let s = self.side[c] as usize;
            let len = self.dist[c] - self.dist[j];
            if best[s].is_none_or(|(b, bj)| len > self.dist[b] - self.dist[bj]) {
                best[s] = Some((c, j));
            }
        }
        best
    }

    /// The side (0 left, 1 right) cell c takes from the main crack at its junction j: the sign
    /// of the cross product of the main crack's direction there (towards its cell
    /// `DIRECTION_CELLS` on, or +x on the pre-crack behind its start) with c - j.
    fn side_from(&self, j: usize, c: usize) -> u8 {
        let mut b = j;
        if self.main[j] == self.stamp {
            for _ in 0..Self::DIRECTION_CELLS {
                if self.ahead[b] == Self::NONE {
                    break;
                }
                b = self.ahead[b] as usize;
            }
        }
        let cell = |k: usize| ((k % self.nx) as f64, (k / self.nx) as f64);
        let ((bx, by), (jx, jy), (cx, cy)) = (cell(b), cell(j), cell(c));
        let (dx, dy) = if b == j {
            (1.0, 0.0)
        } else {
            (bx - jx, by - jy)
        };
        if dx * (cy - jy) - dy * (cx - jx) > 0.0 {
            0
        } else {
            1
        }
    }

    /// The branch from junction j to tip c.
    fn tip_of(&self, c: usize, j: usize) -> BranchTip {
        let ((x, y), (from_x, from_y)) = (self.at(c), self.at(j));
        BranchTip {
            x,
            y,
            length: self.dist[c] - self.dist[j],
            from_x,
            from_y,
            main_beyond: self.path - self.dist[j],
        }
    }

    /// The longest branch on each side of the main crack now, and its tip.
    fn branches(&mut self) -> [Option<BranchTip>; 2] {
        self.branch_cells()
            .map(|b| b.map(|(c, j)| self.tip_of(c, j)))
    }

    /// The longest branch on each side at the end: `branches`, and each one's speed along its
    /// own path, `front_speed` of its history: its cells beyond the junction, traced back from
    /// its tip, give its length at each time a cell of it joined; its advance without the
    /// link-ups (single advances over 5 d, where it joins damage that broke ahead of it) over
    /// the time from its first to its last join. NaN with fewer than 3 join times, or when
    /// every advance was a link-up.
    fn branch_runs(&mut self) -> [BranchRun; 2] {
        self.branch_cells().map(|cells| {
            let Some((tip, j)) = cells else {
                return BranchRun::NONE;
            };
            let b = self.tip_of(tip, j);
            // Outwards along the path a cell joined no earlier than its predecessor; one
            // sample a join time, the branch's length then.
            let mut along: Vec<TipSample> = Vec::new();
            let mut c = tip;
            while c != j {
                match along.last_mut() {
                    Some(s) if s.t == self.joined_t[c] => {}
                    _ => along.push(TipSample {
                        t: self.joined_t[c],
                        tip: self.dist[c] - self.dist[j],
                    }),
                }
                c = self.prev[c] as usize;
            }
            along.reverse();
            BranchRun {
                length: b.length,
                x: b.x,
                y: b.y,
                from_x: b.from_x,
                main_beyond: b.main_beyond,
                speed: front_speed(&along, 0.0, f64::INFINITY, 10.0 * self.h).unwrap_or(f64::NAN),
            }
        })
    }

    fn around(&self, ix: usize, iy: usize) -> impl Iterator<Item = usize> + '_ {
        let r = Self::REACH;
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        (-r..=r).flat_map(move |dy| {
            (-r..=r).filter_map(move |dx| {
                let (x, y) = (ix as i64 + dx, iy as i64 + dy);
                (x >= 0 && x < nx && y >= 0 && y < ny).then_some((y * nx + x) as usize)
            })
        })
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
    let mut status = "ok".to_string();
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
                status = "unstable".into();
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
        if blocks % audit_every == 0 {
            let e = m.energies();
            let bal = e.external_work - (e.held() - base);
            worst_audit = worst_audit.max(bal.abs());
            if !(e.kinetic.is_finite()) || e.kinetic > 2.0 * stored_total {
                status = "runaway".into();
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
            status = "timeout".into();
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
    if v.is_none() && !arrested && status == "ok" {
        status = "short".into();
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
    let failed = status == "unstable" || status == "runaway";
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

#[cfg(test)]
mod tests {
    use super::{
        build, fit_speed, front_speed, CrackFront, Perturbation, PmmaConfig, RateWindow, TipSample,
    };
    use crate::law::LawKind;

    /// The draws are uniform on [-1, 1) (mean, variance 1/3, range), independent between
    /// seeds and axes; `apply` moves every free particle by at most the amplitude and leaves
    /// the loaded rows and, in one layer, z alone; `check` keeps it a perturbation.
    #[test]
    fn the_perturbation_is_uniform_bounded_and_spares_the_loaded_rows() {
        let p = Perturbation {
            seed: 7,
            amplitude: 1e-13,
        };
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|i| p.draw(i, 1)).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| v * v).sum::<f64>() / n as f64 - mean * mean;
        assert!(x.iter().all(|v| (-1.0..1.0).contains(v)));
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0 / 3.0).abs() < 0.01, "variance {var}");
        let q = Perturbation { seed: 8, ..p };
        let corr = |f: &dyn Fn(usize) -> f64| (0..n).map(|i| x[i] * f(i)).sum::<f64>() / n as f64;
        assert!(corr(&|i| q.draw(i, 1)).abs() < 0.01, "seeds 7 and 8");
        assert!(corr(&|i| p.draw(i, 0)).abs() < 0.01, "axes 0 and 1");

        let mut cfg = PmmaConfig::paper(LawKind::RdF, 1e-4);
        (cfg.length, cfg.height, cfg.crack_length, cfg.layers) = (2e-3, 1e-3, 0.5e-3, 1);
        let (mut m, _) = build(&cfg).unwrap();
        let before = m.displacements().to_vec();
        let mut loaded = vec![false; m.num_particles()];
        for q in m.lattice().face(1, true) {
            loaded[q] = true;
        }
        p.apply(&mut m, &loaded, 1).unwrap();
        let mut largest: f64 = 0.0;
        for (k, (a, b)) in before.iter().zip(m.displacements()).enumerate() {
            if loaded[k] {
                assert_eq!(a, b, "loaded particle {k}");
                continue;
            }
            assert_eq!(a[2], b[2], "z of particle {k} in one layer");
            for ax in 0..2 {
                let du = (b[ax] - a[ax]).abs();
                assert!(
                    du <= 1e-13 * (1.0 + 1e-9) && du > 0.0,
                    "particle {k} axis {ax}: {du}"
                );
                largest = largest.max(du);
            }
        }
        assert!(largest > 0.9e-13, "{largest}");

        for bad in [-1e-13, f64::NAN, 1.01e-6] {
            cfg.perturbation = Some(Perturbation {
                seed: 1,
                amplitude: bad,
            });
            let e = build(&cfg).err().expect("refused");
            assert!(e.to_string().contains("perturbation amplitude"), "{e}");
        }
        cfg.perturbation = Some(Perturbation {
            seed: 1,
            amplitude: 1e-6,
        });
        assert!(build(&cfg).is_ok(), "1 % of the spacing is allowed");
    }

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

    #[test]
    fn front_speed_leaves_out_link_ups_and_equals_the_fit_without_them() {
        let s = |t_us: f64, mm: f64| TipSample {
            t: t_us * 1e-6,
            tip: mm * 1e-3,
        };
        // 1 mm per us (1000 m/s), with a 5 mm link-up between 2.0 and 2.1 us.
        let tip = [
            s(0.0, 8.0),
            s(1.0, 9.0),
            s(2.0, 10.0),
            s(2.1, 15.0),
            s(3.1, 16.0),
        ];
        let v = front_speed(&tip, 8e-3, 28e-3, 2e-3).unwrap();
        assert!((v - 3e-3 / 3.1e-6).abs() < 1e-9 * v, "{v}");
        // A steady front: both measures give its speed.
        let steady: Vec<TipSample> = (0..10).map(|k| s(k as f64, 8.0 + 0.5 * k as f64)).collect();
        let (f, g) = (
            front_speed(&steady, 8e-3, 28e-3, 0.6e-3).unwrap(),
            fit_speed(&steady, 8e-3, 28e-3).unwrap(),
        );
        assert!(
            (f - 500.0).abs() < 1e-9 && (g - 500.0).abs() < 1e-9,
            "{f} {g}"
        );
        // Samples outside the window do not count; fewer than 3 inside give none.
        assert!(front_speed(&tip[..2], 8e-3, 28e-3, 0.5e-3).is_none());
        // A front that only links up has no speed of its own (not 0, and not -0); one that
        // stands still has speed +0.
        let jumps = [s(0.0, 8.0), s(1.0, 12.0), s(2.0, 16.0)];
        assert!(front_speed(&jumps, 8e-3, 28e-3, 2e-3).is_none());
        let still = [s(0.0, 8.0), s(1.0, 8.0), s(2.0, 8.0)];
        let v = front_speed(&still, 8e-3, 28e-3, 2e-3).unwrap();
        assert!(v == 0.0 && v.is_sign_positive(), "{v}");
    }

    #[test]
    fn crack_front_follows_only_the_crack_joined_to_the_precrack() {
        let d = 1e-4;
        let (lo, hi) = ([0.0; 3], [31.9e-3, 15.9e-3, 0.0]);
        let y = 7.95e-3;
        let mut f = CrackFront::new(lo, hi, d, y, 4e-3);
        // A bond breaking far ahead (a loaded corner) does not move the tip.
        assert_eq!(f.add(31.5e-3, 15.8e-3), 4e-3);
        // One 1.5 d gap is bridged, a 2 d gap is not.
        assert!((f.add(4.15e-3, y) - 4.15e-3).abs() < 1e-9);
        assert!((f.add(4.3e-3, y + 0.05e-3) - 4.3e-3).abs() < 1e-9);
        assert!((f.add(4.55e-3, y) - 4.3e-3).abs() < 1e-9);
        // The gap closes: the waiting piece joins and the tip jumps to it.
        assert!((f.add(4.45e-3, y) - 4.55e-3).abs() < 1e-9);
        // A branch leaving the plane is followed.
        let mut t = 0.0;
        for k in 1..=10 {
            t = f.add(4.55e-3 + k as f64 * 0.1e-3, y + k as f64 * 0.1e-3);
        }
        assert!((t - 5.55e-3).abs() < 1e-9);
    }

    #[test]
    fn crack_front_measures_a_branch_along_its_own_path() {
        let d = 1e-4;
        let (lo, hi) = ([0.0; 3], [31.9e-3, 15.9e-3, 0.0]);
        let y = 8e-3;
        let mut f = CrackFront::new(lo, hi, d, y, 4e-3);
        // Straight on the centre plane: the path is the advance in x.
        for k in 1..=20 {
            f.add(4e-3 + k as f64 * d, y);
        }
        assert!((f.tip - 6e-3).abs() < 1e-9 && (f.path - 2e-3).abs() < 1e-9);
        // A branch at 45 degrees from x = 5 mm: 1.41 mm along it is 1 mm in x.
        let n = 10;
        for k in 1..=n {
            let s = k as f64 * d;
            f.add(5e-3 + s, y + s);
        }
        let along = 1e-3 + n as f64 * d * 2f64.sqrt();
        assert!((f.path - along).abs() < 1e-9, "{} against {along}", f.path);
        assert!((f.tip - 6e-3).abs() < 1e-9);
        // A piece that broke ahead of the crack counts once the crack reaches it, from the
        // end where it joins.
        for k in 0..10 {
            f.add(7e-3 + k as f64 * d, y);
        }
        assert!((f.path - along).abs() < 1e-9);
        for k in 1..=9 {
            f.add(6e-3 + k as f64 * d, y);
        }
        assert!((f.path - 3.9e-3).abs() < 1e-9, "{}", f.path);
        assert!((f.tip - 7.9e-3).abs() < 1e-9);
    }

    #[test]
    fn crack_front_keeps_the_longest_branch_on_each_side_of_the_main_crack() {
        let d = 1e-4;
        let (lo, hi) = ([0.0; 3], [31.9e-3, 15.9e-3, 0.0]);
        let y = 8e-3;
        let step = d * 2f64.sqrt();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        let mut f = CrackFront::new(lo, hi, d, y, 4e-3);
        assert_eq!(f.branches(), [None, None]);
        // A straight crack on the plane with damage beside it (not near its end, where a cell
        // off the line would be farther along than the tip and the main crack would end
        // there): 1.5 d off is on the crack's width, 2 d off a branch of d / 2 from it.
        for k in 1..=20 {
            let x = 4e-3 + k as f64 * d;
            f.add(x, y);
            if k % 2 == 1 && k < 15 {
                f.add(x, y - 1.5 * d);
                f.add(x, y + 1.5 * d);
                f.add(x, y + 2.0 * d);
            }
        }
        let [side_up, side_down] = f.branches();
        let side_up = side_up.unwrap();
        assert!(close(side_up.length, 0.5 * d), "{side_up:?}");
        assert!(close(side_up.y - side_up.from_y, 0.5 * d), "{side_up:?}");
        assert_eq!(side_down, None);
        // The crack turns 45 degrees up at x = 6 mm: still the main crack, not a branch.
        for k in 1..=10 {
            let s = k as f64 * d;
            f.add(6e-3 + s, y + s);
        }
        assert!(close(f.path, 2e-3 + 10.0 * step));
        let [a, b] = f.branches();
        let a = a.unwrap();
        assert_eq!((a.x, a.y, a.length), (side_up.x, side_up.y, side_up.length));
        assert_eq!(b, None);
        // A branch down from x = 5 mm, 10 diagonal cells on the main crack's right: the
        // first is on the crack's width, so it runs 9 cells from there.
        for k in 1..=10 {
            let s = k as f64 * d;
            f.add(5e-3 + s, y - s);
        }
        let down = f.branches()[1].unwrap();
        assert!(close(down.length, 9.0 * step), "{down:?}");
        assert!(
            close(down.from_x, 5.1e-3) && close(down.from_y, y - d),
            "{down:?}"
        );
        assert!(close(down.x, 6e-3) && close(down.y, y - 1e-3), "{down:?}");
        assert!(close(down.main_beyond, f.path - 1e-3 - step), "{down:?}");
        // A shorter one up from x = 5.5 mm is the longest on the left.
        for k in 1..=4 {
            let s = k as f64 * d;
            f.add(5.5e-3 + s, y + s);
        }
        let up = f.branches()[0].unwrap();
        assert!(
            close(up.length, 3.0 * step) && close(up.from_x, 5.6e-3),
            "{up:?}"
        );
        // The branch down grows past the main crack's length: it becomes the main crack, and
        // the old one beyond x = 5.2 mm (straight on, then up) is now the branch on its left.
        for k in 11..=30 {
            let s = k as f64 * d;
            f.add(5e-3 + s, y - s);
        }
        assert!(close(f.path, 1e-3 + 30.0 * step));
        let [up, down] = f.branches();
        let up = up.unwrap();
        assert!(close(up.length, 0.8e-3 + 10.0 * step), "{up:?}");
        assert!(close(up.from_x, 5.2e-3) && close(up.x, 7e-3) && close(up.y, y + 1e-3));
        assert!(down.is_none_or(|b| b.length < 2.0 * d), "{down:?}");
        // Speeds along a branch's own path: one diagonal cell a microsecond, then a piece that
        // broke ahead joins at 20 us in one go: a link-up, left out of the advance (as
        // `v_front` leaves link-ups out), while its time still counts.
        let mut g = CrackFront::new(lo, hi, d, y, 4e-3);
        for k in 1..=40 {
            g.add(4e-3 + k as f64 * d, y);
        }
        for k in 1..=10 {
            let s = k as f64 * d;
            g.now = k as f64 * 1e-6;
            g.add(5e-3 + s, y + s);
        }
        let [up, down] = g.branch_runs();
        assert!(
            close(up.length, 9.0 * step) && close(up.from_x, 5.1e-3),
            "{up:?}"
        );
        assert!((up.speed - step / 1e-6).abs() < 1e-9 * up.speed, "{up:?}");
        assert!(close(up.main_beyond, 3e-3 - step));
        assert!(down.length == 0.0 && down.speed.is_nan() && down.x.is_nan());
        for k in 12..=20 {
            let s = k as f64 * d;
            g.add(5e-3 + s, y + s);
        }
        g.now = 20e-6;
        g.add(5e-3 + 11.0 * d, y + 11.0 * d);
        let up = g.branch_runs()[0];
        assert!(close(up.length, 19.0 * step), "{up:?}");
        assert!(
            (up.speed - 8.0 * step / 18e-6).abs() < 1e-9 * up.speed,
            "{up:?}"
        );
    }
}
