//! Strong scaling of a distributed lattice (docs/performance.md, "MPI"): the paper's plate
//! at 0.1 mm, 320 x 160 x 10 particles (512,000), RD-F on the crack plane, from the affine
//! field of the Delta = 0.10 mm load (no preload: the step costs the same), one thread a rank.
//! Launched with `mpirun -np 2`: round by round, rank 0 steps a serial copy alone (rank 1
//! sleeps) and then both ranks step the distributed model, so the 1- and 2-rank timings are
//! interleaved (the second core comes and goes on a shared machine). Prints each round's
//! ms/step of both, the share of the distributed step in MPI calls, and the bytes and
//! messages a rank sends a step. Args: [steps per timing (20)] [rounds (5)] [nx ny nz].
//!
//!   cargo build --release --features mpi --example mpi_scaling
//!   mpirun -np 2 target/release/examples/mpi_scaling 20 5

use dlsm::pmma::{self, defaults, PmmaConfig};
use dlsm::{LawKind, Model};
use mpi::collective::CommunicatorCollectives;
use mpi::topology::Communicator;
use std::time::{Duration, Instant};

fn plate(n: [usize; 3]) -> Model {
    let mut cfg = PmmaConfig::paper(LawKind::RdF, 0.1e-3);
    cfg.length = cfg.spacing * n[0] as f64;
    cfg.height = cfg.spacing * n[1] as f64;
    cfg.crack_length = cfg.length / 8.0;
    cfg.layers = n[2];
    cfg.delta = 0.1e-3 * cfg.height / 16e-3;
    let (mut m, _) = pmma::build(&cfg).unwrap();
    m.set_fracture(false).unwrap();
    pmma::set_affine_preload(&mut m, cfg.delta).unwrap();
    m.set_dt(defaults::DT_FRAC * m.critical_dt()).unwrap();
    m.set_fracture(true).unwrap();
    m.set_threads(1).unwrap();
    m
}

/// A barrier that sleeps while it waits (a spinning wait would take the core from rank 0).
fn sleepy_barrier(w: &mpi::topology::SimpleCommunicator) {
    let mut req = w.immediate_barrier();
    loop {
        match req.test() {
            Ok(_) => break,
            Err(r) => req = r,
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn main() {
    let universe = mpi::initialize().unwrap();
    let w = universe.world();
    let (rank, size) = (w.rank(), w.size());
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let steps = *a.first().unwrap_or(&20) as u64;
    let rounds = *a.get(1).unwrap_or(&5);
    let n = if a.len() >= 5 {
        [a[2], a[3], a[4]]
    } else {
        [320, 160, 10]
    };
    let mut dist = plate(n);
    let mut serial = (rank == 0).then(|| plate(n));
    dist.distribute(w.duplicate()).unwrap();
    dist.step(2).unwrap();
    if let Some(s) = serial.as_mut() {
        s.step(2).unwrap();
    }
    if rank == 0 {
        println!(
            "{} particles, {} bonds, {size} ranks, {steps} steps a timing, one thread a rank",
            dist.num_particles(),
            dist.num_bonds()
        );
        println!("round  serial_ms_per_step  dist_ms_per_step  mpi_share_%  bytes_sent_per_step  messages_per_step");
    }
    for round in 0..rounds {
        sleepy_barrier(&w);
        let mut t1 = f64::NAN;
        if let Some(s) = serial.as_mut() {
            let t = Instant::now();
            s.step(steps).unwrap();
            t1 = t.elapsed().as_secs_f64() * 1e3 / steps as f64;
        }
        sleepy_barrier(&w);
        let s0 = dist.dist_stats().unwrap();
        let t = Instant::now();
        dist.step(steps).unwrap();
        let td = t.elapsed().as_secs_f64();
        let s1 = dist.dist_stats().unwrap();
        if rank == 0 {
            println!(
                "{round:>5} {t1:>19.2} {:>17.2} {:>12.1} {:>20} {:>18}",
                td * 1e3 / steps as f64,
                100.0 * (s1.wait_s - s0.wait_s) / td,
                (s1.bytes_sent - s0.bytes_sent) / steps,
                (s1.messages - s0.messages) / steps
            );
        }
    }
    if let Some(s) = serial.as_ref() {
        let same = s.checkpoint_bytes() == dist.checkpoint_bytes();
        println!("serial and distributed states equal bit for bit: {same}");
        assert!(same);
    }
    w.barrier();
}
