//! Elasticity of the intact lattice: micro-parameters, elastic constants, waves, energy,
//! stability, determinism, the static solver and the critical time step.

mod common;
use common::*;
use dlsm::*;

#[test]
fn paper_block_micro_parameters() {
    // NOTES.md point 1: 320 x 160 x 10 at d = 0.1 mm, PMMA, alpha over the model.
    let lat = Lattice::new_box(320, 160, 10, 1e-4).unwrap();
    assert_eq!(lat.num_bonds(), 4_328_980);
    let mp = MicroParams::compute(&Material::pmma(), &lat, AlphaConvention::Model).unwrap();
    assert!(rel(mp.alpha, 140.19e3) < 1e-4, "alpha = {}", mp.alpha);
    assert!(rel(mp.kn, 220.4e3) < 1e-3, "kn = {}", mp.kn);
    assert!(rel(mp.ks, -65.3e3) < 1e-3, "ks = {}", mp.ks);
    assert!(rel(mp.mass, 1.18e-9) < 1e-12);
    let bulk = MicroParams::compute(&Material::pmma(), &lat, AlphaConvention::Bulk).unwrap();
    assert!(rel(bulk.alpha, 150e3) < 1e-12);
}

/// Uniaxial stress: x faces held at ux = 0 and ux = e L, everything else free except three
/// DOFs that remove rigid motion without stressing the affine solution. Returns
/// (E, nu) of the interior: the mean virial stress and strain of the central particles, solved
/// with isotropic Hooke's law (the surface shell of a finite lattice, whose particles miss bonds,
/// leaves a small lateral stress in the interior; Hooke's law with all three stresses sees
/// through it), and the structural modulus from the reaction force.
fn uniaxial(nu: f64) -> (f64, f64, f64) {
    let n = [21usize, 21, 21];
    let d = 1e-4;
    let mut m = block(n, nu, AlphaConvention::Bulk);
    let e = 1e-4;
    let len = (n[0] - 1) as f64 * d;
    let idx = |x: usize, y: usize, z: usize| x + n[0] * (y + n[1] * z);
    for p in m.lattice().face(0, false) {
        m.prescribe(p, 0, Prescribed::Value(0.0)).unwrap();
    }
    for p in m.lattice().face(0, true) {
        m.prescribe(p, 0, Prescribed::Value(e * len)).unwrap();
    }
    let (cy, cz) = (n[1] / 2, n[2] / 2);
    m.prescribe(idx(0, cy, cz), 1, Prescribed::Value(0.0))
        .unwrap();
    m.prescribe(idx(0, cy, cz), 2, Prescribed::Value(0.0))
        .unwrap();
    m.prescribe(idx(0, cy + 3, cz), 2, Prescribed::Value(0.0))
        .unwrap();
    let info = m.static_solve(1e-10, 20_000).unwrap();
    assert!(info.relative_residual <= 1e-10);
    let bf = m.bond_forces();
    let eps = m.strains().to_vec();
    let lat = m.lattice();
    // Virial stress sigma_p = 1/(2 d^3) sum_b f_b dx_b^T, averaged over the central cube.
    let centre = |q: usize| {
        let c = [q % n[0], (q / n[0]) % n[1], q / (n[0] * n[1])];
        (0..3).all(|a| c[a] >= n[a] / 3 && c[a] < n[a] - n[a] / 3)
    };
    let (mut sig, mut st, mut cnt) = ([0.0f64; 3], [0.0f64; 3], 0.0);
    for p in (0..lat.num_particles()).filter(|&p| centre(p)) {
        for k in lat.adj(p) {
            let b = lat.adj_bond[k] as usize;
            for a in 0..3 {
                sig[a] += bf[b][a] * lat.bond_n[b][a] * lat.bond_len[b] / (2.0 * d * d * d);
            }
        }
        for a in 0..3 {
            st[a] += eps[p][a];
        }
        cnt += 1.0;
    }
    let (s, t) = (sig.map(|x| x / cnt), st.map(|x| x / cnt));
    // eps_xx E = s_xx - nu (s_yy + s_zz), eps_yy E = s_yy - nu (s_xx + s_zz): solve for E, nu.
    let (a1, b1) = (s[1] + s[2], t[0]);
    let (a2, b2) = (s[0] + s[2], t[1]);
    let nu_m = (s[0] * b2 - s[1] * b1) / (a1 * b2 - a2 * b1);
    let e_m = (s[0] - nu_m * a1) / b1;
    // Structural modulus: reaction on the loaded face over the full section.
    let f = m.internal_forces();
    let fx: f64 = m.lattice().face(0, true).iter().map(|&p| -f[p][0]).sum();
    let e_struct = fx / ((n[1] * n[2]) as f64 * d * d) / e;
    (e_m, nu_m, e_struct)
}

#[test]
fn elastic_constants_match_input() {
    for nu in [0.10, 0.25, 0.35, 0.45] {
        let (e, nu_m, es) = uniaxial(nu);
        eprintln!(
            "nu = {nu}: interior E = {:.4e} ({:+.2} %), nu = {nu_m:.4} ({:+.2} %); structural E = {es:.4e} ({:+.2} %)",
            e,
            100.0 * (e / 3.09e9 - 1.0),
            100.0 * (nu_m / nu - 1.0),
            100.0 * (es / 3.09e9 - 1.0)
        );
        assert!(rel(e, 3.09e9) < 0.02, "nu = {nu}: E = {e}");
        assert!((nu_m - nu).abs() < 0.02 * nu, "nu = {nu}: measured {nu_m}");
        // The bulk-alpha block is softer than E by its missing surface bonds, a few per cent.
        assert!(es < 3.09e9 && es > 0.85 * 3.09e9, "structural E = {es}");
    }
}

fn run_bounded(nu: f64, shear: ShearModel, steps: u64) -> std::result::Result<(f64, f64), Error> {
    let mut m = block([10, 10, 10], nu, AlphaConvention::Bulk);
    m.set_shear_model(shear);
    perturb(&mut m, 1e-8, 11);
    m.set_dt(0.5 * m.critical_dt())?;
    let e0 = m.elastic_energy();
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for _ in 0..steps / 100 {
        m.step(100)?;
        let en = m.energies();
        let tot = en.kinetic + en.elastic;
        assert!(tot.is_finite());
        lo = lo.min(tot / e0);
        hi = hi.max(tot / e0);
    }
    Ok((lo, hi))
}

#[test]
fn negative_shear_stiffness_stable_with_multibody_only() {
    // nu = 0.35: k_s < 0. Multi-body stays bounded, energy within 1 %.
    let (lo, hi) = run_bounded(0.35, ShearModel::MultiBody, 20_000).unwrap();
    assert!(
        lo > 0.99 && hi < 1.01,
        "multi-body nu=0.35 energy range {lo}..{hi}"
    );
    // Two-body: detected and reported, state stays finite.
    let mut m = block([10, 10, 10], 0.35, AlphaConvention::Bulk);
    m.set_shear_model(ShearModel::TwoBody);
    perturb(&mut m, 1e-8, 11);
    m.set_dt(0.5 * m.critical_dt()).unwrap();
    let err = m.step(20_000).unwrap_err();
    assert_eq!(err.kind, ErrorKind::Numerical);
    assert!(err.message.contains("instability"), "{}", err.message);
    assert!(m.displacements().iter().flatten().all(|x| x.is_finite()));
    assert!(m.steps_taken() < 20_000);
    // nu = 0.2: k_s > 0, both bounded.
    for s in [ShearModel::MultiBody, ShearModel::TwoBody] {
        let (lo, hi) = run_bounded(0.2, s, 20_000).unwrap();
        assert!(
            lo > 0.99 && hi < 1.01,
            "{s:?} nu=0.2 energy range {lo}..{hi}"
        );
    }
}

#[test]
fn undamped_energy_conserved() {
    let mut m = block([9, 8, 7], 0.35, AlphaConvention::Model);
    perturb(&mut m, 1e-8, 5);
    m.set_dt(0.25 * m.critical_dt()).unwrap();
    let e0 = m.elastic_energy();
    let mut worst = 0.0f64;
    for _ in 0..100 {
        m.step(100).unwrap();
        let en = m.energies();
        worst = worst.max(((en.kinetic + en.elastic) / e0 - 1.0).abs());
        // The energy moved between forms: a test that it is not frozen.
        assert!(en.kinetic > 0.0);
    }
    assert!(worst < 0.005, "energy drift {worst}");
}

/// Plane wave along x, polarised along `axis` (0: P, 1: S): the two other displacement
/// components are held at zero everywhere, so a plane wave is an exact solution even with free
/// lateral faces. Speed from the arrival of the half level of a smooth step at two stations.
fn wave_speed(axis: usize) -> f64 {
    let n = [61usize, 21, 21];
    let d = 1e-4;
    let mut m = block(n, 0.35, AlphaConvention::Bulk);
    for p in 0..m.num_particles() {
        for a in (0..3).filter(|&a| a != axis) {
            m.prescribe(p, a, Prescribed::Value(0.0)).unwrap();
        }
    }
    let dt = 0.5 * m.critical_dt();
    m.set_dt(dt).unwrap();
    let face = m.lattice().face(0, false);
    let amp = 1e-8;
    let c_guess = if axis == 0 { 2050.0 } else { 985.0 };
    let rise = 16.0 * d / c_guess;
    let idx = |x: usize| x + n[0] * (n[1] / 2 + n[1] * (n[2] / 2));
    let (s1, s2) = (10usize, 50usize);
    let (mut t1, mut t2) = (None, None);
    let mut prev = [0.0f64; 2];
    while t2.is_none() {
        let t = m.time() + dt;
        let s = (t / rise).min(1.0);
        let val = amp * 0.5 * (1.0 - (std::f64::consts::PI * s).cos());
        for &p in &face {
            m.prescribe(p, axis, Prescribed::Value(val)).unwrap();
        }
        m.step(1).unwrap();
        let u = m.displacements();
        for (k, (st, tt)) in [(s1, &mut t1), (s2, &mut t2)].into_iter().enumerate() {
            let x = u[idx(st)][axis];
            if tt.is_none() && x >= 0.5 * amp {
                // Linear interpolation of the crossing inside the step.
                let f = (0.5 * amp - prev[k]) / (x - prev[k]);
                *tt = Some(m.time() - dt + f * dt);
            }
            prev[k] = x;
        }
        assert!(m.time() < 1e-5, "wave never arrived");
    }
    (s2 - s1) as f64 * d / (t2.unwrap() - t1.unwrap())
}

#[test]
fn wave_speeds_match_theory() {
    let mat = material(0.35);
    let cp = wave_speed(0);
    let cs = wave_speed(1);
    eprintln!(
        "c_P = {cp:.1} m/s (theory {:.1}), c_S = {cs:.1} m/s (theory {:.1})",
        mat.p_wave_speed(),
        mat.s_wave_speed()
    );
    assert!(rel(mat.p_wave_speed(), 2050.0) < 0.005);
    assert!(rel(mat.s_wave_speed(), 985.0) < 0.005);
    assert!(rel(cp, 2050.0) < 0.03, "c_P = {cp}");
    assert!(rel(cs, 985.0) < 0.03, "c_S = {cs}");
}

#[test]
fn bad_time_steps_and_inputs_refused() {
    let mut m = block([4, 4, 4], 0.35, AlphaConvention::Model);
    let dc = m.critical_dt();
    let e = m.set_dt(1.01 * dc).unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("critical"), "{}", e.message);
    assert!(m.set_dt(f64::NAN).is_err());
    assert!(m.set_dt(-1e-9).is_err());
    assert!(m.set_dt(f64::INFINITY).is_err());
    assert!(m.set_dt(dc).is_ok());
    assert!(m.set_external_force(0, [f64::NAN, 0.0, 0.0]).is_err());
    assert!(m.prescribe(0, 0, Prescribed::Value(f64::INFINITY)).is_err());
    assert!(m.prescribe(0, 3, Prescribed::Value(0.0)).is_err());
    assert!(m.prescribe(64, 0, Prescribed::Value(0.0)).is_err());
    let bad = Material {
        youngs_modulus: f64::NAN,
        poisson_ratio: 0.3,
        density: 1000.0,
    };
    assert!(m.set_material(bad, AlphaConvention::Model).is_err());
    let bad = Material {
        youngs_modulus: 1e9,
        poisson_ratio: 0.5,
        density: 1000.0,
    };
    assert!(m.set_material(bad, AlphaConvention::Model).is_err());
    assert!(Lattice::new_box(0, 3, 3, 1e-4).is_err());
    assert!(Lattice::new_box(3, 3, 3, f64::NAN).is_err());
}

#[test]
fn critical_step_bounds_the_true_one() {
    // Power iteration for the largest eigenvalue of K/m; the bound must not exceed 2/omega_max.
    for (nu, shear) in [
        (0.1, ShearModel::MultiBody),
        (0.35, ShearModel::MultiBody),
        (0.45, ShearModel::MultiBody),
        (0.2, ShearModel::TwoBody),
    ] {
        let mut m = block([8, 7, 6], nu, AlphaConvention::Bulk);
        m.set_shear_model(shear);
        perturb(&mut m, 1.0, 3);
        let mut lam = 0.0;
        for _ in 0..400 {
            let f = m.internal_forces();
            let z = m.displacements().to_vec();
            let zz: f64 = z.iter().flatten().map(|x| x * x).sum();
            let zf: f64 = z
                .iter()
                .flatten()
                .zip(f.iter().flatten())
                .map(|(a, b)| a * b)
                .sum();
            lam = -zf / zz;
            let nf: f64 = f.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
            let next: Vec<[f64; 3]> = f
                .iter()
                .map(|v| [-v[0] / nf, -v[1] / nf, -v[2] / nf])
                .collect();
            m.set_displacements(&next).unwrap();
        }
        let dt_true = 2.0 / (lam / m.micro().mass).sqrt();
        eprintln!(
            "nu = {nu} {shear:?}: bound {:.4e} s, power iteration {:.4e} s",
            m.critical_dt(),
            dt_true
        );
        assert!(
            m.critical_dt() <= dt_true,
            "bound above the true critical step"
        );
        // ... and not uselessly small.
        assert!(m.critical_dt() > 0.3 * dt_true);
    }
}

#[test]
fn bit_identical_for_one_and_two_threads() {
    let run = |threads: usize| {
        let mut m = block([12, 9, 7], 0.35, AlphaConvention::Model);
        m.set_threads(threads).unwrap();
        perturb(&mut m, 1e-8, 9);
        for p in m.lattice().face(1, true) {
            m.prescribe(p, 1, Prescribed::Velocity(0.5)).unwrap();
        }
        m.set_dt(0.5 * m.critical_dt()).unwrap();
        m.step(1000).unwrap();
        let en = m.energies();
        (
            m.displacements().to_vec(),
            en.kinetic.to_bits(),
            en.external_work.to_bits(),
        )
    };
    let a = run(1);
    let b = run(2);
    let bits = |u: &Vec<[f64; 3]>| u.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
}

#[test]
fn static_equals_damped_dynamic() {
    let setup = || {
        let mut m = block([10, 8, 3], 0.35, AlphaConvention::Model);
        for p in m.lattice().face(1, false) {
            m.prescribe(p, 1, Prescribed::Value(-2e-7)).unwrap();
        }
        for p in m.lattice().face(1, true) {
            m.prescribe(p, 1, Prescribed::Value(2e-7)).unwrap();
        }
        m
    };
    let mut s = setup();
    let info = s.static_solve(1e-12, 10_000).unwrap();
    let mut d = setup();
    d.set_dt(0.9 * d.critical_dt()).unwrap();
    // Damping near critical for the lowest mode.
    d.set_damping(Damping {
        mass_proportional: 2.0e6,
        local: 0.0,
    })
    .unwrap();
    d.step(60_000).unwrap();
    let us = s.displacements();
    let ud = d.displacements();
    let num: f64 = us
        .iter()
        .flatten()
        .zip(ud.iter().flatten())
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    let den: f64 = us.iter().flatten().map(|a| a * a).sum::<f64>().sqrt();
    eprintln!(
        "static: {} iterations, residual {:.2e}; |u_s - u_d|/|u_s| = {:.2e}",
        info.iterations,
        info.relative_residual,
        num / den
    );
    assert!(
        num / den < 1e-6,
        "static vs dynamic differ by {}",
        num / den
    );
}

#[test]
fn plate_moduli_of_a_one_layer_pair_spring_lattice_are_the_analytic_ones() {
    // One layer, z held, k_s = 0: per particle one x, one y and two diagonal springs, so the
    // energy density gives C11 = C22 = 2 k_n / d and C12 = C66 = k_n / d exactly.
    let (d, kn) = (1e-4, 2.0e5);
    let c = plate::PlateModuli::measure(1, d, kn, 0.0).unwrap();
    for (got, want) in [(c.c11, 2.0), (c.c22, 2.0), (c.c12, 1.0), (c.c66, 1.0)] {
        assert!((got / (kn / d) - want).abs() < 1e-9, "{c:?}");
    }
}

#[test]
fn two_layer_pmma_plate_is_stiffer_than_pmma_and_matched_springs_fix_e_and_nu() {
    // With Eq. 2 and the model-wide alpha of the 320 x 160 x 2 PMMA plate (the default of
    // `dlsm pmma`): E_y = 1.132 E, which is what its static stage stores against Eq. 17
    // (w_ratio 1.134 over the far half of the strip), nu_yx 0.555, and a Rayleigh speed of
    // 1,091 m/s (a surface-wave pulse on the lattice itself runs 1,097-1,102 m/s:
    // examples/plate_rayleigh.rs). PMMA in plane stress: 906 m/s.
    let mat = Material::pmma();
    let d = 1e-4;
    let plate = Lattice::new_box(320, 160, 2, d).unwrap();
    let mp = MicroParams::compute(&mat, &plate, AlphaConvention::Model).unwrap();
    let c = plate::PlateModuli::measure(2, d, mp.kn, mp.ks).unwrap();
    let ey = c.youngs_y() / mat.youngs_modulus;
    assert!((ey - 1.132).abs() < 0.005, "E_y / E = {ey}");
    assert!(
        (c.poisson_yx() - 0.555).abs() < 0.005,
        "nu = {}",
        c.poisson_yx()
    );
    let cr = c.rayleigh_speed(mat.density).unwrap();
    assert!((cr - 1091.0).abs() < 5.0, "c_R = {cr}");
    let iso = plate::PlateModuli::isotropic(mat.youngs_modulus, mat.poisson_ratio);
    assert!((iso.rayleigh_speed(mat.density).unwrap() - 906.0).abs() < 2.0);
    // Matched: E and nu exact; k_s turns positive at two layers; C66 stays above G.
    let (kn, ks) = plate::matched_springs(&mat, 2, d).unwrap();
    let m = plate::PlateModuli::measure(2, d, kn, ks).unwrap();
    assert!(
        (m.youngs_y() / mat.youngs_modulus - 1.0).abs() < 1e-6,
        "{m:?}"
    );
    assert!((m.poisson_yx() - 0.35).abs() < 1e-6, "{m:?}");
    assert!(ks > 0.0 && ks < 0.05 * kn, "k_n {kn} k_s {ks}");
    let g = mat.youngs_modulus / 2.7;
    assert!(
        m.c66 > 1.2 * g && m.c66 < 1.45 * g,
        "C66 / G = {}",
        m.c66 / g
    );
    assert!(plate::matched_springs(&mat, 0, d).is_err());
}
