//! C API of a lattice model (`crate::model::Model`): build a lattice, set the material, the
//! boundary conditions and the time step, run explicit steps or a static solve, read the state
//! back into caller buffers. A thin layer: every check that belongs to the physics is made by the
//! Rust API; this file converts pointers, validates C enums and buffer sizes, and maps errors.
//!
//! Conventions (`docs/c-api.md`): SI units, caller-owned buffers sized in elements, vectors
//! interleaved x0,y0,z0,x1,..., outputs written only on success (except the `*needed` of the
//! two-call outputs, which also receives the size when the buffer is too small).

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::{
    deref, deref_mut, dlsm_status, flag_of, give, put, release, slice, two_call, CEnum, FfiError,
};
use crate::boundary::Prescribed;
use crate::error::{check_finite, Error};
use crate::integrator::Damping;
use crate::lattice::Lattice;
use crate::material::{AlphaConvention, Material};
use crate::model::{FailureReason, Model};
use crate::springs::ShearModel;

/// An opaque lattice model: geometry, material, boundary conditions, state and time step.
///
/// Threads: a lattice may move between threads but must not be used from two threads at once
/// (not even for queries: guard it with a lock if several threads share it). Its internal
/// parallelism runs in the lattice's own thread pool (`dlsm_lattice_set_threads`); results are
/// bit-identical for any thread count.
/// Create with `dlsm_lattice_new_box` or `dlsm_lattice_new_from_points`, release with
/// `dlsm_lattice_free`.
pub struct dlsm_lattice {
    pub(crate) inner: Model,
}

// A lattice handle may move between threads: keep it so.
const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<dlsm_lattice>();
};

/// How alpha^3D = sum(l^2) / V of Eq. 3 (1/m) is taken when spring stiffnesses are derived
/// from E and nu. Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_alpha_convention {
    /// Over the model's own bonds with V = N d^3, surfaces included (the paper's convention).
    /// Stiffens a thin model a little relative to E, since surface particles lack bonds.
    DLSM_ALPHA_MODEL = 0,
    /// The bulk value of the 18-neighbour simple-cubic lattice, 15 / d: the interior reproduces
    /// E and nu exactly.
    DLSM_ALPHA_BULK = 1,
}

c_enum!(dlsm_alpha_convention <=> AlphaConvention {
    DLSM_ALPHA_MODEL <=> Model,
    DLSM_ALPHA_BULK <=> Bulk,
});

/// How a bond's shear displacement is obtained. Functions take it as an `int32_t` and refuse
/// other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_shear_model {
    /// DLSM multi-body shear spring, energy-consistent form (the default): symmetric stiffness,
    /// conserves energy, stable with the negative k_s of nu > 0.25, rotation invariant.
    DLSM_SHEAR_MULTIBODY = 0,
    /// The multi-body spring as printed in the paper (Eq. 8): non-symmetric stiffness, so
    /// undamped energy is not conserved. For comparison with the paper.
    DLSM_SHEAR_MULTIBODY_LITERAL = 1,
    /// Classic two-body shear spring: not rotation invariant, unstable for nu > 0.25 (k_s < 0).
    /// For comparison only.
    DLSM_SHEAR_TWOBODY = 2,
}

c_enum!(dlsm_shear_model <=> ShearModel {
    DLSM_SHEAR_MULTIBODY <=> MultiBody,
    DLSM_SHEAR_MULTIBODY_LITERAL <=> MultiBodyLiteral,
    DLSM_SHEAR_TWOBODY <=> TwoBody,
});

/// Prescription of one degree of freedom (`dlsm_lattice_prescribe`). Functions take it as an
/// `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_bc_kind {
    /// Free: the DOF moves under bond and external forces.
    DLSM_BC_FREE = 0,
    /// Held at a displacement (m); the particle is moved there at once, its velocity zeroed.
    DLSM_BC_VALUE = 1,
    /// Moves at a constant velocity (m/s) from its displacement at the time of the call.
    DLSM_BC_VELOCITY = 2,
}

// A prescription carries its value: `dlsm_lattice_prescribe` matches on the C enum.
c_enum!(dlsm_bc_kind {
    DLSM_BC_FREE,
    DLSM_BC_VALUE,
    DLSM_BC_VELOCITY
});

/// A coordinate axis. Functions take it as an `int32_t` and refuse other values.
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_axis {
    /// x, the first component of an interleaved vector.
    DLSM_AXIS_X = 0,
    /// y, the second component.
    DLSM_AXIS_Y = 1,
    /// z, the third component.
    DLSM_AXIS_Z = 2,
}

c_enum!(dlsm_axis {
    DLSM_AXIS_X,
    DLSM_AXIS_Y,
    DLSM_AXIS_Z
});

// ---- helpers --------------------------------------------------------------------------------

pub(crate) unsafe fn model<'a>(lat: *const dlsm_lattice) -> Result<&'a Model, FfiError> {
    Ok(&deref(lat, "lat")?.inner)
}

pub(crate) unsafe fn model_mut<'a>(lat: *mut dlsm_lattice) -> Result<&'a mut Model, FfiError> {
    Ok(&mut deref_mut(lat, "lat")?.inner)
}

/// A query into a required output: `*out` (the argument `name`) receives `get` of the model.
pub(crate) unsafe fn query<T>(
    lat: *const dlsm_lattice,
    out: *mut T,
    name: &'static str,
    get: impl FnOnce(&Model) -> T,
) -> Result<(), FfiError> {
    let v = get(model(lat)?);
    *deref_mut(out, name)? = v;
    Ok(())
}

/// `n * per` elements of type `T`, refused when the byte size of the array would overflow.
fn elements<T>(n: usize, per: usize, name: &str) -> Result<usize, FfiError> {
    n.checked_mul(per)
        .filter(|&m| m <= isize::MAX as usize / std::mem::size_of::<T>().max(1))
        .ok_or_else(|| Error::invalid(format!("{name} = {n} is too large")).into())
}

/// The `axis` argument (a `dlsm_axis`) as the index of a vector component.
pub(crate) fn axis_of(axis: i32) -> Result<usize, FfiError> {
    Ok(dlsm_axis::from_c("axis", axis)? as usize)
}

/// A caller array of `n` xyz triples as vectors.
unsafe fn vec3_in(p: *const f64, n: usize, name: &'static str) -> Result<Vec<[f64; 3]>, FfiError> {
    let len = elements::<f64>(n, 3, "n")?;
    let s = slice(p, len, name)?;
    Ok(s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Copy vectors into a caller buffer of `capacity` doubles, two-call pattern (3 doubles per
/// vector needed).
unsafe fn vec3_out(
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
    data: &[[f64; 3]],
) -> Result<(), FfiError> {
    let out = two_call(buf, capacity, needed, 3 * data.len(), "buf")?;
    for (o, v) in out.chunks_exact_mut(3).zip(data) {
        o.copy_from_slice(v);
    }
    Ok(())
}

/// Refuse the first particle index that is out of range, naming its position in the array.
fn check_indices(idx: &[usize], n: usize) -> Result<(), FfiError> {
    match idx.iter().enumerate().find(|(_, &p)| p >= n) {
        Some((k, &p)) => Err(Error::invalid(format!(
            "particles[{k}] = {p} is out of range (the lattice has {n} particles)"
        ))
        .into()),
        None => Ok(()),
    }
}

unsafe fn new_model(lattice: Lattice, out: &mut *mut dlsm_lattice) -> Result<(), FfiError> {
    let inner = Model::new(lattice, Material::pmma(), AlphaConvention::Model)?;
    give(out, dlsm_lattice { inner });
    Ok(())
}

// ---- creation -------------------------------------------------------------------------------

/// Create a simple-cubic box of `nx` x `ny` x `nz` particles (each >= 1) at spacing `spacing`
/// (m, finite, > 0), 18 neighbours per interior particle (3 axial bonds at d, 6 face diagonals
/// at sqrt(2) d, each counted from both ends).
///
/// Particle `ix + nx (iy + ny iz)` sits at (ix d, iy d, iz d) (m): x fastest, then y, then z.
/// The material defaults to PMMA (E = 3.09e9 Pa, nu = 0.35, rho = 1180 kg/m^3) with
/// `DLSM_ALPHA_MODEL`; change it with `dlsm_lattice_set_material`. The model starts at rest at
/// t = 0, every DOF free, no external force, no damping, multi-body shear, one thread, and a
/// time step of 0.5 x the critical one.
/// Refused with DLSM_STATUS_INVALID_ARGUMENT: a dimension 0, 2^31 particles or more, a
/// spacing whose box extent or squared bond length 2 d^2 is not a finite normal double (d from
/// about 1.5e-154 to 1.3e154 m), and a spacing at which the particle mass rho d^3, k_n, k_s or
/// the critical time step come out NaN, Inf, 0 or subnormal (the message names which: with
/// PMMA, d = 1e-120 gives a mass of 0, d = 1e102 an infinite one). A box whose lattice and state
/// need more memory than is available (MemAvailable + SwapFree) returns
/// DLSM_STATUS_OUT_OF_MEMORY with the bytes needed, before anything is allocated (about 1.6 kB a
/// particle).
/// On success `*out` receives a new lattice (free with `dlsm_lattice_free`); on failure `*out`
/// is untouched. The new lattice belongs to the caller and may be used from any one thread.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_new_box(
    nx: usize,
    ny: usize,
    nz: usize,
    spacing: f64,
    out: *mut *mut dlsm_lattice,
) -> dlsm_status {
    export!({
        let out = deref_mut(out, "out")?;
        new_model(Lattice::new_box(nx, ny, nz, spacing)?, out)
    })
}

/// Create a lattice from `n_points` (>= 1) host-given particle positions `xyz[3 n_points]`
/// (m, finite, interleaved x0,y0,z0,x1,...; no two coincident). A bond joins every pair closer
/// than `radius` (m); `radius <= 0` means the default 1.5 x `spacing` (the 18 simple-cubic
/// neighbours on a cubic arrangement); NaN/Inf is refused. `spacing` (m, > 0) is the particle
/// size d: each particle has mass rho d^3.
///
/// Particles keep the order of `xyz`. Material defaults as for `dlsm_lattice_new_box` (PMMA,
/// `DLSM_ALPHA_MODEL`, here alpha = sum(l^2) / (N d^3) over the bonds found).
/// Points so far apart that the cell grid of the bond search would exceed 64 cells a point
/// (the extent over the radius, per axis, multiplied) are refused with
/// DLSM_STATUS_INVALID_ARGUMENT before anything is allocated, as are a spacing or radius
/// whose square is not a normal double and the derived quantities `dlsm_lattice_new_box`
/// checks; DLSM_STATUS_OUT_OF_MEMORY when the lattice does not fit in memory.
/// On success `*out` receives a new lattice (free with `dlsm_lattice_free`); on failure `*out`
/// is untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_new_from_points(
    xyz: *const f64,
    n_points: usize,
    spacing: f64,
    radius: f64,
    out: *mut *mut dlsm_lattice,
) -> dlsm_status {
    export!({
        let out = deref_mut(out, "out")?;
        let points = vec3_in(xyz, n_points, "xyz")?;
        check_finite("radius", radius)?;
        let radius = if radius > 0.0 { Some(radius) } else { None };
        new_model(Lattice::from_points(&points, spacing, radius)?, out)
    })
}

/// Release a lattice. NULL is accepted and ignored. Never changes the thread's last error
/// message, so it is safe in cleanup code before reading it. The lattice must not be in use on
/// another thread.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_free(lat: *mut dlsm_lattice) {
    release(lat);
}

// ---- material, springs, time step -----------------------------------------------------------

/// Set the material: Young's modulus `e` (Pa, > 0), Poisson ratio `nu` (in (-1, 0.5)), density
/// `rho` (kg/m^3, > 0), and `alpha_convention` (a `dlsm_alpha_convention`). Recomputes k_n, k_s
/// (Eq. 2), the particle mass rho d^3 and the critical time step; if the current time step
/// exceeds the new critical one it is lowered to 0.5 x critical (read it with
/// `dlsm_lattice_get_dt`). Displacements, velocities and boundary conditions are kept.
/// Refused, the lattice unchanged, when the mass, k_n, k_s or the critical step derived come
/// out NaN, Inf, 0 or subnormal (rho = 5e-324 gives a mass of 0, E = 5e-324 a subnormal k_n).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_material(
    lat: *mut dlsm_lattice,
    e: f64,
    nu: f64,
    rho: f64,
    alpha_convention: i32,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let conv = dlsm_alpha_convention::from_c("alpha_convention", alpha_convention)?.into();
        let mat = Material {
            youngs_modulus: e,
            poisson_ratio: nu,
            density: rho,
        };
        m.set_material(mat, conv)?;
        Ok(())
    })
}

/// The material: `e` (Pa), `nu` (-), `rho` (kg/m^3), `alpha_convention`. Each output may be
/// NULL (not wanted).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_get_material(
    lat: *const dlsm_lattice,
    e: *mut f64,
    nu: *mut f64,
    rho: *mut f64,
    alpha_convention: *mut dlsm_alpha_convention,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let mat = m.material();
        put(e, mat.youngs_modulus);
        put(nu, mat.poisson_ratio);
        put(rho, mat.density);
        put(alpha_convention, m.alpha_convention().into());
        Ok(())
    })
}

/// The DLSM micro-parameters derived from the material (Eq. 2). Each output may be NULL.
/// `kn`: normal spring stiffness (N/m). `ks`: shear spring stiffness (N/m; negative for
/// nu > 0.25). `alpha`: alpha^3D of Eq. 3 (1/m). `mass`: particle mass rho d^3 (kg).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_micro_params(
    lat: *const dlsm_lattice,
    kn: *mut f64,
    ks: *mut f64,
    alpha: *mut f64,
    mass: *mut f64,
) -> dlsm_status {
    export!({
        let p = *model(lat)?.micro();
        put(kn, p.kn);
        put(ks, p.ks);
        put(alpha, p.alpha);
        put(mass, p.mass);
        Ok(())
    })
}

/// Override the spring stiffnesses Eq. 2 derived: `kn` (N/m, finite, > 0) and `ks` (N/m,
/// finite), for example springs from `dlsm_plate_matched_springs`. The critical time step
/// follows; a time step above the new critical one is lowered to 0.5 x critical. A law set for
/// the old k_n is refused by fracture steps until a law is set again. A later
/// `dlsm_lattice_set_material` derives them from Eq. 2 again. Refused, the lattice unchanged,
/// when the critical step they give is 0, subnormal or not finite (k_n = DBL_MAX).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_stiffness(
    lat: *mut dlsm_lattice,
    kn: f64,
    ks: f64,
) -> dlsm_status {
    export!({
        model_mut(lat)?.set_stiffness(kn, ks)?;
        Ok(())
    })
}

/// Choose the shear spring (`shear_model`: a `dlsm_shear_model`). The default is
/// `DLSM_SHEAR_MULTIBODY`. The critical time step does not change.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_shear_model(
    lat: *mut dlsm_lattice,
    shear_model: i32,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let s = dlsm_shear_model::from_c("shear_model", shear_model)?.into();
        m.set_shear_model(s);
        Ok(())
    })
}

/// The shear spring in use (`shear_model` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_get_shear_model(
    lat: *const dlsm_lattice,
    shear_model: *mut dlsm_shear_model,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = deref_mut(shear_model, "shear_model")?;
        *out = m.shear_model().into();
        Ok(())
    })
}

/// The critical time step of the explicit integration (s; `dt` required): 2 / omega_max from a
/// bound on the highest eigenfrequency, so every step up to it is stable.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_critical_dt(
    lat: *const dlsm_lattice,
    dt: *mut f64,
) -> dlsm_status {
    export!({ query(lat, dt, "dt", Model::critical_dt) })
}

/// Set the time step `dt` (s, finite, > 0, not subnormal, at most `dlsm_lattice_critical_dt`; a larger one is
/// refused with DLSM_STATUS_INVALID_ARGUMENT and a message giving the critical step).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_dt(lat: *mut dlsm_lattice, dt: f64) -> dlsm_status {
    export!({
        model_mut(lat)?.set_dt(dt)?;
        Ok(())
    })
}

/// The time step in use (s; `dt` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_get_dt(
    lat: *const dlsm_lattice,
    dt: *mut f64,
) -> dlsm_status {
    export!({ query(lat, dt, "dt", Model::dt) })
}

/// Set the damping of the free DOFs (both 0 by default: undamped, energy-conserving).
/// `mass_proportional`: coefficient c (1/s, finite, >= 0) of the force -c m v.
/// `local`: Cundall local damping coefficient (dimensionless, in [0, 1)) of the force
/// -local |F| sign(v), per component.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_damping(
    lat: *mut dlsm_lattice,
    mass_proportional: f64,
    local: f64,
) -> dlsm_status {
    export!({
        model_mut(lat)?.set_damping(Damping {
            mass_proportional,
            local,
        })?;
        Ok(())
    })
}

/// Size of the lattice's own thread pool: `threads` >= 1, or 0 for one thread per core.
/// The default is 1, so a host that runs its own MPI ranks or OpenMP threads is not
/// oversubscribed. Results are bit-identical for any thread count. The pool belongs to this
/// lattice; it is used only inside calls on the lattice.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_threads(
    lat: *mut dlsm_lattice,
    threads: usize,
) -> dlsm_status {
    export!({
        model_mut(lat)?.set_threads(threads)?;
        Ok(())
    })
}

/// The number of threads of the lattice's pool (`threads` required; 0 was resolved to the
/// core count when set).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_get_threads(
    lat: *const dlsm_lattice,
    threads: *mut usize,
) -> dlsm_status {
    export!({ query(lat, threads, "threads", Model::threads) })
}

// ---- boundary conditions and loads ----------------------------------------------------------

/// Prescribe (or free) the DOF `axis` (a `dlsm_axis`) of each of the `n` particles
/// `particles[n]` (indices < `dlsm_lattice_num_particles`).
///
/// `kind` (a `dlsm_bc_kind`): `DLSM_BC_FREE` frees the DOF; `DLSM_BC_VALUE` holds it at
/// `value` (m) and moves the particle there now (its velocity on that axis is zeroed);
/// `DLSM_BC_VELOCITY` moves it at `value` (m/s) from its current displacement. `value` must be
/// finite (FREE ignores it). Call again at any time to change a prescription (e.g. a VALUE
/// re-prescribed every step drives a DOF along a curve). Every index and argument is checked
/// before anything changes: on failure no DOF is touched. With `n == 0` `particles` may be NULL.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_prescribe(
    lat: *mut dlsm_lattice,
    particles: *const usize,
    n: usize,
    axis: i32,
    kind: i32,
    value: f64,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let idx = slice(particles, elements::<usize>(n, 1, "n")?, "particles")?;
        let axis = axis_of(axis)?;
        check_finite("value", value)?;
        let what = match dlsm_bc_kind::from_c("kind", kind)? {
            dlsm_bc_kind::DLSM_BC_FREE => Prescribed::Free,
            dlsm_bc_kind::DLSM_BC_VALUE => Prescribed::Value(value),
            dlsm_bc_kind::DLSM_BC_VELOCITY => Prescribed::Velocity(value),
        };
        check_indices(idx, m.num_particles())?;
        for &p in idx {
            m.prescribe(p, axis, what)?;
        }
        Ok(())
    })
}

/// Select the particles of a box face: those whose coordinate on `axis` (a `dlsm_axis`) lies
/// within d/4 of the lattice's minimum (`upper` = 0) or maximum (`upper` = 1; other values are
/// refused with DLSM_STATUS_INVALID_ARGUMENT). Indices are written in increasing order into
/// `particles[capacity]`.
///
/// Two-call pattern: `*needed` (required) receives the number of particles selected; when
/// `capacity` is smaller, nothing is written to `particles` and DLSM_STATUS_BUFFER_TOO_SMALL
/// is returned with a message giving the size needed. `particles` may be NULL only when
/// `capacity` is 0. Cost: one pass over the particles, each call.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_select_face(
    lat: *const dlsm_lattice,
    axis: i32,
    upper: i32,
    particles: *mut usize,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let axis = axis_of(axis)?;
        let upper = flag_of("upper", upper)?;
        if needed.is_null() {
            return Err(FfiError::Null("needed"));
        }
        let sel = m.lattice().face(axis, upper);
        two_call(particles, capacity, needed, sel.len(), "particles")?.copy_from_slice(&sel);
        Ok(())
    })
}

/// Select the particles whose reference position lies in the axis-aligned box
/// [lo, hi] (m, bounds included): `lo[3]` and `hi[3]` (required; not NaN, +-infinity allowed
/// for an open side; lo <= hi on every axis). Indices are written in increasing order.
/// Two-call pattern as for `dlsm_lattice_select_face` (`*needed` may be 0). Cost: one pass
/// over the particles, each call.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_select_box(
    lat: *const dlsm_lattice,
    lo: *const f64,
    hi: *const f64,
    particles: *mut usize,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let lo = slice(lo, 3, "lo")?;
        let hi = slice(hi, 3, "hi")?;
        if needed.is_null() {
            return Err(FfiError::Null("needed"));
        }
        let (mut l, mut h) = ([0.0; 3], [0.0; 3]);
        for a in 0..3 {
            if lo[a].is_nan() || hi[a].is_nan() {
                return Err(Error::invalid(format!("lo[{a}] and hi[{a}] must not be NaN")).into());
            }
            if lo[a] > hi[a] {
                return Err(Error::invalid(format!(
                    "lo[{a}] = {} > hi[{a}] = {}: an empty box",
                    lo[a], hi[a]
                ))
                .into());
            }
            l[a] = lo[a];
            h[a] = hi[a];
        }
        let sel = m.lattice().inside(l, h);
        two_call(particles, capacity, needed, sel.len(), "particles")?.copy_from_slice(&sel);
        Ok(())
    })
}

/// Set the external force on each of the `n` particles `particles[n]` to
/// `forces[3 n]` (N, finite, interleaved fx0,fy0,fz0,...). Forces are held until changed (set
/// 0 to remove one) and act on free DOFs only. A particle listed twice gets its last force.
/// Every index and force is checked before anything changes. With `n == 0` both arrays may be
/// NULL.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_external_forces(
    lat: *mut dlsm_lattice,
    particles: *const usize,
    n: usize,
    forces: *const f64,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let idx = slice(particles, elements::<usize>(n, 1, "n")?, "particles")?;
        let f = vec3_in(forces, n, "forces")?;
        check_indices(idx, m.num_particles())?;
        if let Some(k) = f.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(Error::invalid(format!(
                "forces[{}..{}] (particle {}) must be finite",
                3 * k,
                3 * k + 3,
                idx[k]
            ))
            .into());
        }
        for (&p, fp) in idx.iter().zip(&f) {
            m.set_external_force(p, *fp)?;
        }
        Ok(())
    })
}

/// Replace every displacement with `u[3 n]` (m, finite, interleaved); `n` must equal
/// `dlsm_lattice_num_particles`. Prescriptions are kept (a prescribed DOF returns to its
/// prescribed path at the next step). Velocities are not changed.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_displacements(
    lat: *mut dlsm_lattice,
    u: *const f64,
    n: usize,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let u = vec3_in(u, n, "u")?;
        m.set_displacements(&u)?;
        Ok(())
    })
}

/// Replace every velocity with `v[3 n]` (m/s, finite, interleaved); `n` must equal
/// `dlsm_lattice_num_particles`. Taken as the velocity at both half steps around the current
/// time.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_set_velocities(
    lat: *mut dlsm_lattice,
    v: *const f64,
    n: usize,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let v = vec3_in(v, n, "v")?;
        m.set_velocities(&v)?;
        Ok(())
    })
}

// ---- solving --------------------------------------------------------------------------------

/// Static equilibrium of the linear-elastic lattice under the current prescriptions and
/// external forces: Jacobi-preconditioned conjugate gradients on the free DOFs until the
/// out-of-balance force is at most `tol` (finite, > 0) times the internal force norm, within
/// `max_iter` iterations. On success the displacements hold the solution and velocities are
/// zeroed (prescribed-velocity DOFs keep their velocity); `*iterations` (may be NULL) and
/// `*residual` (relative, dimensionless; may be NULL) are written. Not converging, or a model
/// not constrained against rigid motion, returns DLSM_STATUS_NUMERICAL with the reached residual
/// in the message; so does a residual that is NaN or Inf (displacements, prescribed values or
/// external forces whose forces overflow), the outputs then unwritten. Time does not advance.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_static_solve(
    lat: *mut dlsm_lattice,
    tol: f64,
    max_iter: usize,
    iterations: *mut usize,
    residual: *mut f64,
) -> dlsm_status {
    export!({
        let info = model_mut(lat)?.static_solve(tol, max_iter)?;
        put(iterations, info.iterations);
        put(residual, info.relative_residual);
        Ok(())
    })
}

/// Advance `n_steps` explicit central-difference steps of `dlsm_lattice_get_dt` each.
///
/// When a step goes unstable (a particle moving more than 0.1 spacing in one step, or a
/// displacement, velocity or energy turning NaN or infinite) the call stops and returns
/// DLSM_STATUS_NUMERICAL with the failed step's number and time in the message, and the
/// lattice is back EXACTLY at its state before the call, bit for bit: displacements,
/// velocities, law records, broken bonds, strain fit, broken-bond log, energy accounts, time
/// and step count (the steps of the call before the failed one are undone too). Read the
/// failure with `dlsm_lattice_last_failure`. A further step is then refused with
/// DLSM_STATUS_INVALID_STATE until a setter changes something (a smaller dt, damping, the
/// material, loads, ...). For this, each call first copies the state a step changes: with
/// fracture on about 72 bytes per particle and 104 per bond, once per call, so a call of many
/// steps spreads the cost and one step per call pays it every step (measured in docs/c-api.md,
/// "When a step fails").
/// `n_steps == 0` does nothing. Uses the lattice's thread pool.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_step(lat: *mut dlsm_lattice, n_steps: u64) -> dlsm_status {
    export!({
        model_mut(lat)?.step(n_steps)?;
        Ok(())
    })
}

/// Why the last `dlsm_lattice_step` call failed (`dlsm_lattice_last_failure`).
#[repr(i32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum dlsm_failure_reason {
    /// The last step call succeeded (or none was made).
    DLSM_FAILURE_NONE = 0,
    /// A displacement, velocity or energy of the step turned NaN or infinite.
    DLSM_FAILURE_NON_FINITE = 1,
    /// A particle moved more than 0.1 spacing in one step (kinetic-energy runaway).
    DLSM_FAILURE_DISPLACEMENT_JUMP = 2,
}

c_enum!(dlsm_failure_reason {
    DLSM_FAILURE_NONE,
    DLSM_FAILURE_NON_FINITE,
    DLSM_FAILURE_DISPLACEMENT_JUMP,
});

/// The failed step of the last `dlsm_lattice_step` call: `*reason` (required) its
/// `dlsm_failure_reason` (DLSM_FAILURE_NONE when the last call succeeded or none was made;
/// then `*step` and `*time` are 0), `*step` (may be NULL) its number (the steps taken before
/// it plus one: the lattice is back at step `*step - 1` or earlier, where the call started),
/// `*time` (may be NULL) the time at its start (s).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_last_failure(
    lat: *const dlsm_lattice,
    reason: *mut dlsm_failure_reason,
    step: *mut u64,
    time: *mut f64,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = deref_mut(reason, "reason")?;
        let (r, s, t) = match m.last_failure() {
            None => (dlsm_failure_reason::DLSM_FAILURE_NONE, 0, 0.0),
            Some(f) => (
                match f.reason {
                    FailureReason::NonFinite => dlsm_failure_reason::DLSM_FAILURE_NON_FINITE,
                    FailureReason::DisplacementJump => {
                        dlsm_failure_reason::DLSM_FAILURE_DISPLACEMENT_JUMP
                    }
                },
                f.step,
                f.time,
            ),
        };
        *out = r;
        put(step, s);
        put(time, t);
        Ok(())
    })
}

// ---- queries --------------------------------------------------------------------------------

/// The number of particles N (`n` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_num_particles(
    lat: *const dlsm_lattice,
    n: *mut usize,
) -> dlsm_status {
    export!({ query(lat, n, "n", Model::num_particles) })
}

/// The number of bonds (`n` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_num_bonds(
    lat: *const dlsm_lattice,
    n: *mut usize,
) -> dlsm_status {
    export!({ query(lat, n, "n", Model::num_bonds) })
}

/// The particle spacing d (m; `spacing` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_spacing(
    lat: *const dlsm_lattice,
    spacing: *mut f64,
) -> dlsm_status {
    export!({ query(lat, spacing, "spacing", |m| m.lattice().spacing) })
}

/// The bonds' particle pairs (particle indices, `size_t`) into `ij[capacity]`, interleaved
/// i0,j0,i1,j1,... with i < j. Bond b's index is its position here. Two-call pattern:
/// `*needed` (required) receives 2 x `dlsm_lattice_num_bonds`; a smaller `capacity` returns
/// DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing to `ij`, which may be NULL
/// only when `capacity` is 0. Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_bonds(
    lat: *const dlsm_lattice,
    ij: *mut usize,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let l = model(lat)?.lattice();
        let need = elements::<usize>(l.num_bonds(), 2, "the bond count")?;
        let out = two_call(ij, capacity, needed, need, "ij")?;
        for (b, o) in out.chunks_exact_mut(2).enumerate() {
            o[0] = l.bond_i[b] as usize;
            o[1] = l.bond_j[b] as usize;
        }
        Ok(())
    })
}

/// Reference positions (m) into `buf[capacity]` (doubles), interleaved x0,y0,z0,...
/// Two-call pattern: `*needed` (required) receives 3N; a smaller `capacity` returns
/// DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing to `buf`, which may be NULL
/// only when `capacity` is 0. Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_positions(
    lat: *const dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({ vec3_out(buf, capacity, needed, model(lat)?.positions()) })
}

/// Displacements at the current time (m) into `buf[capacity]` (doubles), interleaved.
/// Two-call pattern: `*needed` (required) receives 3N; a smaller `capacity` returns
/// DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing to `buf`, which may be NULL
/// only when `capacity` is 0. Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_displacements(
    lat: *const dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({ vec3_out(buf, capacity, needed, model(lat)?.displacements()) })
}

/// Velocities (m/s) of the last half step (t - dt/2, the leapfrog velocity) into
/// `buf[capacity]` (doubles), interleaved. Two-call pattern: `*needed` (required) receives 3N;
/// a smaller `capacity` returns DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes
/// nothing to `buf`, which may be NULL only when `capacity` is 0. Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_velocities(
    lat: *const dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({ vec3_out(buf, capacity, needed, model(lat)?.velocities()) })
}

/// Internal (bond) force on each particle (N) at the current displacements into
/// `buf[capacity]` (doubles), interleaved. At a held DOF in equilibrium, minus this force is
/// the support reaction. Two-call pattern: `*needed` (required) receives 3N; a smaller
/// `capacity` returns DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing to
/// `buf`, which may be NULL only when `capacity` is 0. Cost: computed on demand, one force pass
/// over every bond (the force part of a step) and a temporary of 3N doubles. A force that is
/// NaN or Inf returns DLSM_STATUS_NUMERICAL ("the state is not finite", naming the particle)
/// and leaves `buf` untouched.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_internal_forces(
    lat: *mut dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let need = elements::<f64>(m.num_particles(), 3, "N")?;
        two_call(buf, capacity, needed, need, "buf")?;
        let f = m.internal_forces();
        if let Some(p) = f.iter().position(|x| x.iter().any(|c| !c.is_finite())) {
            return Err(Error::numerical(format!(
                "the state is not finite: the internal force on particle {p} is {:?} N",
                f[p]
            ))
            .into());
        }
        vec3_out(buf, capacity, needed, &f)
    })
}

/// Least-squares particle strains (dimensionless) of the current displacements into
/// `buf[capacity]` (doubles), per particle [xx, yy, zz, yz, xz, xy] (tensor shear components,
/// not engineering ones). Two-call pattern: `*needed` (required) receives 6N; a smaller
/// `capacity` returns DLSM_STATUS_BUFFER_TOO_SMALL stating the size and writes nothing to
/// `buf`, which may be NULL only when `capacity` is 0. Cost: computed on demand, one strain
/// fit over every particle's bonds (a part of a step).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_strains(
    lat: *mut dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let need = elements::<f64>(m.num_particles(), 6, "N")?;
        let out = two_call(buf, capacity, needed, need, "buf")?;
        for (o, e) in out.chunks_exact_mut(6).zip(m.strains()) {
            o.copy_from_slice(e);
        }
        Ok(())
    })
}

/// Energies (J) at the last completed integer time level, t - dt (t itself before the first
/// step). Each output may be NULL. `kinetic`: 1/2 sum m v(t-3dt/2) . v(t-dt/2), the kinetic
/// energy central differences conserve. `elastic`: spring energy. `external_work`: work done
/// on the lattice by prescribed DOFs and external forces since creation. `damping_work`:
/// energy removed by damping. Undamped, kinetic + elastic = external_work up to round-off,
/// except that `dlsm_lattice_static_solve` sets displacements without counting their work.
/// An energy that is NaN or Inf returns DLSM_STATUS_NUMERICAL ("the state is not finite",
/// naming it) and writes no output. Cost: as `dlsm_lattice_energy_audit` (the same pass).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_energies(
    lat: *mut dlsm_lattice,
    kinetic: *mut f64,
    elastic: *mut f64,
    external_work: *mut f64,
    damping_work: *mut f64,
) -> dlsm_status {
    export!({
        let e = model_mut(lat)?.energies();
        e.check_finite()?;
        put(kinetic, e.kinetic);
        put(elastic, e.elastic);
        put(external_work, e.external_work);
        put(damping_work, e.damping);
        Ok(())
    })
}

/// The simulated time t (s; `t` required): steps taken x their time steps.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_time(lat: *const dlsm_lattice, t: *mut f64) -> dlsm_status {
    export!({ query(lat, t, "t", Model::time) })
}

/// The number of steps taken since creation (`n` required).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_steps(lat: *const dlsm_lattice, n: *mut u64) -> dlsm_status {
    export!({ query(lat, n, "n", Model::steps_taken) })
}
