//! The MPI side of a distributed lattice: the host's communicator taken from its Fortran
//! handle and duplicated, the check that the ranks agree, and the exchange of a step.

use super::{split_chunks, Dist, DistStats};
use crate::error::{Error, Result};
use crate::step::{ChunkWork, CHUNK};
use mpi::datatype::PartitionMut;
use mpi::ffi;
use mpi::raw::FromRaw;
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::CommunicatorCollectives;
use std::time::Instant;

/// Refused (InvalidState) when MPI is not initialised or already finalised: dlsm never calls
/// MPI_Init or MPI_Finalize, the host does.
pub fn world_is_usable() -> Result<()> {
    if !mpi::environment::is_initialized() {
        return Err(Error::state(
            "MPI is not initialised: the host must call MPI_Init (or MPI_Init_thread) before \
             handing a communicator to dlsm; dlsm never initialises or finalises MPI",
        ));
    }
    if mpi::environment::is_finalized() {
        return Err(Error::state(
            "MPI is already finalised: no communicator can be used",
        ));
    }
    Ok(())
}

/// The host's communicator from its Fortran handle (`MPI_Comm_c2f(comm)` on the host's side),
/// duplicated: the duplicate is dlsm's own, freed when the model is dropped; the host's is
/// never freed. Refused: MPI not initialised (InvalidState), MPI_COMM_NULL, a handle that is
/// not a communicator, an intercommunicator (InvalidArgument).
pub fn comm_from_fint(fcomm: i32) -> Result<SimpleCommunicator> {
    world_is_usable()?;
    // SAFETY: f2c only looks the handle up (OpenMPI gives NULL for an unknown index; MPICH's
    // handles are the integers themselves); RSMPI_COMM_NULL is a constant the shim defines.
    let (raw, null) = unsafe { (ffi::RSMPI_Comm_f2c(fcomm), ffi::RSMPI_COMM_NULL) };
    if raw == null {
        return Err(Error::invalid(
            "the communicator is MPI_COMM_NULL: pass a communicator this process belongs to",
        ));
    }
    // SAFETY: an all-zero handle is a plain value (a null pointer in OpenMPI, 0 in MPICH,
    // neither a valid communicator).
    let zero: ffi::MPI_Comm = unsafe { std::mem::zeroed() };
    if raw == zero {
        return Err(Error::invalid(format!(
            "{fcomm} is not the Fortran handle of a communicator (MPI_Comm_c2f of one)"
        )));
    }
    let mut inter = 0;
    // SAFETY: raw is a live communicator of this process (checked above as far as MPI can).
    let rc = unsafe { ffi::MPI_Comm_test_inter(raw, &mut inter) };
    if rc != 0 || inter != 0 {
        return Err(Error::invalid(
            "the communicator is an intercommunicator (or not valid): dlsm needs an \
             intracommunicator",
        ));
    }
    let mut dup = null;
    // SAFETY: as above; MPI_Comm_dup writes the new handle into dup.
    let rc = unsafe { ffi::MPI_Comm_dup(raw, &mut dup) };
    if rc != 0 || dup == null {
        return Err(Error::state(format!(
            "MPI_Comm_dup failed (error code {rc})"
        )));
    }
    // SAFETY: dup is a new live intracommunicator used by nothing else.
    Ok(unsafe { SimpleCommunicator::from_raw(dup) })
}

/// Ranks' counts and displacements (in elements) of `per` doubles a particle (or a chunk,
/// `by_chunk`) of each rank's chunks.
fn layout(first: &[usize], n: usize, per: usize, by_chunk: bool) -> (Vec<i32>, Vec<i32>) {
    let size = first.len() - 1;
    let at = |c: usize| if by_chunk { c } else { (c * CHUNK).min(n) };
    let counts = (0..size)
        .map(|r| ((at(first[r + 1]) - at(first[r])) * per) as i32)
        .collect();
    let displs = (0..size).map(|r| (at(first[r]) * per) as i32).collect();
    (counts, displs)
}

impl Dist {
    /// Take `comm` for a lattice of `n` particles and `nb` bonds (`dims` of a box, else 0s):
    /// collective. Every rank learns every rank's sizes, so a disagreement is refused on every
    /// rank (InvalidArgument, naming the ranks), as is a lattice with fewer chunks than ranks.
    pub fn new(comm: SimpleCommunicator, n: usize, nb: usize, dims: [usize; 3]) -> Result<Dist> {
        let size = comm.size() as usize;
        let rank = comm.rank() as usize;
        let mine = [
            n as u64,
            nb as u64,
            dims[0] as u64,
            dims[1] as u64,
            dims[2] as u64,
        ];
        let mut all = vec![0u64; 5 * size];
        comm.all_gather_into(&mine[..], &mut all[..]);
        let rows: Vec<&[u64]> = all.chunks(5).collect();
        if let Some(r) = rows.iter().position(|row| *row != rows[0]) {
            return Err(Error::invalid(format!(
                "the ranks disagree on the lattice: rank 0 has {} particles, {} bonds, box {} x {} \
                 x {}; rank {r} has {} particles, {} bonds, box {} x {} x {} (every rank must build \
                 the same lattice)",
                rows[0][0], rows[0][1], rows[0][2], rows[0][3], rows[0][4], rows[r][0], rows[r][1],
                rows[r][2], rows[r][3], rows[r][4]
            )));
        }
        if 3 * n > i32::MAX as usize {
            return Err(Error::invalid(format!(
                "{n} particles: the exchange counts 3 doubles a particle in MPI's int counts, at \
                 most {} particles",
                i32::MAX / 3
            )));
        }
        let first = split_chunks(n, size)?;
        Ok(Dist {
            comm: Some(comm),
            rank,
            size,
            first,
            stats: DistStats::default(),
        })
    }

    /// All-gather each rank's part of `full` (`per` doubles a particle or chunk) into every
    /// rank's `full`, counting the traffic.
    fn gather(&mut self, full: &mut [f64], n: usize, per: usize, by_chunk: bool) {
        let (counts, displs) = layout(&self.first, n, per, by_chunk);
        let (lo, len) = (displs[self.rank] as usize, counts[self.rank] as usize);
        let send = full[lo..lo + len].to_vec();
        let t = Instant::now();
        let comm = self
            .comm
            .as_ref()
            .expect("a live Dist has its communicator");
        comm.all_gather_varcount_into(
            &send[..],
            &mut PartitionMut::new(full, &counts[..], &displs[..]),
        );
        let s = &mut self.stats;
        s.wait_s += t.elapsed().as_secs_f64();
        let others = (self.size - 1) as u64;
        s.bytes_sent += 8 * len as u64 * others;
        s.bytes_received += 8 * (full.len() - len) as u64;
        s.messages += others;
    }

    /// The exchange of a step, after force-and-integrate: every rank's new u and v (and what
    /// each particle paid back, with payback on) and its chunks' work tuples, into every
    /// rank's arrays. Collective: every rank calls it once a step.
    pub fn exchange_step(
        &mut self,
        u: &mut [[f64; 3]],
        v: &mut [[f64; 3]],
        paid: Option<&mut [f64]>,
        chunks: &mut ChunkWork,
    ) {
        let n = u.len();
        self.gather(u.as_flattened_mut(), n, 3, false);
        self.gather(v.as_flattened_mut(), n, 3, false);
        if let Some(paid) = paid {
            self.gather(paid, n, 1, false);
        }
        let mut w: Vec<f64> = chunks
            .iter()
            .flat_map(|&(a, b, c, bad)| [a, b, c, if bad { 1.0 } else { 0.0 }])
            .collect();
        self.gather(&mut w, n, 4, true);
        for (c, x) in chunks.iter_mut().zip(w.chunks(4)) {
            *c = (x[0], x[1], x[2], x[3] != 0.0);
        }
        self.stats.exchanges += 1;
    }
}

// SAFETY: the communicator is used only by `Dist::new`, `exchange_step` and drop, which run
// on the thread that calls `Model::distribute`, `Model::step` or drops the model, never
// inside the model's thread pool (`Model::step_once` exchanges after the pool's stages);
// a host that calls a lattice from several threads serialises the calls (MPI's
// MPI_THREAD_SERIALIZED or better where those are different threads).
unsafe impl Send for Dist {}
unsafe impl Sync for Dist {}

impl Drop for Dist {
    fn drop(&mut self) {
        // Freeing a communicator after MPI_Finalize is an error: once the host has finalised,
        // the duplicate is gone with MPI anyway.
        if mpi::environment::is_finalized() {
            std::mem::forget(self.comm.take());
        }
    }
}
