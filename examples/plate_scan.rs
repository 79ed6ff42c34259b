//! Which springs could make a thin lattice plate PMMA? For k_s / k_n from -0.6 to +0.2, the
//! in-plane moduli of a LAYERS-layer plate (d = 0.1 mm) with k_n scaled so that E_y = E, its
//! Poisson ratio, C66 against G, and its Rayleigh speed along x (PMMA in plane stress: 906.9
//! m/s); then the springs `plate::matched_springs` picks (E and nu exact) for 1, 2, 4 and 10
//! layers.
//!
//! usage: cargo run --release --example plate_scan -- LAYERS
use dlsm::plate::{matched_springs, PlateModuli};
use dlsm::Material;

fn main() {
    let layers: usize = std::env::args()
        .nth(1)
        .expect("usage: plate_scan LAYERS")
        .parse()
        .expect("LAYERS must be a count");
    let mat = Material::pmma();
    let (d, e, g) = (1e-4, mat.youngs_modulus, mat.youngs_modulus / 2.7);
    let kn = 2.0e5;
    for k in -12..=4 {
        let r = k as f64 * 0.05;
        match PlateModuli::measure(layers, d, kn, r * kn) {
            Ok(c) => {
                // The moduli are linear in (k_n, k_s) at a fixed ratio: scale to E_y = E.
                let s = e / c.youngs_y();
                let cs = PlateModuli {
                    c11: c.c11 * s,
                    c22: c.c22 * s,
                    c12: c.c12 * s,
                    c66: c.c66 * s,
                };
                println!(
                    "k_s/k_n {r:+.2}: k_n {:7.1} N/mm  nu {:.3}  C66/G {:.3}  (C11-C12)/2G {:.3}  c_R {:.1} m/s",
                    kn * s * 1e-3,
                    c.poisson_yx(),
                    cs.c66 / g,
                    (cs.c11 - cs.c12) / (2.0 * g),
                    cs.rayleigh_speed(mat.density).unwrap_or(f64::NAN)
                );
            }
            Err(err) => println!("k_s/k_n {r:+.2}: {err}"),
        }
    }
    for l in [1usize, 2, 4, 10] {
        let (kn, ks) = matched_springs(&mat, l, d).unwrap();
        let c = PlateModuli::measure(l, d, kn, ks).unwrap();
        println!(
            "matched, {l} layer(s): k_n {:.2} N/mm  k_s {:+.2} N/mm  C66/G {:.3}  c_R {:.1} m/s",
            kn * 1e-3,
            ks * 1e-3,
            c.c66 / g,
            c.rayleigh_speed(mat.density).unwrap_or(f64::NAN)
        );
    }
}
