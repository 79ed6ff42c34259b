//! Tests of the law at an integration point (src/law/point.rs, src/law/traction.rs and their C
//! API in src/capi/law.rs): the consistent tangent against a central finite difference of the
//! force at the same history and step in every phase of every law, the step warnings, the
//! traction-separation form (its 3x3 tangent and its work to separate in modes I and II), and
//! the refusals.
//!
//! The finite differences: at `u` with the nearest kink of the force (a phase limit, `u_max`,
//! the origin, `u*-hat`, and `u_prev`, where the rate is clipped at 0) at distance `gap`, the
//! step is `h = 1e-4 gap`, so `[u - 2h, u + 2h]` stays on one smooth branch. Each check asserts
//! that truncation and round-off are below 1e-7 of the tangent: the central difference at `h`
//! and at `2h` agree within 3e-8 (their difference is 3x the truncation error at `h`), and
//! `16 eps max|F| / h` (a bound of the round-off of the difference quotient) is below 1e-7 of
//! the tangent; then it asserts the tangent equals the difference at `h` within 1e-6.

// Negated comparisons are meant: a NaN must fail each check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use dlsm::capi::dlsm_status;
use dlsm::capi::law::*;
use dlsm::law::*;

/// k_n of the paper's PMMA lattice (N/m).
const KN: f64 = 2.204e5;
/// The step of the implicit host's time integration (s), the one of the issue's report.
const DT: f64 = 1e-8;

fn law(kind: LawKind, window: f64) -> CohesiveLaw {
    let mut rate = match kind {
        LawKind::RdP => RateParams::paper_rdp(),
        _ => RateParams::paper_rdf(),
    };
    rate.window = window;
    CohesiveLaw::from_material(kind, KN, &MaterialLawInputs::pmma(), rate).unwrap()
}

/// The laws checked: every kind, RD-F also with a rate window longer and shorter than DT.
fn laws() -> Vec<(&'static str, CohesiveLaw)> {
    vec![
        ("RI", law(LawKind::Ri, 0.0)),
        ("RD-P", law(LawKind::RdP, 0.0)),
        ("RD-F", law(LawKind::RdF, 0.0)),
        ("RD-F window 10 dt", law(LawKind::RdF, 10.0 * DT)),
        ("RD-F window dt/2", law(LawKind::RdF, 0.5 * DT)),
    ]
}

/// The record after pulling a virgin bond to `u_end` in steps of `du` at the step DT (the
/// first step shorter, so that the last ones are `du`).
fn pulled(law: &CohesiveLaw, u_end: f64, du: f64) -> BondState {
    let mut s = BondState::default();
    let n = (u_end / du).ceil() as usize;
    for k in 0..n {
        s = law.eval(&s, u_end - (n - 1 - k) as f64 * du, DT).state;
    }
    s
}

/// Check `tangent(u)` against the central difference of `force` at `u` (module docs).
fn check_fd(what: &str, force: impl Fn(f64) -> f64, tangent: f64, u: f64, gap: f64) {
    let h = 1e-4 * gap;
    let fd = |h: f64| (force(u + h) - force(u - h)) / (2.0 * h);
    let (d1, d2) = (fd(h), fd(2.0 * h));
    // Relative to the tangent; where it is 0 (RI's flat phase II), relative to k_n.
    let scale = if tangent != 0.0 { tangent.abs() } else { KN };
    let fmax = [u - 2.0 * h, u, u + 2.0 * h]
        .iter()
        .map(|&x| force(x).abs())
        .fold(0.0, f64::max);
    let roundoff = 16.0 * f64::EPSILON * fmax / h;
    assert!(
        roundoff < 1e-7 * scale,
        "{what}: round-off bound {roundoff:e} not below 1e-7 of {tangent:e}"
    );
    assert!(
        (d2 - d1).abs() < 3e-8 * scale,
        "{what}: FD at h and 2h differ by {:e} of the tangent (truncation)",
        (d2 - d1).abs() / scale
    );
    let err = (tangent - d1).abs() / scale;
    assert!(
        err < 1e-6,
        "{what}: tangent {tangent:e} vs FD {d1:e}, relative {err:e}"
    );
}

#[test]
fn consistent_tangent_equals_central_difference_in_every_phase() {
    for (name, law) in laws() {
        let p = *law.params();
        let us = p.u_ult;
        let (u1, u2) = (p.delta1 * us, p.delta2 * us);
        // Steps of du at DT: 10 m/s, where RD-F's k_red-hat is 2.0 k_red and its u*-hat
        // 1.004 u*, RD-P's u*-hat 1.6 u*.
        let du = 1e-7;
        let eval = |old: &BondState, u: f64| {
            law.eval_point(old, u, DT, TangentKind::Consistent, f64::INFINITY)
                .unwrap()
        };
        let mut cases: Vec<(&str, BondState, f64, Phase)> = Vec::new();
        // Phase I: rate-independent.
        let s = pulled(&law, 0.2 * us, du);
        cases.push(("linear", s, 0.2 * us + du, Phase::Linear));
        // Phase II (hardening): RD-F's slope moves with the rate.
        let s = pulled(&law, 0.5 * (u1 + u2), du);
        cases.push(("hardening", s, 0.5 * (u1 + u2) + du, Phase::Hardening));
        // Phase III (softening): u*-hat and k_red-hat move with the rate.
        let s = pulled(&law, 0.75 * us, du);
        cases.push(("softening", s, 0.75 * us + du, Phase::Softening));
        // Unloading, then reloading on the secant (opening again below u_max).
        let s = pulled(&law, 0.75 * us, du);
        cases.push(("unloading", s, 0.6 * us, Phase::Unloading));
        let s2 = law.eval(&s, 0.5 * us, DT).state;
        cases.push(("reloading", s2, 0.5 * us + du, Phase::Unloading));
        for (what, old, u, phase) in cases {
            let r = eval(&old, u);
            assert_eq!(r.phase, phase, "{name} {what}");
            assert!(!r.eval.broke_now, "{name} {what}");
            // The nearest kink: u_prev (rate clip), the phase limits, u_max, u*-hat.
            let uh = law.u_ult_hat(r.eval.rate);
            let gap = [old.u_prev, u1, u2, old.u_max, uh, 0.0]
                .iter()
                .map(|&k| (u - k).abs())
                .filter(|&d| d > 0.0)
                .fold(f64::INFINITY, f64::min);
            let f = |x: f64| law.eval(&old, x, DT).force;
            check_fd(&format!("{name} {what}"), f, r.tangent, u, gap);
            // eval_point is eval, bit for bit.
            let e = law.eval(&old, u, DT);
            assert_eq!(r.eval, e);
            if phase == Phase::Unloading {
                assert_eq!(r.tangent, old.f_max / old.u_max, "{name} {what}");
            }
        }
        // The rate-dependent laws' tangent is not the fixed-rate slope where the rate counts.
        if name.starts_with("RD-F") {
            let s = pulled(&law, 0.75 * us, du);
            let e = law.eval(&s, 0.75 * us + du, DT);
            let fixed = law.eval_with_rate(&s, 0.75 * us + du, e.rate).tangent;
            assert!(
                (e.tangent - fixed).abs() > 0.01 * fixed.abs(),
                "{name}: the rate's part is missing ({} vs {fixed})",
                e.tangent
            );
        }
        // Compression and broken: exact.
        let s = pulled(&law, 0.75 * us, du);
        let r = eval(&s, -0.1 * us);
        assert_eq!(
            (r.phase, r.tangent, r.eval.force),
            (Phase::Compression, KN, KN * (-0.1 * us))
        );
        let broken = pulled(&law, 2.0 * us, du);
        assert_eq!(broken.broken, 1, "{name}");
        let r = eval(&broken, 0.5 * us);
        assert_eq!(
            (r.phase, r.tangent, r.eval.force),
            (Phase::Broken, 0.0, 0.0)
        );
        let f = |x: f64| law.eval(&broken, x, DT).force;
        assert_eq!(f(0.5 * us + 1e-9) - f(0.5 * us - 1e-9), 0.0);
    }
}

#[test]
fn rdf_consistent_tangent_is_the_finite_difference_the_issue_reported() {
    // The issue's report: at dt = 1e-8 s a finite difference gives 25-68 k_n where the old
    // output gave 1.1-1.3 k_n (RD-F hardening at high rate). Now the output is the difference.
    let law = law(LawKind::RdF, 0.0);
    let p = *law.params();
    let u = 0.45 * p.u_ult;
    let s = pulled(&law, u, 1e-7);
    let e = law.eval(&s, u + 1e-7, DT);
    let fd = (law.eval(&s, u + 1e-7 + 1e-12, DT).force - law.eval(&s, u + 1e-7 - 1e-12, DT).force)
        / 2e-12;
    assert!(e.tangent > 5.0 * KN, "tangent {} k_n", e.tangent / KN);
    assert!(
        ((e.tangent - fd) / fd).abs() < 1e-5,
        "{} vs {fd}",
        e.tangent
    );
}

fn rdf_slope_at_fixed_rate(law: &CohesiveLaw, s: &BondState, u: f64) -> f64 {
    let rate = law.eval(s, u, DT).rate;
    law.eval_with_rate(s, u, rate).tangent
}

#[test]
fn tangent_kinds() {
    let law = law(LawKind::RdF, 0.0);
    let us = law.params().u_ult;
    let s = pulled(&law, 0.75 * us, 1e-7);
    let u = 0.75 * us + 1e-7;
    let get = |k| law.eval_point(&s, u, DT, k, f64::INFINITY).unwrap();
    let (el, se, co) = (
        get(TangentKind::Elastic),
        get(TangentKind::Secant),
        get(TangentKind::Consistent),
    );
    assert_eq!(el.tangent, KN);
    assert_eq!(se.tangent, se.eval.force / u);
    assert_eq!(co.tangent, co.eval.tangent);
    // At a fixed step a larger opening is a larger rate, which raises RD-F's force more than
    // softening lowers it: the consistent tangent is positive where the rate-blind slope is
    // negative.
    assert!(co.tangent > 0.0, "softening: {}", co.tangent);
    assert!(rdf_slope_at_fixed_rate(&law, &s, u) < 0.0);
    assert!(se.tangent > 0.0 && se.tangent < KN);
    // The same force and history whatever the tangent.
    assert_eq!(
        (el.eval.force, el.eval.state),
        (co.eval.force, co.eval.state)
    );
}

#[test]
fn step_warnings_and_suggested_ratio() {
    let rdf = law(LawKind::RdF, 0.0);
    let us = rdf.params().u_ult;
    let du = 1e-7;
    let s = pulled(&rdf, 0.75 * us, du);
    // The same rate again: no warning.
    let r = rdf
        .eval_point(&s, 0.75 * us + du, DT, TangentKind::Consistent, 0.5)
        .unwrap();
    assert_eq!((r.flags.0, r.dt_ratio), (0, 1.0));
    assert!(r.rate_jump < 1e-6, "{}", r.rate_jump);
    // 1.5 times the rate (10 -> 15 m/s, r_ref = 5 m/s): a jump of 0.5 of the old rate.
    let r = rdf
        .eval_point(&s, 0.75 * us + 1.5 * du, DT, TangentKind::Consistent, 0.25)
        .unwrap();
    assert!(r.flags.has(PointFlags::RATE_JUMP), "{r:?}");
    assert!((r.rate_jump - 0.5).abs() < 1e-6, "{}", r.rate_jump);
    assert!((r.dt_ratio - 0.5).abs() < 1e-6, "{}", r.dt_ratio);
    // Off with an infinite limit; never for RI, whose force ignores the rate.
    let r = rdf
        .eval_point(
            &s,
            0.75 * us + 1.5 * du,
            DT,
            TangentKind::Consistent,
            f64::INFINITY,
        )
        .unwrap();
    assert_eq!(r.flags.0, 0);
    let ri = law(LawKind::Ri, 0.0);
    let sr = pulled(&ri, 0.75 * us, du);
    let r = ri
        .eval_point(
            &sr,
            0.75 * us + 10.0 * du,
            DT,
            TangentKind::Consistent,
            0.01,
        )
        .unwrap();
    assert_eq!((r.flags.0, r.rate_jump), (0, 0.0));
    // Not where the rate does not set the force (phase I).
    let s1 = pulled(&rdf, 0.1 * us, du);
    let r = rdf
        .eval_point(&s1, 0.1 * us + 10.0 * du, DT, TangentKind::Consistent, 0.01)
        .unwrap();
    assert_eq!(r.flags.0, 0);
    // From rest through phases I, II into III in one step: two kinks crossed.
    let r = ri
        .eval_point(
            &BondState::default(),
            0.75 * us,
            DT,
            TangentKind::Consistent,
            1.0,
        )
        .unwrap();
    assert_eq!(r.phases_crossed, 2);
    assert!(r.flags.has(PointFlags::PHASES_CROSSED));
    assert_eq!(r.dt_ratio, 0.5);
    // Through everything to breaking: three, ratio 1/3.
    let r = ri
        .eval_point(
            &BondState::default(),
            1.5 * us,
            DT,
            TangentKind::Consistent,
            1.0,
        )
        .unwrap();
    assert_eq!((r.phases_crossed, r.phase), (3, Phase::Broken));
    assert!((r.dt_ratio - 1.0 / 3.0).abs() < 1e-15);
    // One kink is fine.
    let r = ri
        .eval_point(
            &BondState::default(),
            0.4 * us,
            DT,
            TangentKind::Consistent,
            1.0,
        )
        .unwrap();
    assert_eq!((r.phases_crossed, r.flags.0, r.dt_ratio), (1, 0, 1.0));
    // A huge jump is capped at the smallest ratio.
    let r = rdf
        .eval_point(&s, 0.75 * us + 50.0 * du, DT, TangentKind::Consistent, 0.01)
        .unwrap();
    assert_eq!(r.dt_ratio, 0.1);
}

#[test]
fn bad_steps_and_limits_are_refused() {
    let law = law(LawKind::RdF, 0.0);
    let s = BondState::default();
    let us = law.params().u_ult;
    for dt in [0.0, -1e-8, f64::NAN, f64::INFINITY, 5e-324, 1e-310] {
        let e = law
            .eval_point(&s, 0.1 * us, dt, TangentKind::Consistent, 1.0)
            .unwrap_err();
        assert!(e.message.contains("dt"), "{dt}: {}", e.message);
    }
    // The rate beyond the law's range (the force would overflow).
    let e = law
        .eval_point(&s, 1e-3, 1e-300, TangentKind::Consistent, 1.0)
        .unwrap_err();
    assert!(e.message.contains("rate"), "{}", e.message);
    // A force that overflows.
    let e = law
        .eval_point(&s, 1e306, 1.0, TangentKind::Consistent, 1.0)
        .unwrap_err();
    assert!(e.message.contains("overflow"), "{}", e.message);
    for lim in [0.0, -1.0, f64::NAN] {
        assert!(law
            .eval_point(&s, 0.1 * us, DT, TangentKind::Consistent, lim)
            .is_err());
    }
    let bad = BondState {
        broken: 2,
        ..BondState::default()
    };
    assert!(law
        .eval_point(&bad, 0.1 * us, DT, TangentKind::Consistent, 1.0)
        .is_err());
    for d in [
        [f64::NAN, 0.0, 0.0],
        [0.0, f64::INFINITY, 0.0],
        [1e300, 1e300, 1e300],
    ] {
        assert!(law
            .eval_traction(&s, d, DT, TangentKind::Consistent, 1.0)
            .is_err());
    }
}

// ---- traction-separation form -----------------------------------------------------------

/// A law in traction units for cohesive elements: k_n = E / l* (Pa/m), so its work to break is
/// Eq. 12's G_f (J/m^2).
fn cohesive(kind: LawKind) -> (CohesiveLaw, f64) {
    let m = MaterialLawInputs::pmma();
    let rate = RateParams::paper_rdf();
    let law = CohesiveLaw::from_material(kind, m.e / m.l_star, &m, rate).unwrap();
    (law, m.gf)
}

/// Open along the unit direction `dir` in steps of `du` at the step `dt` from a virgin record
/// until it breaks; the work of the traction over the path (trapezoid).
fn separate(law: &CohesiveLaw, dir: [f64; 3], du: f64, dt: f64) -> f64 {
    let mut s = BondState::default();
    let (mut w, mut t_prev) = (0.0, [0.0; 3]);
    for k in 1..10_000_000u64 {
        let a = k as f64 * du;
        let d = [a * dir[0], a * dir[1], a * dir[2]];
        let r = law
            .eval_traction(&s, d, dt, TangentKind::Consistent, f64::INFINITY)
            .unwrap();
        for i in 0..3 {
            w += 0.5 * (t_prev[i] + r.traction[i]) * du * dir[i];
        }
        s = r.point.eval.state;
        t_prev = r.traction;
        if r.point.eval.broke_now {
            return w;
        }
    }
    panic!("no separation");
}

#[test]
fn work_to_separate_in_modes_i_and_ii_is_gf() {
    let (ri, gf) = cohesive(LawKind::Ri);
    let du = ri.params().u_ult / 20000.0;
    let c = std::f64::consts::FRAC_1_SQRT_2;
    for (mode, dir) in [
        ("I", [1.0, 0.0, 0.0]),
        ("II (t1)", [0.0, 1.0, 0.0]),
        ("II (t2)", [0.0, 0.0, 1.0]),
        ("mixed", [c, 0.5, 0.5]),
    ] {
        let w = separate(&ri, dir, du, 1e-6);
        assert!(
            ((w - gf) / gf).abs() < 0.01,
            "mode {mode}: {w} J/m^2 vs G_f {gf}"
        );
    }
    // RD-F at a constant rate: the rate's work to break in every mode.
    let (rdf, _) = cohesive(LawKind::RdF);
    let rate = 10.0;
    let want = rdf.work_to_break(rate);
    assert!(want > 1.2 * gf);
    for dir in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        let w = separate(&rdf, dir, du, du / rate);
        assert!(((w - want) / want).abs() < 0.01, "{w} vs {want}");
    }
}

#[test]
fn traction_tangent_equals_central_difference() {
    for (name, law) in laws() {
        let us = law.params().u_ult;
        let du = 1e-7;
        // Opening directions: mixed, and with the effective opening in phases I, II, III.
        let dir = [0.8, 0.36, -0.48];
        for (what, lam) in [
            ("linear", 0.2 * us),
            ("hardening", 0.45 * us),
            ("softening", 0.75 * us),
        ] {
            let old = pulled(&law, lam, du);
            let lam1 = lam + du;
            let d = [lam1 * dir[0], lam1 * dir[1], lam1 * dir[2]];
            let r = law
                .eval_traction(&old, d, DT, TangentKind::Consistent, f64::INFINITY)
                .unwrap();
            assert!((r.opening - lam1).abs() < 1e-15 * lam1);
            let kmax = r
                .tangent
                .iter()
                .flatten()
                .fold(0.0f64, |a, &b| a.max(b.abs()));
            let h = 1e-4 * du;
            for j in 0..3 {
                let at = |x: f64| {
                    let mut dd = d;
                    dd[j] += x;
                    law.eval_traction(&old, dd, DT, TangentKind::Consistent, f64::INFINITY)
                        .unwrap()
                        .traction
                };
                let (p, m) = (at(h), at(-h));
                let (p2, m2) = (at(2.0 * h), at(-2.0 * h));
                for i in 0..3 {
                    let fd = (p[i] - m[i]) / (2.0 * h);
                    let fd2 = (p2[i] - m2[i]) / (4.0 * h);
                    assert!((fd - fd2).abs() < 3e-8 * kmax, "{name} {what} truncation");
                    let err = (r.tangent[i][j] - fd).abs() / kmax;
                    assert!(
                        err < 1e-6,
                        "{name} {what}: K[{i}][{j}] = {:e} vs FD {fd:e} ({err:e} of max)",
                        r.tangent[i][j]
                    );
                }
            }
        }
        // Compression: penalty k_n, the shear on the history's damaged secant, exact.
        let old = pulled(&law, 0.75 * us, du);
        let d = (old.f_max / old.u_max) / KN;
        let r = law
            .eval_traction(
                &old,
                [-0.1 * us, 0.2 * us, 0.0],
                DT,
                TangentKind::Consistent,
                1.0,
            )
            .unwrap();
        assert_eq!(r.point.phase, Phase::Compression);
        assert_eq!(r.traction, [KN * (-0.1 * us), d * KN * (0.2 * us), 0.0]);
        assert_eq!(r.tangent[0][0], KN);
        assert_eq!(
            (r.tangent[1][1], r.tangent[2][2], r.tangent[0][1]),
            (d * KN, d * KN, 0.0)
        );
        // No damage from compression: the history maximum is kept.
        assert_eq!(
            (r.point.eval.state.u_max, r.point.eval.state.f_max),
            (old.u_max, old.f_max)
        );
    }
}

#[test]
fn traction_opening_is_the_lattice_norm_reading() {
    use dlsm::fracture::{law_variable, LawVariable};
    let (law, _) = cohesive(LawKind::Ri);
    let us = law.params().u_ult;
    let s = BondState::default();
    for d in [
        [0.1, 0.2, 0.05],
        [0.0, 0.3, 0.1],
        [-0.1, 0.2, 0.3],
        [0.3, 0.0, 0.0],
    ] {
        let d = [d[0] * us, d[1] * us, d[2] * us];
        let r = law
            .eval_traction(&s, d, DT, TangentKind::Consistent, f64::INFINITY)
            .unwrap();
        let k = dlsm::springs::BondKinematics {
            un: d[0],
            us: [0.0, d[1], d[2]],
        };
        let want = law_variable(LawVariable::Norm, &k);
        if d[0] != 0.0 {
            assert!((r.opening - want).abs() <= 1e-15 * want.abs(), "{d:?}");
        } else {
            // Pure mode II: dn = 0 counts as opening here (the lattice reads u_n = 0).
            assert!((r.opening - (d[1] * d[1] + d[2] * d[2]).sqrt()).abs() < 1e-15 * us);
        }
    }
}

// ---- C API ------------------------------------------------------------------------------

fn c_law() -> *mut dlsm_law {
    let rate = dlsm_rate_params {
        udot_ref_u: 40.0,
        udot_ref_k: 5.0,
        eta: 4.0,
        xi: 0.2,
        window: 0.0,
    };
    let mut law: *mut dlsm_law = std::ptr::null_mut();
    let st = unsafe {
        dlsm_law_new_from_material(
            3, KN, 3.09e9, 75e6, 300.0, 1e-4, 0.0, 0.536, &rate, &mut law,
        )
    };
    assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
    law
}

fn point_result() -> dlsm_law_point_result {
    let mut r: dlsm_law_point_result = unsafe { std::mem::zeroed() };
    r.struct_size = std::mem::size_of::<dlsm_law_point_result>();
    r
}

#[test]
fn c_point_matches_rust_and_refuses_bad_calls() {
    use dlsm_status::*;
    let claw = c_law();
    let rust = law(LawKind::RdF, 0.0);
    let us = rust.params().u_ult;
    let old = pulled(&rust, 0.75 * us, 1e-7);
    let u = 0.75 * us + 1e-7;
    let want = rust
        .eval_point(&old, u, DT, TangentKind::Consistent, 0.5)
        .unwrap();
    let mut r = point_result();
    let mut st = old;
    // In place: new_state is old.
    let s = unsafe { dlsm_law_eval_point(claw, &st, u, DT, 2, 0.5, &mut st, &mut r) };
    assert_eq!(s, DLSM_STATUS_OK);
    assert_eq!(st, want.eval.state);
    assert_eq!(
        (r.force, r.tangent, r.secant, r.rate),
        (
            want.eval.force,
            want.tangent,
            want.eval.secant,
            want.eval.rate
        )
    );
    assert_eq!((r.phase, r.flags, r.broke_now, r.dt_ratio), (3, 0, 0, 1.0));
    // dlsm_law_eval's tangent is the same consistent tangent.
    let (mut f, mut sec, mut tan, mut ns, mut broke) = (0.0, 0.0, 0.0, old, 0i32);
    let s = unsafe {
        dlsm_law_eval(
            claw, &old, u, DT, &mut f, &mut sec, &mut tan, &mut ns, &mut broke,
        )
    };
    assert_eq!(s, DLSM_STATUS_OK);
    assert_eq!(tan, want.tangent);

    // Refusals write nothing.
    let call = |u: f64, dt: f64, kind: i32, lim: f64, r: &mut dlsm_law_point_result| {
        let mut ns = BondState::default();
        let s = unsafe { dlsm_law_eval_point(claw, &old, u, dt, kind, lim, &mut ns, r) };
        if s != DLSM_STATUS_OK {
            assert_eq!(ns, BondState::default());
        }
        s
    };
    let mut r = point_result();
    for dt in [5e-324, 0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            call(u, dt, 2, 0.5, &mut r),
            DLSM_STATUS_INVALID_ARGUMENT,
            "dt {dt}"
        );
    }
    assert_eq!(r.force, 0.0, "untouched");
    assert_eq!(
        call(u, 1e-300, 2, 0.5, &mut r),
        DLSM_STATUS_INVALID_ARGUMENT
    );
    assert_eq!(
        call(f64::NAN, DT, 2, 0.5, &mut r),
        DLSM_STATUS_INVALID_ARGUMENT
    );
    assert_eq!(call(u, DT, 3, 0.5, &mut r), DLSM_STATUS_INVALID_ARGUMENT);
    assert_eq!(call(u, DT, -1, 0.5, &mut r), DLSM_STATUS_INVALID_ARGUMENT);
    assert_eq!(call(u, DT, 2, 0.0, &mut r), DLSM_STATUS_INVALID_ARGUMENT);
    r.struct_size -= 8;
    assert_eq!(call(u, DT, 2, 0.5, &mut r), DLSM_STATUS_INVALID_ARGUMENT);
    r.struct_size += 8;
    assert_eq!(call(u, DT, 2, f64::INFINITY, &mut r), DLSM_STATUS_OK);
    unsafe {
        let mut ns = BondState::default();
        assert_eq!(
            dlsm_law_eval_point(claw, &old, u, DT, 2, 1.0, &mut ns, std::ptr::null_mut()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(
            dlsm_law_eval_point(claw, &old, u, DT, 2, 1.0, std::ptr::null_mut(), &mut r),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(
            dlsm_law_eval_point(std::ptr::null(), &old, u, DT, 2, 1.0, &mut ns, &mut r),
            DLSM_STATUS_NULL_ARGUMENT
        );
        dlsm_law_free(claw);
    }
}

#[test]
fn c_traction_matches_rust() {
    use dlsm_status::*;
    let claw = c_law();
    let rust = law(LawKind::RdF, 0.0);
    let us = rust.params().u_ult;
    let old = pulled(&rust, 0.75 * us, 1e-7);
    let d = [0.6 * us, 0.4 * us, 0.2 * us];
    let want = rust
        .eval_traction(&old, d, DT, TangentKind::Consistent, 1.0)
        .unwrap();
    let mut r: dlsm_law_traction_result = unsafe { std::mem::zeroed() };
    r.struct_size = std::mem::size_of::<dlsm_law_traction_result>();
    let mut ns = BondState::default();
    let s = unsafe { dlsm_law_eval_traction(claw, &old, d.as_ptr(), DT, 2, 1.0, &mut ns, &mut r) };
    assert_eq!(s, DLSM_STATUS_OK);
    assert_eq!(r.traction, want.traction);
    for i in 0..3 {
        for j in 0..3 {
            assert_eq!(r.tangent[3 * i + j], want.tangent[i][j]);
        }
    }
    assert_eq!(
        (r.opening, r.force, ns),
        (want.opening, want.point.eval.force, want.point.eval.state)
    );
    unsafe {
        assert_eq!(
            dlsm_law_eval_traction(claw, &old, std::ptr::null(), DT, 2, 1.0, &mut ns, &mut r),
            DLSM_STATUS_NULL_ARGUMENT
        );
        let bad = [f64::NAN, 0.0, 0.0];
        assert_eq!(
            dlsm_law_eval_traction(claw, &old, bad.as_ptr(), DT, 2, 1.0, &mut ns, &mut r),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        assert_eq!(
            dlsm_law_eval_traction(claw, &old, d.as_ptr(), 5e-324, 2, 1.0, &mut ns, &mut r),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        dlsm_law_free(claw);
    }
}

/// Every combination of hostile values (NaN, infinities, zeros, subnormals, huge and tiny
/// numbers) for the openings, the step, the rate limit and the record: a status, never a
/// panic (DLSM_STATUS_INTERNAL), and finite outputs whenever the call succeeds.
#[test]
fn hostile_inputs_return_a_status_and_finite_outputs() {
    use dlsm_status::*;
    let hostile = [
        f64::NAN,
        f64::INFINITY,
        -f64::INFINITY,
        0.0,
        -0.0,
        5e-324,
        f64::MIN_POSITIVE,
        1e-300,
        1e-12,
        3e-6,
        -3e-6,
        1e-3,
        1.0,
        1e300,
        f64::MAX,
        -f64::MAX,
    ];
    let claw = c_law();
    let rust = law(LawKind::RdF, 0.0);
    let us = rust.params().u_ult;
    let records = [
        BondState::default(),
        pulled(&rust, 0.5 * us, 1e-7),
        pulled(&rust, 0.9 * us, 1e-7),
        pulled(&rust, 2.0 * us, 1e-7),
        BondState {
            u_prev: 1e300,
            u_max: 1e300,
            f_max: 1e300,
            rate: 1e300,
            broken: 0,
            past_peak: 1,
        },
        BondState {
            rate: f64::NAN,
            ..BondState::default()
        },
    ];
    let (mut ok, mut refused) = (0, 0);
    for old in &records {
        for &u in &hostile {
            for &dt in &hostile {
                for (k, &lim) in [0.5, f64::INFINITY, f64::NAN, 0.0].iter().enumerate() {
                    let mut r = point_result();
                    let mut ns = BondState::default();
                    let s = unsafe {
                        dlsm_law_eval_point(claw, old, u, dt, (k % 3) as i32, lim, &mut ns, &mut r)
                    };
                    assert_ne!(s, DLSM_STATUS_INTERNAL, "u {u} dt {dt} lim {lim} {old:?}");
                    if s == DLSM_STATUS_OK {
                        ok += 1;
                        for v in [
                            r.force,
                            r.tangent,
                            r.secant,
                            r.rate,
                            r.dt_ratio,
                            r.rate_jump,
                        ] {
                            assert!(v.is_finite(), "u {u} dt {dt}: {r:?}");
                        }
                    } else {
                        refused += 1;
                    }
                    let d = [u, 0.5 * u, -dt];
                    let mut t: dlsm_law_traction_result = unsafe { std::mem::zeroed() };
                    t.struct_size = std::mem::size_of::<dlsm_law_traction_result>();
                    let s = unsafe {
                        dlsm_law_eval_traction(claw, old, d.as_ptr(), dt, 2, lim, &mut ns, &mut t)
                    };
                    assert_ne!(s, DLSM_STATUS_INTERNAL, "opening {d:?} dt {dt} {old:?}");
                    if s == DLSM_STATUS_OK {
                        assert!(
                            t.traction.iter().chain(&t.tangent).all(|v| v.is_finite()),
                            "opening {d:?} dt {dt}: {t:?}"
                        );
                    }
                }
            }
        }
    }
    assert!(ok > 100 && refused > 100, "ok {ok}, refused {refused}");
    unsafe { dlsm_law_free(claw) };
}
