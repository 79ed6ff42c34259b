//! The configuration of one PMMA strip run: `PmmaConfig` (the paper's set-up from
//! `PmmaConfig::paper`), its option enums, and `defaults`, the set-up of the `dlsm` command line
//! where it departs from the paper's (one place for the command line's defaults).

use super::paper::*;
use super::Perturbation;
use crate::fracture::{DamagedShear, LawVariable};
use crate::law::{LawKind, RateParams};
use crate::material::{AlphaConvention, Material};
use crate::model::{FitUpdate, FitWeight};
use crate::springs::ShearModel;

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
    /// (`dlsm params` prints both). Two layers then get k_s > 0: no negative shear spring.
    Plate,
}

/// One PMMA strip run: the plate, the load, the law and the numerical choices. SI units.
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
    /// What the law reads as u. The paper's set-up: `Norm`, |normal + shear deformation|, its
    /// "u represents the norm of u"; `Normal` is the normal elongation alone, a slower crack
    /// (docs/validation.md).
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
    /// The paper's set-up at a given law and load (m): its plate, spacing, ten layers, law
    /// inputs and fixed time step (`super::paper`).
    pub fn paper(law: LawKind, delta: f64) -> Self {
        PmmaConfig {
            law,
            delta,
            spacing: PAPER_SPACING,
            layers: PAPER_LAYERS,
            length: PAPER_LENGTH,
            height: PAPER_HEIGHT,
            crack_length: PAPER_CRACK_LENGTH,
            material: Material::pmma(),
            sigma_max: PAPER_SIGMA_MAX,
            gf: PAPER_GF,
            delta2: PAPER_DELTA2,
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
            dt: TimeStep::Fixed(PAPER_DT),
            window: PAPER_WINDOW,
            max_time: PAPER_MAX_TIME,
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

/// The set-up of the `dlsm` command line (`dlsm pmma`, and `dlsm sweep` and `dlsm calibrate`,
/// which compare with it) where it departs from `PmmaConfig::paper`, and the values its options
/// take when not given: the one place these defaults live. They are the cheapest set-up that
/// keeps more than one layer stable and close to the paper's ten layers for RD-F (`dlsm sweep`;
/// docs/validation.md). Lengths and times are in the command line's units (mm, us), as it
/// converts them, so that a default and the same value typed give the same run.
pub mod defaults {
    use super::{BreakableSet, Precrack, RateWindow, Springs};
    use crate::fracture::{DamagedShear, LawVariable};
    use crate::model::{FitUpdate, FitWeight};
    use crate::springs::ShearModel;

    /// Particle spacing (mm): the paper's. Twice as coarse, the paper's delta_2 has no solution
    /// of Eqs. 12-14 (`delta2_for_spacing`).
    pub const SPACING_MM: f64 = 0.1;
    /// Particle layers through the thickness. One layer, with z held, is a different, stiffer
    /// lattice that agrees with Eq. 1 only by a cancellation; two stay close to the paper's ten
    /// with the fit and shear rules below (docs/validation.md).
    pub const LAYERS: usize = 2;
    /// A damaged bond's weight in the strain fit: out once the bond passes the static u*
    /// (only the rate boost holds it then). With the paper's `Binary` an opening of several u*
    /// counts as strain and more than one layer runs away.
    pub const FIT_WEIGHT: FitWeight = FitWeight::Ultimate;
    /// The law's u: `TensileNorm` counts a bond's shear in compression too. With `Norm` (the
    /// paper's reading, `PmmaConfig::paper`) a bond pressed a little and sheared much stays in
    /// phase I, and with every bond breakable at ten layers such bonds can push a torn-out
    /// surface fibre off with their negative shear springs until the run turns unstable.
    pub const LAW_VARIABLE: LawVariable = LawVariable::TensileNorm;
    /// What the fit does when a weight drops: the library's own (an energy error of order dt^2).
    pub const FIT_UPDATE: FitUpdate = FitUpdate::FreezeMidstep;
    /// A softening bond's negative shear spring, dropped when the bond leaves phase I. With the
    /// paper's `SameRatio` the bond's shear stiffness turns negative and more than one layer
    /// runs away at the highest loads. The energy dropping it releases is paid back by the
    /// breaking bonds with only the crack plane breakable; with every bond breakable it is not.
    pub const DAMAGED_SHEAR: DamagedShear = DamagedShear::NegativeOff;
    /// Time step as a fraction of the lattice's critical step (`TimeStep::FractionOfCritical`).
    pub const DT_FRAC: f64 = 0.9;
    /// The paper's six loads (mm).
    pub const DELTAS_MM: [f64; 6] = [0.06, 0.08, 0.10, 0.12, 0.14, 0.16];
    /// Longest simulated time per run (us).
    pub const MAX_TIME_US: f64 = 250.0;
    /// The paper's choices, as in `PmmaConfig::paper`.
    pub const RATE_WINDOW: RateWindow = RateWindow::ShearCrossing;
    pub const BREAKABLE: BreakableSet = BreakableSet::Paper;
    pub const PRECRACK: Precrack = Precrack::Static;
    pub const SPRINGS: Springs = Springs::Eq2;
    pub const SHEAR: ShearModel = ShearModel::MultiBody;
    pub const ENERGY_PAYBACK: bool = false;
    /// The largest displacement a seeded perturbation adds, as a fraction of the spacing: far
    /// below any physical scale, and enough to send a chaotic run down another path.
    pub const PERTURB: f64 = 1e-9;
}
