//! What a PMMA run hands back: its result (`PmmaResult`, with its `PmmaStatus`), the tip history,
//! and the events it reports to its observer while it runs.

use super::{BranchRun, BranchSample};
use crate::model::Model;
use std::fmt;

/// One (t, tip) sample (s, m from the left edge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipSample {
    pub t: f64,
    pub tip: f64,
}

/// How a run ended. `as_str` (and `Display`) give the names written in `pmma.csv` and the
/// tables of `dlsm pmma` and `dlsm sweep`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PmmaStatus {
    /// The tip reached the far edge (less 1.5 d), or the crack arrested (`arrested`).
    Ok,
    /// A step was unstable (a particle moved more than 0.1 d, or a value was not finite); the
    /// run stopped there.
    Unstable,
    /// The kinetic energy exceeded twice the stored energy, or was not finite.
    Runaway,
    /// The simulated time passed `PmmaConfig::max_time` before the tip reached the far edge.
    Timeout,
    /// The run ended, but fewer than 3 tip samples lie in the speed window and the crack did
    /// not arrest: no speed.
    Short,
}

impl PmmaStatus {
    /// Every status, in the order of the C API's `dlsm_pmma_status`.
    pub const ALL: [PmmaStatus; 5] = [
        PmmaStatus::Ok,
        PmmaStatus::Unstable,
        PmmaStatus::Runaway,
        PmmaStatus::Timeout,
        PmmaStatus::Short,
    ];

    /// The status's name in the CSV files and tables: `ok`, `unstable`, `runaway`, `timeout`
    /// or `short`.
    pub const fn as_str(self) -> &'static str {
        match self {
            PmmaStatus::Ok => "ok",
            PmmaStatus::Unstable => "unstable",
            PmmaStatus::Runaway => "runaway",
            PmmaStatus::Timeout => "timeout",
            PmmaStatus::Short => "short",
        }
    }

    /// Whether the run failed numerically (unstable or runaway): its speeds are NaN, never
    /// averaged.
    pub const fn failed(self) -> bool {
        matches!(self, PmmaStatus::Unstable | PmmaStatus::Runaway)
    }
}

impl fmt::Display for PmmaStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // `pad`, so that width and alignment in a format string apply as to a `&str`.
        f.pad(self.as_str())
    }
}

/// Compares with a status's name (`r.status == "ok"`).
impl PartialEq<str> for PmmaStatus {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for PmmaStatus {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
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

/// The measurements of one run.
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
    /// How the run ended.
    pub status: PmmaStatus,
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

/// What a run hands to its observer while it runs.
pub enum Event<'a> {
    /// About every 2 s of wall time during the dynamic stage: the simulated time (s), the steps
    /// taken, the crack tip (m from the left edge) and the steps per second since the last one.
    Progress {
        t: f64,
        steps: u64,
        tip: f64,
        steps_per_s: f64,
    },
    /// At each of `PmmaConfig::snapshot_times`, at the end of the first block of steps that
    /// reaches it: the model, to read (or write out) its fields.
    Snapshot { t: f64, model: &'a mut Model },
}

#[cfg(test)]
mod tests {
    use super::PmmaStatus;

    /// The names are those the CSV files have always carried, `Display` pads like a `&str`,
    /// and only unstable and runaway runs count as failed.
    #[test]
    fn statuses_keep_their_names() {
        let names: Vec<&str> = PmmaStatus::ALL.iter().map(|s| s.as_str()).collect();
        assert_eq!(names, ["ok", "unstable", "runaway", "timeout", "short"]);
        for s in PmmaStatus::ALL {
            assert_eq!(s.to_string(), s.as_str());
            assert!(s == s.as_str());
        }
        assert_eq!(
            format!("{:>9}|{:<8}|", PmmaStatus::Ok, PmmaStatus::Short),
            "       ok|short   |"
        );
        let failed: Vec<PmmaStatus> = PmmaStatus::ALL.into_iter().filter(|s| s.failed()).collect();
        assert_eq!(failed, [PmmaStatus::Unstable, PmmaStatus::Runaway]);
    }
}
