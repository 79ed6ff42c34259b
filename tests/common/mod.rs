//! Helpers shared by the integration tests.
#![allow(dead_code)]

use dlsm::*;

/// Deterministic pseudo-random numbers in [-0.5, 0.5) (no rand crate needed).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }
}

pub fn material(nu: f64) -> Material {
    Material {
        youngs_modulus: 3.09e9,
        poisson_ratio: nu,
        density: 1180.0,
    }
}

pub fn block(n: [usize; 3], nu: f64, conv: AlphaConvention) -> Model {
    let lat = Lattice::new_box(n[0], n[1], n[2], 1e-4).unwrap();
    Model::new(lat, material(nu), conv).unwrap()
}

/// Random displacements of amplitude `amp` (m).
pub fn perturb(m: &mut Model, amp: f64, seed: u64) {
    let mut r = Lcg(seed);
    let u: Vec<[f64; 3]> = (0..m.num_particles())
        .map(|_| [amp * r.next(), amp * r.next(), amp * r.next()])
        .collect();
    m.set_displacements(&u).unwrap();
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The paper's RD-F law for PMMA (Eqs. 12-16, `RateParams::paper_rdf`) built for `m`'s springs
/// and set on it.
pub fn set_pmma_rdf(m: &mut Model) {
    let law = m
        .law_from_material(
            LawKind::RdF,
            &MaterialLawInputs::pmma(),
            RateParams::paper_rdf(),
        )
        .unwrap();
    m.set_law(law).unwrap();
}

/// Prescribe velocity -v on the lower and +v on the upper y face (m/s): the block is pulled
/// apart in y.
pub fn pull_y_faces(m: &mut Model, v: f64) {
    for (upper, vel) in [(false, -v), (true, v)] {
        for p in m.lattice().face(1, upper) {
            m.prescribe(p, 1, Prescribed::Velocity(vel)).unwrap();
        }
    }
}
