//! C API of what a host reads beyond the state (`crate::model::outputs`): per-bond normal
//! force, damage and law state, per-particle stress, and the VTK snapshot. Every array output
//! follows the two-call pattern `(buf, capacity, needed)` of ABI 2.

// The pointer contracts are stated in each function's C documentation (cbindgen copies it).
#![allow(clippy::missing_safety_doc)]

use super::checkpoint::path_of;
use super::lattice::{dlsm_lattice, model, model_mut};
use super::{dlsm_status, two_call};
use crate::error::Error;
use crate::law::dlsm_bond_state;
use crate::vtk;
use std::ffi::c_char;

/// Per-bond normal spring force (N, > 0 in tension) at the current displacements into
/// `buf[capacity]`, bond b the b-th pair of `dlsm_lattice_bonds`: k_n u_n for an intact
/// bond (an elastic one, or a law bond still undamaged), d k_n u_n in tension for a damaged law
/// bond (d = (f_max / u_max) / k_n, the secant of its state: the force as the last step left
/// the bond, no state changed), k_n min(u_n, 0) for a broken or cut bond (contact only). u_n
/// is the normal elongation (m) along the reference direction from bond_i to bond_j.
/// Two-call pattern: `needed` (required) receives `dlsm_lattice_num_bonds`; a smaller
/// `capacity` returns DLSM_STATUS_BUFFER_TOO_SMALL and writes only `*needed`; `buf` may be NULL
/// only with `capacity` 0. Cost: one pass over the bonds, no strain fit (docs/c-api.md,
/// "Outputs", has the time).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_bond_normal_forces(
    lat: *const dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = two_call(buf, capacity, needed, m.num_bonds(), "buf")?;
        out.copy_from_slice(&m.bond_normal_forces());
        Ok(())
    })
}

/// Per-bond damage (dimensionless, in [0, 1]) into `buf[capacity]`, bond b the b-th pair of
/// `dlsm_lattice_bonds`: for a law bond 1 - (f_max / u_max) / k_n, the fraction of its
/// normal stiffness its secant has lost (0 until it is damaged); 1 for a bond broken by the law
/// or cut by a pre-crack; 0 for an intact bond that does not follow the law. Two-call pattern
/// as `dlsm_lattice_bond_normal_forces` (`needed` = `dlsm_lattice_num_bonds`). Cost: one pass
/// over the bonds' flags and records, no strain fit.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_bond_damage(
    lat: *const dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = two_call(buf, capacity, needed, m.num_bonds(), "buf")?;
        out.copy_from_slice(&m.bond_damage());
        Ok(())
    })
}

/// Per-bond law state into `buf[capacity]` (`dlsm_bond_state` records, the ones the law
/// functions take), bond b the b-th pair of `dlsm_lattice_bonds`: the history record of a bond
/// that holds one (a breakable bond once fracture was on; u_prev, u_max in m, f_max in N, rate
/// in m/s), a zeroed (virgin) record for a bond that does not; `broken` is 1 for every bond
/// broken by the law or cut by a pre-crack. Two-call pattern as
/// `dlsm_lattice_bond_normal_forces` (`needed` = `dlsm_lattice_num_bonds`). Cost: a copy.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_bond_states(
    lat: *const dlsm_lattice,
    buf: *mut dlsm_bond_state,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let out = two_call(buf, capacity, needed, m.num_bonds(), "buf")?;
        out.copy_from_slice(&m.bond_states());
        Ok(())
    })
}

/// Per-particle stress (Pa, > 0 in tension) at the current displacements into `buf[capacity]`,
/// six doubles a particle in Voigt order [xx, yy, zz, yz, xz, xy]: the virial
/// sigma_p = 1 / (2 d^3) sum over p's bonds b of l_b sym(n_b f_b^T), with n_b, l_b the bond's
/// reference direction and length, f_b = F_n n_b + s k_s u_s its spring force (F_n as
/// `dlsm_lattice_bond_normal_forces`, the shear spring scaled as its damage scales it, 0 for a
/// broken bond) and d^3 (d the spacing) the volume of a particle. In a homogeneous strain an
/// interior particle's stress is the material's (docs/c-api.md, "Outputs"); a surface particle
/// misses bonds and reads less. Two-call pattern as `dlsm_lattice_bond_normal_forces` with
/// `needed` = 6 x `dlsm_lattice_num_particles`. Cost: one strain fit, one pass over the bonds
/// and one over the particles.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_stresses(
    lat: *mut dlsm_lattice,
    buf: *mut f64,
    capacity: usize,
    needed: *mut usize,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let need = m.num_particles().checked_mul(6).ok_or_else(|| {
            Error::invalid("6 x the number of particles overflows size_t".to_string())
        })?;
        let out = two_call(buf, capacity, needed, need, "buf")?;
        for (o, s) in out.chunks_exact_mut(6).zip(m.particle_stresses()) {
            o.copy_from_slice(&s);
        }
        Ok(())
    })
}

/// Write a VTK snapshot of `lat` to the file `path` (NUL-terminated): a legacy VTK file
/// (`# vtk DataFile Version 3.0`, binary, DATASET UNSTRUCTURED_GRID) that ParaView, VTK and
/// meshio open. Points: the reference positions (m), one vertex cell per particle, with point
/// data `displacement` (m) and `velocity` (m/s) vectors, `strain` (the fit strain of
/// `dlsm_lattice_strains`) and `stress` (Pa, `dlsm_lattice_stresses`) tensors and their six
/// components as scalars `eps_xx` .. `eps_xy` and `sig_xx` .. `sig_xy`, and `damage` (the
/// particle's fraction of broken bonds, `dlsm_lattice_damage`). One line cell per broken
/// bond; cell data `cell_kind` is 0 for a particle's vertex, 1 for a bond broken by the law,
/// 2 for a bond cut by a pre-crack. Field data `TIME` is the lattice's time (s). Values are
/// written as 32-bit floats.
///
/// Atomic, as `dlsm_lattice_save`: written to a temporary file in the same directory, flushed
/// and renamed over `path`. A path that cannot be written (no such directory, no permission,
/// empty) returns DLSM_STATUS_INVALID_ARGUMENT with the system's reason in the message.
/// Cost: two strain fits, a pass over the bonds and the file (about 100 bytes a particle).
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_write_vtk(
    lat: *mut dlsm_lattice,
    path: *const c_char,
) -> dlsm_status {
    export!({
        let m = model_mut(lat)?;
        let path = path_of(path)?;
        let title = format!("dlsm lattice t = {:e} s", m.time());
        m.write_vtk(&path, &title, m.time(), vtk::Format::Binary)?;
        Ok(())
    })
}
