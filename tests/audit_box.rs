//! The box lattice's energy audit (strain fit and bond-energy pass, `Model::energies`,
//! `bond_energies`, and the outputs that fit strains) against the generic paths
//! (`with_generic_audit`), bit for bit, over the rule combinations and thread counts.

use dlsm::model::with_generic_audit;
use dlsm::*;

const D: f64 = 1e-4;

#[derive(Clone, Copy, Debug)]
struct Rules {
    shear: ShearModel,
    var: LawVariable,
    ds: DamagedShear,
    fit_w: FitWeight,
    fit_u: FitUpdate,
    all_breakable: bool,
    negative_ks: bool,
    kind: LawKind,
}

/// A 24 x 14 x nz notched PMMA block pulled apart fast enough to damage and break bonds.
fn notched(nz: usize, r: Rules) -> Model {
    let (nx, ny) = (24usize, 14usize);
    let lat = Lattice::new_box(nx, ny, nz, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    m.set_shear_model(r.shear);
    m.set_law_variable(r.var);
    m.set_damaged_shear(r.ds);
    m.set_fit_weight(r.fit_w);
    m.set_fit_update(r.fit_u).unwrap();
    if r.negative_ks {
        let kn = m.micro().kn;
        m.set_stiffness(kn, -0.1 * kn).unwrap();
    }
    let ymid = 0.5 * (ny - 1) as f64 * D;
    m.cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [5.5 * D, 0.0, 1.0])
        .unwrap();
    let which = if r.all_breakable {
        Breakable::All
    } else {
        Breakable::CrossingPlane {
            axis: 1,
            value: ymid,
        }
    };
    m.set_breakable(which).unwrap();
    let rate = if r.kind == LawKind::RdP {
        RateParams::paper_rdp()
    } else {
        RateParams::paper_rdf()
    };
    let law = m
        .law_from_material(r.kind, &MaterialLawInputs::pmma(), rate)
        .unwrap();
    m.set_law(law).unwrap();
    m.set_fracture(true).unwrap();
    let vel = 4.0;
    for p in m.lattice().face(1, false) {
        m.prescribe(p, 1, Prescribed::Velocity(-vel)).unwrap();
    }
    for p in m.lattice().face(1, true) {
        m.prescribe(p, 1, Prescribed::Velocity(vel)).unwrap();
    }
    m.set_dt(0.5 * m.critical_dt()).unwrap();
    m
}

fn bits(e: &Energies) -> [u64; 6] {
    [
        e.time.to_bits(),
        e.kinetic.to_bits(),
        e.elastic.to_bits(),
        e.external_work.to_bits(),
        e.damping.to_bits(),
        e.dissipated.to_bits(),
    ]
}

fn bits_of<const N: usize>(v: &[[f64; N]]) -> Vec<[u64; N]> {
    v.iter().map(|a| a.map(f64::to_bits)).collect()
}

/// Every audit value and output that fits strains, box path and generic path, at several
/// points of the run: returns how many bonds were damaged or broken at the end (so the test
/// knows the law paths were exercised).
fn check(r: Rules, nz: usize, threads: usize) -> (usize, usize) {
    let mut m = notched(nz, r);
    m.set_threads(threads).unwrap();
    for round in 0..6 {
        let fast = m.energies();
        let slow = with_generic_audit(|| m.energies());
        assert_eq!(
            bits(&fast),
            bits(&slow),
            "{r:?} nz {nz} threads {threads} round {round}"
        );
        let fast = m.bond_energies();
        let slow = with_generic_audit(|| m.bond_energies());
        assert!(
            bits_of(&fast) == bits_of(&slow),
            "bond energies {r:?} round {round}"
        );
        let fast = m.particle_stresses();
        let slow = with_generic_audit(|| m.particle_stresses());
        assert!(
            bits_of(&fast) == bits_of(&slow),
            "stresses {r:?} round {round}"
        );
        let (a, b) = (
            m.elastic_energy(),
            with_generic_audit(|| m.elastic_energy()),
        );
        assert_eq!(
            a.to_bits(),
            b.to_bits(),
            "elastic energy {r:?} round {round}"
        );
        if m.step(60).is_err() {
            break;
        }
    }
    let broken = m.broken_mask().iter().filter(|&&b| b != 0).count();
    let damaged = m.bond_damage().iter().filter(|&&d| d > 0.0).count();
    (broken, damaged)
}

#[test]
fn box_audit_is_the_generic_audit_bit_for_bit() {
    let base = Rules {
        shear: ShearModel::MultiBody,
        var: LawVariable::Normal,
        ds: DamagedShear::SameRatio,
        fit_w: FitWeight::Binary,
        fit_u: FitUpdate::Refit,
        all_breakable: false,
        negative_ks: false,
        kind: LawKind::RdF,
    };
    let mut cases = vec![base];
    for shear in [ShearModel::MultiBodyLiteral, ShearModel::TwoBody] {
        cases.push(Rules { shear, ..base });
    }
    for var in [LawVariable::Norm, LawVariable::TensileNorm] {
        cases.push(Rules { var, ..base });
    }
    for ds in [DamagedShear::NegativeSquared, DamagedShear::NegativeOff] {
        cases.push(Rules {
            ds,
            negative_ks: true,
            ..base
        });
    }
    for fit_w in [FitWeight::Fade, FitWeight::Ultimate] {
        for fit_u in [
            FitUpdate::Refit,
            FitUpdate::Freeze,
            FitUpdate::FreezeMidstep,
        ] {
            cases.push(Rules {
                fit_w,
                fit_u,
                ..base
            });
        }
    }
    cases.push(Rules {
        all_breakable: true,
        ..base
    });
    cases.push(Rules {
        all_breakable: true,
        fit_w: FitWeight::Fade,
        fit_u: FitUpdate::Freeze,
        var: LawVariable::Norm,
        ..base
    });
    cases.push(Rules {
        kind: LawKind::RdP,
        var: LawVariable::TensileNorm,
        ..base
    });
    let (mut broke, mut damaged) = (0, 0);
    for (c, r) in cases.iter().enumerate() {
        let nz = if c % 3 == 0 { 2 } else { 1 };
        let threads = [1, 3][c % 2];
        let (b, d) = check(*r, nz, threads);
        broke += (b > 0) as usize;
        damaged += (d > 0) as usize;
    }
    // The law paths ran: most cases broke and damaged bonds.
    assert!(
        broke * 2 > cases.len(),
        "{broke} of {} cases broke bonds",
        cases.len()
    );
    assert!(
        damaged * 2 > cases.len(),
        "{damaged} of {} cases damaged bonds",
        cases.len()
    );
}
