//! A lattice's steps distributed over the ranks of an MPI communicator (cargo feature `mpi`).
//!
//! What is distributed, and how the bits stay those of the serial build: every rank holds the
//! whole model (the state is replicated, see below) and the force-and-integrate stage, the
//! stage that visits every particle's bonds and writes u and v, is split over the ranks by the
//! step's fixed particle chunks (`step::kernel::CHUNK`, 4096 particles): rank r computes the
//! chunks `first[r]..first[r + 1]`, a contiguous block of particle indices, which for a box
//! lattice (x fastest, then y, then z) is a slab of z planes. After the stage the ranks
//! exchange the new u and v of their slabs (and what each particle paid back) and the chunks'
//! work tuples (`exchange_step`), so every rank holds, bit for bit, the state the serial build
//! holds: each particle's u and v were computed by the same operations from the same inputs,
//! and the chunks' work is added in chunk order on every rank (`Model::commit`), exactly as in
//! the serial build. No floating-point reduction runs in MPI (an MPI_SUM's order depends on
//! the decomposition); only bytes are copied. Everything else a step or a query does (the fit,
//! the law, the broken-bond log, energies, the audit, crack-tip tracking, rollback of a failed
//! step, the static preload) runs on the replicated state on every rank, with the same result
//! on every rank, so no rank can decide differently (a failed step is refused on all of them).
//!
//! The limit of this first version: memory is not distributed (each rank holds every
//! particle), and the stages before force-and-integrate run on every rank. docs/performance.md
//! ("MPI") has what was measured and the model of the halo decomposition that would remove it.
//!
//! Contract for the caller: every rank of the communicator makes the same calls with the same
//! arguments in the same order (SPMD), as a host code's ranks do for a collective library.
//! `Model::distribute` checks that the ranks agree on the lattice's size.

use crate::error::{Error, ErrorKind, Result};
#[cfg(not(feature = "mpi"))]
use crate::step::ChunkWork;

/// Traffic of a distributed lattice's exchanges since `Model::distribute` (this rank).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DistStats {
    /// Steps exchanged (one exchange a step).
    pub exchanges: u64,
    /// Bytes this rank sent (its slabs, once to every other rank).
    pub bytes_sent: u64,
    /// Bytes this rank received.
    pub bytes_received: u64,
    /// Point-to-point messages this rank sent (an all-gather over R ranks counts R - 1).
    pub messages: u64,
    /// Wall time spent in the exchanges' MPI calls (s), waits for slower ranks included.
    pub wait_s: f64,
}

/// The error of an MPI entry point in a build without the `mpi` feature.
#[cfg_attr(feature = "mpi", allow(dead_code))]
pub(crate) fn unsupported() -> Error {
    Error {
        kind: ErrorKind::Unsupported,
        message: "dlsm was built without MPI (cargo feature `mpi` off): a lattice cannot be \
                  distributed; rebuild with `cargo build --release --features mpi`"
            .into(),
    }
}

/// Rank r's chunks are `first[r]..first[r + 1]`: `nc` chunks over `size` ranks, the first
/// `nc % size` ranks one more, refused when a rank would get none.
#[cfg_attr(not(feature = "mpi"), allow(dead_code))]
pub(crate) fn split_chunks(n: usize, size: usize) -> Result<Vec<usize>> {
    let nc = n.div_ceil(crate::step::CHUNK);
    if nc < size {
        return Err(Error::invalid(format!(
            "cannot distribute {n} particles over {size} ranks: the decomposition is by blocks of \
             {} particles ({nc} block(s) here, a slab of z planes each on a box lattice) and every \
             rank needs at least one; use at most {nc} ranks or a larger lattice",
            crate::step::CHUNK
        )));
    }
    let (base, extra) = (nc / size, nc % size);
    let mut first = vec![0usize; size + 1];
    for r in 0..size {
        first[r + 1] = first[r] + base + usize::from(r < extra);
    }
    Ok(first)
}

/// A model's distribution. A clone of a model is serial (`DistSlot::clone` is empty): the
/// communicator belongs to the one model it was handed to.
#[derive(Default)]
pub(crate) struct DistSlot(pub Option<Box<Dist>>);

impl Clone for DistSlot {
    fn clone(&self) -> Self {
        DistSlot(None)
    }
}

/// A model's communicator (its own duplicate), its place in it and its chunks.
pub(crate) struct Dist {
    #[cfg(feature = "mpi")]
    comm: Option<mpi::topology::SimpleCommunicator>,
    #[cfg(not(feature = "mpi"))]
    _never: std::convert::Infallible,
    pub rank: usize,
    pub size: usize,
    /// Rank r steps chunks first[r]..first[r + 1].
    pub first: Vec<usize>,
    pub stats: DistStats,
}

impl Dist {
    /// This rank's chunks.
    pub fn own_chunks(&self) -> std::ops::Range<usize> {
        self.first[self.rank]..self.first[self.rank + 1]
    }
}

#[cfg(feature = "mpi")]
mod with_mpi;
#[cfg(feature = "mpi")]
pub use with_mpi::{comm_from_fint, world_is_usable};

#[cfg(not(feature = "mpi"))]
impl Dist {
    /// Never called: a `Dist` cannot be built without the feature.
    pub fn exchange_step(
        &mut self,
        _u: &mut [[f64; 3]],
        _v: &mut [[f64; 3]],
        _paid: Option<&mut [f64]>,
        _chunks: &mut ChunkWork,
    ) {
        match self._never {}
    }
}
