//! C API of the standalone cohesive bond law (`crate::law`): build a law, query its derived
//! values, evaluate one bond or an array of bonds. A thin layer: no physics here.

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::{deref, deref_mut, dlsm_status, give, put, release, CEnum, FfiError};
use crate::error::{check_finite, check_normal_positive, Error};
use crate::law::{
    check_state, dlsm_bond_state, CohesiveLaw, Eval, LawKind, LawParams, MaterialLawInputs,
    RateParams,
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
    /// paper's reading). C initialisers that leave it out get 0.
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
/// law's highest rate (see `dlsm_law_new`): the force or the rate would be infinite.
///
/// Outputs: `force` (N, > 0 tension; required), `secant` (N/m), `tangent` (N/m),
/// `new_state` (required), `broke_now` (1 if the bond broke in this call, else 0). `secant`, `tangent`
/// and `broke_now` may be NULL. `old` and `new_state` MAY be the same pointer (update in place).
/// Outputs are written only on success.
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
/// rate; negative counts as 0) given instead of taken from `old->u_prev` and a step.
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
/// `tangent[n]` (N/m; may be NULL), `broke[n]` (1 where the bond broke in this call, else 0;
/// may be NULL). In place: `new_state` may be the same array as `old` (each record is read
/// before it is written). Any other overlap (a `new_state` that starts inside `old` elsewhere
/// than at its start, or outputs overlapping each other or the inputs) is refused with
/// DLSM_STATUS_INVALID_ARGUMENT. Every input is checked before anything is written: on failure
/// no output is touched. Cost: two passes over the bonds (check, then evaluate), no
/// allocation. With `n == 0` the array pointers may be NULL.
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
