//! The command line under `mpirun` (cargo feature `mpi`): MPI initialised when the process was
//! launched by mpirun, the rank and size, and the results of `dlsm pmma --ensemble-ranks` sent
//! to rank 0. Without the feature, a launch by mpirun with more than one rank is refused (the
//! ranks would each run the whole job and write the same files).

/// This process's place in MPI_COMM_WORLD (rank 0 of 1 when not launched by mpirun). Keeps
/// MPI initialised until dropped (MPI_Finalize).
pub struct Ranks {
    pub rank: usize,
    pub size: usize,
    #[cfg(feature = "mpi")]
    _universe: Option<mpi::environment::Universe>,
}

/// The rank count mpirun (OpenMPI or MPICH's Hydra) set in the environment, if any.
fn launched_ranks() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
}

/// Initialise MPI when launched by mpirun.
pub fn init() -> Result<Ranks, String> {
    #[cfg(feature = "mpi")]
    {
        use mpi::topology::Communicator;
        if launched_ranks().is_none() {
            return Ok(Ranks {
                rank: 0,
                size: 1,
                _universe: None,
            });
        }
        let u = mpi::initialize().ok_or("MPI was already initialised")?;
        let w = u.world();
        let (rank, size) = (w.rank() as usize, w.size() as usize);
        if let Some(n) = launched_ranks().filter(|&n| n != size) {
            return Err(format!(
                "mpirun launched {n} ranks but MPI reports {size}: this dlsm was built against \
                 another MPI than the mpirun that launched it"
            ));
        }
        Ok(Ranks {
            rank,
            size,
            _universe: Some(u),
        })
    }
    #[cfg(not(feature = "mpi"))]
    match launched_ranks() {
        Some(n) if n > 1 => Err(format!(
            "launched by mpirun with {n} ranks, but this dlsm was built without MPI (each rank \
             would run the whole job): rebuild with `cargo build --release --features mpi`"
        )),
        _ => Ok(Ranks { rank: 0, size: 1 }),
    }
}

/// Send `bytes` to rank 0 (a rank other than 0).
#[cfg(feature = "mpi")]
pub fn send_to_root(bytes: &[u8]) {
    use mpi::point_to_point::Destination;
    use mpi::topology::Communicator;
    mpi::topology::SimpleCommunicator::world()
        .process_at_rank(0)
        .send(bytes);
}

/// Receive the next message of rank `from` (on rank 0).
#[cfg(feature = "mpi")]
pub fn receive_from(from: usize) -> Vec<u8> {
    use mpi::point_to_point::Source;
    use mpi::topology::Communicator;
    mpi::topology::SimpleCommunicator::world()
        .process_at_rank(from as i32)
        .receive_vec::<u8>()
        .0
}

/// Send this rank's stdout to /dev/null (ranks other than 0: rank 0 prints the table).
pub fn silence_stdout() {
    use std::os::fd::AsRawFd;
    if let Ok(null) = std::fs::OpenOptions::new().write(true).open("/dev/null") {
        // SAFETY: dup2 onto fd 1 of an open file; `null` is closed after, fd 1 stays open.
        unsafe {
            libc::dup2(null.as_raw_fd(), 1);
        }
    }
}
