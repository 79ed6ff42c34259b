//! The outputs a host reads: per-bond normal force, damage and law state, the particles'
//! virial stress, the VTK file of the C API (parsed back with a real VTK reader), and the
//! energy audit's cost.

mod common;
use common::*;
use dlsm::pmma::{defaults, BreakableSet, PmmaConfig};
use dlsm::*;

/// The 320 x 160 x 1 plate of `dlsm bench` (51,200 particles), RD-F, every bond breakable,
/// fracture on, from the affine field, two steps taken.
fn bench_plate(breakable: BreakableSet) -> Model {
    let mut cfg = PmmaConfig::paper(LawKind::RdF, 0.1e-3);
    cfg.length = cfg.spacing * 320.0;
    cfg.height = cfg.spacing * 160.0;
    cfg.crack_length = cfg.length / 8.0;
    cfg.layers = 1;
    cfg.delta = 0.1e-3 * cfg.height / 16e-3;
    cfg.breakable = breakable;
    let (mut m, _) = dlsm::pmma::build(&cfg).unwrap();
    m.set_fracture(false).unwrap();
    let (lo, hi) = m.lattice().bounds();
    let u: Vec<[f64; 3]> = m
        .positions()
        .iter()
        .map(|x| {
            [
                0.0,
                cfg.delta * (2.0 * (x[1] - lo[1]) / (hi[1] - lo[1]) - 1.0),
                0.0,
            ]
        })
        .collect();
    m.set_displacements(&u).unwrap();
    m.set_dt(defaults::DT_FRAC * m.critical_dt()).unwrap();
    m.set_fracture(true).unwrap();
    m.step(2).unwrap();
    m
}

/// The energy audit's cost against a step's, one thread, on the bench plate: best of 5 rounds
/// of 20 steps and of 20 audits, interleaved.
/// `cargo test --release --test outputs -- --ignored --nocapture audit_cost`
#[test]
#[ignore]
fn audit_cost() {
    for breakable in [BreakableSet::All, BreakableSet::Paper] {
        let mut m = bench_plate(breakable);
        m.set_threads(1).unwrap();
        let (mut step, mut audit) = (f64::INFINITY, f64::INFINITY);
        let mut sink = 0.0;
        for _ in 0..5 {
            let t = std::time::Instant::now();
            m.step(20).unwrap();
            step = step.min(t.elapsed().as_secs_f64() / 20.0);
            let t = std::time::Instant::now();
            for _ in 0..20 {
                sink += m.energies().elastic;
            }
            audit = audit.min(t.elapsed().as_secs_f64() / 20.0);
        }
        assert!(sink.is_finite());
        println!(
            "{breakable:?}: {} particles: step {:.2} ms, energy audit {:.2} ms = {:.2} steps",
            m.num_particles(),
            step * 1e3,
            audit * 1e3,
            audit / step
        );
    }
}

#[test]
#[ignore]
fn audit_parts() {
    let mut m = bench_plate(BreakableSet::Paper);
    m.set_threads(1).unwrap();
    let mut best = [f64::INFINITY; 3];
    for _ in 0..5 {
        let t = std::time::Instant::now();
        for _ in 0..20 {
            m.strains();
        }
        best[0] = best[0].min(t.elapsed().as_secs_f64() / 20.0);
        let t = std::time::Instant::now();
        for _ in 0..20 {
            m.bond_energies();
        }
        best[1] = best[1].min(t.elapsed().as_secs_f64() / 20.0);
        let t = std::time::Instant::now();
        for _ in 0..20 {
            m.energies();
        }
        best[2] = best[2].min(t.elapsed().as_secs_f64() / 20.0);
    }
    println!(
        "strains {:.2} ms, bond_energies {:.2} ms, energies {:.2} ms",
        best[0] * 1e3,
        best[1] * 1e3,
        best[2] * 1e3
    );
}
