//! A model distributed over MPI ranks (`crate::dist`): handing it a communicator, and what it
//! tells about its distribution.

use super::Model;
#[cfg(feature = "mpi")]
use crate::dist::Dist;
use crate::dist::DistStats;
#[cfg(feature = "mpi")]
use crate::error::Error;
use crate::error::Result;
use crate::step::CHUNK;

impl Model {
    /// Distribute the steps over the ranks of `comm` (collective: every rank of `comm` calls
    /// it, with the same lattice). The model keeps `comm` (drop frees it). Every rank keeps
    /// the whole state and every query answers for the whole lattice on every rank, the same
    /// bits as the serial build (`crate::dist`). Refused on every rank: ranks that disagree
    /// on the lattice's size, fewer particle blocks (slabs) than ranks (InvalidArgument), a
    /// model already distributed (InvalidState).
    #[cfg(feature = "mpi")]
    pub fn distribute(&mut self, comm: mpi::topology::SimpleCommunicator) -> Result<()> {
        if self.dist.0.is_some() {
            return Err(Error::state("the lattice is already distributed"));
        }
        let dims = self.lat.dims.unwrap_or([0; 3]);
        let d = Dist::new(comm, self.lat.num_particles(), self.lat.num_bonds(), dims)?;
        self.dist.0 = Some(Box::new(d));
        Ok(())
    }

    /// `distribute` on the host's communicator given as its Fortran handle (`MPI_Comm_c2f`):
    /// dlsm duplicates it and frees only the duplicate. Refused: a build without MPI
    /// (Unsupported), MPI not initialised (InvalidState), MPI_COMM_NULL or a handle that is
    /// not an intracommunicator (InvalidArgument), and what `distribute` refuses.
    pub fn distribute_fint(&mut self, fcomm: i32) -> Result<()> {
        #[cfg(feature = "mpi")]
        {
            if self.dist.0.is_some() {
                return Err(Error::state("the lattice is already distributed"));
            }
            self.distribute(crate::dist::comm_from_fint(fcomm)?)
        }
        #[cfg(not(feature = "mpi"))]
        {
            let _ = fcomm;
            Err(crate::dist::unsupported())
        }
    }

    /// This rank and the number of ranks: (0, 1) for a serial model.
    pub fn rank(&self) -> (usize, usize) {
        self.dist.0.as_ref().map_or((0, 1), |d| (d.rank, d.size))
    }

    /// The particles this rank steps, first..end (all of them for a serial model).
    pub fn own_particles(&self) -> std::ops::Range<usize> {
        let n = self.lat.num_particles();
        let c = self.own_chunks();
        (c.start * CHUNK).min(n)..(c.end * CHUNK).min(n)
    }

    /// The traffic of this rank's exchanges so far (None for a serial model).
    pub fn dist_stats(&self) -> Option<DistStats> {
        self.dist.0.as_ref().map(|d| d.stats)
    }

    /// The chunks of force-and-integrate this rank steps: all for a serial model.
    pub(crate) fn own_chunks(&self) -> std::ops::Range<usize> {
        match self.dist.0.as_deref() {
            Some(d) => d.own_chunks(),
            None => 0..self.lat.num_particles().div_ceil(CHUNK),
        }
    }
}
