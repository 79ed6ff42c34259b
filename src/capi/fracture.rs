//! C API of fracture in a lattice (`crate::model::Model`, section "fracture"): give the lattice
//! a cohesive law, choose which bonds may break, cut pre-cracks, switch fracture on, and read
//! back what broke (the broken-bond log from a record on), the broken and breakable masks, the
//! per-particle damage and the energy audit. A thin layer: every check that belongs to the
//! physics is made by the Rust API; this file converts pointers, validates C enums and buffer
//! sizes, and maps errors.
//!
//! Conventions (`docs/c-api.md`): SI units, caller-owned buffers sized in elements, outputs written
//! only on success. Threads: as for every lattice function, a lattice may move between threads
//! but must not be used from two at once; a `dlsm_law` may be shared freely.

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::lattice::dlsm_lattice;
use super::lattice::{axis_of, model, model_mut, query};
use super::law::{delta1_of, dlsm_law, dlsm_rate_params, kind_and_rate};
use super::{deref, deref_mut, dlsm_status, slice, two_call, CEnum, FfiError};
use super::{flag_of, give, put};
use crate::error::Error;
use crate::fracture::{Breakable, DamagedShear, LawVariable};
use crate::law::MaterialLawInputs;
use crate::model::{FitUpdate, FitWeight, Model};

/// What the cohesive law reads as a bond's deformation u (`dlsm_lattice_set_law_variable`).
/// Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_law_variable {
    /// The normal elongation u_ij . n (m).
    DLSM_LAW_VARIABLE_NORMAL = 0,
    /// The default. The norm of normal plus shear deformation, sqrt(u_n^2 + |u_s|^2) (m), while
    /// the bond is in tension (u_n > 0); in compression the normal elongation (contact, no
    /// cohesive damage). The paper writes "u represents the norm of u".
    DLSM_LAW_VARIABLE_NORM = 1,
    /// The norm of the tensile normal and the shear deformation, sqrt(max(u_n, 0)^2 + |u_s|^2)
    /// (m), in tension and compression alike: a bond sheared while pressed is damaged by its
    /// shear (the normal contact stays elastic).
    DLSM_LAW_VARIABLE_TENSILE_NORM = 2,
}

c_enum!(dlsm_law_variable => LawVariable {
    DLSM_LAW_VARIABLE_NORMAL => Normal,
    DLSM_LAW_VARIABLE_NORM => Norm,
    DLSM_LAW_VARIABLE_TENSILE_NORM => TensileNorm,
});

/// How a damaged bond's weight in the particles' least-squares strain fit follows its damage
/// (`dlsm_lattice_set_fit_weight`). Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_fit_weight {
    /// The default. 1 while intact, 0 once broken (the paper's DLSM; with the default
    /// DLSM_FIT_UPDATE_FREEZE_MIDSTEP no energy is created when a bond leaves).
    DLSM_FIT_WEIGHT_BINARY = 0,
    /// The bond's damaged-secant ratio d = k_sec / k_n (1 intact, 0 broken): the bond fades out
    /// of the fit as it softens instead of leaving it at once.
    DLSM_FIT_WEIGHT_FADE = 1,
    /// 1 until the bond passes the static ultimate deformation u* (where only the rate boost of
    /// Eq. 15 still holds it), then 0: the opening of a rate-held bridging bond does not enter
    /// the strain fit, where it would strain the particles around it without the bond carrying
    /// a matching force.
    DLSM_FIT_WEIGHT_ULTIMATE = 2,
}

c_enum!(dlsm_fit_weight => FitWeight {
    DLSM_FIT_WEIGHT_BINARY => Binary,
    DLSM_FIT_WEIGHT_FADE => Fade,
    DLSM_FIT_WEIGHT_ULTIMATE => Ultimate,
});

/// How a damaged bond's shear spring follows its damage when k_s < 0 (nu > 0.25)
/// (`dlsm_lattice_set_damaged_shear`, `dlsm_pmma_config_set_damaged_shear`). With k_s >= 0
/// every rule is `DLSM_DAMAGED_SHEAR_SAME`. Functions take it as an `int32_t` and refuse other
/// values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_damaged_shear {
    /// The library's default (the paper's): the shear force is scaled by the same ratio
    /// f / (k_n u) as the normal force. With k_s < 0 a softening bond then keeps a negative
    /// shear stiffness while its normal stiffness fades, which can make a run unstable (see
    /// `docs/formulation.md`).
    DLSM_DAMAGED_SHEAR_SAME = 0,
    /// Scaled once more by the damage ratio d = k_sec / k_n (shear ~ d^2): an experiment.
    DLSM_DAMAGED_SHEAR_SQUARED = 1,
    /// The bond drops its shear spring when it leaves phase I (the default of `dlsm pmma`).
    /// Stable where `SAME` runs away, but the negative shear energy it held, 1/2 |k_s| |u_s|^2,
    /// is released without work (`dlsm_lattice_energy_created` counts it): a bond that then
    /// breaks pays it back from its fracture work, one that never breaks does not.
    DLSM_DAMAGED_SHEAR_OFF = 2,
}

c_enum!(dlsm_damaged_shear => DamagedShear {
    DLSM_DAMAGED_SHEAR_SAME => SameRatio,
    DLSM_DAMAGED_SHEAR_SQUARED => NegativeSquared,
    DLSM_DAMAGED_SHEAR_OFF => NegativeOff,
});

/// What the strain fit does with the weight a bond loses (`dlsm_lattice_set_fit_update`).
/// Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_fit_update {
    /// Remove the lost weight from the fit and refit: the literal reading of "broken bonds drop
    /// out of the fit". Removing a stretched bond changes its particles' strain at fixed
    /// displacements and, with k_s < 0 (nu > 0.25), the shear energy of their other bonds with
    /// it, with no work paid: energy is created (`dlsm_lattice_energy_audit` shows it). For
    /// comparison with the paper.
    DLSM_FIT_UPDATE_REFIT = 0,
    /// The bond's current relative displacement leaves the fit, but the part of it that the
    /// lost weight carried is kept, frozen at its value at the start of the step in which the
    /// weight dropped, and the fit matrix keeps the bond. The strain is continuous when a bond
    /// leaves, the forces stay the exact gradient of the energy, and the fit never becomes
    /// ill-conditioned. The cost: a frozen residual in the strain of crack-face particles. Each
    /// drop still costs an energy error of order dt (the bond's motion over that step).
    DLSM_FIT_UPDATE_FREEZE = 1,
    /// The default. As DLSM_FIT_UPDATE_FREEZE, but frozen at the mean of the relative
    /// displacements at the start and the end of that step: the error's first-order parts
    /// cancel, what is left is of order dt^2.
    DLSM_FIT_UPDATE_FREEZE_MIDSTEP = 2,
}

c_enum!(dlsm_fit_update => FitUpdate {
    DLSM_FIT_UPDATE_REFIT => Refit,
    DLSM_FIT_UPDATE_FREEZE => Freeze,
    DLSM_FIT_UPDATE_FREEZE_MIDSTEP => FreezeMidstep,
});

/// One bond broken by the cohesive law (`dlsm_lattice_broken_bonds`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct dlsm_broken_bond {
    /// First particle of the bond (index, i < j).
    pub i: usize,
    /// Second particle of the bond (index).
    pub j: usize,
    /// Time of the step in which the bond broke (s): the time level the law was evaluated at.
    pub time: f64,
    /// Midpoint of the bond's reference positions (m), x, y, z.
    pub midpoint: [f64; 3],
}

// ---- helpers --------------------------------------------------------------------------------

/// A required xyz triple (m).
unsafe fn vec3(p: *const f64, name: &'static str) -> Result<[f64; 3], FfiError> {
    let s = slice(p, 3, name)?;
    Ok([s[0], s[1], s[2]])
}

/// Refuse lo > hi on the given axes (an empty box or rectangle is a caller mistake). NaN and
/// infinities are left to the Rust API, which refuses them with its own message.
fn check_ordered(
    lo: &[f64; 3],
    hi: &[f64; 3],
    axes: impl Iterator<Item = usize>,
) -> Result<(), FfiError> {
    for a in axes {
        if lo[a] > hi[a] {
            return Err(Error::invalid(format!(
                "lo[{a}] = {} > hi[{a}] = {}: an empty region",
                lo[a], hi[a]
            ))
            .into());
        }
    }
    Ok(())
}

/// Copy a per-bond 0/1 mask into a caller buffer of `int32_t` flags, two-call pattern
/// (`num_bonds` needed).
unsafe fn mask_out(
    mask: &[u8],
    buf: *mut i32,
    capacity: usize,
    needed: *mut usize,
) -> Result<(), FfiError> {
    let out = two_call(buf, capacity, needed, mask.len(), "buf")?;
    for (o, &m) in out.iter_mut().zip(mask) {
        *o = (m != 0) as i32;
    }
    Ok(())
}

// ---- the law --------------------------------------------------------------------------------

/// Give the lattice a cohesive law for its breakable bonds. The lattice keeps its own copy:
/// `law` (required) may be freed, or used elsewhere, right after the call.
///
/// The law's k_n must equal the lattice's (`dlsm_lattice_micro_params`, within 1e-9 relative):
/// otherwise DLSM_STATUS_INVALID_ARGUMENT with both values in the message. Build it with
/// `dlsm_lattice_new_law` to get the lattice's k_n. Fracture stays as it was switched (off
/// until `dlsm_lattice_set_fracture`); if it is on, the law records of the intact breakable bonds
/// restart at the current deformation (what they had dissipated is kept in the audit).
/// A later `dlsm_lattice_set_material` changes k_n but not the law: until a new law is set,
/// steps with fracture on (and switching fracture on) return DLSM_STATUS_INVALID_STATE.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_law(
    lat: *mut dlsm_lattice,
    law: *const dlsm_law,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let law = deref(law, "law")?;
        m.set_law(law.inner.clone())?;
        Ok(())
    })
}

/// Create a law from material properties (Eqs. 12-14) with this lattice's normal stiffness
/// k_n (N/m), Young's modulus E (Pa) and mean bond length l* = the spacing d (m), as
/// `dlsm_law_new_from_material` would with those three values.
///
/// `kind`: a `dlsm_law_kind`. `sigma_max`: tensile strength (Pa, > 0). `gf`: fracture energy
/// (N/m, > 0). `delta1`: end of the linear phase as a fraction of u*; a value `<= 0` means
/// "derive it" from delta1 u* = (sigma_max / E) l*; NaN/Inf is refused. `delta2`: start of
/// softening as a fraction of u*, in (0, 1). `rate`: the Eq. 15 parameters, required
/// (non-NULL) for RDP and RDF, may be NULL for ELASTIC and RI (which ignore it).
/// On success `*out` (required) receives a new law, independent of the lattice (free it with
/// `dlsm_law_free`; it is immutable and may be shared between threads); on failure `*out` is
/// untouched. The lattice is not changed: pass the law to `dlsm_lattice_set_law`. Cost: the
/// solve of Eqs. 12-14 (a few hundred evaluations of the envelope), no allocation beyond the
/// law.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_new_law(
    lat: *const dlsm_lattice,
    kind: i32,
    sigma_max: f64,
    gf: f64,
    delta1: f64,
    delta2: f64,
    rate: *const dlsm_rate_params,
    out: *mut *mut dlsm_law,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = deref_mut(out, "out")?;
        let (kind, rate) = kind_and_rate(kind, rate)?;
        let inputs = MaterialLawInputs {
            e: m.material().youngs_modulus,
            sigma_max,
            gf,
            l_star: m.lattice().spacing,
            delta2,
            delta1: delta1_of(delta1)?,
        };
        let inner = m.law_from_material(kind, &inputs, rate)?;
        give(out, dlsm_law { inner });
        Ok(())
    })
}

/// Choose what the law reads as a bond's deformation (`variable`: a `dlsm_law_variable`; the
/// default is `DLSM_LAW_VARIABLE_NORM`). Takes effect from the next step; set it before
/// switching fracture on, since running law records are not restarted.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_law_variable(
    lat: *mut dlsm_lattice,
    variable: i32,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        m.set_law_variable(dlsm_law_variable::from_c("variable", variable)?.into());
        Ok(())
    })
}

/// Choose how a damaged bond's weight in the strain fit follows its damage (`weight`: a
/// `dlsm_fit_weight`). The default is `DLSM_FIT_WEIGHT_BINARY`: weight 1 until the bond breaks,
/// then 0 (the paper's DLSM); `DLSM_FIT_WEIGHT_FADE` makes the weight the damaged-secant ratio
/// k_sec / k_n, so a softening bond fades out of the fit; `DLSM_FIT_WEIGHT_ULTIMATE` keeps
/// weight 1 until the bond passes the static u*, then 0.
/// Takes effect from the next step.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_fit_weight(
    lat: *mut dlsm_lattice,
    weight: i32,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        m.set_fit_weight(dlsm_fit_weight::from_c("weight", weight)?.into());
        Ok(())
    })
}

/// Choose how a damaged bond's shear spring follows its damage when k_s < 0 (`mode`: a
/// `dlsm_damaged_shear`; default `DLSM_DAMAGED_SHEAR_SAME`). Takes effect from the next step;
/// a bond already past phase I follows the new rule from then on.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_damaged_shear(
    lat: *mut dlsm_lattice,
    mode: i32,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        m.set_damaged_shear(dlsm_damaged_shear::from_c("mode", mode)?.into());
        Ok(())
    })
}

/// Pay back the energy the law bonds create (`on`: 1) or not (0, the default). With k_s < 0 a
/// damaged bond's fading or dropped negative shear spring releases energy no work paid for
/// (`dlsm_lattice_energy_created`). With payback on, the change of each bond's net creation
/// (the negative part of its net dissipation) in a step becomes a debt, or a credit when the
/// bond pays it back from its fracture work, of its two particles, half each; a particle in
/// debt feels the damping force -c m (v - v_nbr) (v_nbr: its lattice neighbours' mean velocity,
/// so rigid motion is not damped), with c (1/s) set each step to remove the debt within it, at
/// most c dt = 1/2 (prescribed DOFs feel none). What it removes is counted in the audit's
/// `damping_work` and in `dlsm_lattice_energy_payback`. A numerical remedy, not the paper's:
/// the force jump that created the energy is unchanged. Takes effect from the next step.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_energy_payback(
    lat: *mut dlsm_lattice,
    on: i32,
) -> dlsm_status {
    export!({
        let on = flag_of("on", on)?;
        model_mut(lat)?.set_energy_payback(on);
        Ok(())
    })
}

/// Choose what the strain fit does with the weight a bond loses (`update`: a
/// `dlsm_fit_update`). The default is `DLSM_FIT_UPDATE_FREEZE_MIDSTEP` (the lost part of the
/// bond's relative displacement stays in the fit, frozen: continuous strains, no energy created
/// but for an error of order dt^2; `DLSM_FIT_UPDATE_FREEZE` freezes it half a step earlier,
/// with an error of order dt); `DLSM_FIT_UPDATE_REFIT` removes it and refits (the literal
/// formulation, which creates energy when k_s < 0). Set it before any bond loses weight:
/// changing the rule once bonds have left the fit or broken returns DLSM_STATUS_INVALID_STATE
/// (setting the rule in force is always accepted).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_fit_update(
    lat: *mut dlsm_lattice,
    update: i32,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        m.set_fit_update(dlsm_fit_update::from_c("update", update)?.into())?;
        Ok(())
    })
}

/// Switch fracture on (`on` = 1) or off (`on` = 0; other values are refused with
/// DLSM_STATUS_INVALID_ARGUMENT).
///
/// On: from the next step the breakable bonds follow the lattice's law; each intact breakable
/// bond's record starts at its current deformation, so the first step sees no rate spike.
/// Without a law (`dlsm_lattice_set_law`) this returns DLSM_STATUS_INVALID_STATE. Off: every
/// bond is elastic again; broken bonds stay broken. Fracture is off when a lattice is created.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_fracture(lat: *mut dlsm_lattice, on: i32) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        m.set_fracture(flag_of("on", on)?)?;
        Ok(())
    })
}

// ---- which bonds may break, pre-cracks ------------------------------------------------------

/// Make every bond breakable (the default of a new lattice). Bonds already broken or cut stay
/// so. If fracture is on, the records of intact breakable bonds restart at the current
/// deformation.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_breakable_all(lat: *mut dlsm_lattice) -> dlsm_status {
    export!({
        model_mut(lat)?.set_breakable(Breakable::All)?;
        Ok(())
    })
}

/// Make breakable only the bonds that cross the plane x[`axis`] = `value` (`axis`: a
/// `dlsm_axis`; `value` in m, finite): those whose two reference positions lie strictly on
/// opposite sides of it. Every other bond stays elastic. Replaces the previous choice; bonds
/// already broken or cut stay so. Records restart as for `dlsm_lattice_set_breakable_all`.
/// A bond with an end on the plane is not admitted: pick a plane between particle rows.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_breakable_plane(
    lat: *mut dlsm_lattice,
    axis: i32,
    value: f64,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let axis = axis_of(axis)?;
        m.set_breakable(Breakable::CrossingPlane { axis, value })?;
        Ok(())
    })
}

/// Make breakable only the bonds whose reference midpoint lies in the box [lo, hi] (m, bounds
/// included): `lo[3]`, `hi[3]` required, finite, lo <= hi on every axis. Every other bond stays
/// elastic. Replaces the previous choice; bonds already broken or cut stay so. Records restart
/// as for `dlsm_lattice_set_breakable_all`.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_breakable_box(
    lat: *mut dlsm_lattice,
    lo: *const f64,
    hi: *const f64,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let (lo, hi) = (vec3(lo, "lo")?, vec3(hi, "hi")?);
        check_ordered(&lo, &hi, 0..3)?;
        m.set_breakable(Breakable::InsideBox { lo, hi })?;
        Ok(())
    })
}

/// The rectangle arguments of the two cut functions, checked.
unsafe fn rectangle(
    axis: i32,
    lo: *const f64,
    hi: *const f64,
) -> std::result::Result<(usize, [f64; 3], [f64; 3]), FfiError> {
    let axis = axis_of(axis)?;
    let (lo, hi) = (vec3(lo, "lo")?, vec3(hi, "hi")?);
    check_ordered(&lo, &hi, (0..3).filter(|&a| a != axis))?;
    Ok((axis, lo, hi))
}

/// Cut a pre-crack: every intact bond that crosses the plane x[`axis`] = `value` (`axis`: a
/// `dlsm_axis`; `value` in m, finite) at a point inside the rectangle spanned by `lo[3]` and
/// `hi[3]` (m, required, finite) on the two other axes (bounds included; the components of
/// `lo` and `hi` on `axis` itself are ignored, and lo <= hi is required on the other two).
///
/// Cut bonds are broken from the start: they leave the strain fit and keep only compression
/// contact. They count in `dlsm_lattice_num_cut`, the broken mask and the damage, but not in
/// `dlsm_lattice_num_broken` nor in the broken-bond log. `*n_cut` (may be NULL) receives the
/// number of bonds this call cut. Cut before switching fracture on.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_cut_rectangle(
    lat: *mut dlsm_lattice,
    axis: i32,
    value: f64,
    lo: *const f64,
    hi: *const f64,
    n_cut: *mut usize,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let (axis, lo, hi) = rectangle(axis, lo, hi)?;
        let n = m.cut_rectangle(axis, value, lo, hi)?;
        put(n_cut, n);
        Ok(())
    })
}

/// Cut a crack into a loaded lattice (the rectangle and its checks as in
/// `dlsm_lattice_cut_rectangle`), the way a strip test seeds its crack in a plate already
/// strained: each cut bond leaves the strain fit as a bond that breaks does (with the default
/// fit update, FREEZE_MIDSTEP, its relative displacement stays in the fit, so no particle's strain jumps
/// and no energy is created), and the energy it stored is removed with it and counted as
/// dissipated. Cut bonds count as in `dlsm_lattice_cut_rectangle`. `*n_cut` and `*energy` (may
/// be NULL) receive the number of bonds cut and the energy removed with them (J). Any time,
/// fracture on or off.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_cut_rectangle_loaded(
    lat: *mut dlsm_lattice,
    axis: i32,
    value: f64,
    lo: *const f64,
    hi: *const f64,
    n_cut: *mut usize,
    energy: *mut f64,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let (axis, lo, hi) = rectangle(axis, lo, hi)?;
        let (n, e) = m.cut_rectangle_loaded(axis, value, lo, hi)?;
        put(n_cut, n);
        put(energy, e);
        Ok(())
    })
}

// ---- what broke -----------------------------------------------------------------------------

/// The number of bonds broken by the law so far (`n` required); pre-crack cuts are not counted.
/// Equal to the length of the broken-bond log read by `dlsm_lattice_broken_bonds`.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_num_broken(
    lat: *const dlsm_lattice,
    n: *mut usize,
) -> dlsm_status {
    export!({ query(lat, n, "n", Model::num_broken) })
}

/// The number of bonds cut by pre-cracks (`dlsm_lattice_cut_rectangle`) so far (`n` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_num_cut(
    lat: *const dlsm_lattice,
    n: *mut usize,
) -> dlsm_status {
    export!({ query(lat, n, "n", Model::num_cut) })
}

/// Read the bonds broken by the law, in the order they broke, from the record `first` on.
///
/// The log grows by the bonds each step breaks and never shrinks, so a record keeps its index:
/// a host that has read `k` records passes `first` = `k` to get only the newer ones (start at
/// 0). Two-call pattern: `*needed` (required) receives the number of records from `first` on,
/// `dlsm_lattice_num_broken` - `first`; with `capacity` below it nothing is written to `buf`
/// and DLSM_STATUS_BUFFER_TOO_SMALL is returned with a message giving the number; otherwise
/// records `first .. first + *needed` are copied to `buf[0 .. *needed]`. `buf` may be NULL
/// only when `capacity` is 0. A `first` beyond the log returns DLSM_STATUS_INVALID_ARGUMENT.
/// Pre-crack cuts are not in the log. Cost: a copy of the records asked for.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_broken_bonds(
    lat: *const dlsm_lattice,
    first: usize,
    buf: *mut dlsm_broken_bond,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        if needed.is_null() {
            return Err(FfiError::Null("needed"));
        }
        let log = m.broken_log();
        if first > log.len() {
            return Err(Error::invalid(format!(
                "first = {first} is beyond the broken-bond log ({} bonds so far)",
                log.len()
            ))
            .into());
        }
        let out = two_call(buf, capacity, needed, log.len() - first, "buf")?;
        for (o, b) in out.iter_mut().zip(&log[first..]) {
            *o = dlsm_broken_bond {
                i: b.i as usize,
                j: b.j as usize,
                time: b.time,
                midpoint: b.midpoint,
            };
        }
        Ok(())
    })
}

/// Per-bond broken flags (`int32_t`) into `buf[capacity]`: 1 for a bond broken by the law or
/// cut by a pre-crack, 0 otherwise. Bond b is the b-th pair of `dlsm_lattice_bonds`.
/// Two-call pattern: `*needed` (required) receives `dlsm_lattice_num_bonds`; a smaller
/// `capacity` returns DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing to
/// `buf`, which may be NULL only when `capacity` is 0. Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_broken_mask(
    lat: *const dlsm_lattice,
    buf: *mut i32,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({ mask_out(model(lat)?.broken_mask(), buf, capacity, needed) })
}

/// Per-bond breakable flags (`int32_t`) into `buf[capacity]`: 1 for a bond that follows the
/// law when fracture is on, 0 for one that stays elastic. A flag stays 1 after its bond broke
/// or was cut. Two-call pattern as for `dlsm_lattice_broken_mask` (`dlsm_lattice_num_bonds`
/// flags needed). Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_breakable_mask(
    lat: *const dlsm_lattice,
    buf: *mut i32,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({ mask_out(model(lat)?.breakable_mask(), buf, capacity, needed) })
}

/// Per-particle damage (dimensionless, in [0, 1]) into `buf[capacity]`. The damage of a
/// particle is the fraction of its bonds broken by the law or cut (0 for a particle without
/// bonds). Two-call pattern: `*needed` (required) receives `dlsm_lattice_num_particles`; a
/// smaller `capacity` returns DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing
/// to `buf`, which may be NULL only when `capacity` is 0. Cost: one pass over the bonds.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_damage(
    lat: *const dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = two_call(buf, capacity, needed, m.num_particles(), "buf")?;
        out.copy_from_slice(&m.damage());
        Ok(())
    })
}

/// The energy account (J) at the last completed integer time level, t - dt (t itself before
/// the first step). Each output may be NULL (not wanted).
///
/// `kinetic`: 1/2 sum m v(t-3dt/2) . v(t-dt/2). `elastic`: energy the springs store (damaged
/// bonds at their secant). `dissipated`: energy the cohesive law dissipated, the work done on
/// the law-following bonds beyond what they store. `external_work`: work done by prescribed
/// DOFs and external forces since creation. `damping_work`: energy removed by damping.
/// Audit: kinetic + elastic + dissipated + damping_work - external_work stays constant up to
/// the step error. `dlsm_lattice_static_solve` sets displacements without adding their work to
/// `external_work`, and prescribed-velocity DOFs start with kinetic energy, so audit a dynamic
/// stage against the energies at its own start (as `fracture_demo.c` does). An energy that is
/// NaN or Inf returns DLSM_STATUS_NUMERICAL ("the state is not finite") and writes no output.
/// Cost: a strain fit of every particle at t - dt and a pass over the bonds, each bond's stored
/// energy (about two steps of a box lattice with few law bonds, half a step where every bond
/// is breakable; docs/c-api.md, "Outputs", has the times).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_energy_audit(
    lat: *mut dlsm_lattice,
    kinetic: *mut f64,
    elastic: *mut f64,
    dissipated: *mut f64,
    external_work: *mut f64,
    damping_work: *mut f64,
) -> dlsm_status {
    export!({
        let e = model_mut(lat)?.energies();
        e.check_finite()?;
        put(kinetic, e.kinetic);
        put(elastic, e.elastic);
        put(dissipated, e.dissipated);
        put(external_work, e.external_work);
        put(damping_work, e.damping);
        Ok(())
    })
}

/// Energy the law bonds created since the lattice was built (J, >= 0) into `*created`
/// (required): for each bond and step, the negative part of its dissipation increment (work
/// done on it over the step less the change of what it stores), summed. The energy audit
/// cannot show it (a law bond's dissipation is defined as its work less what it stores). An
/// energy-honest law gives 0; the time integration adds a little with a rate-dependent law
/// (the step in which a bond on the rate-boosted envelope starts to unload). With k_s < 0 it
/// counts the negative shear energy a damaged bond's shear spring releases as it fades
/// (`DLSM_DAMAGED_SHEAR_SAME`) or is dropped (`DLSM_DAMAGED_SHEAR_OFF`), at the moment it is
/// released, even when the bond pays it back later from its fracture work. A failed
/// `dlsm_lattice_step` call puts it back with the rest of the state.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_energy_created(
    lat: *const dlsm_lattice,
    created: *mut f64,
) -> dlsm_status {
    export!({ query(lat, created, "created", Model::energy_created) })
}

/// What the energy payback (`dlsm_lattice_set_energy_payback`) has removed so far into
/// `*paid` (J, >= 0; part of the audit's `damping_work`), what the particles still owe, net,
/// into `*owed` (J; negative where bonds paid back more than was still owed), and the same
/// without those credits into `*unpaid` (J, >= 0). Each output may be NULL (not wanted). All
/// are 0 while payback was never on.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_energy_payback(
    lat: *const dlsm_lattice,
    paid: *mut f64,
    owed: *mut f64,
    unpaid: *mut f64,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        put(paid, m.energy_paid_back());
        put(owed, m.energy_debt());
        put(unpaid, m.energy_unpaid());
        Ok(())
    })
}
