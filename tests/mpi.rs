//! A distributed lattice (cargo feature `mpi`) against the serial build, bit for bit. Run
//! under MPI by `.ci/mpi` (`mpirun -np 1|2|3` on this test binary, with DLSM_MPI_RANKS set to
//! the rank count it launched, which the test checks: a binary launched by another MPI's
//! mpirun runs as N single-rank jobs). Each rank runs the serial model and the distributed
//! one and compares them: the whole state through the checkpoint's bytes (u, v, v_prev, bond
//! states, records, fit weights, the broken-bond log in order, counters), and the energies.
#![cfg(feature = "mpi")]

mod common;

use dlsm::{
    AlphaConvention, Breakable, DamagedShear, ErrorKind, Lattice, Material, Model, Prescribed,
};
use mpi::topology::Communicator;

const D: f64 = 0.16e-3;

/// A 40 x 40 x 8 PMMA block (12,800 particles: four 4096-particle blocks, so 1-3 ranks
/// each get at least one) with an 8.5 d notch on its centre plane, every bond breakable
/// under RD-F, stretched 2.2 % in y and let go with its left face pulled: the notch runs.
fn block(payback: bool) -> Model {
    let (nx, ny, nz) = (40usize, 40usize, 8usize);
    let lat = Lattice::new_box(nx, ny, nz, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    let ymid = 0.5 * (ny - 1) as f64 * D;
    m.cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [8.5 * D, 0.0, 1.0])
        .unwrap();
    m.set_breakable(Breakable::All).unwrap();
    common::set_pmma_rdf(&mut m);
    if payback {
        m.set_damaged_shear(DamagedShear::NegativeOff);
        m.set_energy_payback(true);
    }
    let u: Vec<[f64; 3]> = m
        .positions()
        .iter()
        .map(|x| [0.0, 0.022 * (x[1] - ymid), 0.0])
        .collect();
    m.set_displacements(&u).unwrap();
    for p in m.lattice().face(0, false) {
        m.prescribe(p, 0, Prescribed::Velocity(-0.5)).unwrap();
    }
    m.set_fracture(true).unwrap();
    m.set_dt(0.5 * m.critical_dt()).unwrap();
    m
}

fn energy_bits(m: &mut Model) -> Vec<u64> {
    let e = m.energies();
    [
        e.time,
        e.kinetic,
        e.elastic,
        e.external_work,
        e.damping,
        e.dissipated,
        m.energy_created(),
        m.energy_paid_back(),
    ]
    .iter()
    .map(|x| x.to_bits())
    .collect()
}

/// Step both models in the same pieces; the checkpoint bytes and energies equal after each.
fn same_run(serial: &mut Model, dist: &mut Model, pieces: &[u64], what: &str) {
    for (k, &n) in pieces.iter().enumerate() {
        serial.step(n).unwrap();
        dist.step(n).unwrap();
        assert_eq!(
            serial.checkpoint_bytes(),
            dist.checkpoint_bytes(),
            "{what}: state differs after piece {k}"
        );
        assert_eq!(energy_bits(serial), energy_bits(dist), "{what}: energies");
    }
}

#[test]
fn distributed_lattice_equals_the_serial_build_bit_for_bit() {
    // Before MPI_Init: refused with a status and a message, nothing called in MPI.
    let mut early = block(false);
    let e = early.distribute_fint(0).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidState, "{}", e.message);
    assert!(e.message.contains("not initialised"), "{}", e.message);
    drop(early);
    let universe = mpi::initialize().expect("MPI initialises once");
    let world = universe.world();
    let ranks = world.size() as usize;
    let expected: usize = std::env::var("DLSM_MPI_RANKS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    assert_eq!(
        ranks, expected,
        "launched with {expected} ranks but MPI reports {ranks}: mpirun of another MPI?"
    );

    // The fracturing run: past first breakage, every bond breakable.
    for payback in [false, true] {
        let what = if payback { "RD-F, payback" } else { "RD-F" };
        let mut serial = block(payback);
        let mut dist = block(payback);
        dist.distribute(world.duplicate()).unwrap();
        assert_eq!(dist.rank(), (world.rank() as usize, ranks));
        let pieces: &[u64] = if payback { &[150] } else { &[100, 50, 50] };
        same_run(&mut serial, &mut dist, pieces, what);
        assert!(
            serial.num_broken() > 20,
            "{what}: {} broken",
            serial.num_broken()
        );
        let log = |m: &Model| -> Vec<(u32, u32, u64)> {
            m.broken_log()
                .iter()
                .map(|b| (b.i, b.j, b.time.to_bits()))
                .collect()
        };
        assert_eq!(log(&serial), log(&dist), "{what}: broken-bond log");
        let s = dist.dist_stats().unwrap();
        assert_eq!(s.exchanges, pieces.iter().sum::<u64>());
        if ranks > 1 {
            assert!(s.bytes_sent > 0 && s.messages > 0);
        }
        if world.rank() == 0 {
            eprintln!(
                "{what} on {ranks} rank(s): {} bonds broken, rank 0 sent {} B in {} messages, \
                 {:.3} s in MPI",
                serial.num_broken(),
                s.bytes_sent,
                s.messages,
                s.wait_s
            );
        }
    }

    // A failed step: refused, rolled back, the same on every rank as in the serial build.
    let mut serial = block(false);
    let mut dist = block(false);
    dist.distribute(world.duplicate()).unwrap();
    for m in [&mut serial, &mut dist] {
        m.step(50).unwrap();
        // A particle of the last rank's slab kicked far past what a step may move it.
        let mut v = m.velocities().to_vec();
        let p = m.num_particles() - 2000;
        v[p][1] = 2e3;
        m.set_velocities(&v).unwrap();
        let e = m.step(400).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Numerical);
        assert_eq!(m.steps_taken(), 50);
    }
    assert_eq!(serial.last_failure(), dist.last_failure());
    assert_eq!(
        serial.checkpoint_bytes(),
        dist.checkpoint_bytes(),
        "rollback"
    );

    // The static preload (fracture off), then steps from it.
    let preload = |m: &mut Model| {
        m.set_fracture(false).unwrap();
        for p in m.lattice().face(1, true) {
            m.prescribe(p, 1, Prescribed::Value(0.01 * D)).unwrap();
        }
        for p in m.lattice().face(1, false) {
            m.prescribe(p, 1, Prescribed::Value(-0.01 * D)).unwrap();
        }
        m.static_solve(1e-8, 5000).unwrap().iterations
    };
    let mut serial = block(false);
    let mut dist = block(false);
    dist.distribute(world.duplicate()).unwrap();
    assert_eq!(preload(&mut serial), preload(&mut dist));
    assert_eq!(
        serial.checkpoint_bytes(),
        dist.checkpoint_bytes(),
        "preload"
    );
    same_run(&mut serial, &mut dist, &[50], "after the preload");

    // Bad input, on every rank, no hang: a second distribute, more ranks than blocks, ranks
    // whose lattices differ.
    assert_eq!(
        dist.distribute(world.duplicate()).unwrap_err().kind,
        ErrorKind::InvalidState
    );
    if ranks > 1 {
        let lat = Lattice::new_box(10, 10, 10, D).unwrap();
        let mut small = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
        let e = small.distribute(world.duplicate()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);
        assert!(e.message.contains("block"), "{}", e.message);
        let nz = 10 + world.rank() as usize;
        let lat = Lattice::new_box(40, 40, nz, D).unwrap();
        let mut odd = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
        let e = odd.distribute(world.duplicate()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);
        assert!(e.message.contains("disagree"), "{}", e.message);
        assert_eq!(odd.rank(), (0, 1), "the lattice stays serial");
    }
    drop((serial, dist));
}
