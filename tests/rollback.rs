//! A step call that goes unstable leaves the lattice exactly as it found it: every query
//! equals its value before the call, bit for bit; a further step is refused until a setter
//! changes something; and the run then goes on as one that never failed.

mod common;

use dlsm::capi::dlsm_status;
use dlsm::model::FailureReason;
use dlsm::*;

const D: f64 = 1e-4;

/// A 24 x 14 x 2 PMMA block, RD-F, fracture on, every bond breakable, a 6 d edge notch on its
/// centre plane, top and bottom rows pulled apart at 3 m/s each.
fn block(payback: bool) -> Model {
    let (nx, ny, nz) = (24usize, 14usize, 2usize);
    let lat = Lattice::new_box(nx, ny, nz, D).unwrap();
    let mut m = Model::new(lat, Material::pmma(), AlphaConvention::Model).unwrap();
    let ymid = 0.5 * (ny - 1) as f64 * D;
    m.cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [6.0 * D, 0.0, 1.0])
        .unwrap();
    m.set_breakable(Breakable::All).unwrap();
    if payback {
        m.set_damaged_shear(DamagedShear::NegativeOff);
        m.set_energy_payback(true);
    }
    common::set_pmma_rdf(&mut m);
    m.set_fracture(true).unwrap();
    common::pull_y_faces(&mut m, 3.0);
    // A step whose time does not come back from (t + dt) - dt.
    m.set_dt(0.4567 * m.critical_dt()).unwrap();
    m
}

/// Every query of the state, each printed exactly (`{:?}` of an f64 reads back to its bits).
fn snapshot(m: &mut Model) -> Vec<(&'static str, String)> {
    let e = m.energies();
    vec![
        ("positions", format!("{:?}", m.positions())),
        ("displacements", format!("{:?}", m.displacements())),
        ("velocities", format!("{:?}", m.velocities())),
        ("broken mask", format!("{:?}", m.broken_mask())),
        ("broken-bond log", format!("{:?}", m.broken_log())),
        ("fit weights", format!("{:?}", m.fit_weights())),
        ("law records", format!("{:?}", m.bond_records())),
        ("damage", format!("{:?}", m.damage())),
        ("energies and audit", format!("{e:?}")),
        ("energy created", format!("{:?}", m.energy_created())),
        (
            "payback",
            format!("{:?} {:?}", m.energy_paid_back(), m.energy_debt()),
        ),
        ("time", format!("{:?}", m.time())),
        ("steps", format!("{}", m.steps_taken())),
        ("strains", format!("{:?}", m.strains())),
        ("internal forces", format!("{:?}", m.internal_forces())),
        ("bond energies", format!("{:?}", m.bond_energies())),
    ]
}

fn assert_same(a: &[(&str, String)], b: &[(&str, String)], what: &str) {
    for ((name, x), (_, y)) in a.iter().zip(b) {
        assert!(x == y, "{what}: {name} differs");
    }
}

/// The particle nearest `x`.
fn nearest(m: &Model, x: [f64; 3]) -> usize {
    let d2 = |p: &[f64; 3]| (0..3).map(|a| (p[a] - x[a]).powi(2)).sum::<f64>();
    (0..m.num_particles())
        .min_by(|&a, &b| d2(&m.positions()[a]).total_cmp(&d2(&m.positions()[b])))
        .unwrap()
}

/// A force on a particle ahead of the notch tip that tears the block open and the particle out
/// (a displacement jump) some two hundred steps later.
fn tearing_force(m: &Model) -> (usize, [f64; 3]) {
    let p = nearest(m, [10.0 * D, 6.0 * D, 0.0]);
    let dt = m.dt();
    // Free, it would move 0.1 spacing in one step after 6 steps of acceleration.
    let f = 0.1 * D * m.micro().mass / (6.0 * dt * dt);
    (p, [0.0, f, 0.0])
}

#[test]
fn a_failed_call_restores_the_state_refuses_steps_and_the_run_goes_on_as_one_that_never_failed() {
    for payback in [false, true] {
        let mut m = block(payback);
        m.step(150).unwrap();
        let broken_before = m.num_broken();
        let (p, f) = tearing_force(&m);
        m.set_external_force(p, f).unwrap();
        // The run that never fails, from here.
        let mut never = m.clone();
        let before = snapshot(&mut m);
        let steps0 = m.steps_taken();

        // The same run one step per call shows where it fails and that bonds break first.
        let mut one = m.clone();
        let (fail_at, broken_then) = loop {
            match one.step(1) {
                Ok(()) => assert!(one.steps_taken() < steps0 + 1000, "no instability"),
                Err(e) => {
                    assert_eq!(e.kind, ErrorKind::Numerical);
                    break (one.steps_taken() + 1, one.num_broken());
                }
            }
        };
        assert!(fail_at > steps0 + 5, "it fails in the call's first steps");
        assert!(
            broken_then > broken_before,
            "no bond broke in the steps before the failure: the test misses the break rollback"
        );

        let err = m.step(1000).unwrap_err();
        assert_eq!(err.kind, ErrorKind::Numerical);
        assert!(
            err.message.contains(&format!("step {fail_at} ")),
            "{}",
            err.message
        );
        let fl = m.last_failure().expect("a failure is recorded");
        assert_eq!(fl.step, fail_at);
        assert_eq!(fl.reason, FailureReason::DisplacementJump);
        assert_same(&before, &snapshot(&mut m), "after the failed call");

        // Refused, with nothing changed, until a setter changes something.
        let err = m.step(1).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidState);
        assert!(err.message.contains("change something"), "{}", err.message);
        assert_same(&before, &snapshot(&mut m), "after the refused call");

        // A setter that fails changes nothing and still refuses.
        assert!(m.set_dt(f64::NAN).is_err());
        assert_eq!(m.step(1).unwrap_err().kind, ErrorKind::InvalidState);

        // Fix: a smaller force, and a smaller step; both runs get the same fix, and go on to
        // break the bonds that broke in the failed call again.
        for r in [&mut m, &mut never] {
            r.set_external_force(p, [0.0, 0.5 * f[1], 0.0]).unwrap();
            r.set_dt(0.4 * r.critical_dt()).unwrap();
        }
        let go_on = 2 * (fail_at - steps0);
        m.step(go_on).unwrap();
        never.step(go_on).unwrap();
        assert!(m.last_failure().is_none());
        assert_eq!(m.steps_taken(), steps0 + go_on);
        assert!(
            m.num_broken() > broken_before + 20,
            "the resumed run broke {} bonds",
            m.num_broken()
        );
        assert_same(
            &snapshot(&mut never),
            &snapshot(&mut m),
            "the resumed run against the run that never failed",
        );
    }
}

#[test]
fn a_non_finite_step_is_reported_and_rolled_back() {
    let mut m = block(false);
    m.step(40).unwrap();
    let p = nearest(&m, [12.0 * D, 6.0 * D, D]);
    // The acceleration overflows to infinity.
    m.set_external_force(p, [0.0, f64::MAX, 0.0]).unwrap();
    let before = snapshot(&mut m);
    let err = m.step(10).unwrap_err();
    assert_eq!(err.kind, ErrorKind::Numerical);
    let f = m.last_failure().unwrap();
    assert_eq!(f.reason, FailureReason::NonFinite);
    assert_eq!(f.step, 41);
    assert_eq!(f.time.to_bits(), m.time().to_bits());
    assert_same(&before, &snapshot(&mut m), "after the non-finite step");
}

#[test]
fn the_c_api_reports_the_failed_step_and_refuses_the_next() {
    use dlsm::capi::lattice::*;
    let ok = dlsm_status::DLSM_STATUS_OK;
    let mut lat: *mut dlsm_lattice = std::ptr::null_mut();
    unsafe {
        assert_eq!(dlsm_lattice_new_box(6, 5, 2, D, &mut lat), ok);
        let last = |lat: *mut dlsm_lattice| {
            let (mut r, mut s, mut t) = (dlsm_failure_reason::DLSM_FAILURE_NON_FINITE, 7u64, 7.0);
            assert_eq!(dlsm_lattice_last_failure(lat, &mut r, &mut s, &mut t), ok);
            (r, s, t)
        };
        assert_eq!(last(lat), (dlsm_failure_reason::DLSM_FAILURE_NONE, 0, 0.0));
        assert_eq!(dlsm_lattice_step(lat, 5), ok);
        let (mut n, mut t5) = (0usize, 0.0);
        assert_eq!(dlsm_lattice_num_particles(lat, &mut n), ok);
        assert_eq!(dlsm_lattice_time(lat, &mut t5), ok);
        // One particle thrown at 10 km/s: it moves about one spacing in the next step.
        let mut v = vec![0.0; 3 * n];
        v[3 * 7] = 1e4;
        assert_eq!(dlsm_lattice_set_velocities(lat, v.as_ptr(), n), ok);
        assert_eq!(
            dlsm_lattice_step(lat, 3),
            dlsm_status::DLSM_STATUS_NUMERICAL
        );
        let (r, s, t) = last(lat);
        assert_eq!(r, dlsm_failure_reason::DLSM_FAILURE_DISPLACEMENT_JUMP);
        assert_eq!((s, t.to_bits()), (6, t5.to_bits()));
        let mut steps = 0u64;
        assert_eq!(dlsm_lattice_steps(lat, &mut steps), ok);
        assert_eq!(steps, 5);
        assert_eq!(
            dlsm_lattice_step(lat, 1),
            dlsm_status::DLSM_STATUS_INVALID_STATE
        );
        // A setter lifts the refusal (the particle is still thrown: it fails again).
        let mut dt = 0.0;
        assert_eq!(dlsm_lattice_get_dt(lat, &mut dt), ok);
        assert_eq!(dlsm_lattice_set_dt(lat, dt), ok);
        assert_eq!(
            dlsm_lattice_step(lat, 1),
            dlsm_status::DLSM_STATUS_NUMERICAL
        );
        v[3 * 7] = 0.0;
        assert_eq!(dlsm_lattice_set_velocities(lat, v.as_ptr(), n), ok);
        assert_eq!(dlsm_lattice_step(lat, 1), ok);
        assert_eq!(last(lat).0, dlsm_failure_reason::DLSM_FAILURE_NONE);
        let null = std::ptr::null_mut();
        assert_eq!(
            dlsm_lattice_last_failure(lat, null, null as *mut u64, null as *mut f64),
            dlsm_status::DLSM_STATUS_NULL_ARGUMENT
        );
        dlsm_lattice_free(lat);
    }
}
