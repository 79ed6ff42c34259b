//! C API of the paper's PMMA strip test (`crate::scene`): an opaque configuration grown by
//! setters, the scene's lattice ready for its static stage (for hosts that run the stages
//! themselves), and the whole experiment in one call with its result in a versioned struct.
//! A thin layer: the scene, its physics and its measurements live in `crate::scene`; this file
//! converts pointers, validates C enums and arguments, and maps errors.
//!
//! Conventions (`docs/c-api.md`): SI units, outputs written only on success. Threads: a
//! configuration may move between threads; its setters must not run while another thread uses
//! it, but `dlsm_pmma_build` and `dlsm_pmma_run` only read it and may run at once from several
//! threads on the same configuration.

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::fracture::{dlsm_damaged_shear, dlsm_fit_weight, dlsm_law_variable};
use super::lattice::dlsm_lattice;
use super::law::dlsm_law_kind;
use super::{deref, deref_mut, dlsm_status, flag_of, give, release, CEnum, FfiError};
use crate::error::{check_finite, check_positive, Error};
use crate::law::LawKind;
use crate::pmma::{
    self as scene, BreakableSet, PmmaConfig, PmmaResult, PmmaStatus, Precrack, RateWindow, Springs,
    TimeStep,
};

/// The fraction of the critical step that `dlsm_pmma_config_set_dt` with `dt <= 0` selects
/// (the `dlsm pmma` command line's default).
const DEFAULT_DT_FRACTION: f64 = 0.9;

/// An opaque configuration of the PMMA strip test (Sect. 4-6 of Kazerani, Zhao & Zhao): a
/// plate with an edge crack on its centre plane, Delta prescribed in y on its top and bottom
/// rows, a static preload with fracture off, then dynamics with fracture on.
///
/// Threads: may move between threads; a setter must not run while another thread uses the
/// configuration, but `dlsm_pmma_build` and `dlsm_pmma_run` only read it and may run at once
/// from several threads. Create with `dlsm_pmma_config_new`, release with
/// `dlsm_pmma_config_free`.
pub struct dlsm_pmma_config {
    pub(crate) inner: PmmaConfig,
}

impl dlsm_pmma_config {
    /// Every field of the configuration as text (tests check that a refused setter changed
    /// nothing; not part of the C API).
    #[doc(hidden)]
    pub fn describe(&self) -> String {
        format!("{:?}", self.inner)
    }
}

const _: () = {
    const fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<dlsm_pmma_config>();
};

/// Which bonds of the PMMA plate may break (`dlsm_pmma_config_set_breakable`). Functions take
/// it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_pmma_breakable {
    /// The paper's choice (the default): the bonds crossing the crack plane for
    /// Delta <= 0.15 mm, every bond above (where the paper's cracks branch).
    DLSM_PMMA_BREAKABLE_PAPER = 0,
    /// Only the bonds crossing the crack plane, at any load.
    DLSM_PMMA_BREAKABLE_PLANE = 1,
    /// Every bond, at any load.
    DLSM_PMMA_BREAKABLE_ALL = 2,
}

c_enum!(dlsm_pmma_breakable => BreakableSet {
    DLSM_PMMA_BREAKABLE_PAPER => Paper,
    DLSM_PMMA_BREAKABLE_PLANE => Plane,
    DLSM_PMMA_BREAKABLE_ALL => All,
});

/// When the PMMA plate's pre-crack is cut (`dlsm_pmma_config_set_precrack`). Functions take it
/// as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_pmma_precrack {
    /// Before the static preload (the default): the preload meets the crack, and the bonds at
    /// its tip start the dynamic stage loaded by the linear lattice's singular field.
    DLSM_PMMA_PRECRACK_STATIC = 0,
    /// The intact plate is preloaded and the crack is cut at t = 0
    /// (`dlsm_lattice_cut_rectangle_loaded`), as a strip experiment seeds its crack.
    DLSM_PMMA_PRECRACK_DYNAMIC = 1,
}

c_enum!(dlsm_pmma_precrack => Precrack {
    DLSM_PMMA_PRECRACK_STATIC => Static,
    DLSM_PMMA_PRECRACK_DYNAMIC => Dynamic,
});

/// Where the PMMA plate's spring stiffnesses come from (`dlsm_pmma_config_set_springs`).
/// Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_pmma_springs {
    /// Eq. 2 with the model-wide alpha (the default, the paper's). A thin plate is then
    /// stiffer than PMMA and its Rayleigh speed higher, the more so the fewer its layers
    /// (`dlsm_pmma_result.c_rayleigh` gives it).
    DLSM_PMMA_SPRINGS_EQ2 = 0,
    /// Matched so that the modelled plate has PMMA's E and nu in plane stress
    /// (`dlsm_plate_matched_springs`).
    DLSM_PMMA_SPRINGS_PLATE = 1,
}

c_enum!(dlsm_pmma_springs => Springs {
    DLSM_PMMA_SPRINGS_EQ2 => Eq2,
    DLSM_PMMA_SPRINGS_PLATE => Plate,
});

/// Time constant of the bonds' deformation-rate filter (`dlsm_pmma_config_set_rate_window`):
/// the rate of Eq. 15 relaxes towards the step's backward difference with this time constant.
/// Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_pmma_rate_window {
    /// d / c_S, the time a shear wave takes to cross one spacing (the default).
    DLSM_PMMA_RATE_WINDOW_SHEAR_CROSSING = 0,
    /// None: the backward difference of one step, as the paper (speeds then depend on dt).
    DLSM_PMMA_RATE_WINDOW_INSTANTANEOUS = 1,
    /// The time constant given in seconds.
    DLSM_PMMA_RATE_WINDOW_SECONDS = 2,
}

// The SECONDS window carries its time constant: `dlsm_pmma_config_set_rate_window` matches on
// the C enum.
c_enum!(dlsm_pmma_rate_window {
    DLSM_PMMA_RATE_WINDOW_SHEAR_CROSSING,
    DLSM_PMMA_RATE_WINDOW_INSTANTANEOUS,
    DLSM_PMMA_RATE_WINDOW_SECONDS,
});

/// How a PMMA run ended (`dlsm_pmma_result.status`). Physics, not an API error: a run with any
/// of these returns DLSM_STATUS_OK.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_pmma_status {
    /// The tip reached the far edge (less 1.5 d), or arrested (`arrested` = 1).
    DLSM_PMMA_STATUS_OK = 0,
    /// A step was unstable (a particle moved more than 0.1 d, or a value was not finite); the
    /// run stopped there. `v_sim` is NaN.
    DLSM_PMMA_STATUS_UNSTABLE = 1,
    /// The kinetic energy exceeded twice the stored energy, or was not finite. `v_sim` is NaN.
    DLSM_PMMA_STATUS_RUNAWAY = 2,
    /// The simulated time passed the configured maximum (`dlsm_pmma_config_set_max_time`)
    /// before the tip reached the far edge.
    DLSM_PMMA_STATUS_TIMEOUT = 3,
    /// The run ended, but the tip history has fewer than 3 samples inside the speed window
    /// (`dlsm_pmma_config_set_window`) and the crack did not arrest: `v_sim` is NaN.
    DLSM_PMMA_STATUS_SHORT = 4,
}

/// The outcome of `dlsm_pmma_run`.
///
/// Versioned by its size: set `struct_size` to `sizeof(dlsm_pmma_result)` before the call (the
/// library refuses a size it does not know, and a later version that grows the struct will keep
/// accepting this size and fill only these fields). Version 1 ended at `status`: its size is
/// `offsetof(dlsm_pmma_result, negative_dissipation_pct)`, version 2 at `speed_before`
/// (`offsetof(dlsm_pmma_result, c_rayleigh)`), version 3 at `c_rayleigh`
/// (`offsetof(dlsm_pmma_result, v_path)`), version 4 at `final_path`
/// (`offsetof(dlsm_pmma_result, branch_above)`), version 5 at `branch_below_from_x`
/// (`offsetof(dlsm_pmma_result, energy_paid_pct)`), version 6, this header's, at
/// `energy_unpaid_pct` (`sizeof(dlsm_pmma_result)`); a caller compiled against any of them
/// gets those fields only (versioned structs: `docs/c-api.md`). Written only when the call
/// succeeds.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct dlsm_pmma_result {
    /// Set by the caller to `sizeof(dlsm_pmma_result)` (bytes); left as it is.
    pub struct_size: usize,
    /// Steady crack speed (m/s): least-squares slope of the tip position against time over the
    /// samples with the tip inside the speed window; 0 when the crack arrested before the window
    /// was crossed; NaN when the status is UNSTABLE, RUNAWAY or SHORT.
    pub v_sim: f64,
    /// The front's own speed in the window (m/s): the tip's advance without link-ups (single
    /// advances over 5 spacings, where the crack joins one that broke ahead of it) over the
    /// time it took; close to `v_sim` for one steady crack. NaN as `v_sim`, with too few
    /// samples, or when every advance in the window is a link-up.
    pub v_front: f64,
    /// The experiments' speed at this load (m/s), Eq. 1 at W = `w_eq17`:
    /// 675 (1 - 1000 / W), 0 below W = 1000 N/m.
    pub v_exp: f64,
    /// Stored energy per unit crack area, Eq. 17: W = 2 E Delta^2 / h (N/m).
    pub w_eq17: f64,
    /// Strain energy per unit crack area the lattice stored after the static stage, measured on
    /// the far half of the plate (N/m).
    pub w_lattice: f64,
    /// Worst energy-audit imbalance over the run, as a percentage of the stored energy after the
    /// static stage (%).
    pub energy_error_pct: f64,
    /// Tip position at the end of the run (m from the left edge).
    pub final_tip: f64,
    /// Wall-clock time of the whole run, static stage included (s).
    pub wall_s: f64,
    /// Explicit steps taken.
    pub steps: u64,
    /// Number of particles of the plate.
    pub particles: usize,
    /// Number of bonds of the plate.
    pub bonds: usize,
    /// 1 when the tip stopped advancing for longer than max(2 h / c_S, 20 us), 0 otherwise.
    pub arrested: i32,
    /// 1 when every bond was breakable and the broken bonds formed two or more separate fronts
    /// over at least 1 mm of x, 0 otherwise.
    pub branched: i32,
    /// How the run ended: a `dlsm_pmma_status`.
    pub status: i32,
    // ---- version 2 ----
    /// The law bonds' negative dissipations at the end, summed, as a percentage of the stored
    /// energy after the static stage (%, >= 0): energy the bond forces created that the audit
    /// cannot see.
    pub negative_dissipation_pct: f64,
    /// The same counted step by step (`dlsm_lattice_energy_created` over the dynamic stage), as
    /// a percentage of the stored energy (%, >= `negative_dissipation_pct`): it also counts
    /// what bonds created and later paid back from their fracture work.
    pub energy_created_pct: f64,
    /// Energy dissipated per unit of new crack area (N/m): the lattice's own fracture energy.
    pub g_lattice: f64,
    /// With every bond breakable: the longest x extent over which the broken bonds form two or
    /// more separate fronts (m; 0 when the crack stayed single, and with only the crack plane
    /// breakable).
    pub split_length: f64,
    /// Where two fronts first appear (m from the left edge); 0 when they do not.
    pub onset_x: f64,
    /// When two fronts first appear (s); 0 when they do not.
    pub onset_t: f64,
    /// Tip speed over the 3 us before the onset (m/s); 0 without an onset.
    pub speed_before: f64,
    // ---- version 3 ----
    /// Rayleigh speed along x of the modelled plate with its springs (m/s), from its in-plane
    /// moduli (`dlsm_plate_moduli`, `dlsm_plate_rayleigh_speed`): the speed limit of a crack on
    /// this lattice, above the material's in a thin plate with Eq. 2's springs.
    pub c_rayleigh: f64,
    // ---- version 4 ----
    /// Steady speed of the crack along its own path (m/s): the least-squares slope of its
    /// length beyond the pre-crack tip (the shortest path through the broken bonds joined to
    /// the pre-crack, projected on the x-y plane) against time, over the speed window moved to
    /// start at the pre-crack tip. Equal to `v_sim` for a single crack on the centre plane; a
    /// branch that runs at an angle is measured along itself. 0 and NaN as `v_sim`.
    pub v_path: f64,
    /// `v_path` without the link-ups (single advances over 5 spacings), as `v_front` is
    /// `v_sim` without them. NaN as `v_front`.
    pub v_path_front: f64,
    /// The crack's length along its path beyond the pre-crack tip at the end (m).
    pub final_path: f64,
    // ---- version 5 ----
    /// With every bond breakable: the length (m) of the longest branch on the main crack's
    /// left (above, for a crack running in +x) at the end, along its path beyond its junction
    /// with the main crack. The main crack is the path through the broken bonds to the one
    /// farthest along the crack (`final_path`); any other broken bond joined to the crack is on
    /// a branch. 0 without one, and with only the crack plane breakable.
    pub branch_above: f64,
    /// That branch's speed along its own path (m/s): its advance without the link-ups (single
    /// advances over 5 spacings, as in `v_front`) over the time from its first to its last
    /// join, from its path's broken bonds traced back from its tip to the band and the times
    /// they joined the crack. NaN without a branch, with fewer than 3 join times, when it
    /// grew only by link-ups, and as `v_sim`.
    pub branch_above_speed: f64,
    /// As `branch_above`, on the main crack's right (below) (m).
    pub branch_below: f64,
    /// As `branch_above_speed`, for the branch below (m/s).
    pub branch_below_speed: f64,
    /// x of the branch above's junction with the main crack (m); NaN without a branch.
    pub branch_above_from_x: f64,
    /// x of the branch below's junction with the main crack (m); NaN without a branch.
    pub branch_below_from_x: f64,
    // ---- version 6 ----
    /// Energy the payback damping removed over the run
    /// (`dlsm_pmma_config_set_energy_payback`), as a percentage of the stored energy after the
    /// static stage (%; 0 with payback off): the net energy the run created is
    /// `negative_dissipation_pct` less this.
    pub energy_paid_pct: f64,
    /// What the particles still owed at the end, credits left out (the `unpaid` of
    /// `dlsm_lattice_energy_payback`), as a percentage of the stored energy (%; 0 with payback
    /// off).
    pub energy_unpaid_pct: f64,
}

/// Size in bytes of version 1 of `dlsm_pmma_result` (the fields up to `status`), which
/// `dlsm_pmma_run` still accepts.
const PMMA_RESULT_V1_SIZE: usize = std::mem::offset_of!(dlsm_pmma_result, negative_dissipation_pct);
/// Size in bytes of version 2 (the fields up to `speed_before`).
const PMMA_RESULT_V2_SIZE: usize = std::mem::offset_of!(dlsm_pmma_result, c_rayleigh);
/// Size in bytes of version 3 (the fields up to `c_rayleigh`).
const PMMA_RESULT_V3_SIZE: usize = std::mem::offset_of!(dlsm_pmma_result, v_path);
/// Size in bytes of version 4 (the fields up to `final_path`).
const PMMA_RESULT_V4_SIZE: usize = std::mem::offset_of!(dlsm_pmma_result, branch_above);
/// Size in bytes of version 5 (the fields up to `branch_below_from_x`).
const PMMA_RESULT_V5_SIZE: usize = std::mem::offset_of!(dlsm_pmma_result, energy_paid_pct);

// ---- helpers --------------------------------------------------------------------------------

unsafe fn config<'a>(cfg: *const dlsm_pmma_config) -> Result<&'a PmmaConfig, FfiError> {
    Ok(&deref(cfg, "cfg")?.inner)
}

unsafe fn config_mut<'a>(cfg: *mut dlsm_pmma_config) -> Result<&'a mut PmmaConfig, FfiError> {
    Ok(&mut deref_mut(cfg, "cfg")?.inner)
}

/// The `law_kind` argument: a `dlsm_law_kind` of a breaking law (ELASTIC is refused).
fn breaking_law_of(law_kind: i32) -> Result<LawKind, FfiError> {
    const ELASTIC: dlsm_law_kind = dlsm_law_kind::DLSM_LAW_ELASTIC;
    match dlsm_law_kind::from_i32(law_kind) {
        Some(ELASTIC) => Err(Error::invalid(
            "law_kind = 0 (DLSM_LAW_ELASTIC) never breaks: the PMMA scene needs 1 RI, 2 RDP or 3 RDF",
        )
        .into()),
        Some(k) => Ok(k.into()),
        None => Err(Error::invalid(format!(
            "law_kind = {law_kind} is not a dlsm_law_kind of a breaking law ({})",
            dlsm_law_kind::values_except(&[ELASTIC])
        ))
        .into()),
    }
}

fn status_of_scene(s: &PmmaStatus) -> dlsm_pmma_status {
    match s {
        PmmaStatus::Ok => dlsm_pmma_status::DLSM_PMMA_STATUS_OK,
        PmmaStatus::Unstable => dlsm_pmma_status::DLSM_PMMA_STATUS_UNSTABLE,
        PmmaStatus::Runaway => dlsm_pmma_status::DLSM_PMMA_STATUS_RUNAWAY,
        PmmaStatus::Timeout => dlsm_pmma_status::DLSM_PMMA_STATUS_TIMEOUT,
        PmmaStatus::Short => dlsm_pmma_status::DLSM_PMMA_STATUS_SHORT,
    }
}

fn result_of(r: &PmmaResult, struct_size: usize) -> dlsm_pmma_result {
    dlsm_pmma_result {
        struct_size,
        v_sim: r.v_sim,
        v_front: r.v_front,
        v_exp: r.v_exp,
        w_eq17: r.w_eq17,
        w_lattice: r.w_lattice,
        energy_error_pct: r.energy_error_pct,
        final_tip: r.final_tip,
        wall_s: r.wall_s,
        steps: r.steps,
        particles: r.particles,
        bonds: r.bonds,
        arrested: r.arrested as i32,
        branched: r.branched as i32,
        status: status_of_scene(&r.status) as i32,
        negative_dissipation_pct: r.negative_dissipation_pct,
        energy_created_pct: r.energy_created_pct,
        g_lattice: r.g_lattice,
        split_length: r.branching.split_length,
        onset_x: r.branching.onset_x,
        onset_t: r.branching.onset_t,
        speed_before: if r.branching.speed_before.is_finite() {
            r.branching.speed_before
        } else {
            0.0
        },
        c_rayleigh: r.c_rayleigh,
        v_path: r.v_path,
        v_path_front: r.v_path_front,
        final_path: r.final_path,
        branch_above: r.branches[0].length,
        branch_above_speed: r.branches[0].speed,
        branch_below: r.branches[1].length,
        branch_below_speed: r.branches[1].speed,
        branch_above_from_x: r.branches[0].from_x,
        branch_below_from_x: r.branches[1].from_x,
        energy_paid_pct: r.energy_paid_pct,
        energy_unpaid_pct: r.energy_unpaid_pct,
    }
}

// ---- the configuration ----------------------------------------------------------------------

/// Create a configuration of the paper's PMMA strip test at one load.
///
/// `law_kind`: a `dlsm_law_kind` of a breaking law (DLSM_LAW_RI, DLSM_LAW_RDP or DLSM_LAW_RDF;
/// DLSM_LAW_ELASTIC is refused). `delta`: the y displacement prescribed on the top row (+Delta)
/// and the bottom row (-Delta) (m, finite, > 0; the paper's loads are 0.06e-3 to 0.16e-3 m).
///
/// The paper's defaults: spacing d = 1e-4 m, 10 particle layers, a 32e-3 x 16e-3 m plate with a
/// 4e-3 m edge crack on its centre plane, PMMA (E = 3.09e9 Pa, nu = 0.35, rho = 1180 kg/m^3),
/// sigma_max = 75e6 Pa, G_f = 300 N/m, delta2 = 0.536, the paper's Eq. 15 parameters, a rate
/// filter over d / c_S (`dlsm_pmma_config_set_rate_window`), the norm of normal plus shear
/// deformation as the law variable (DLSM_LAW_VARIABLE_NORM), the paper's strain-fit and
/// damaged-shear rules (DLSM_FIT_WEIGHT_BINARY, DLSM_DAMAGED_SHEAR_SAME; a dropped fit weight
/// frozen by DLSM_FIT_UPDATE_FREEZE_MIDSTEP), the static pre-crack, the paper's breakable
/// set, a fixed time step of 1e-8 s, a speed window from 8e-3 to 28e-3 m, at most 250e-6 s
/// simulated, one thread. On success `*out` (required) receives a new configuration (free it
/// with `dlsm_pmma_config_free`); on failure `*out` is untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_new(
    law_kind: i32,
    delta: f64,
    out: *mut *mut dlsm_pmma_config,
) -> dlsm_status {
    export!({
        let out = deref_mut(out, "out")?;
        let law = breaking_law_of(law_kind)?;
        check_positive("delta", delta)?;
        let inner = PmmaConfig::paper(law, delta);
        give(out, dlsm_pmma_config { inner });
        Ok(())
    })
}

/// Release a configuration. NULL is accepted and ignored. Never changes the thread's last error
/// message, so it is safe in cleanup code before reading it. Lattices built from the
/// configuration are independent of it and stay valid.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_free(cfg: *mut dlsm_pmma_config) {
    release(cfg);
}

/// Set the particle spacing d (m, finite, > 0; default 1e-4). The plate has
/// round(length / d) x round(height / d) particles per layer, at least 8 x 4 (checked by
/// `dlsm_pmma_build` and `dlsm_pmma_run`). The time step is not rescaled: at a finer spacing
/// choose one with `dlsm_pmma_config_set_dt` or `dlsm_pmma_config_set_dt_fraction`.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_spacing(
    cfg: *mut dlsm_pmma_config,
    spacing: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_positive("spacing", spacing)?;
        c.spacing = spacing;
        Ok(())
    })
}

/// Set the number of particle layers through the thickness (>= 1; default 10). The plate is
/// layers x d thick. A single layer has its z displacements held at zero (plane stress in 2-D).
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_layers(
    cfg: *mut dlsm_pmma_config,
    layers: usize,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        if layers == 0 {
            return Err(Error::invalid("layers must be >= 1, got 0").into());
        }
        c.layers = layers;
        Ok(())
    })
}

/// Set the plate: its `length` in x and `height` in y (m, finite, > 0; defaults 32e-3 and
/// 16e-3) and the length of the edge crack cut from the left edge along the centre plane
/// (`crack_length`, m, finite, 0 < crack_length < length; default 4e-3). The speed window
/// (`dlsm_pmma_config_set_window`) is not changed: keep it inside the plate.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_plate(
    cfg: *mut dlsm_pmma_config,
    length: f64,
    height: f64,
    crack_length: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_positive("length", length)?;
        check_positive("height", height)?;
        check_positive("crack_length", crack_length)?;
        if crack_length >= length {
            return Err(Error::invalid(format!(
                "crack_length = {crack_length} m must be shorter than length = {length} m"
            ))
            .into());
        }
        c.length = length;
        c.height = height;
        c.crack_length = crack_length;
        Ok(())
    })
}

/// Set the window of the speed fit: the tip samples with the tip between `a` and `b` (m from
/// the left edge, finite, 0 <= a < b; default 8e-3 and 28e-3) are fitted by a least-squares
/// line; fewer than 3 such samples make the run SHORT.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_window(
    cfg: *mut dlsm_pmma_config,
    a: f64,
    b: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_finite("a", a)?;
        check_finite("b", b)?;
        if !(a >= 0.0 && a < b) {
            return Err(Error::invalid(format!(
                "the window [a, b] = [{a}, {b}] m needs 0 <= a < b"
            ))
            .into());
        }
        c.window = (a, b);
        Ok(())
    })
}

/// Set the time step of the dynamic stage: `dt` > 0 is a fixed step (s, finite, at most the
/// lattice's critical step, which `dlsm_pmma_run` checks; default 1e-8, the paper's);
/// `dt` <= 0 selects 0.9 x the lattice's critical step (the `dlsm pmma` command line's default;
/// another fraction: `dlsm_pmma_config_set_dt_fraction`). NaN/Inf is refused. The last call of
/// this function or `dlsm_pmma_config_set_dt_fraction` wins.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_dt(
    cfg: *mut dlsm_pmma_config,
    dt: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_finite("dt", dt)?;
        c.dt = if dt > 0.0 {
            TimeStep::Fixed(dt)
        } else {
            TimeStep::FractionOfCritical(DEFAULT_DT_FRACTION)
        };
        Ok(())
    })
}

/// Set the time step of the dynamic stage to the fraction `f` (dimensionless, finite,
/// 0 < f <= 1) of the lattice's critical step. The last call of this function or
/// `dlsm_pmma_config_set_dt` wins.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_dt_fraction(
    cfg: *mut dlsm_pmma_config,
    f: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_positive("f", f)?;
        if f > 1.0 {
            return Err(
                Error::invalid(format!("f = {f} is above the critical step (0 < f <= 1)")).into(),
            );
        }
        c.dt = TimeStep::FractionOfCritical(f);
        Ok(())
    })
}

/// Perturb the preloaded plate before its dynamic stage, to measure how far a run's result
/// depends on its initial state (a crack that splits can be chaotic: each seed is then one
/// draw of an ensemble; `docs/validation.md`). Every displacement component
/// of each particle off the loaded rows moves by `amplitude` (m) times a number in [-1, 1)
/// drawn from `seed` (any value), the same at any thread count. `amplitude` must be finite
/// and not negative; 0 removes the perturbation (the default). `dlsm_pmma_build` and
/// `dlsm_pmma_run` refuse an amplitude above 1 % of the spacing with
/// DLSM_STATUS_INVALID_ARGUMENT; 1e-9 of the spacing is plenty. `dlsm_pmma_build` returns the
/// unperturbed plate: `dlsm_pmma_run` applies the perturbation after the static stage.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_perturbation(
    cfg: *mut dlsm_pmma_config,
    seed: u64,
    amplitude: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_finite("amplitude", amplitude)?;
        if amplitude < 0.0 {
            return Err(Error::invalid(format!("amplitude = {amplitude} m must be >= 0")).into());
        }
        c.perturbation = (amplitude > 0.0).then_some(scene::Perturbation { seed, amplitude });
        Ok(())
    })
}

/// Set the size of the thread pool of the scene's lattice: `threads` >= 1, or 0 for one per
/// core (default 1). Results are bit-identical for any thread count. A count above 1024 is
/// refused.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_threads(
    cfg: *mut dlsm_pmma_config,
    threads: usize,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        // The lattice's own limit (`dlsm_lattice_set_threads`), checked here rather than at
        // build time.
        if threads > 1024 {
            return Err(Error::invalid(format!(
                "threads = {threads} is unreasonable (at most 1024; 0 = one per core)"
            ))
            .into());
        }
        c.threads = threads;
        Ok(())
    })
}

/// Set the longest simulated time of the dynamic stage (s, finite, > 0; default 250e-6): a run
/// still going after it ends with DLSM_PMMA_STATUS_TIMEOUT.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_max_time(
    cfg: *mut dlsm_pmma_config,
    max_time: f64,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        check_positive("max_time", max_time)?;
        c.max_time = max_time;
        Ok(())
    })
}

/// Choose what the law reads as a bond's deformation (`variable`: a `dlsm_law_variable`;
/// default DLSM_LAW_VARIABLE_NORM, the paper's "u represents the norm of u"), as
/// `dlsm_lattice_set_law_variable` does on a lattice.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_law_variable(
    cfg: *mut dlsm_pmma_config,
    variable: i32,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        c.law_variable = dlsm_law_variable::from_c("variable", variable)?.into();
        Ok(())
    })
}

/// Choose how a damaged bond's weight in the strain fit follows its damage (`weight`: a
/// `dlsm_fit_weight`; default DLSM_FIT_WEIGHT_BINARY, the paper's), as
/// `dlsm_lattice_set_fit_weight` does on a lattice. `dlsm pmma` runs with
/// DLSM_FIT_WEIGHT_ULTIMATE and DLSM_DAMAGED_SHEAR_OFF on two layers by default.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_fit_weight(
    cfg: *mut dlsm_pmma_config,
    weight: i32,
) -> dlsm_status {
    export!({
        let w = dlsm_fit_weight::from_c("weight", weight)?.into();
        config_mut(cfg)?.fit_weight = w;
        Ok(())
    })
}

/// Choose how a damaged bond's shear spring follows its damage (`mode`: a
/// `dlsm_damaged_shear`; default DLSM_DAMAGED_SHEAR_SAME, the paper's), as
/// `dlsm_lattice_set_damaged_shear` does on a lattice.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_damaged_shear(
    cfg: *mut dlsm_pmma_config,
    mode: i32,
) -> dlsm_status {
    export!({
        let d = dlsm_damaged_shear::from_c("mode", mode)?.into();
        config_mut(cfg)?.damaged_shear = d;
        Ok(())
    })
}

/// Pay back the energy the law bonds create (`on`: 1) or not (0, the default), as
/// `dlsm_lattice_set_energy_payback` does on a lattice; `energy_paid_pct` of the result says
/// how much was paid.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_energy_payback(
    cfg: *mut dlsm_pmma_config,
    on: i32,
) -> dlsm_status {
    export!({
        let on = flag_of("on", on)?;
        config_mut(cfg)?.energy_payback = on;
        Ok(())
    })
}

/// Choose where the plate's spring stiffnesses come from (`springs`: a `dlsm_pmma_springs`;
/// default DLSM_PMMA_SPRINGS_EQ2, the paper's).
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_springs(
    cfg: *mut dlsm_pmma_config,
    springs: i32,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        c.springs = dlsm_pmma_springs::from_c("springs", springs)?.into();
        Ok(())
    })
}

/// Choose the bonds' rate filter (`kind`: a `dlsm_pmma_rate_window`; default
/// DLSM_PMMA_RATE_WINDOW_SHEAR_CROSSING). `seconds` (s, finite and > 0) is read only with
/// DLSM_PMMA_RATE_WINDOW_SECONDS.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_rate_window(
    cfg: *mut dlsm_pmma_config,
    kind: i32,
    seconds: f64,
) -> dlsm_status {
    export!({
        let w = match dlsm_pmma_rate_window::from_c("kind", kind)? {
            dlsm_pmma_rate_window::DLSM_PMMA_RATE_WINDOW_SHEAR_CROSSING => {
                RateWindow::ShearCrossing
            }
            dlsm_pmma_rate_window::DLSM_PMMA_RATE_WINDOW_INSTANTANEOUS => RateWindow::Instantaneous,
            dlsm_pmma_rate_window::DLSM_PMMA_RATE_WINDOW_SECONDS => {
                if !(seconds > 0.0 && seconds.is_finite()) {
                    return Err(Error::invalid(format!(
                        "the rate window needs seconds > 0 and finite, got {seconds}"
                    ))
                    .into());
                }
                RateWindow::Seconds(seconds)
            }
        };
        config_mut(cfg)?.rate_window = w;
        Ok(())
    })
}

/// Choose which bonds may break (`breakable`: a `dlsm_pmma_breakable`; default
/// DLSM_PMMA_BREAKABLE_PAPER).
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_breakable(
    cfg: *mut dlsm_pmma_config,
    breakable: i32,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        c.breakable = dlsm_pmma_breakable::from_c("breakable", breakable)?.into();
        Ok(())
    })
}

/// Choose when the pre-crack is cut (`precrack`: a `dlsm_pmma_precrack`; default
/// DLSM_PMMA_PRECRACK_STATIC).
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_config_set_precrack(
    cfg: *mut dlsm_pmma_config,
    precrack: i32,
) -> dlsm_status {
    export!({
        let c = config_mut(cfg)?;
        c.precrack = dlsm_pmma_precrack::from_c("precrack", precrack)?.into();
        Ok(())
    })
}

// ---- the scene ------------------------------------------------------------------------------

/// Build the scene's lattice, ready for its static stage, for a host that runs the stages
/// itself: a box of round(length / d) x round(height / d) x layers particles at spacing d
/// (particle `ix + nx (iy + ny iz)` at (ix d, iy d, iz d) m), the configured material and
/// law variable, the crack (bonds crossing y = y_mid for x < crack_length cut; with
/// DLSM_PMMA_PRECRACK_DYNAMIC not cut: the host cuts the same rectangle with
/// `dlsm_lattice_cut_rectangle_loaded` after the static stage, before fracture on), the breakable
/// bonds, -Delta / +Delta prescribed in y on the bottom / top rows (and z held at 0 on a single
/// layer), the cohesive law set, fracture off, the uncracked plate's uniform plane-stress strain
/// as the displacements (a starting guess for `dlsm_lattice_static_solve`), t = 0. The time
/// step is the lattice's default (0.5 x critical): the configured one is applied by
/// `dlsm_pmma_run` only.
///
/// What `dlsm_pmma_run` then does, and a host can do with the lattice functions: static solve
/// with fracture off (tolerance 1e-8, at most 50000 iterations), set the time step, the loaded
/// cut if the pre-crack is DYNAMIC, the perturbation if one is set
/// (`dlsm_pmma_config_set_perturbation`), fracture on,
/// steps in blocks of 10, the tip after each block = the largest midpoint x of the bonds broken
/// within d/4 of y_mid (of any broken bond when every bond is breakable), starting at
/// crack_length.
///
/// On success `*out` (required) receives a new lattice (free it with `dlsm_lattice_free`;
/// independent of `cfg`) and `*y_mid` (may be NULL) the y of the crack plane (m), halfway
/// between the two middle rows; on failure neither is written. A plate whose lattice does not
/// fit in the memory available (a fine spacing: 2e-6 m asks for about 200 GB) returns
/// DLSM_STATUS_OUT_OF_MEMORY with the bytes needed, before anything is allocated.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_build(
    cfg: *const dlsm_pmma_config,
    out: *mut *mut dlsm_lattice,
    y_mid: *mut f64,
) -> dlsm_status {
    export!({
        let c = config(cfg)?;
        let out = deref_mut(out, "out")?;
        let (inner, y) = scene::build(c)?;
        *out = Box::into_raw(Box::new(dlsm_lattice { inner }));
        if !y_mid.is_null() {
            *y_mid = y;
        }
        Ok(())
    })
}

/// Run the whole experiment on a lattice of its own: build (as `dlsm_pmma_build`), static
/// preload with fracture off, then dynamics with fracture on until the tip reaches the far edge
/// less 1.5 d, the crack arrests, the run turns unstable or runs away, or the maximum time
/// passes; then fit the speed. Uses the configured thread count; blocks until done.
///
/// `result` (required) must have `struct_size` = `sizeof(dlsm_pmma_result)` or the size of an
/// earlier version that `dlsm_pmma_result` lists (then only that version's fields are written;
/// versioned structs: `docs/c-api.md`); otherwise DLSM_STATUS_INVALID_ARGUMENT naming the
/// sizes. On success it is filled and DLSM_STATUS_OK is returned whatever the physics did:
/// read `result->status` (a `dlsm_pmma_status`). A configuration the scene cannot build (a
/// spacing too coarse for the plate, a fixed time step above the critical one, ...) returns
/// DLSM_STATUS_INVALID_ARGUMENT, a static stage that does not converge DLSM_STATUS_NUMERICAL;
/// on failure `*result` is untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_pmma_run(
    cfg: *const dlsm_pmma_config,
    result: *mut dlsm_pmma_result,
) -> dlsm_status {
    export!({
        let c = config(cfg)?;
        if result.is_null() {
            return Err(FfiError::Null("result"));
        }
        // Only the leading field is read before the size is known to be ours.
        let size = std::ptr::read(result as *const usize);
        let ours = std::mem::size_of::<dlsm_pmma_result>();
        if ![
            ours,
            PMMA_RESULT_V1_SIZE,
            PMMA_RESULT_V2_SIZE,
            PMMA_RESULT_V3_SIZE,
            PMMA_RESULT_V4_SIZE,
            PMMA_RESULT_V5_SIZE,
        ]
        .contains(&size)
        {
            return Err(Error::invalid(format!(
                "result->struct_size = {size} bytes, but this library's dlsm_pmma_result has \
                 {ours} (version 6; the earlier versions 1: {PMMA_RESULT_V1_SIZE}, 2: \
                 {PMMA_RESULT_V2_SIZE}, 3: {PMMA_RESULT_V3_SIZE}, 4: {PMMA_RESULT_V4_SIZE}, 5: \
                 {PMMA_RESULT_V5_SIZE}): set it to sizeof(dlsm_pmma_result) (is the header from \
                 another version?)"
            ))
            .into());
        }
        let r = scene::run(c, &mut |_| {})?;
        let full = result_of(&r, size);
        // SAFETY: the caller's struct holds `size` bytes (its own struct_size), and `full` is
        // a dlsm_pmma_result of at least that size.
        std::ptr::copy_nonoverlapping(
            &full as *const dlsm_pmma_result as *const u8,
            result as *mut u8,
            size,
        );
        Ok(())
    })
}
