//! The Rayleigh speed of the PMMA plate lattice itself, measured on the lattice and computed
//! from its moduli: is an RI crack above PMMA's c_R (906 m/s) because the lattice's own surface
//! waves are faster?
//!
//! First the in-plane moduli of an infinite plate with these springs and the Rayleigh speed
//! they give (`plate::PlateModuli`). Then a 360 x 300 x LAYERS plate (d = 0.1 mm) with the
//! springs of the 320 x 160 x LAYERS PMMA plate (Eq. 2, model-wide alpha, as `dlsm pmma` builds
//! it; `matched`: `plate::matched_springs`), free but for its bottom row (held, so the pulse's
//! impulse cannot move the plate), at rest, 0.9 dt_crit. A smooth vertical force pulse,
//! F(t) = F0 sin^2(pi t / T) for t < T, spread over a Gaussian of 4 spacings, pushes into the top
//! free face at x = 4 mm. The vertical displacement of the top row, averaged over the layers, is
//! recorded 8 and 24 mm away; the speed is their distance over the lag of the pulse: that of
//! the two records' largest downward peaks, and the one that maximises the cross-correlation of
//! the records windowed to one pulse length about their peaks (parabolic refinement). In two
//! dimensions the Rayleigh pulse does not decay along the surface while the body waves do, so
//! it dominates the records; the reflections from the held bottom row (30 mm down) arrive
//! after it. One layer (z held) gives no clean pulse.
//!
//! usage: cargo run --release --example plate_rayleigh -- LAYERS [NU] [T_US] [matched]
//! (NU default 0.35, T_US default 3; PLATE_RAYLEIGH_STATIC=1: the moduli only;
//! PLATE_RAYLEIGH_CSV=FILE: the two records)
use dlsm::plate::{matched_springs, PlateModuli};
use dlsm::{AlphaConvention, Lattice, Material, MicroParams, Model};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let layers: usize = args
        .get(1)
        .expect("usage: plate_rayleigh LAYERS [NU] [T_US] [matched]")
        .parse()
        .expect("LAYERS must be a count");
    let nu: f64 = args.get(2).map_or(0.35, |s| s.parse().expect("NU"));
    let pulse = args.get(3).map_or(3.0, |s| s.parse::<f64>().expect("T_US")) * 1e-6;
    let d = 1e-4;
    let (nx, ny) = (360usize, 300usize);
    let (x0, x1, x2) = (40usize, 120usize, 280usize);
    let mut mat = Material::pmma();
    mat.poisson_ratio = nu;
    // The springs `dlsm pmma` uses for a 320 x 160 x LAYERS plate.
    let plate = Lattice::new_box(320, 160, layers, d).unwrap();
    let micro = MicroParams::compute(&mat, &plate, AlphaConvention::Model).unwrap();
    // `matched` as the fourth argument: the springs that give the plate PMMA's E and nu.
    let (kn, ks) = if args.get(4).map(String::as_str) == Some("matched") {
        matched_springs(&mat, layers, d).unwrap()
    } else {
        (micro.kn, micro.ks)
    };
    let lat = Lattice::new_box(nx, ny, layers, d).unwrap();
    let mut m = Model::new(lat, mat, AlphaConvention::Model).unwrap();
    m.set_stiffness(kn, ks).unwrap();
    let dt = 0.9 * m.critical_dt();
    m.set_dt(dt).unwrap();
    m.set_threads(1).unwrap();
    let c = PlateModuli::measure(layers, d, kn, ks).unwrap();
    let iso = PlateModuli::isotropic(mat.youngs_modulus, nu);
    println!(
        "  plate moduli (GPa): C11 {:.3} C22 {:.3} C12 {:.3} C66 {:.3} (continuum plane stress {:.3} {:.3} {:.3}); E_y {:.3} = {:.3} E, nu {:.3}",
        c.c11 * 1e-9, c.c22 * 1e-9, c.c12 * 1e-9, c.c66 * 1e-9,
        iso.c11 * 1e-9, iso.c12 * 1e-9, iso.c66 * 1e-9,
        c.youngs_y() * 1e-9, c.youngs_y() / mat.youngs_modulus, c.poisson_yx()
    );
    println!(
        "  c_R from the plate's moduli {:.1} m/s (continuum {:.1}); c_S {:.1} (continuum {:.1})",
        c.rayleigh_speed(mat.density).unwrap_or(f64::NAN),
        iso.rayleigh_speed(mat.density).unwrap_or(f64::NAN),
        c.s_wave_speed(mat.density),
        mat.s_wave_speed()
    );
    if std::env::var_os("PLATE_RAYLEIGH_STATIC").is_some() {
        return;
    }
    let idx = |ix: usize, iy: usize, iz: usize| ix + nx * (iy + ny * iz);
    if layers == 1 {
        // One layer has no out-of-plane bonds: hold z, as `dlsm pmma` does.
        for p in 0..nx * ny {
            m.prescribe(p, 2, dlsm::Prescribed::Value(0.0)).unwrap();
        }
    }
    // The bottom row held, so the pulse's net impulse cannot move the free plate as a whole.
    for ix in 0..nx {
        for iz in 0..layers {
            for a in 0..3 {
                m.prescribe(idx(ix, 0, iz), a, dlsm::Prescribed::Value(0.0))
                    .unwrap();
            }
        }
    }
    let top = ny - 1;
    // Long enough for a pulse at 750 m/s to pass the far station.
    let t_end = pulse + (x2 - x0) as f64 * d / 750.0;
    let f0 = 1e-3;
    let (mut r1, mut r2) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    while t < t_end {
        let s = (t / pulse).min(1.0);
        let f = if t < pulse {
            -f0 * (std::f64::consts::PI * s).sin().powi(2)
        } else {
            0.0
        };
        // Spread over a Gaussian of 4 spacings so the lattice's shortest waves stay quiet.
        for k in 0..=24usize {
            let w = (-((k as f64 - 12.0) / 4.0).powi(2)).exp();
            for iz in 0..layers {
                m.set_external_force(idx(x0 + k - 12, top, iz), [0.0, f * w, 0.0])
                    .unwrap();
            }
        }
        m.step(1).unwrap();
        t = m.time();
        let u = m.displacements();
        let avg =
            |ix: usize| (0..layers).map(|iz| u[idx(ix, top, iz)][1]).sum::<f64>() / layers as f64;
        r1.push(avg(x1));
        r2.push(avg(x2));
    }
    if let Ok(path) = std::env::var("PLATE_RAYLEIGH_CSV") {
        let mut out = String::from("t_us,uy_1,uy_2\n");
        for k in 0..r1.len() {
            out += &format!("{},{},{}\n", (k + 1) as f64 * dt * 1e6, r1[k], r2[k]);
        }
        std::fs::write(path, out).unwrap();
    }
    // The Rayleigh pulse is each record's largest downward excursion (parabolic refinement).
    let n = r1.len();
    let argmin = |r: &[f64]| {
        (1..r.len() - 1)
            .min_by(|&i, &j| r[i].partial_cmp(&r[j]).unwrap())
            .unwrap()
    };
    let refine = |k: usize, a: f64, b: f64, c: f64| k as f64 + 0.5 * (a - c) / (a - 2.0 * b + c);
    let (k1, k2) = (argmin(&r1), argmin(&r2));
    let p1 = (refine(k1, r1[k1 - 1], r1[k1], r1[k1 + 1]) + 1.0) * dt;
    let p2 = (refine(k2, r2[k2 - 1], r2[k2], r2[k2 + 1]) + 1.0) * dt;
    // Cross-correlation of the two pulses, each record windowed to one pulse length about its
    // peak, so the earlier body waves do not enter.
    let w = (pulse / dt) as usize;
    let win = |r: &[f64], k: usize, i: usize| if i + w >= k && i <= k + w { r[i] } else { 0.0 };
    let cc = |lag: usize| -> f64 {
        (k1.saturating_sub(w)..(k1 + w + 1).min(n))
            .filter(|&i| i + lag < n)
            .map(|i| win(&r1, k1, i) * win(&r2, k2, i + lag))
            .sum()
    };
    let (lo, hi) = ((k2 - k1).saturating_sub(w).max(1), k2 - k1 + w);
    let best = (lo..=hi)
        .max_by(|&i, &j| cc(i).partial_cmp(&cc(j)).unwrap())
        .unwrap();
    let lag = refine(best, cc(best - 1), cc(best), cc(best + 1)) * dt;
    let dist = (x2 - x1) as f64 * d;
    println!(
        "layers {layers} nu {nu} pulse {:.2} us: k_n {:.1} N/mm k_s {:.1} N/mm dt {:.4} us steps {n}",
        pulse * 1e6,
        kn * 1e-3,
        ks * 1e-3,
        dt * 1e6
    );
    println!(
        "  c_R lattice: cross-correlation {:.1} m/s, peak to peak {:.1} m/s (peaks at {:.2} and {:.2} us; from the source {:.1} and {:.1} m/s); from the moduli {:.1} m/s",
        dist / lag,
        dist / (p2 - p1),
        p1 * 1e6,
        p2 * 1e6,
        (x1 - x0) as f64 * d / (p1 - 0.5 * pulse),
        (x2 - x0) as f64 * d / (p2 - 0.5 * pulse),
        c.rayleigh_speed(mat.density).unwrap_or(f64::NAN)
    );
}
