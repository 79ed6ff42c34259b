//! Fracture in the engine: breakable masks, pre-cracks, the energy audit, the broken-bond log,
//! damage, and determinism of a fracturing run.

mod common;
use common::*;
use dlsm::*;

const D: f64 = 1e-4;

struct Notched {
    m: Model,
    cut: usize,
    ymid: f64,
}

/// A 30 x 16 x nz PMMA block with a 6.5 d edge notch on its centre plane, only that plane
/// breakable, top and bottom rows pulled apart at `vel` (m/s) each.
fn notched(nz: usize, kind: LawKind, vel: f64, configure: impl FnOnce(&mut Model)) -> Notched {
    let (nx, ny) = (30usize, 16usize);
    let lat = Lattice::new_box(nx, ny, nz, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    configure(&mut m);
    let ymid = 0.5 * (ny - 1) as f64 * D;
    let cut = m
        .cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [6.5 * D, 0.0, 1.0])
        .unwrap();
    m.set_breakable(Breakable::CrossingPlane {
        axis: 1,
        value: ymid,
    })
    .unwrap();
    let rate = if kind == LawKind::RdP {
        RateParams::paper_rdp()
    } else {
        RateParams::paper_rdf()
    };
    let law = m
        .law_from_material(kind, &MaterialLawInputs::pmma(), rate)
        .unwrap();
    m.set_law(law).unwrap();
    m.set_fracture(true).unwrap();
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Velocity(-vel)).unwrap();
    }
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Velocity(vel)).unwrap();
    }
    m.set_dt(0.5 * m.critical_dt()).unwrap();
    Notched { m, cut, ymid }
}

/// Run until every breakable bond is broken; returns the largest audit imbalance relative to
/// the external work done by then, and the broken bonds read through a cursor.
fn run_to_separation(n: &mut Notched) -> (f64, Vec<BrokenBond>) {
    let m = &mut n.m;
    let e0 = m.energies();
    let base = e0.kinetic + e0.elastic;
    let breakable = m.breakable_mask().iter().filter(|&&b| b != 0).count();
    let mut worst = 0.0f64;
    let mut cursor = 0usize;
    let mut fetched = Vec::new();
    let mut w_max = 0.0f64;
    let mut imbalances = Vec::new();
    for _ in 0..1000 {
        m.step(50).unwrap();
        let e = m.energies();
        let bal = e.external_work - (e.kinetic + e.elastic + e.dissipated - base);
        w_max = w_max.max(e.external_work);
        imbalances.push(bal);
        // The cursor hands out only what broke since the last read.
        let log = m.broken_log();
        fetched.extend_from_slice(&log[cursor..]);
        cursor = log.len();
        if m.num_broken() + n.cut >= breakable {
            break;
        }
    }
    assert_eq!(
        m.num_broken() + n.cut,
        breakable,
        "the block did not separate"
    );
    for b in imbalances {
        worst = worst.max(b.abs() / w_max);
    }
    (worst, fetched)
}

#[test]
fn notched_block_breaks_only_breakable_bonds_and_closes_the_energy_audit() {
    for kind in [LawKind::Ri, LawKind::RdF] {
        let mut n = notched(2, kind, 1.0, |_| {});
        let (worst, fetched) = run_to_separation(&mut n);
        let m = &n.m;
        eprintln!(
            "{kind:?}: {} broken, {} cut, audit imbalance {:.3} % of the external work",
            m.num_broken(),
            n.cut,
            100.0 * worst
        );
        assert!(
            worst < 0.02,
            "{kind:?}: energy audit off by {:.2} %",
            100.0 * worst
        );
        // Only bonds crossing the centre plane broke, and each is reported once.
        let lat = m.lattice();
        let mask = m.breakable_mask();
        let mut seen = std::collections::HashSet::new();
        for bb in &fetched {
            let (pi, pj) = (lat.pos[bb.i as usize], lat.pos[bb.j as usize]);
            assert!(
                (pi[1] - n.ymid) * (pj[1] - n.ymid) < 0.0,
                "bond {bb:?} does not cross the plane"
            );
            assert!(
                seen.insert((bb.i, bb.j)),
                "bond {:?} reported twice",
                (bb.i, bb.j)
            );
            assert!((bb.midpoint[1] - n.ymid).abs() < 1e-12);
        }
        assert_eq!(fetched.len(), m.num_broken());
        assert_eq!(fetched, m.broken_log());
        let broken_flags = m
            .broken_mask()
            .iter()
            .zip(mask)
            .filter(|(b, k)| **b != 0 && **k == 0)
            .count();
        assert_eq!(broken_flags, 0, "a non-breakable bond broke");
        // Times are non-decreasing and the notch-tip bonds go first.
        assert!(fetched.windows(2).all(|w| w[0].time <= w[1].time));
        assert!(
            fetched[0].midpoint[0] < 10.0 * D,
            "first break far from the notch: {:?}",
            fetched[0]
        );
        // The lattice dissipated energy and the law never gave a negative account.
        let mut m = n.m;
        let e = m.energies();
        assert!(e.dissipated > 0.0);
        // Damage: the particles of the crack faces lost their crossing bonds (5 of 18 in the bulk).
        let dmg = m.damage();
        assert!(dmg.iter().all(|&x| (0.0..=1.0).contains(&x)));
        assert!(dmg.iter().cloned().fold(0.0, f64::max) > 0.2);
    }
}

/// The literal formulation (a broken bond removed from the fit at once) creates energy with
/// k_s < 0: the audit must see it. This is what the default (freeze + fade) remedies.
#[test]
fn naive_fit_removal_creates_energy_and_the_audit_shows_it() {
    let mut n = notched(2, LawKind::RdF, 1.0, |m| {
        m.set_fit_weight(FitWeight::Binary);
        m.set_fit_update(FitUpdate::Refit).unwrap();
    });
    let (worst, _) = run_to_separation(&mut n);
    eprintln!("refit: audit imbalance {:.1} %", 100.0 * worst);
    assert!(
        worst > 0.10,
        "expected the naive formulation to create > 10 % energy, saw {:.2} %",
        100.0 * worst
    );
}

/// With k_s < 0 each bond that leaves the fit costs the time-discrete run an energy error: the
/// step in which its weight drops used the live strain map at its start and the frozen one at
/// its end. Frozen at the step's start (`Freeze`) that error is of first order in dt; frozen at
/// the mean of the step's two ends (`FreezeMidstep`, the default) the first-order parts cancel.
/// With k_s = 0 (nu = 0.25) no shear energy depends on the fit and the audit closes to
/// rounding. The PMMA scene on a small plate (8 x 4 mm, 2 layers, RI, fixed loaded rows, as in
/// the paper: no external work in the dynamic stage).
#[test]
fn freezing_at_midstep_makes_the_fit_drop_error_second_order() {
    use dlsm::pmma::{run, PmmaConfig, TimeStep};
    let audit = |update: FitUpdate, frac: f64, nu: f64| {
        let mut c = PmmaConfig::paper(LawKind::Ri, 0.03e-3);
        (c.layers, c.length, c.height, c.crack_length) = (2, 8e-3, 4e-3, 1.5e-3);
        c.window = (3e-3, 7e-3);
        c.fit_weight = FitWeight::Ultimate;
        c.damaged_shear = DamagedShear::NegativeOff;
        c.material.poisson_ratio = nu;
        c.fit_update = update;
        c.dt = TimeStep::FractionOfCritical(frac);
        let r = run(&c, &mut |_| {}).unwrap();
        assert_eq!(r.status, "ok");
        assert!(r.v_sim > 500.0, "the crack must run: {} m/s", r.v_sim);
        r.energy_error_pct
    };
    let lat = Lattice::new_box(4, 4, 2, D).unwrap();
    let fresh = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    assert_eq!(fresh.fit_update(), FitUpdate::FreezeMidstep, "the default");
    let f1 = audit(FitUpdate::Freeze, 0.8, 0.35);
    let f2 = audit(FitUpdate::Freeze, 0.4, 0.35);
    let m1 = audit(FitUpdate::FreezeMidstep, 0.8, 0.35);
    let m2 = audit(FitUpdate::FreezeMidstep, 0.4, 0.35);
    let k0 = audit(FitUpdate::Freeze, 0.8, 0.25);
    eprintln!(
        "RI, small plate, audit % of the stored energy: freeze {f1:.4} / {f2:.4}, \
         freeze-mid {m1:.4} / {m2:.4} (0.8 / 0.4 dt_crit); k_s = 0: {k0:.2e}"
    );
    assert!(k0 < 1e-9, "k_s = 0 should close to rounding: {k0:e} %");
    // First order: halving dt halves the error (2 +- 0.6); second order: quarters it (> 3).
    assert!((1.4..2.6).contains(&(f1 / f2)), "freeze: {f1:e} / {f2:e}");
    assert!(m1 / m2 > 3.0, "freeze-mid: {m1:e} / {m2:e}");
    assert!(m1 < 0.2 * f1, "freeze-mid {m1:e} against freeze {f1:e}");
}

#[test]
fn precrack_cuts_exactly_the_crossing_bonds() {
    let lat = Lattice::new_box(12, 8, 3, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    let ymid = 3.5 * D;
    let xend = 4.5 * D;
    let cut = m
        .cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [xend, 0.0, 1.0])
        .unwrap();
    // Brute force: bonds whose ends straddle y = ymid with the crossing point at x <= xend.
    let l = m.lattice();
    let mut expect = 0;
    for b in 0..l.num_bonds() {
        let (a, c) = (l.pos[l.bond_i[b] as usize], l.pos[l.bond_j[b] as usize]);
        if (a[1] - ymid) * (c[1] - ymid) < 0.0 && 0.5 * (a[0] + c[0]) <= xend {
            expect += 1;
        }
    }
    // Per column of the notch (x = 0..4, 5 columns, 3 layers): 1 axial + up to 4 diagonals.
    assert_eq!(cut, expect);
    assert_eq!(m.num_cut(), cut);
    assert_eq!(m.num_broken(), 0, "cuts are not law breaks");
    // A cut bond carries no tension: pull the faces apart statically.
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Value(-1e-6)).unwrap();
    }
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Value(1e-6)).unwrap();
    }
    m.static_solve(1e-10, 10_000).unwrap();
    let f = m.bond_forces();
    for (fb, &broken) in f.iter().zip(m.broken_mask()) {
        if broken != 0 {
            assert_eq!(*fb, [0.0; 3]);
        }
    }
    // The notch opens: the faces at x = 0 separate more than far from it.
    let u = m.displacements();
    let at = |x: usize, y: usize| u[x + 12 * y][1];
    assert!(at(0, 4) - at(0, 3) > 5.0 * (at(11, 4) - at(11, 3)));
}

#[test]
fn fracture_off_keeps_bonds_elastic_and_switching_on_has_no_rate_spike() {
    let mut n = notched(2, LawKind::RdF, 0.0, |_| {});
    let m = &mut n.m;
    m.set_fracture(false).unwrap();
    // Overload statically far beyond strength: nothing breaks with fracture off.
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Value(-5e-5)).unwrap();
    }
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Value(5e-5)).unwrap();
    }
    m.static_solve(1e-10, 10_000).unwrap();
    m.step(20).unwrap();
    assert_eq!(m.num_broken(), 0);
    // Switch on: the first step evaluates rates from the current deformation, not from zero.
    // At rest a static RD-F law equals RI; with a spike (u/dt ~ 1e3 m/s) u*-hat would be huge
    // and the overloaded notch-tip bonds would survive. They must break at once instead.
    let f = m.bond_forces();
    let kn = m.micro().kn;
    let u_ult = m.law().unwrap().params().u_ult;
    let umax = (0..m.num_bonds())
        .filter(|&b| m.breakable_mask()[b] != 0 && m.broken_mask()[b] == 0)
        .map(|b| {
            f[b].iter()
                .zip(&m.lattice().bond_n[b])
                .map(|(a, c)| a * c)
                .sum::<f64>()
                / kn
        })
        .fold(0.0, f64::max);
    assert!(
        umax > 1.2 * u_ult,
        "the static overload should exceed u*: {umax:.3e} vs {u_ult:.3e}"
    );
    m.set_fracture(true).unwrap();
    m.step(1).unwrap();
    assert!(
        m.num_broken() > 0,
        "overloaded notch-tip bonds should break in the first step"
    );
    let err = {
        let lat = Lattice::new_box(3, 3, 3, D).unwrap();
        let mut m2 = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
        m2.set_fracture(true).unwrap_err()
    };
    assert_eq!(err.kind, ErrorKind::InvalidState);
}

#[test]
fn law_must_match_the_lattice_stiffness() {
    let lat = Lattice::new_box(3, 3, 3, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    let law = CohesiveLaw::from_material(
        LawKind::Ri,
        1.0e5,
        &MaterialLawInputs::pmma(),
        RateParams::paper_rdf(),
    )
    .unwrap();
    assert_eq!(m.set_law(law).unwrap_err().kind, ErrorKind::InvalidArgument);
    // A law that matched goes stale when the material changes k_n: fracture steps refuse it
    // until a law for the new k_n is set.
    let pmma = MaterialLawInputs::pmma();
    let good = m
        .law_from_material(LawKind::Ri, &pmma, RateParams::paper_rdf())
        .unwrap();
    m.set_law(good).unwrap();
    m.set_fracture(true).unwrap();
    m.step(1).unwrap();
    let stiffer = Material {
        youngs_modulus: 2.0 * Material::pmma().youngs_modulus,
        ..Material::pmma()
    };
    m.set_material(stiffer, AlphaConvention::Model).unwrap();
    let err = m.step(1).unwrap_err();
    assert_eq!(err.kind, ErrorKind::InvalidState);
    assert!(err.message.contains("k_n"), "{}", err.message);
    assert_eq!(m.steps_taken(), 1, "the refused step must not advance");
    let fresh = m
        .law_from_material(LawKind::Ri, &pmma, RateParams::paper_rdf())
        .unwrap();
    m.set_law(fresh).unwrap();
    m.step(1).unwrap();
    assert!(m.cut_rectangle(3, 0.0, [0.0; 3], [1.0; 3]).is_err());
    assert!(m.cut_rectangle(1, f64::NAN, [0.0; 3], [1.0; 3]).is_err());
    assert!(m
        .set_breakable(Breakable::CrossingPlane {
            axis: 5,
            value: 0.0
        })
        .is_err());
}

/// The displacements' bits, for bit-identity checks.
fn u_bits(m: &Model) -> Vec<u64> {
    m.displacements()
        .iter()
        .flatten()
        .map(|x| x.to_bits())
        .collect()
}

#[test]
fn fracturing_run_is_bit_identical_for_1_2_3_threads() {
    let run = |threads: usize| {
        let mut n = notched(3, LawKind::RdF, 2.0, |m| m.set_threads(threads).unwrap());
        n.m.step(2500).unwrap();
        assert!(n.m.num_broken() > 0, "no fracture happened in the window");
        let u = u_bits(&n.m);
        let log: Vec<(u32, u32, u64)> =
            n.m.broken_log()
                .iter()
                .map(|b| (b.i, b.j, b.time.to_bits()))
                .collect();
        let e = n.m.energies();
        (u, log, e.dissipated.to_bits(), e.elastic.to_bits())
    };
    let a = run(1);
    assert_eq!(a, run(2));
    assert_eq!(a, run(3));
}

/// The step's fast paths (lane groups of four particles, their AVX2 build, the integrator's
/// branch-free loop) against the plain per-particle path, over a fracturing run: bit for bit.
/// A 40 x 40 x 3 block (two chunks, a middle layer of particles with all 18 neighbours,
/// faces and edges) is stretched 2.2 % in y and let go, so the notch on its centre plane
/// runs; its bottom layer is held in z and its left face pulled in x, so the first chunk has
/// held and moving prescribed DOFs and the second none. Once with the crack plane breakable,
/// once with every bond.
#[test]
fn fast_paths_are_bit_identical_to_the_plain_step() {
    let run = |lanes: bool, avx2: bool, integration: bool, all: bool| {
        let (nx, ny, nz) = (40usize, 40usize, 3usize);
        let lat = Lattice::new_box(nx, ny, nz, D).unwrap();
        let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
        m.set_fast_paths(lanes, avx2, integration);
        let ymid = 0.5 * (ny - 1) as f64 * D;
        m.cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [8.5 * D, 0.0, 1.0])
            .unwrap();
        m.set_breakable(if all {
            // The law pass over every bond: the kernel keeps particle-major copies then.
            Breakable::All
        } else {
            Breakable::CrossingPlane {
                axis: 1,
                value: ymid,
            }
        })
        .unwrap();
        common::set_pmma_rdf(&mut m);
        let u: Vec<[f64; 3]> = m
            .positions()
            .iter()
            .map(|x| [0.0, 0.022 * (x[1] - ymid), 0.0])
            .collect();
        m.set_displacements(&u).unwrap();
        for p in 0..nx * ny {
            m.prescribe(p, 2, Prescribed::Value(0.0)).unwrap();
        }
        for p in m.lattice().face(0, false) {
            m.prescribe(p, 0, Prescribed::Velocity(-0.5)).unwrap();
        }
        m.set_fracture(true).unwrap();
        m.set_dt(0.9 * m.critical_dt()).unwrap();
        // Every bond breakable may run away in the end; the rollback is deterministic too.
        let stepped = m.step(if all { 150 } else { 400 }).is_ok();
        assert!(stepped || all, "the crack-plane run went unstable");
        let bits =
            |v: &[[f64; 3]]| -> Vec<u64> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        let log: Vec<(u32, u32, u64)> = m
            .broken_log()
            .iter()
            .map(|b| (b.i, b.j, b.time.to_bits()))
            .collect();
        let e = m.energies();
        (
            bits(m.displacements()),
            bits(m.velocities()),
            log,
            [e.dissipated, e.elastic, e.kinetic, e.external_work].map(f64::to_bits),
        )
    };
    for all in [false, true] {
        let plain = run(false, false, false, all);
        assert!(plain.2.len() > 20, "only {} bonds broke", plain.2.len());
        let fast_integrator = run(false, false, true, all);
        assert!(
            plain == fast_integrator,
            "the integrator's fast loop differs ({all})"
        );
        assert!(
            plain == run(true, false, true, all),
            "lane groups differ ({all})"
        );
        assert!(
            plain == run(true, true, true, all),
            "the AVX2 build differs ({all})"
        );
    }
}

/// The per-particle kernel of the multi-body step against the per-bond reference passes,
/// from the same states of a fracturing run (law bonds, breaks, fading fit weights, a
/// pre-crack, free faces, the one-layer case): each step agrees to rounding. (Whole
/// trajectories do not: the law's thresholds turn rounding into O(1) differences later.)
#[test]
fn per_particle_kernel_matches_the_per_bond_reference() {
    for (nz, all) in [(3, false), (1, true), (2, true)] {
        let mut n = notched(nz, LawKind::RdF, 3.0, |m| {
            m.set_reference_kernel(true);
            perturb(m, 1e-11, 7);
            if nz == 3 {
                // Partial fit weights and frozen fit data (the default is binary).
                m.set_fit_weight(FitWeight::Fade);
            }
            if nz == 1 {
                // One layer: out-of-plane motion has only the negative shear stiffness, so it
                // is held (as the PMMA scene does).
                for p in 0..m.num_particles() {
                    m.prescribe(p, 2, Prescribed::Value(0.0)).unwrap();
                }
            }
        });
        if all {
            n.m.set_breakable(Breakable::All).unwrap();
        }
        let mut worst = 0.0f64;
        let mut checked_damaged = 0;
        for _ in 0..30 {
            // Every bond breakable runs away in the end (the open stability problem at the
            // paper's highest load): compare up to there.
            if let Err(e) = n.m.step(50) {
                println!("nz = {nz}: stopped at {} broken: {e:?}", n.m.num_broken());
                break;
            }
            let mut k = n.m.clone();
            k.set_reference_kernel(false);
            for _ in 0..3 {
                assert_eq!(k.step(1).is_ok(), n.m.step(1).is_ok());
            }
            let (a, b) = (k.displacements(), n.m.displacements());
            let scale = b.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
            let diff = a
                .iter()
                .flatten()
                .zip(b.iter().flatten())
                .fold(0.0f64, |s, (x, y)| s.max((x - y).abs()));
            worst = worst.max(diff / scale);
            assert_eq!(k.broken_log().len(), n.m.broken_log().len(), "nz = {nz}");
            let (ek, er) = (k.energies(), n.m.energies());
            assert!(
                (ek.dissipated - er.dissipated).abs()
                    <= 1e-9 * er.elastic.abs().max(er.dissipated.abs()),
                "nz = {nz}: dissipated {:e} vs {:e} (elastic {:e})",
                ek.dissipated,
                er.dissipated,
                er.elastic
            );
            // The energy the law bonds created, counted in each path's law pass.
            let (ck, cr) = (k.energy_created(), n.m.energy_created());
            assert!(
                (ck - cr).abs() <= 1e-9 * er.elastic.abs().max(cr),
                "nz = {nz}: created {ck:e} vs {cr:e}"
            );
            if n.m.energies().dissipated > 0.0 {
                checked_damaged += 1;
            }
        }
        assert!(
            n.m.energy_created() > 0.0,
            "nz = {nz}: the damaged bonds' shear springs (k_s < 0) must show as created energy"
        );
        assert!(
            n.m.num_broken() > 3,
            "nz = {nz}: too little fracture to test the law path"
        );
        assert!(
            checked_damaged > 5,
            "nz = {nz}: too few damaged states checked"
        );
        assert!(
            worst < 1e-12,
            "nz = {nz}: kernel and reference differ by {worst:e} (relative)"
        );
        println!(
            "nz = {nz}: {} broken, max relative difference per 3 steps {worst:.2e}",
            n.m.num_broken()
        );
    }
}

/// The static solve's linear operator through the kernel against the per-bond reference
/// (bond forces gathered by hand): cut and faded bonds carry nothing, no contact.
#[test]
fn kernel_linear_operator_matches_the_bond_forces() {
    let mut n = notched(3, LawKind::RdF, 3.0, |m| perturb(m, 1e-9, 3));
    n.m.step(1500).unwrap();
    assert!(n.m.num_broken() > 0);
    n.m.set_fracture(false).unwrap();
    let f = n.m.internal_forces();
    let bf = n.m.bond_forces();
    let lat = n.m.lattice().clone();
    let mut g = vec![[0.0f64; 3]; f.len()];
    for (b, fb) in bf.iter().enumerate() {
        let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
        for a in 0..3 {
            g[i][a] += fb[a];
            g[j][a] -= fb[a];
        }
    }
    let scale = g.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
    let diff = f
        .iter()
        .flatten()
        .zip(g.iter().flatten())
        .fold(0.0f64, |s, (x, y)| s.max((x - y).abs()));
    assert!(
        scale > 0.0 && diff < 1e-12 * scale,
        "difference {diff:e} of {scale:e}"
    );
}

#[allow(dead_code)]
fn unused() {
    let _ = rel(1.0, 1.0);
}

/// A 12 x 8 x 2 PMMA block pulled to `strain` in y by its top and bottom rows, statically.
fn loaded_block(update: FitUpdate, strain: f64) -> (Model, f64) {
    let (nx, ny) = (12usize, 8usize);
    let lat = Lattice::new_box(nx, ny, 2, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    m.set_fit_update(update).unwrap();
    let ymid = 0.5 * (ny - 1) as f64 * D;
    let delta = strain * ymid;
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Value(-delta)).unwrap();
    }
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Value(delta)).unwrap();
    }
    m.static_solve(1e-12, 20_000).unwrap();
    (m, ymid)
}

#[test]
fn a_loaded_cut_removes_its_bonds_energy_and_keeps_the_strains() {
    let (mut m, ymid) = loaded_block(FitUpdate::Freeze, 0.01);
    let e0 = m.energies();
    let eps0 = m.strains().to_vec();
    let (lo, hi) = ([-1.0, 0.0, -1.0], [4.5 * D, 0.0, 1.0]);
    let (n, removed) = m.cut_rectangle_loaded(1, ymid, lo, hi).unwrap();
    // The same bonds as a cut before loading.
    let (mut fresh, _) = loaded_block(FitUpdate::Freeze, 0.0);
    assert_eq!(n, fresh.cut_rectangle(1, ymid, lo, hi).unwrap());
    assert_eq!(
        (m.num_cut(), m.num_broken()),
        (n, 0),
        "cuts are not law breaks"
    );
    let e1 = m.energies();
    // The removed energy is what those bonds stored (tension: positive), now counted as
    // dissipated, so stored + dissipated does not move.
    assert!(
        removed > 1e-3 * e0.elastic,
        "removed {removed} of {}",
        e0.elastic
    );
    assert!(rel(e1.elastic, e0.elastic - removed) < 1e-12);
    assert!(rel(e1.dissipated, e0.dissipated + removed) < 1e-12);
    assert!(rel(e1.elastic + e1.dissipated, e0.elastic + e0.dissipated) < 1e-13);
    // With the frozen fit no particle's strain jumps...
    let eps1 = m.strains().to_vec();
    let scale = eps0.iter().flatten().fold(0.0f64, |a, &x| a.max(x.abs()));
    for (a, b) in eps0.iter().zip(&eps1) {
        for c in 0..6 {
            assert!((a[c] - b[c]).abs() <= 1e-12 * scale, "{a:?} -> {b:?}");
        }
    }
    // ...and the cut bonds carry no tension afterwards.
    let f = m.bond_forces();
    for (fb, &broken) in f.iter().zip(m.broken_mask()) {
        if broken != 0 {
            assert_eq!(*fb, [0.0; 3]);
        }
    }
    // With the refit the crack-face strains do jump: the frozen fit is what keeps them.
    let (mut r, _) = loaded_block(FitUpdate::Refit, 0.01);
    let before = r.strains().to_vec();
    r.cut_rectangle_loaded(1, ymid, lo, hi).unwrap();
    let jump = before
        .iter()
        .zip(r.strains())
        .map(|(a, b)| (0..6).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(jump > 1e-3 * scale, "refit jump {jump}");
    assert!(m.cut_rectangle_loaded(3, ymid, lo, hi).is_err());
    assert!(m.cut_rectangle_loaded(1, f64::NAN, lo, hi).is_err());
}

#[test]
fn bond_energies_split_the_energies_bond_by_bond() {
    // A crack running through the notched block: intact, damaged and broken bonds at once.
    let mut n = notched(2, LawKind::RdF, 1.0, |_| {});
    let mut damaged = 0;
    for _ in 0..200 {
        n.m.step(20).unwrap();
        if n.m.num_broken() > 10 {
            break;
        }
    }
    assert!(n.m.num_broken() > 10, "the crack has to run");
    let e = n.m.energies();
    let be = n.m.bond_energies();
    assert_eq!(be.len(), n.m.num_bonds());
    let stored: f64 = be.iter().map(|x| x[0]).sum();
    let dissipated: f64 = be.iter().map(|x| x[1]).sum();
    assert!(rel(stored, e.elastic) < 1e-10, "{stored} vs {}", e.elastic);
    assert!(
        rel(dissipated, e.dissipated) < 1e-10,
        "{dissipated} vs {}",
        e.dissipated
    );
    assert!(e.dissipated > 0.0);
    // A bond that never left phase I dissipates nothing: its work is its stored energy, at
    // the same time level (the records' work is at t_n, while the displacements are at t_n+1).
    let law = n.m.law().unwrap().clone();
    let bond_scale = e.elastic / n.m.num_bonds() as f64;
    for (&b, r) in n.m.record_bonds().iter().zip(n.m.bond_records()) {
        let b = b as usize;
        assert!(std::ptr::eq(n.m.bond_record(b).unwrap(), r));
        if r.started && law.undamaged(&r.state) {
            assert!(be[b][1].abs() < 1e-9 * bond_scale, "bond {b}: {:?}", be[b]);
        } else if r.started {
            damaged += 1;
        }
    }
    assert!(damaged > 10);
}

/// `Model::energy_created` counts, step by step, the energy law bonds create. At the level of
/// one bond: a bond that leaves phase I under `NegativeOff` (k_s < 0) releases its negative
/// shear energy 1/2 |k_s| |u_s|^2 at once; an undamaged bond creates nothing; `SameRatio`
/// just past phase I creates only a sliver of it.
#[test]
fn energy_created_counts_a_dropped_negative_shear_spring() {
    use dlsm::fracture::{law_response, start_record};
    use dlsm::springs::BondKinematics;
    let (kn, ks): (f64, f64) = (2.2e5, -6.5e4);
    let law = CohesiveLaw::from_material(
        LawKind::RdF,
        kn,
        &MaterialLawInputs::pmma(),
        RateParams::paper_rdf(),
    )
    .unwrap();
    let u1 = law.params().delta1 * law.params().u_ult;
    let dt = 1e-8;
    // A shear of 0.3 delta_1 u* and a normal stretch set so that the law variable, the norm
    // sqrt(u_n^2 + |u_s|^2), is just below and then just past delta_1 u*.
    let us = [0.0, 0.3 * u1, 0.0];
    let un_of = |f: f64| ((f * u1).powi(2) - us[1] * us[1]).sqrt();
    let (k0, k1) = (
        BondKinematics {
            un: un_of(0.999),
            us,
        },
        BondKinematics {
            un: un_of(1.001),
            us,
        },
    );
    let shear_energy = 0.5 * ks.abs() * us[1] * us[1];
    for (ds, lo, hi) in [
        (DamagedShear::NegativeOff, 0.95, 1.0),
        (DamagedShear::SameRatio, 0.0, 0.01),
    ] {
        let mut rec = BondRecord::default();
        start_record(LawVariable::Norm, kn, ks, &k0, &mut rec);
        // Undamaged: the linear spring, nothing created.
        let (_, _, c0, o0) = law_response(&law, LawVariable::Norm, ds, kn, ks, dt, &k0, &mut rec);
        assert_eq!((c0, o0), (0.0, 0.0), "{ds:?}");
        assert!(law.undamaged(&rec.state));
        let (_, broke, c1, o1) =
            law_response(&law, LawVariable::Norm, ds, kn, ks, dt, &k1, &mut rec);
        assert!(!broke && !law.undamaged(&rec.state), "{ds:?}: past phase I");
        // Its first creation is all of its net creation (what the payback owes).
        assert!(
            (o1 - c1).abs() <= 1e-6 * shear_energy,
            "{ds:?}: owed {o1} vs {c1}"
        );
        let ratio = c1 / shear_energy;
        eprintln!("{ds:?}: created {c1:.3e} J = {ratio:.4} x 1/2 |k_s| |u_s|^2");
        assert!(
            (lo..=hi).contains(&ratio),
            "{ds:?}: created {ratio} x the shear energy, expected in [{lo}, {hi}]"
        );
    }
}

/// Over a crack run in the notched block: `NegativeOff` creates energy as its bonds leave
/// phase I (3.6 % of the external work here, RD-F), which the bonds pay back from their
/// fracture work, so their net dissipations hide it (0 here). With k_s = 0 (nu = 0.25) RI
/// creates nothing, and what RD-F still creates (0.2 %) is the time integration's: the
/// trapezoid over a step in which a bond on the rate-boosted envelope of Eq. 16 starts to
/// unload (its force drops to the static secant).
#[test]
fn energy_created_over_a_crack_run_exceeds_the_net_negative_dissipation() {
    let mut created = Vec::new();
    for (kind, nu) in [
        (LawKind::RdF, 0.35),
        (LawKind::RdF, 0.25),
        (LawKind::Ri, 0.25),
    ] {
        let mut mat = Material::pmma();
        mat.poisson_ratio = nu;
        let mut n = notched(2, kind, 1.0, |m| {
            *m = Model::new(m.lattice().clone(), mat, AlphaConvention::Model).unwrap();
            m.set_damaged_shear(DamagedShear::NegativeOff);
        });
        assert_eq!(nu == 0.25, n.m.micro().ks.abs() < 1e-9 * n.m.micro().kn);
        run_to_separation(&mut n);
        let e = n.m.energies();
        let net: f64 = n.m.bond_energies().iter().map(|x| (-x[1]).max(0.0)).sum();
        let c = n.m.energy_created();
        eprintln!(
            "{kind:?}, nu {nu}: created {:.4} % of the external work step by step, net negative \
             dissipation {:.4} %",
            100.0 * c / e.external_work,
            100.0 * net / e.external_work
        );
        assert!(c.is_finite() && c >= net * (1.0 - 1e-9), "{c} vs {net}");
        created.push(c / e.external_work);
    }
    assert!(
        created[0] > 1e-2,
        "off with k_s < 0 creates energy: {}",
        created[0]
    );
    assert!(
        created[1] < 0.1 * created[0],
        "RD-F, k_s = 0: {}",
        created[1]
    );
    assert!(created[2] < 1e-9, "RI, k_s = 0: {}", created[2]);
}

/// The energy payback (`Model::set_energy_payback`): in the notched block with every bond
/// breakable and `NegativeOff`, the bonds create energy no work paid for (net negative
/// dissipation); with the payback on, the damping takes most of it back out of the particles
/// that carry it, the audit (damping counted) still closes, and the run stays bit-identical
/// for any thread count. Off, nothing is paid.
#[test]
fn energy_payback_takes_back_what_the_bonds_create() {
    let run = |payback: bool, threads: usize| {
        let mut n = notched(2, LawKind::RdF, 2.0, |m| {
            m.set_threads(threads).unwrap();
            m.set_damaged_shear(DamagedShear::NegativeOff);
            m.set_energy_payback(payback);
        });
        n.m.set_breakable(Breakable::All).unwrap();
        let e0 = n.m.energies();
        let base = e0.held();
        let mut worst = 0.0f64;
        for _ in 0..40 {
            n.m.step(50).unwrap();
            let e = n.m.energies();
            let bal = e.external_work - (e.held() - base);
            worst = worst.max(bal.abs() / e.external_work.max(1e-300));
        }
        let e = n.m.energies();
        let net: f64 = n.m.bond_energies().iter().map(|x| (-x[1]).max(0.0)).sum();
        let u = u_bits(&n.m);
        (
            net / e.external_work,
            n.m.energy_paid_back() / e.external_work,
            n.m.energy_debt() / e.external_work,
            worst,
            n.m.num_broken(),
            u,
        )
    };
    let off = run(false, 1);
    let on = run(true, 1);
    eprintln!(
        "off: net created {:.3} %, paid {:.3} %, audit {:.4} %, {} broken; on: net created \
         {:.3} %, paid {:.3} %, owed {:.3} %, audit {:.4} %, {} broken",
        100.0 * off.0,
        100.0 * off.1,
        100.0 * off.3,
        off.4,
        100.0 * on.0,
        100.0 * on.1,
        100.0 * on.2,
        100.0 * on.3,
        on.4
    );
    assert!(off.4 > 0 && on.4 > 0, "no fracture");
    assert_eq!(off.1, 0.0, "off pays nothing");
    assert!(off.0 > 0.01, "the block must create energy: {}", off.0);
    // What is still owed plus what was paid is the bonds' net creation (credits included).
    assert!(
        (on.1 + on.2 - on.0).abs() < 0.05 * on.0,
        "paid {} + owed {} vs created {}",
        on.1,
        on.2,
        on.0
    );
    assert!(on.1 > 0.5 * on.0, "paid {} of {}", on.1, on.0);
    // Net of the payback the lattice creates (or over-dissipates) far less than without it.
    assert!(
        (on.0 - on.1).abs() < 0.25 * off.0,
        "net {} with payback against {} without",
        on.0 - on.1,
        off.0
    );
    assert!(off.3 < 0.02 && on.3 < 0.02, "audits {} / {}", off.3, on.3);
    assert_eq!(on, run(true, 2), "payback: not bit-identical for 2 threads");
}

/// Law records are held only for the bonds that may break: a model where few bonds may break
/// holds little for them (`Model::memory_bytes`). Changing the breakable set keeps every
/// record that has a history, bit for bit, and gives new breakable bonds fresh ones.
#[test]
fn law_records_are_held_for_the_breakable_bonds() {
    let mut n = notched(2, LawKind::RdF, 1.0, |_| {});
    let m = &mut n.m;
    let nb = m.num_bonds();
    let breakable: Vec<usize> = (0..nb).filter(|&b| m.breakable_mask()[b] != 0).collect();
    assert!(breakable.len() > 50 && breakable.len() * 10 < nb);
    let held: Vec<usize> = m.record_bonds().iter().map(|&b| b as usize).collect();
    assert_eq!(held, breakable);
    assert_eq!(m.bond_records().len(), breakable.len());
    for b in 0..nb {
        assert_eq!(
            m.bond_record(b).is_some(),
            m.breakable_mask()[b] != 0,
            "bond {b}"
        );
    }
    assert!(m.bond_record(nb).is_none());
    for _ in 0..200 {
        m.step(20).unwrap();
        if m.num_broken() > 5 {
            break;
        }
    }
    assert!(m.num_broken() > 5, "the crack has to run");
    let before: Vec<(usize, String)> = breakable
        .iter()
        .map(|&b| (b, format!("{:?}", m.bond_record(b).unwrap())))
        .collect();
    // (With fracture on, a change of the breakable set restarts the records at the current
    // displacements; off, it leaves them.)
    m.set_fracture(false).unwrap();
    m.set_breakable(Breakable::All).unwrap();
    assert_eq!(m.bond_records().len(), nb);
    for (b, r) in &before {
        assert_eq!(&format!("{:?}", m.bond_record(*b).unwrap()), r, "bond {b}");
    }
    m.set_breakable(Breakable::CrossingPlane {
        axis: 1,
        value: n.ymid,
    })
    .unwrap();
    for (b, r) in &before {
        assert_eq!(&format!("{:?}", m.bond_record(*b).unwrap()), r, "bond {b}");
    }
    // The records the other bonds got were never used: they are dropped again.
    let held: Vec<usize> = m.record_bonds().iter().map(|&b| b as usize).collect();
    assert_eq!(held, breakable);
    m.set_fracture(true).unwrap();
    m.step(20).unwrap();
}
