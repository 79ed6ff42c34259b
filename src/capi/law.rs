//! C API of the standalone cohesive bond law (`crate::law`): build a law, query its derived
//! values, evaluate one bond or an array of bonds. A thin layer: no physics here.

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::{deref, deref_mut, dlsm_status, give, put, release, slice, CEnum, FfiError};
use crate::error::{check_finite, check_normal_positive, Error};
use crate::law::{
    check_state, dlsm_bond_state, CohesiveLaw, Eval, LawKind, LawParams, MaterialLawInputs, Phase,
    RateParams, TangentKind,
};

/// An opaque cohesive bond law (Eqs. 11-16 of Kazerani, Zhao & Zhao).
/// Immutable after creation: safe to share between threads and to use from several at once.
/// Create with `dlsm_law_new` or `dlsm_law_new_from_material`, release with `dlsm_law_free`.
pub struct dlsm_law {
    pub(crate) inner: CohesiveLaw,
}

/// Which version of the law. Functions take the kind as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_law_kind {
    /// Linear spring k_n u, never breaks.
    DLSM_LAW_ELASTIC = 0,
    /// Rate-independent law (Eq. 11).
    DLSM_LAW_RI = 1,
    /// Rate-dependent ultimate deformation only (Eq. 15 for u*, k_red fixed).
    DLSM_LAW_RDP = 2,
    /// Fully rate-dependent law (Eq. 16 with both parts of Eq. 15).
    DLSM_LAW_RDF = 3,
}

c_enum!(dlsm_law_kind <=> LawKind {
    DLSM_LAW_ELASTIC <=> Elastic,
    DLSM_LAW_RI <=> Ri,
    DLSM_LAW_RDP <=> RdP,
    DLSM_LAW_RDF <=> RdF,
});

/// Parameters of Eq. 15.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct dlsm_rate_params {
    /// Reference rate of the ultimate deformation (m/s).
    pub udot_ref_u: f64,
    /// Reference rate of the softening stiffness (m/s); read by RDF only.
    pub udot_ref_k: f64,
    /// Exponent of the ultimate deformation (dimensionless).
    pub eta: f64,
    /// Exponent of the softening stiffness (dimensionless); read by RDF only.
    pub xi: f64,
    /// Time constant of the rate filter (s); 0 = the instantaneous backward difference (the
    /// paper's reading). C initialisers that leave it out get 0. The filter's formula:
    /// `dlsm_law_eval_point`.
    pub window: f64,
}

/// The `kind` argument (a `dlsm_law_kind`) and the rate parameters it needs.
pub(crate) unsafe fn kind_and_rate(
    kind: i32,
    rate: *const dlsm_rate_params,
) -> Result<(LawKind, RateParams), FfiError> {
    let kind = dlsm_law_kind::from_c("kind", kind)?.into();
    Ok((kind, rate_of(kind, rate)?))
}

/// The `delta1` argument of the constructors from material properties: finite; a value `<= 0`
/// asks for delta1 to be derived (None).
pub(crate) fn delta1_of(delta1: f64) -> Result<Option<f64>, FfiError> {
    check_finite("delta1", delta1)?;
    Ok((delta1 > 0.0).then_some(delta1))
}

/// The rate parameters, required for RDP/RDF; for ELASTIC/RI a NULL pointer gives zeros (unused).
unsafe fn rate_of(kind: LawKind, rate: *const dlsm_rate_params) -> Result<RateParams, FfiError> {
    if rate.is_null() {
        return match kind {
            LawKind::RdP | LawKind::RdF => Err(FfiError::Null("rate")),
            LawKind::Elastic | LawKind::Ri => Ok(RateParams {
                udot_ref_u: 0.0,
                udot_ref_k: 0.0,
                eta: 0.0,
                xi: 0.0,
                window: 0.0,
            }),
        };
    }
    let r = *rate;
    Ok(RateParams {
        udot_ref_u: r.udot_ref_u,
        udot_ref_k: r.udot_ref_k,
        eta: r.eta,
        xi: r.xi,
        window: r.window,
    })
}

/// Create a law from its own parameters.
///
/// `kind`: a `dlsm_law_kind` value. `kn`: normal stiffness (N/m, > 0). `u_ult`: static ultimate
/// deformation u* (m, > 0). `delta1`, `delta2`: phase limits as fractions of u*,
/// 0 < delta1 < delta2 < 1. `kred`: static initial softening stiffness (N/m, > 0).
/// ELASTIC reads only `kn`. `rate`: Eq. 15 parameters, required (non-NULL) for RDP (udot_ref_u,
/// eta > 0) and RDF (all four > 0); may be NULL for ELASTIC and RI, which ignore it. The
/// exponents read (eta; xi for RDF) must lie in (0, 100]. The law evaluates rates up to its
/// highest rate, where Eq. 15 raises u* or k_red 1e12 times (udot_ref_u 1e12^(1/eta), for RDF
/// also udot_ref_k 1e12^(1/xi)); parameters whose forces or work to break overflow there are
/// refused.
/// On success `*out` receives a new law (free with `dlsm_law_free`); on failure `*out` is untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_new(
    kind: i32,
    kn: f64,
    u_ult: f64,
    delta1: f64,
    delta2: f64,
    kred: f64,
    rate: *const dlsm_rate_params,
    out: *mut *mut dlsm_law,
) -> dlsm_status {
    export!({
        let out = deref_mut(out, "out")?;
        let (kind, rate) = kind_and_rate(kind, rate)?;
        let inner = CohesiveLaw::new(LawParams {
            kind,
            kn,
            u_ult,
            delta1,
            delta2,
            kred,
            rate,
        })?;
        give(out, dlsm_law { inner });
        Ok(())
    })
}

/// Create a law from material properties by Eqs. 12-14 (u* and k_red; delta1 too unless given).
///
/// `kn`: normal stiffness (N/m). `e`: Young's modulus (Pa). `sigma_max`: tensile strength (Pa).
/// `gf`: fracture energy (N/m). `l_star`: mean bond length (m). `delta1`: end of the linear
/// phase as a fraction of u*; a value `<= 0` means "derive it" from
/// delta1 u* = (sigma_max / E) l*; NaN/Inf is refused. `delta2`: start of softening as a
/// fraction of u*, in (0, 1). `rate`: as for `dlsm_law_new`. The equations and how they are
/// solved: `docs/formulation.md`. Inputs with no solution (delta1 >= delta2) are refused with
/// a message. On success `*out` receives a new law; on failure `*out` is untouched. Cost: the
/// solve of Eqs. 12-14 (a few hundred evaluations of the envelope).
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_new_from_material(
    kind: i32,
    kn: f64,
    e: f64,
    sigma_max: f64,
    gf: f64,
    l_star: f64,
    delta1: f64,
    delta2: f64,
    rate: *const dlsm_rate_params,
    out: *mut *mut dlsm_law,
) -> dlsm_status {
    export!({
        let out = deref_mut(out, "out")?;
        let (kind, rate) = kind_and_rate(kind, rate)?;
        let m = MaterialLawInputs {
            e,
            sigma_max,
            gf,
            l_star,
            delta2,
            delta1: delta1_of(delta1)?,
        };
        let inner = CohesiveLaw::from_material(kind, kn, &m, rate)?;
        give(out, dlsm_law { inner });
        Ok(())
    })
}

/// Release a law. NULL is accepted and ignored. Never changes the thread's last error message,
/// so it is safe in cleanup code before reading it.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_free(law: *mut dlsm_law) {
    release(law);
}

/// The law's kind (`kind` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_get_kind(
    law: *const dlsm_law,
    kind: *mut dlsm_law_kind,
) -> dlsm_status {
    export!({
        let law = deref(law, "law")?;
        let kind = deref_mut(kind, "kind")?;
        *kind = law.inner.kind().into();
        Ok(())
    })
}

/// The law's static parameters. Each output may be NULL (not wanted).
///
/// `u_ult`: u* (m; infinity for ELASTIC). `delta1`, `delta2`: fractions of u*. `kred`: static
/// k_red (N/m). `kn`: N/m. `alpha_eq13`: the Eq. 13 coefficient (dimensionless; G_f of Eq. 12 is
/// alpha E u*^2 / (2 l*)). `peak_force_static`: the highest force of the rate-independent
/// envelope, max(k_n delta1 u*, k_red delta2 u*) (N; infinity for ELASTIC).
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_params(
    law: *const dlsm_law,
    u_ult: *mut f64,
    delta1: *mut f64,
    delta2: *mut f64,
    kred: *mut f64,
    kn: *mut f64,
    alpha_eq13: *mut f64,
    peak_force_static: *mut f64,
) -> dlsm_status {
    export!({
        let law = &deref(law, "law")?.inner;
        let p = law.params();
        put(u_ult, p.u_ult);
        put(delta1, p.delta1);
        put(delta2, p.delta2);
        put(kred, p.kred);
        put(kn, p.kn);
        put(alpha_eq13, law.alpha_eq13());
        put(peak_force_static, law.peak_force(0.0));
        Ok(())
    })
}

/// Eq. 15 values at a deformation rate `rate` (m/s, finite, at most the law's highest rate,
/// see `dlsm_law_new`; negative counts as 0; a higher rate is refused, it would overflow).
/// Each output may be NULL. `u_ult_hat`: u*-hat (m). `kred_hat`: k_red-hat (N/m).
/// `peak_force`: the highest envelope force at that rate (N).
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_rate_values(
    law: *const dlsm_law,
    rate: f64,
    u_ult_hat: *mut f64,
    kred_hat: *mut f64,
    peak_force: *mut f64,
) -> dlsm_status {
    export!({
        let law = &deref(law, "law")?.inner;
        law.check_rate("rate", rate)?;
        put(u_ult_hat, law.u_ult_hat(rate));
        put(kred_hat, law.kred_hat(rate));
        put(peak_force, law.peak_force(rate));
        Ok(())
    })
}

/// Work (J) to break a virgin bond pulled at the constant rate `rate` (m/s, finite, at most the
/// law's highest rate; negative counts as 0): the integral of Eq. 16 from 0 to u*-hat. `work_J` required.
#[no_mangle]
#[allow(non_snake_case)]
pub unsafe extern "C" fn dlsm_law_work_to_break(
    law: *const dlsm_law,
    rate: f64,
    work_J: *mut f64,
) -> dlsm_status {
    export!({
        let law = &deref(law, "law")?.inner;
        let work = deref_mut(work_J, "work_J")?;
        law.check_rate("rate", rate)?;
        *work = law.work_to_break(rate);
        Ok(())
    })
}

/// Shared body of the one-bond evaluations: copy `old` first (it may alias `new_state`),
/// check everything, evaluate, then write the outputs.
#[allow(clippy::too_many_arguments)]
unsafe fn eval_one(
    law: *const dlsm_law,
    old: *const dlsm_bond_state,
    u: f64,
    force: *mut f64,
    secant: *mut f64,
    tangent: *mut f64,
    new_state: *mut dlsm_bond_state,
    broke_now: *mut i32,
    check_step: impl FnOnce(&CohesiveLaw, &dlsm_bond_state) -> Result<(), FfiError>,
    run: impl FnOnce(&CohesiveLaw, &dlsm_bond_state) -> Eval,
) -> Result<(), FfiError> {
    let law = &deref(law, "law")?.inner;
    let old: dlsm_bond_state = *deref(old, "old")?;
    if force.is_null() {
        return Err(FfiError::Null("force"));
    }
    if new_state.is_null() {
        return Err(FfiError::Null("new_state"));
    }
    check_finite("u", u)?;
    check_state(&old, "old")?;
    check_step(law, &old)?;
    let e = run(law, &old);
    if !e.tangent.is_finite() && !tangent.is_null() {
        return Err(Error::invalid(format!(
            "the consistent tangent at u = {u:e} m overflows ({}): the step is too small for \
             the rate's derivative (1 / dt)",
            e.tangent
        ))
        .into());
    }
    *new_state = e.state;
    *force = e.force;
    put(secant, e.secant);
    put(tangent, e.tangent);
    put(broke_now, e.broke_now as i32);
    Ok(())
}

/// Evaluate one bond at the law variable `u` (m, finite, > 0 opening) after a step `dt`
/// (s, finite, > 0, not subnormal) from the record `old`; the rate is
/// max(0, (u - old->u_prev) / dt) (filtered over the rate window). Refused with
/// DLSM_STATUS_INVALID_ARGUMENT, nothing written, when k_n u overflows or the rate exceeds the
/// law's highest rate (see `dlsm_law_new`): the force or the rate would be infinite; and, when
/// `tangent` is not NULL, when the consistent tangent overflows.
///
/// Outputs: `force` (N, > 0 tension; required), `secant` (the damaged secant force / u, N/m),
/// `tangent` (the consistent tangent dF/du at the same `old` and `dt`, N/m: the rate's
/// dependence on u through u_prev, dt and the rate window included, as `dlsm_law_eval_point`
/// with DLSM_TANGENT_CONSISTENT; 0 when broken), `new_state` (required), `broke_now` (1 if the
/// bond broke in this call, else 0). `secant`, `tangent` and `broke_now` may be NULL. `old` and
/// `new_state` MAY be the same pointer (update in place). Outputs are written only on success.
/// The unloading, compression and rate rules: `dlsm_law_eval_point`.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_eval(
    law: *const dlsm_law,
    old: *const dlsm_bond_state,
    u: f64,
    dt: f64,
    force: *mut f64,
    secant: *mut f64,
    tangent: *mut f64,
    new_state: *mut dlsm_bond_state,
    broke_now: *mut i32,
) -> dlsm_status {
    export!({
        eval_one(
            law,
            old,
            u,
            force,
            secant,
            tangent,
            new_state,
            broke_now,
            |l, s| Ok(l.check_eval(s, u, dt)?),
            |l, s| l.eval(s, u, dt),
        )
    })
}

/// As `dlsm_law_eval`, with the deformation rate `rate` (m/s, finite, at most the law's highest
/// rate; negative counts as 0) given instead of taken from `old->u_prev` and a step; `tangent`
/// is dF/du at that fixed rate.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_eval_rate(
    law: *const dlsm_law,
    old: *const dlsm_bond_state,
    u: f64,
    rate: f64,
    force: *mut f64,
    secant: *mut f64,
    tangent: *mut f64,
    new_state: *mut dlsm_bond_state,
    broke_now: *mut i32,
) -> dlsm_status {
    export!({
        eval_one(
            law,
            old,
            u,
            force,
            secant,
            tangent,
            new_state,
            broke_now,
            |l, _| Ok(l.check_eval_rate(u, rate)?),
            |l, s| l.eval_with_rate(s, u, rate),
        )
    })
}

/// Byte range of an array, for the overlap check.
fn span<T>(p: *const T, n: usize) -> (usize, usize) {
    let a = p as usize;
    (a, a + n * std::mem::size_of::<T>())
}

/// Evaluate `n` bonds as `dlsm_law_eval` would one at a time (bit for bit the same results),
/// all with the same step `dt` (s, finite, > 0, not subnormal), each bond refused as
/// `dlsm_law_eval` refuses it (the message names the bond).
///
/// Inputs: `old[n]`, `u[n]` (m, all finite). Outputs: `new_state[n]`, `force[n]` (N),
/// `tangent[n]` (the consistent tangent of `dlsm_law_eval`, N/m; may be NULL), `broke[n]` (1
/// where the bond broke in this call, else 0; may be NULL). In place: `new_state` may be the
/// same array as `old` (each record is read before it is written). Any other overlap (a
/// `new_state` that starts inside `old` elsewhere than at its start, or outputs overlapping
/// each other or the inputs) is refused with DLSM_STATUS_INVALID_ARGUMENT. Every input is
/// checked before anything is written: on failure no output is touched. Cost: two passes over
/// the bonds (check, then evaluate), no allocation. With `n == 0` the array pointers may be
/// NULL.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_eval_batch(
    law: *const dlsm_law,
    n: usize,
    old: *const dlsm_bond_state,
    u: *const f64,
    dt: f64,
    new_state: *mut dlsm_bond_state,
    force: *mut f64,
    tangent: *mut f64,
    broke: *mut i32,
) -> dlsm_status {
    export!({
        let law = &deref(law, "law")?.inner;
        if n > isize::MAX as usize / std::mem::size_of::<dlsm_bond_state>() {
            return Err(Error::invalid(format!("n = {n} is too large")).into());
        }
        if n == 0 {
            check_normal_positive("dt", dt)?;
            return Ok(());
        }
        for (p, name) in [(old.is_null(), "old"), (u.is_null(), "u")] {
            if p {
                return Err(FfiError::Null(name));
            }
        }
        if new_state.is_null() {
            return Err(FfiError::Null("new_state"));
        }
        if force.is_null() {
            return Err(FfiError::Null("force"));
        }
        let in_place = std::ptr::eq(old, new_state);
        let table: [(&str, bool, (usize, usize)); 6] = [
            ("old", !in_place, span(old, n)),
            ("u", true, span(u, n)),
            (
                "new_state",
                true,
                span(new_state as *const dlsm_bond_state, n),
            ),
            ("force", true, span(force as *const f64, n)),
            (
                "tangent",
                !tangent.is_null(),
                span(tangent as *const f64, n),
            ),
            ("broke", !broke.is_null(), span(broke as *const i32, n)),
        ];
        // Every output against every input and every other output (`old` against `new_state`
        // only when they are not the very same array).
        for i in 2..table.len() {
            for j in 0..i {
                let (ni, ui, (a0, a1)) = table[i];
                let (nj, uj, (b0, b1)) = table[j];
                if ui && uj && a0 < b1 && b0 < a1 {
                    return Err(Error::invalid(format!(
                        "buffers `{ni}` and `{nj}` overlap; outputs must be distinct from each \
                         other and from the inputs (`new_state` may only be `old` itself)"
                    ))
                    .into());
                }
            }
        }
        check_normal_positive("dt", dt)?;
        // The records are read element by element (never as a slice), since `new_state` may
        // be `old`: each is read before its slot is written.
        for i in 0..n {
            let s = old.add(i).read();
            let ui = u.add(i).read();
            if !ui.is_finite() {
                return Err(Error::invalid(format!("u[{i}] must be finite, got {ui}")).into());
            }
            check_state(&s, "old")
                .and_then(|()| law.check_eval(&s, ui, dt))
                .map_err(|e| Error::invalid(format!("bond {i}: {}", e.message)))?;
        }
        for i in 0..n {
            let e = law.eval(&old.add(i).read(), u.add(i).read(), dt);
            new_state.add(i).write(e.state);
            force.add(i).write(e.force);
            if !tangent.is_null() {
                tangent.add(i).write(e.tangent);
            }
            if !broke.is_null() {
                broke.add(i).write(e.broke_now as i32);
            }
        }
        Ok(())
    })
}

/// Reset a bond record to a virgin bond at rest (all fields zero). `state` required.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_state_init(state: *mut dlsm_bond_state) -> dlsm_status {
    export!({
        let state = deref_mut(state, "state")?;
        *state = dlsm_bond_state::default();
        Ok(())
    })
}

// ---- the law at an integration point ---------------------------------------------------------

/// Which stiffness `dlsm_law_eval_point` and `dlsm_law_eval_traction` return as the tangent.
/// Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_tangent {
    /// k_n whatever the state (modified Newton: never zero or negative, linear convergence).
    DLSM_TANGENT_ELASTIC = 0,
    /// The damaged secant force / u (>= 0; never the negative slope of softening).
    DLSM_TANGENT_SECANT = 1,
    /// The consistent tangent dF/du at the same history and dt, the rate's dependence on u
    /// through u_prev, dt and the rate window included (quadratic Newton convergence).
    DLSM_TANGENT_CONSISTENT = 2,
}

c_enum!(dlsm_tangent => TangentKind {
    DLSM_TANGENT_ELASTIC => Elastic,
    DLSM_TANGENT_SECANT => Secant,
    DLSM_TANGENT_CONSISTENT => Consistent,
});

/// Where on the law an integration-point evaluation ended (`dlsm_law_point_result.phase`).
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_law_phase {
    /// u < 0: contact k_n u, no damage.
    DLSM_LAW_PHASE_COMPRESSION = 0,
    /// Phase I (u <= delta1 u*), an undamaged bond below its maximum, or the ELASTIC law.
    DLSM_LAW_PHASE_LINEAR = 1,
    /// Phase II of Eq. 16 on the loading envelope (delta1 u* < u <= delta2 u*).
    DLSM_LAW_PHASE_HARDENING = 2,
    /// Phase III of Eq. 16 on the loading envelope (delta2 u* < u < u*-hat).
    DLSM_LAW_PHASE_SOFTENING = 3,
    /// Below the history maximum of a damaged bond: on the secant to the origin.
    DLSM_LAW_PHASE_UNLOADING = 4,
    /// Broken (in this call or before), u >= 0: no force.
    DLSM_LAW_PHASE_BROKEN = 5,
}

c_enum!(dlsm_law_phase <=> Phase {
    DLSM_LAW_PHASE_COMPRESSION <=> Compression,
    DLSM_LAW_PHASE_LINEAR <=> Linear,
    DLSM_LAW_PHASE_HARDENING <=> Hardening,
    DLSM_LAW_PHASE_SOFTENING <=> Softening,
    DLSM_LAW_PHASE_UNLOADING <=> Unloading,
    DLSM_LAW_PHASE_BROKEN <=> Broken,
});

/// The bits of `dlsm_law_point_result.flags` (0: the step is fine).
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_law_point_flag {
    /// RDP/RDF, where the rate sets the force (softening, RDF hardening, the call that breaks
    /// the bond at u*-hat): |rate - old->rate| / max(old->rate, r_ref) > max_rate_jump, with
    /// r_ref = udot_ref_u (RDP) or min(udot_ref_u, udot_ref_k) (RDF).
    DLSM_LAW_POINT_RATE_JUMP = 1,
    /// More than one kink of the law at this history lies between old->u_prev and u: the
    /// origin (damaged or broken bonds), u_max (damaged), delta1 u* and delta2 u* (above
    /// u_max), u*-hat.
    DLSM_LAW_POINT_PHASES_CROSSED = 2,
}

/// Result of `dlsm_law_eval_point`. Versioned by its size: set `struct_size` to
/// `sizeof(dlsm_law_point_result)` before the call (versioned structs: `docs/c-api.md`); a
/// later version that grows it will keep accepting this size and fill only these fields.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct dlsm_law_point_result {
    /// Set by the caller to `sizeof(dlsm_law_point_result)` (bytes); left as it is.
    pub struct_size: usize,
    /// Force (N, > 0 tension).
    pub force: f64,
    /// The stiffness the call asked for (a `dlsm_tangent`), N/m.
    pub tangent: f64,
    /// The damaged secant force / u (N/m; at u = 0 the stiffness of the branch).
    pub secant: f64,
    /// The rate used (m/s, >= 0).
    pub rate: f64,
    /// Suggested ratio of the next (or the retried) step to dt: 1 when `flags` is 0, else in
    /// [0.1, 1): the smallest of max_rate_jump / rate_jump (RATE_JUMP) and
    /// 1 / phases_crossed (PHASES_CROSSED), at least 0.1.
    pub dt_ratio: f64,
    /// |rate - old->rate| / max(old->rate, r_ref) (dimensionless; 0 for ELASTIC and RI).
    pub rate_jump: f64,
    /// How many kinks of the law lie between old->u_prev and u.
    pub phases_crossed: usize,
    /// A `dlsm_law_phase`.
    pub phase: i32,
    /// Bit set of `dlsm_law_point_flag` values.
    pub flags: i32,
    /// 1 if the bond broke in this call, else 0.
    pub broke_now: i32,
}

/// Result of `dlsm_law_eval_traction`. Versioned by its size like `dlsm_law_point_result`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct dlsm_law_traction_result {
    /// Set by the caller to `sizeof(dlsm_law_traction_result)` (bytes); left as it is.
    pub struct_size: usize,
    /// Traction: normal, tangential 1, tangential 2 (the law's force unit per the opening's
    /// area unit: Pa when k_n is in Pa/m).
    pub traction: [f64; 3],
    /// The stiffness asked for, row-major: tangent[3 i + j] = dT_i / d delta_j for the
    /// consistent one (units of k_n).
    pub tangent: [f64; 9],
    /// The law variable: the effective opening lambda when dn >= 0, dn in compression (m).
    pub opening: f64,
    /// The scalar law's force f at `opening` (units of k_n times m).
    pub force: f64,
    /// The rate used (m/s, >= 0).
    pub rate: f64,
    /// As in `dlsm_law_point_result`.
    pub dt_ratio: f64,
    /// As in `dlsm_law_point_result`.
    pub rate_jump: f64,
    /// As in `dlsm_law_point_result`.
    pub phases_crossed: usize,
    /// A `dlsm_law_phase` of the scalar law at `opening`.
    pub phase: i32,
    /// Bit set of `dlsm_law_point_flag` values.
    pub flags: i32,
    /// 1 if the bond broke in this call, else 0.
    pub broke_now: i32,
}

/// Read the caller's `struct_size` (the leading field) and refuse one this library does not
/// write.
unsafe fn struct_size_of<T>(p: *mut T, name: &str, what: &str) -> Result<(), FfiError> {
    if p.is_null() {
        return Err(FfiError::Null("result"));
    }
    let size = std::ptr::read(p as *const usize);
    let ours = std::mem::size_of::<T>();
    if size != ours {
        return Err(Error::invalid(format!(
            "{name}->struct_size = {size} bytes, but this library's {what} has {ours}: set it to \
             sizeof({what}) (is the header from another version?)"
        ))
        .into());
    }
    Ok(())
}

/// Evaluate one integration point: the law at `u` (m, finite) after the step `dt` (s) from
/// the record `old`, the force and new history bit for bit those of `dlsm_law_eval`, with the
/// stiffness `tangent` asks for (a `dlsm_tangent`) and a warning when the step cannot be
/// integrated reliably. For an implicit host: iterate on u from the same `old` (the converged
/// record of the previous step) and the same dt, and keep `new_state` once converged.
///
/// The law at a point (also in `docs/c-api.md`, "The law at an integration point"):
/// - rate: inst = max(0, (u - old->u_prev) / dt); without a window (window = 0) rate = inst,
///   with one rate = old->rate + min(dt / window, 1) (inst - old->rate), an exponential
///   average over `window` seconds. The consistent tangent differentiates through it:
///   d rate / d u = min(dt / window, 1) / dt (1 / dt without a window) while
///   u > old->u_prev, else 0.
/// - loading (u >= u_max): the Eq. 16 envelope at that rate; break for good at u >= u*-hat.
/// - unloading (0 <= u < u_max): the secant to the origin through the rate-independent
///   envelope at u_max, f = (f_max / u_max) u; damage never heals; a bond whose u_max passed
///   the static u* breaks when it unloads.
/// - compression (u < 0): contact k_n u, intact or broken, no damage (the history is kept).
/// - broken, u >= 0: no force, tangent 0.
///
/// `max_rate_jump` (> 0, dimensionless; INFINITY turns the warning off) is the host's limit
/// for DLSM_LAW_POINT_RATE_JUMP. `result` (required) must have `struct_size` =
/// `sizeof(dlsm_law_point_result)`. `new_state` required; it MAY be `old` (in place).
/// Refused with DLSM_STATUS_INVALID_ARGUMENT, nothing written: `dt` not finite, <= 0 or
/// subnormal; `u` not finite or k_n u overflowing; a rate above the law's highest rate (see
/// `dlsm_law_new`); a consistent tangent that overflows; a record the law cannot produce;
/// `max_rate_jump` NaN or <= 0; an unknown `tangent`. Cost: one `dlsm_law_eval`.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_eval_point(
    law: *const dlsm_law,
    old: *const dlsm_bond_state,
    u: f64,
    dt: f64,
    tangent: i32,
    max_rate_jump: f64,
    new_state: *mut dlsm_bond_state,
    result: *mut dlsm_law_point_result,
) -> dlsm_status {
    export!({
        let law = &deref(law, "law")?.inner;
        let old: dlsm_bond_state = *deref(old, "old")?;
        if new_state.is_null() {
            return Err(FfiError::Null("new_state"));
        }
        struct_size_of(result, "result", "dlsm_law_point_result")?;
        let kind = dlsm_tangent::from_c("tangent", tangent)?.into();
        check_finite("u", u)?;
        let p = law.eval_point(&old, u, dt, kind, max_rate_jump)?;
        *new_state = p.eval.state;
        *result = dlsm_law_point_result {
            struct_size: std::mem::size_of::<dlsm_law_point_result>(),
            force: p.eval.force,
            tangent: p.tangent,
            secant: p.eval.secant,
            rate: p.eval.rate,
            dt_ratio: p.dt_ratio,
            rate_jump: p.rate_jump,
            phases_crossed: p.phases_crossed,
            phase: dlsm_law_phase::from(p.phase) as i32,
            flags: p.flags.0 as i32,
            broke_now: p.eval.broke_now as i32,
        };
        Ok(())
    })
}

/// Evaluate the law as a traction-separation law of a cohesive element: `opening` (3 doubles,
/// m, finite) = (dn, dt1, dt2), the normal and two tangential openings, after the step `dt`
/// (s) from the record `old`.
///
/// - dn >= 0 (opening; dn = 0 is pure mode II): the law variable is the effective opening
///   lambda = sqrt(dn^2 + dt1^2 + dt2^2), the lattice's DLSM_LAW_VARIABLE_NORM reading, and
///   the traction is central, T = (f(lambda) / lambda) (dn, dt1, dt2), f the scalar law of
///   `dlsm_law_eval_point` (its rate, unloading and breaking rules). The shear penalty is k_n,
///   so the work to separate is the same in every mode: G_f for a law built with k_n = E / l*
///   (Pa/m) by `dlsm_law_new_from_material`.
/// - dn < 0 (compression): penalty T_n = k_n dn, no damage from compression; the tangential
///   traction is d k_n dt with d = (f_max / u_max) / k_n of the history (1 undamaged, 0
///   broken): shear while pressed neither damages nor heals; the scalar law is evaluated at
///   u = dn (its contact branch), so `old->u_prev` becomes dn. The tangential traction jumps
///   when dn crosses 0 while sheared (as in the lattice).
///
/// `result->tangent` (row-major 3x3): ELASTIC k_n I; SECANT (f / lambda) I (compression:
/// diag(k_n, d k_n, d k_n)); CONSISTENT (f / lambda) I + (f' - f / lambda) n n^T, n = opening /
/// lambda, f' the scalar consistent tangent (compression: as SECANT, exact there); at
/// lambda = 0 the scalar stiffness of that kind times I. Arguments and refusals as for
/// `dlsm_law_eval_point` (`result->struct_size` = `sizeof(dlsm_law_traction_result)`), and an
/// opening whose k_n opening[i] or effective opening overflows is refused. Cost: one `dlsm_law_eval` and a 3x3 product.
#[no_mangle]
pub unsafe extern "C" fn dlsm_law_eval_traction(
    law: *const dlsm_law,
    old: *const dlsm_bond_state,
    opening: *const f64,
    dt: f64,
    tangent: i32,
    max_rate_jump: f64,
    new_state: *mut dlsm_bond_state,
    result: *mut dlsm_law_traction_result,
) -> dlsm_status {
    export!({
        let law = &deref(law, "law")?.inner;
        let old: dlsm_bond_state = *deref(old, "old")?;
        let d = slice(opening, 3, "opening")?;
        let delta = [d[0], d[1], d[2]];
        if new_state.is_null() {
            return Err(FfiError::Null("new_state"));
        }
        struct_size_of(result, "result", "dlsm_law_traction_result")?;
        let kind = dlsm_tangent::from_c("tangent", tangent)?.into();
        let t = law.eval_traction(&old, delta, dt, kind, max_rate_jump)?;
        let mut k = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                k[3 * i + j] = t.tangent[i][j];
            }
        }
        let p = &t.point;
        *new_state = p.eval.state;
        *result = dlsm_law_traction_result {
            struct_size: std::mem::size_of::<dlsm_law_traction_result>(),
            traction: t.traction,
            tangent: k,
            opening: t.opening,
            force: p.eval.force,
            rate: p.eval.rate,
            dt_ratio: p.dt_ratio,
            rate_jump: p.rate_jump,
            phases_crossed: p.phases_crossed,
            phase: dlsm_law_phase::from(p.phase) as i32,
            flags: p.flags.0 as i32,
            broke_now: p.eval.broke_now as i32,
        };
        Ok(())
    })
}
