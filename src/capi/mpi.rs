//! C API of a lattice distributed over MPI ranks (`crate::dist`). The host passes its
//! communicator as the integer `MPI_Comm_c2f(comm)` (an `MPI_Fint`, an `int` in OpenMPI and
//! MPICH), so dlsm.h needs no mpi.h. A library built without MPI exports the same functions;
//! they return DLSM_STATUS_UNSUPPORTED ("built without MPI").
//!
//! On a distributed lattice every rank holds the whole state: every query (positions,
//! displacements, velocities, bond states, the broken-bond log, energies, the audit) returns
//! the whole lattice with its global particle and bond indices on every rank, the same bits
//! on every rank and the same as a serial build. Every rank must make the same calls with the
//! same arguments in the same order; a host writes its files from one rank.

// The pointer contract of every function is its C documentation.
#![allow(clippy::missing_safety_doc)]

use super::lattice::{model, model_mut};
use super::{deref_mut, dlsm_status, FfiError};
use crate::capi::lattice::dlsm_lattice;

/// Distribute `lat`'s time steps over the ranks of the host's communicator `fcomm`, given as
/// `MPI_Comm_c2f(comm)`. Collective: every rank of `comm` calls it on its copy of the same
/// lattice (built with the same arguments). dlsm duplicates `comm` (MPI_Comm_dup), keeps the
/// duplicate until `dlsm_lattice_free` and frees only it; it never calls MPI_Init or
/// MPI_Finalize. Each rank then steps a slab of the particles (blocks of 4096 in index order,
/// z planes on a box lattice) and the ranks exchange the new displacements and velocities
/// every step (48 bytes a particle of each slab, to every other rank); results stay those of
/// the serial build bit for bit. Errors, on every rank of `comm`, no abort: a build without
/// MPI (DLSM_STATUS_UNSUPPORTED), MPI not initialised (DLSM_STATUS_INVALID_STATE),
/// MPI_COMM_NULL or an intercommunicator (a garbage handle is refused under OpenMPI, whose
/// MPI_Comm_f2c checks it; MPICH's handles are not checkable and MPI's own error handler
/// sees it), ranks whose lattices differ in
/// particle or bond count or box size, fewer 4096-particle blocks than ranks
/// (DLSM_STATUS_INVALID_ARGUMENT), a lattice already distributed (DLSM_STATUS_INVALID_STATE).
/// On an error the lattice stays serial. Cost: one all-gather of 5 integers.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_distribute(
    lat: *mut dlsm_lattice,
    fcomm: i32,
) -> dlsm_status {
    export!({
        model_mut(lat)?.distribute_fint(fcomm)?;
        Ok(())
    })
}

/// This process's rank in the lattice's communicator (`*rank`) and the number of ranks
/// (`*ranks`), both required: 0 and 1 for a lattice that is not distributed (and in a build
/// without MPI). Its slab is particles `*first` to `*end` - 1 (`first`, `end` may be NULL):
/// the particles this rank steps; queries still return every particle.
#[no_mangle]
pub unsafe extern "C" fn dlsm_lattice_get_rank(
    lat: *const dlsm_lattice,
    rank: *mut usize,
    ranks: *mut usize,
    first: *mut usize,
    end: *mut usize,
) -> dlsm_status {
    export!({
        let m = model(lat)?;
        let (r, n) = m.rank();
        let own = m.own_particles();
        *deref_mut(rank, "rank")? = r;
        *deref_mut(ranks, "ranks")? = n;
        if !first.is_null() {
            *first = own.start;
        }
        if !end.is_null() {
            *end = own.end;
        }
        Ok::<(), FfiError>(())
    })
}

/// Whether this build of dlsm has MPI (`*available` required: 1 with the cargo feature `mpi`,
/// 0 without). Needs no MPI initialised.
#[no_mangle]
pub unsafe extern "C" fn dlsm_mpi_available(available: *mut i32) -> dlsm_status {
    export!({
        *deref_mut(available, "available")? = i32::from(cfg!(feature = "mpi"));
        Ok::<(), FfiError>(())
    })
}
