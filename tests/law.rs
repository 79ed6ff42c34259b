//! Tests of the cohesive bond law (src/law.rs) and its C API (src/capi/law.rs).
//!
//! The constant-rate single-bond drive below (`drive`) is the one `examples_c/law_bar.c` runs
//! through the C API: `du = u_ult / 20000`, `dt = du / rate`, `u_k = k * du` for k = 1, 2, ...
//! from a zeroed state, trapezoid work `w += 0.5 * (f_prev + f) * (u - u_prev)` including the
//! step that breaks (whose force is 0).

use dlsm::capi::dlsm_status;
use dlsm::capi::law::*;
use dlsm::law::*;
use dlsm::ErrorKind;

/// k_n of the paper's PMMA lattice (N/m). The ratios tested do not depend on it.
const KN: f64 = 2.204e5;
/// Increments per static u* in the single-bond drive.
const N_INC: f64 = 20000.0;
/// Rates of the constant-rate pulls (m/s).
const RATES: [f64; 5] = [0.1, 1.0, 10.0, 40.0, 100.0];

fn pmma(kind: LawKind) -> CohesiveLaw {
    let rate = match kind {
        LawKind::RdP => RateParams::paper_rdp(),
        _ => RateParams::paper_rdf(),
    };
    CohesiveLaw::from_material(kind, KN, &MaterialLawInputs::pmma(), rate).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[derive(Debug)]
struct Drive {
    work: f64,
    u_break: f64,
    increments: u64,
}

/// Pull a virgin bond at the constant rate `rate` until it breaks (see the module docs).
fn drive(law: &CohesiveLaw, rate: f64) -> Drive {
    let du = law.params().u_ult / N_INC;
    let dt = du / rate;
    let mut s = BondState::default();
    let (mut f_prev, mut u_prev, mut w) = (0.0f64, 0.0f64, 0.0f64);
    let mut k: u64 = 0;
    loop {
        k += 1;
        let u = k as f64 * du;
        let e = law.eval(&s, u, dt);
        assert!(rel(e.rate, rate) < 1e-6, "rate {} != {}", e.rate, rate);
        w += 0.5 * (f_prev + e.force) * (u - u_prev);
        s = e.state;
        if e.broke_now {
            assert_eq!(s.broken, 1);
            return Drive {
                work: w,
                u_break: u,
                increments: k,
            };
        }
        f_prev = e.force;
        u_prev = u;
        assert!(k < 50_000_000, "no break after {k} increments");
    }
}

#[test]
fn pmma_parameters_match_the_paper() {
    let law = pmma(LawKind::Ri);
    let p = *law.params();
    let m = MaterialLawInputs::pmma();
    println!(
        "PMMA: u* = {:.5e} m, delta1 = {:.5}, kred/kn = {:.5}, alpha = {:.5}, Gf(Eq.12) = {:.4}",
        p.u_ult,
        p.delta1,
        p.kred / p.kn,
        law.alpha_eq13(),
        law.gf_eq12(m.e, m.l_star)
    );
    assert!(rel(p.u_ult, 6.79e-6) < 5e-3, "u* = {}", p.u_ult);
    assert!((p.delta1 - 0.3575).abs() < 5e-4, "delta1 = {}", p.delta1);
    assert!(
        (p.kred / p.kn - 0.667).abs() < 1e-3,
        "kred/kn = {}",
        p.kred / p.kn
    );
    assert!(
        (law.alpha_eq13() - 0.4213).abs() < 2e-4,
        "alpha = {}",
        law.alpha_eq13()
    );
    assert!(rel(law.gf_eq12(m.e, m.l_star), 300.0) < 1e-3);
    assert_eq!(p.delta2, 0.536);
    assert_eq!(p.kn, KN);
    // Phase I ends at the tensile strain (NOTES 3): delta1 u* = (sigma_max / E) l*.
    assert!(rel(p.delta1 * p.u_ult, 75e6 / 3.09e9 * 1e-4) < 1e-12);
    // Rate-independent phase II is flat (NOTES 4): kred delta2 u* = kn delta1 u*.
    assert!(rel(p.kred * p.delta2, p.kn * p.delta1) < 1e-12);
    // Eq. 13 collapses to delta1 (1 + delta2 - delta1).
    assert!(rel(law.alpha_eq13(), p.delta1 * (1.0 + p.delta2 - p.delta1)) < 1e-12);
    // Per-bond work at rate 0 is alpha kn u*^2 / 2.
    let w0 = 0.5 * law.alpha_eq13() * p.kn * p.u_ult * p.u_ult;
    assert!(rel(law.work_to_break(0.0), w0) < 1e-12);
    assert!(rel(law.peak_force(0.0), p.kn * p.delta1 * p.u_ult) < 1e-12);
}

#[test]
fn given_delta1_solves_the_quadratic() {
    let mut m = MaterialLawInputs::pmma();
    m.delta1 = Some(0.358);
    let law = CohesiveLaw::from_material(LawKind::Ri, KN, &m, RateParams::paper_rdf()).unwrap();
    let p = *law.params();
    let s = m.sigma_max / m.e * m.l_star;
    assert_eq!(p.delta1, 0.358);
    // Eq. 14.
    assert!(rel(p.kred / p.kn, s / (p.delta2 * p.u_ult)) < 1e-12);
    // Eq. 13 in the reduced form.
    let alpha = p.delta1 * p.delta2 + s / p.u_ult * (1.0 - p.delta1);
    assert!(rel(law.alpha_eq13(), alpha) < 1e-12);
    // Eq. 12 gives back G_f.
    assert!(rel(law.gf_eq12(m.e, m.l_star), m.gf) < 1e-10);
    // Close to the derived-delta1 solution since 0.358 ~ 0.3575.
    assert!(rel(p.u_ult, pmma(LawKind::Ri).params().u_ult) < 2e-3);
}

#[test]
fn envelope_is_continuous_at_the_phase_limits() {
    for kind in [LawKind::Ri, LawKind::RdP, LawKind::RdF] {
        let law = pmma(kind);
        let p = *law.params();
        for rate in [0.0, 1.0, 10.0, 40.0, 100.0] {
            let peak = law.peak_force(rate);
            let uh = law.u_ult_hat(rate);
            for x in [p.delta1 * p.u_ult, p.delta2 * p.u_ult, p.u_ult, uh] {
                let lo = law.envelope(x * (1.0 - 1e-12), rate);
                let hi = law.envelope(x * (1.0 + 1e-12), rate);
                assert!(
                    (lo - hi).abs() < 1e-9 * peak,
                    "{kind:?} rate {rate}: jump {lo} -> {hi} at {x}"
                );
            }
            // The peak is reached at the end of phase I or II.
            let f2 = law.envelope(p.delta2 * p.u_ult, rate);
            let f1 = law.envelope(p.delta1 * p.u_ult, rate);
            assert!(rel(peak, f1.max(f2)) < 1e-12);
            assert_eq!(law.envelope(uh * 1.001, rate), 0.0);
            assert_eq!(law.envelope(-1e-6, rate), -KN * 1e-6);
            assert_eq!(law.envelope_slope(-1e-6, rate), KN);
        }
    }
}

#[test]
fn quasi_static_pull_dissipates_eq12_work() {
    let rate = 1e-9;
    for kind in [LawKind::Ri, LawKind::RdP, LawKind::RdF] {
        let law = pmma(kind);
        let p = *law.params();
        let w0 = 0.5 * law.alpha_eq13() * p.kn * p.u_ult * p.u_ult;
        let d = drive(&law, rate);
        println!(
            "{kind:?} at {rate} m/s: W = {:.6e} J, W / (alpha kn u*^2 / 2) = {:.6}, \
             u_break / u* = {:.6}, {} increments",
            d.work,
            d.work / w0,
            d.u_break / p.u_ult,
            d.increments
        );
        assert!(rel(d.work, law.work_to_break(rate)) < 5e-3);
        match kind {
            // xi = 0.2 keeps RD-F's k_red-hat 1.2 % above k_red even at 1e-9 m/s
            // ((1e-9 / 5)^0.2 = 0.0115), so only RI and RD-P reach the static work here.
            LawKind::RdF => assert!(d.work > w0 * 1.005),
            _ => {
                assert!(rel(d.work, w0) < 5e-3, "{kind:?}: {} vs {}", d.work, w0);
                assert!(rel(d.u_break, p.u_ult) < 1e-3);
            }
        }
    }
}

#[test]
fn rdf_constant_rate_pulls_follow_eq15() {
    let law = pmma(LawKind::RdF);
    let p = *law.params();
    let mut last_work = 0.0;
    for rate in RATES {
        // Eq. 15, written out independently of the library.
        let uh = p.u_ult * (1.0 + (rate / 40.0f64).powf(4.0));
        let kh = p.kred * (1.0 + (rate / 5.0f64).powf(0.2));
        assert!(rel(law.u_ult_hat(rate), uh) < 1e-12);
        assert!(rel(law.kred_hat(rate), kh) < 1e-12);
        let d = drive(&law, rate);
        let wa = law.work_to_break(rate);
        println!(
            "RdF at {rate} m/s: u_break / u*-hat = {:.6}, W / W_analytic = {:.9}, W = {:.6e} J, \
             W / W_static = {:.4}, {} increments",
            d.u_break / uh,
            d.work / wa,
            d.work,
            d.work / law.work_to_break(0.0),
            d.increments
        );
        // The same figures law_bar.c prints as `single_rate = .. work_J = ..`.
        println!(
            "single_rate = {rate} work_J = {:e} u_break_m = {:e}",
            d.work, d.u_break
        );
        assert!(d.increments >= 20000);
        assert!(rel(d.u_break, uh) < 1e-3, "u_break {} vs {}", d.u_break, uh);
        assert!(rel(d.work, wa) < 1e-2, "work {} vs {}", d.work, wa);
        assert!(d.work > last_work, "work must rise with rate");
        last_work = d.work;
    }
    // Closing rates give the static values.
    assert_eq!(law.u_ult_hat(-5.0), p.u_ult);
    assert_eq!(law.kred_hat(-5.0), p.kred);
}

#[test]
fn rdp_raises_only_u_ult() {
    let law = pmma(LawKind::RdP);
    let p = *law.params();
    for rate in RATES {
        assert_eq!(law.kred_hat(rate), p.kred);
        let uh = p.u_ult * (1.0 + rate / 16.0);
        assert!(rel(law.u_ult_hat(rate), uh) < 1e-12);
        let d = drive(&law, rate);
        assert!(rel(d.u_break, uh) < 1e-3);
        assert!(rel(d.work, law.work_to_break(rate)) < 1e-2);
    }
}

#[test]
fn ri_is_rate_independent() {
    let law = pmma(LawKind::Ri);
    let p = *law.params();
    let d0 = drive(&law, 1e-9);
    for rate in RATES {
        assert_eq!(law.u_ult_hat(rate), p.u_ult);
        assert_eq!(law.kred_hat(rate), p.kred);
        let d = drive(&law, rate);
        assert!(rel(d.work, d0.work) < 1e-3);
        assert!(rel(d.u_break, d0.u_break) < 1e-3);
    }
}

#[test]
fn unload_reload_after_peak_never_heals() {
    let law = pmma(LawKind::RdF);
    let p = *law.params();
    let (u2, us) = (p.delta2 * p.u_ult, p.u_ult);
    let rate = 10.0;
    let du = us / 2000.0;
    let dt = du / rate;
    let mut s = BondState::default();
    let mut last_secant = KN;
    let step = |s: &mut BondState, u: f64, dt: f64, last_secant: &mut f64| {
        let e = law.eval(s, u, dt);
        if s.u_max > 0.0 && u > 0.0 && u < s.u_max && s.broken == 0 && !e.broke_now {
            // Below the history maximum: exactly on the damaged secant.
            let secant = s.f_max / s.u_max;
            assert_eq!(e.force, secant * u);
            assert_eq!(e.tangent, secant);
        }
        if u >= s.u_max && u > 0.0 {
            assert!(e.force <= law.envelope(u, e.rate) * (1.0 + 1e-12) + 1e-300);
        }
        // Damage never heals: the secant of the history point only falls.
        if e.state.u_max > 0.0 {
            let sec = e.state.f_max / e.state.u_max;
            assert!(sec <= *last_secant * (1.0 + 1e-12), "secant rose at {u}");
            *last_secant = sec;
        }
        *s = e.state;
        e
    };
    // Pull into softening, half-way from delta2 u* to u*.
    let ua = u2 + 0.5 * (us - u2);
    let mut u = 0.0;
    while u < ua {
        u += du;
        step(&mut s, u, dt, &mut last_secant);
    }
    assert_eq!(s.past_peak, 1);
    assert_eq!(s.broken, 0);
    let (u_max, f_max) = (s.u_max, s.f_max);
    // The history force is the rate-independent envelope at u_max (the damage).
    assert!(rel(f_max, law.envelope(u_max, 0.0)) < 1e-12);
    assert!(f_max < law.peak_force(0.0));
    // Unload to 0 and a little into compression.
    while u > -0.1 * us {
        u -= du;
        let e = step(&mut s, u, dt, &mut last_secant);
        if u < 0.0 {
            assert_eq!(e.force, KN * u);
        }
        if u > 0.0 {
            assert!(
                e.force <= f_max / u_max * u * (1.0 + 1e-12),
                "rose above the secant at {u}"
            );
        }
    }
    assert_eq!(
        (s.u_max, s.f_max),
        (u_max, f_max),
        "history kept through unloading"
    );
    // Reload quasi-statically (dt = 1e300 s: rate -> 0, below what xi = 0.2 can feel) past u_max:
    // the secant up to u_max, then the static envelope, which lies below the secant's extension
    // (softening): never above the damaged secant.
    let mut broke = false;
    while !broke {
        u += du;
        let e = step(&mut s, u, 1e300, &mut last_secant);
        if u > 0.0 && !e.broke_now {
            assert!(
                e.force <= f_max / u_max * u * (1.0 + 1e-9),
                "above the damaged secant at {u}"
            );
        }
        broke = e.broke_now;
        assert!(u < 100.0 * us);
    }
    assert!(
        rel(u, us) < 2e-3,
        "slow reload breaks at the static u*: {u} vs {us}"
    );
    // Broken for good: no tension at any u or rate, contact in compression.
    for (u, rate) in [
        (0.0, 0.0),
        (0.5 * us, 0.0),
        (0.5 * us, 1e3),
        (2.0 * us, 0.0),
        (1e-3, 1e9),
    ] {
        let e = law.eval_with_rate(&s, u, rate);
        assert_eq!(e.force, 0.0);
        assert_eq!(e.tangent, 0.0);
        assert!(!e.broke_now);
        assert_eq!(e.state.broken, 1);
    }
    let e = law.eval_with_rate(&s, -1e-7, 0.0);
    assert_eq!(e.force, -KN * 1e-7);
    assert_eq!(e.state.broken, 1);
}

#[test]
fn unload_before_peak_and_rate_drop_break() {
    let law = pmma(LawKind::RdF);
    let p = *law.params();
    // Phase I: unloading is the virgin line.
    let s = law
        .eval_with_rate(&BondState::default(), 0.5 * p.delta1 * p.u_ult, 1.0)
        .state;
    let e = law.eval_with_rate(&s, 0.25 * p.delta1 * p.u_ult, 0.0);
    assert!(rel(e.force, KN * 0.25 * p.delta1 * p.u_ult) < 1e-12);
    // Pulled beyond u* at a high rate, then held: the rate drops to 0, u*-hat falls back to u*
    // and the bond breaks (Eq. 15 is instantaneous).
    let u = 1.2 * p.u_ult;
    let s = law.eval_with_rate(&BondState::default(), u, 100.0);
    assert!(!s.broke_now && s.force > 0.0);
    let e = law.eval(&s.state, u, 1e-8);
    assert_eq!(e.rate, 0.0);
    assert!(e.broke_now);
    assert_eq!(e.force, 0.0);
    // Compression of an intact, damaged bond keeps the history.
    let e = law.eval_with_rate(&s.state, -1e-7, 0.0);
    assert_eq!(e.force, -KN * 1e-7);
    assert_eq!(
        (e.state.u_max, e.state.f_max),
        (s.state.u_max, s.state.f_max)
    );
}

#[test]
fn elastic_never_breaks() {
    let law = CohesiveLaw::elastic(KN).unwrap();
    assert_eq!(law.kind(), LawKind::Elastic);
    assert_eq!(law.u_ult_hat(100.0), f64::INFINITY);
    let mut s = BondState::default();
    for u in [1e-6, 1e-3, 1.0, -1e-3] {
        let e = law.eval(&s, u, 1e-9);
        assert_eq!(e.force, KN * u);
        assert_eq!((e.secant, e.tangent), (KN, KN));
        assert!(!e.broke_now);
        s = e.state;
        assert_eq!(s.u_prev, u);
    }
    assert!(CohesiveLaw::elastic(0.0).is_err());
}

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG, top 53 bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_states(law: &CohesiveLaw, n: usize) -> (Vec<BondState>, Vec<f64>) {
    let p = *law.params();
    let us = p.u_ult;
    let mut r = Lcg(12345);
    let mut old = Vec::with_capacity(n);
    let mut u = Vec::with_capacity(n);
    for i in 0..n {
        let u_max = if i % 7 == 0 { 0.0 } else { 1.2 * us * r.next() };
        let f_env = law.envelope(u_max, 0.0).max(law.envelope(u_max, 50.0));
        let broken = (r.next() < 0.1) as i32;
        old.push(BondState {
            u_prev: us * (1.7 * r.next() - 0.5),
            u_max,
            f_max: if broken == 1 {
                0.0
            } else {
                f_env * (0.5 + 0.5 * r.next())
            },
            rate: 50.0 * r.next(),
            broken,
            past_peak: (u_max > p.delta2 * us || broken == 1) as i32,
        });
        u.push(us * (2.0 * r.next() - 0.5));
    }
    (old, u)
}

#[test]
fn eval_batch_equals_eval_bit_for_bit() {
    let dt = 1e-8;
    for kind in [LawKind::Elastic, LawKind::Ri, LawKind::RdP, LawKind::RdF] {
        let law = match kind {
            LawKind::Elastic => CohesiveLaw::elastic(KN).unwrap(),
            k => pmma(k),
        };
        let n = 400;
        let (old, u) = random_states(&pmma(LawKind::RdF), n);
        let mut new = vec![BondState::default(); n];
        let mut force = vec![0.0; n];
        let mut tangent = vec![0.0; n];
        let mut broke = vec![0u8; n];
        law.eval_batch(
            &old,
            &u,
            dt,
            &mut new,
            &mut force,
            Some(&mut tangent),
            &mut broke,
        )
        .unwrap();
        let mut force2 = vec![0.0; n];
        let mut new2 = vec![BondState::default(); n];
        let mut broke2 = vec![0u8; n];
        law.eval_batch(&old, &u, dt, &mut new2, &mut force2, None, &mut broke2)
            .unwrap();
        let mut n_broke = 0;
        for i in 0..n {
            let e = law.eval(&old[i], u[i], dt);
            let bits = |s: &BondState| {
                (
                    s.u_prev.to_bits(),
                    s.u_max.to_bits(),
                    s.f_max.to_bits(),
                    s.broken,
                    s.past_peak,
                )
            };
            assert_eq!(force[i].to_bits(), e.force.to_bits(), "{kind:?} bond {i}");
            assert_eq!(tangent[i].to_bits(), e.tangent.to_bits());
            assert_eq!(bits(&new[i]), bits(&e.state));
            assert_eq!(broke[i], e.broke_now as u8);
            assert_eq!(force2[i].to_bits(), e.force.to_bits());
            assert_eq!(bits(&new2[i]), bits(&e.state));
            assert_eq!(broke2[i], broke[i]);
            n_broke += broke[i] as usize;
        }
        if kind != LawKind::Elastic {
            assert!(n_broke > 0, "the sample should exercise breaking");
        }
    }
}

#[test]
fn eval_batch_refuses_bad_input_and_writes_nothing() {
    let law = pmma(LawKind::RdF);
    let (old, mut u) = random_states(&law, 10);
    let mut new = vec![BondState::default(); 10];
    let mut force = vec![7.0; 10];
    let mut broke = vec![9u8; 10];
    let e = law.eval_batch(&old, &u[..9], 1e-8, &mut new, &mut force, None, &mut broke);
    assert_eq!(e.unwrap_err().kind, ErrorKind::InvalidArgument);
    let e = law.eval_batch(&old, &u, 0.0, &mut new, &mut force, None, &mut broke);
    assert_eq!(e.unwrap_err().kind, ErrorKind::InvalidArgument);
    u[9] = f64::NAN;
    let e = law.eval_batch(&old, &u, 1e-8, &mut new, &mut force, None, &mut broke);
    assert_eq!(e.unwrap_err().kind, ErrorKind::InvalidArgument);
    assert!(force.iter().all(|&f| f == 7.0) && broke.iter().all(|&b| b == 9));
    assert!(new.iter().all(|s| *s == BondState::default()));
}

#[test]
fn bad_parameters_are_refused() {
    let inv = |r: dlsm::Result<CohesiveLaw>| {
        let e = r.unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);
        e.message
    };
    let rdf = RateParams::paper_rdf();
    let mut m = MaterialLawInputs::pmma();
    m.gf = -300.0;
    inv(CohesiveLaw::from_material(LawKind::RdF, KN, &m, rdf));
    let mut m = MaterialLawInputs::pmma();
    m.e = f64::NAN;
    inv(CohesiveLaw::from_material(LawKind::RdF, KN, &m, rdf));
    // A spacing too large: the derived delta1 exceeds delta2.
    let mut m = MaterialLawInputs::pmma();
    m.l_star = 4e-4;
    let msg = inv(CohesiveLaw::from_material(LawKind::Ri, KN, &m, rdf));
    assert!(
        msg.contains("delta1 = 0.84") && msg.contains(">= delta2 = 0.536"),
        "{msg}"
    );
    assert!(msg.contains("l* = 0.4 mm"), "{msg}");
    let mut m = MaterialLawInputs::pmma();
    m.delta1 = Some(0.6);
    inv(CohesiveLaw::from_material(LawKind::Ri, KN, &m, rdf));
    // Zero reference rate for RD-F.
    let mut r0 = rdf;
    r0.udot_ref_k = 0.0;
    inv(CohesiveLaw::from_material(
        LawKind::RdF,
        KN,
        &MaterialLawInputs::pmma(),
        r0,
    ));
    let good = *pmma(LawKind::RdF).params();
    inv(CohesiveLaw::new(LawParams { rate: r0, ..good }));
    // ... which RD-P does not read, while its own reference rate must be > 0.
    assert!(CohesiveLaw::new(LawParams {
        kind: LawKind::RdP,
        rate: r0,
        ..good
    })
    .is_ok());
    let mut r1 = rdf;
    r1.udot_ref_u = 0.0;
    inv(CohesiveLaw::new(LawParams {
        kind: LawKind::RdP,
        rate: r1,
        ..good
    }));
    // delta1 >= delta2, delta2 >= 1, kn <= 0, NaN u*.
    inv(CohesiveLaw::new(LawParams {
        delta1: 0.6,
        ..good
    }));
    inv(CohesiveLaw::new(LawParams {
        delta1: 0.536,
        ..good
    }));
    inv(CohesiveLaw::new(LawParams {
        delta2: 1.0,
        ..good
    }));
    inv(CohesiveLaw::new(LawParams { kn: 0.0, ..good }));
    inv(CohesiveLaw::new(LawParams {
        u_ult: f64::NAN,
        ..good
    }));
    inv(CohesiveLaw::new(LawParams { kred: -1.0, ..good }));
    // RI ignores the rate parameters.
    assert!(CohesiveLaw::new(LawParams {
        kind: LawKind::Ri,
        rate: r0,
        ..good
    })
    .is_ok());
}

// ---- The C API, called from Rust -------------------------------------------------------

fn c_pmma_rdf() -> *mut dlsm_law {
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
    assert!(!law.is_null());
    law
}

#[test]
fn c_api_matches_rust() {
    let law = c_pmma_rdf();
    let rust = pmma(LawKind::RdF);
    unsafe {
        let (mut us, mut d1, mut alpha, mut peak) = (0.0, 0.0, 0.0, 0.0);
        let null: *mut f64 = std::ptr::null_mut();
        let st = dlsm_law_params(
            law, &mut us, &mut d1, null, null, null, &mut alpha, &mut peak,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
        assert_eq!(us, rust.params().u_ult);
        assert_eq!(d1, rust.params().delta1);
        assert_eq!(alpha, rust.alpha_eq13());
        assert_eq!(peak, rust.peak_force(0.0));
        let mut kind = dlsm_law_kind::DLSM_LAW_ELASTIC;
        assert_eq!(
            dlsm_law_get_kind(law, &mut kind),
            dlsm_status::DLSM_STATUS_OK
        );
        assert_eq!(kind, dlsm_law_kind::DLSM_LAW_RDF);
        let (mut uh, mut kh, mut w) = (0.0, 0.0, 0.0);
        assert_eq!(
            dlsm_law_rate_values(law, 40.0, &mut uh, &mut kh, null),
            dlsm_status::DLSM_STATUS_OK
        );
        assert_eq!((uh, kh), (rust.u_ult_hat(40.0), rust.kred_hat(40.0)));
        assert_eq!(
            dlsm_law_work_to_break(law, 40.0, &mut w),
            dlsm_status::DLSM_STATUS_OK
        );
        assert_eq!(w, rust.work_to_break(40.0));

        // One bond, updated in place (old == new_state), against the Rust drive.
        let d = drive(&rust, 40.0);
        let du = us / N_INC;
        let dt = du / 40.0;
        let mut s = dlsm_bond_state::default();
        assert_eq!(dlsm_law_state_init(&mut s), dlsm_status::DLSM_STATUS_OK);
        let (mut f_prev, mut u_prev, mut work) = (0.0f64, 0.0f64, 0.0f64);
        let mut k: u64 = 0;
        loop {
            k += 1;
            let u = k as f64 * du;
            let (mut f, mut broke) = (0.0, 0i32);
            let ps: *mut dlsm_bond_state = &mut s;
            let st = dlsm_law_eval(law, ps, u, dt, &mut f, null, null, ps, &mut broke);
            assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
            work += 0.5 * (f_prev + f) * (u - u_prev);
            if broke == 1 {
                break;
            }
            f_prev = f;
            u_prev = u;
        }
        assert_eq!(k, d.increments);
        assert_eq!(work.to_bits(), d.work.to_bits());

        // Rate given.
        let (mut f, mut sec, mut tan, mut ns) = (0.0, 0.0, 0.0, dlsm_bond_state::default());
        let old = dlsm_bond_state::default();
        let st = dlsm_law_eval_rate(
            law, &old, 3e-6, 10.0, &mut f, &mut sec, &mut tan, &mut ns, null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
        let e = rust.eval_with_rate(&old, 3e-6, 10.0);
        assert_eq!((f, sec, tan, ns), (e.force, e.secant, e.tangent, e.state));
        dlsm_law_free(law);
    }
}

#[test]
fn c_api_refuses_bad_calls() {
    let law = c_pmma_rdf();
    let null: *mut f64 = std::ptr::null_mut();
    unsafe {
        let mut out: *mut dlsm_law = null as _;
        let rate = dlsm_rate_params {
            udot_ref_u: 40.0,
            udot_ref_k: 5.0,
            eta: 4.0,
            xi: 0.2,
            window: 0.0,
        };
        // Out-of-range kind, NULL rate for RDF, NULL out, NaN delta1, derive with too large l*.
        let st = dlsm_law_new(7, KN, 6.8e-6, 0.35, 0.536, 1e5, &rate, &mut out);
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let st = dlsm_law_new(3, KN, 6.8e-6, 0.35, 0.536, 1e5, std::ptr::null(), &mut out);
        assert_eq!(st, dlsm_status::DLSM_STATUS_NULL_ARGUMENT);
        let st = dlsm_law_new(1, KN, 6.8e-6, 0.35, 0.536, 1e5, std::ptr::null(), null as _);
        assert_eq!(st, dlsm_status::DLSM_STATUS_NULL_ARGUMENT);
        let st = dlsm_law_new_from_material(
            1,
            KN,
            3.09e9,
            75e6,
            300.0,
            1e-4,
            f64::NAN,
            0.536,
            std::ptr::null(),
            &mut out,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let st = dlsm_law_new_from_material(
            1,
            KN,
            3.09e9,
            75e6,
            300.0,
            4e-4,
            0.0,
            0.536,
            std::ptr::null(),
            &mut out,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let mut buf = [0u8; 256];
        let mut need = 0usize;
        dlsm_law_free(std::ptr::null_mut()); // must not touch the message
        dlsm::capi::common::dlsm_last_error_message(buf.as_mut_ptr() as _, 256, &mut need);
        let msg = std::str::from_utf8(&buf[..need - 1]).unwrap();
        assert!(
            msg.starts_with("dlsm_law_new_from_material: delta1 = 0.84"),
            "{msg}"
        );
        assert!(out.is_null(), "out untouched on failure");
        // RI with NULL rate is fine.
        let st = dlsm_law_new(1, KN, 6.8e-6, 0.35, 0.536, 1e5, std::ptr::null(), &mut out);
        assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
        dlsm_law_free(out);

        // Eval: dt <= 0, NaN u, bad state; outputs untouched.
        let old = dlsm_bond_state::default();
        let (mut f, mut ns) = (
            5.0,
            dlsm_bond_state {
                u_prev: 9.0,
                ..Default::default()
            },
        );
        let st = dlsm_law_eval(law, &old, 1e-6, 0.0, &mut f, null, null, &mut ns, null as _);
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let st = dlsm_law_eval(
            law,
            &old,
            f64::NAN,
            1e-8,
            &mut f,
            null,
            null,
            &mut ns,
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let bad = dlsm_bond_state {
            broken: 2,
            ..Default::default()
        };
        let st = dlsm_law_eval(
            law, &bad, 1e-6, 1e-8, &mut f, null, null, &mut ns, null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let st = dlsm_law_eval(law, &old, 1e-6, 1e-8, null, null, null, &mut ns, null as _);
        assert_eq!(st, dlsm_status::DLSM_STATUS_NULL_ARGUMENT);
        assert_eq!((f, ns.u_prev), (5.0, 9.0));

        // Batch: in place (new_state == old) gives what separate arrays give, bit for bit,
        // flags included; a new_state that overlaps old elsewhere than exactly is refused.
        let (old, u) = random_states(&pmma(LawKind::RdF), 8);
        let mut new = [dlsm_bond_state::default(); 8];
        let mut force = [0.0f64; 8];
        let mut in_place = old.clone();
        let (mut f_in, mut t_in, mut b_in) = ([0.0f64; 8], [0.0f64; 8], [7i32; 8]);
        let st = dlsm_law_eval_batch(
            law,
            8,
            in_place.as_ptr(),
            u.as_ptr(),
            1e-8,
            in_place.as_mut_ptr(),
            f_in.as_mut_ptr(),
            t_in.as_mut_ptr(),
            b_in.as_mut_ptr(),
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
        let mut broke_any = false;
        for i in 0..8 {
            let e = pmma(LawKind::RdF).eval(&old[i], u[i], 1e-8);
            assert_eq!(in_place[i], e.state, "bond {i} in place");
            assert_eq!(f_in[i].to_bits(), e.force.to_bits());
            assert_eq!(t_in[i].to_bits(), e.tangent.to_bits());
            assert_eq!(b_in[i], e.broke_now as i32);
            broke_any |= e.broke_now;
            assert_ne!(old[i], in_place[i], "bond {i}: the record moved on");
        }
        let _ = broke_any;
        let mut shifted = [dlsm_bond_state::default(); 9];
        shifted[..8].copy_from_slice(&old);
        let st = dlsm_law_eval_batch(
            law,
            8,
            shifted.as_ptr(),
            u.as_ptr(),
            1e-8,
            shifted.as_mut_ptr().add(1),
            force.as_mut_ptr(),
            null,
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        assert_eq!(&shifted[..8], &old[..], "a refused call writes nothing");
        let st = dlsm_law_eval_batch(
            law,
            8,
            old.as_ptr(),
            u.as_ptr(),
            1e-8,
            new.as_mut_ptr(),
            u.as_ptr() as *mut f64,
            null,
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let st = dlsm_law_eval_batch(
            law,
            8,
            old.as_ptr(),
            u.as_ptr(),
            1e-8,
            new.as_mut_ptr(),
            force.as_mut_ptr(),
            force.as_mut_ptr().add(4),
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_INVALID_ARGUMENT);
        let st = dlsm_law_eval_batch(
            law,
            8,
            std::ptr::null(),
            u.as_ptr(),
            1e-8,
            new.as_mut_ptr(),
            force.as_mut_ptr(),
            null,
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_NULL_ARGUMENT);
        let st = dlsm_law_eval_batch(
            law,
            0,
            std::ptr::null(),
            std::ptr::null(),
            1e-8,
            null as _,
            null,
            null,
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
        let st = dlsm_law_eval_batch(
            law,
            8,
            old.as_ptr(),
            u.as_ptr(),
            1e-8,
            new.as_mut_ptr(),
            force.as_mut_ptr(),
            null,
            null as _,
        );
        assert_eq!(st, dlsm_status::DLSM_STATUS_OK);
        for i in 0..8 {
            let e = pmma(LawKind::RdF).eval(&old[i], u[i], 1e-8);
            assert_eq!(force[i].to_bits(), e.force.to_bits());
            assert_eq!(new[i], e.state);
        }
        let st = dlsm_law_state_init(null as _);
        assert_eq!(st, dlsm_status::DLSM_STATUS_NULL_ARGUMENT);
        dlsm_law_free(law);
    }
}

/// Along a path with random opening and closing and jumping rates, the bond's dissipation
/// (work done on it minus what its damaged secant stores) never goes negative.
#[test]
fn dissipation_is_never_negative() {
    for kind in [LawKind::Ri, LawKind::RdP, LawKind::RdF] {
        let law = pmma(kind);
        let us = law.params().u_ult;
        let mut s = BondState::default();
        let (mut u, mut f, mut w) = (0.0f64, 0.0f64, 0.0f64);
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200_000 {
            let du = us * 2e-3 * (rnd() - 0.35);
            let dt = 10f64.powf(-12.0 + 5.0 * rnd());
            let un = u + du;
            let e = law.eval(&s, un, dt);
            w += 0.5 * (f + e.force) * (un - u);
            u = un;
            f = e.force;
            s = e.state;
            let stored = if s.broken != 0 {
                0.5 * KN * u.min(0.0).powi(2)
            } else if u < 0.0 || s.u_max == 0.0 {
                0.5 * KN * u * u
            } else {
                0.5 * (s.f_max / s.u_max) * u * u.min(s.u_max) + 0.0
            };
            assert!(
                w - stored >= -1e-9 * law.work_to_break(0.0),
                "{kind:?}: dissipation {} < 0 at u = {u}",
                w - stored
            );
            if s.broken != 0 {
                break;
            }
        }
        assert_eq!(
            s.broken, 1,
            "{kind:?}: the random walk should end in a break"
        );
    }
}

/// The rate filter: an exponential average of the backward-difference rate with time constant
/// `window`. A one-step spike is attenuated by dt / window; a constant rate passes unchanged.
#[test]
fn rate_filter_averages_the_backward_difference() {
    let mut rate = RateParams::paper_rdf();
    rate.window = 1e-7;
    let law =
        CohesiveLaw::from_material(LawKind::RdF, KN, &MaterialLawInputs::pmma(), rate).unwrap();
    let dt = 1e-9;
    // A constant 0.01 m/s for 30 windows (u stays in phase I): the filtered rate reaches it.
    let mut s = BondState::default();
    let mut u = 0.0;
    for _ in 0..3000 {
        u += 0.01 * dt;
        let e = law.eval(&s, u, dt);
        s = e.state;
    }
    assert!(
        rel(s.rate, 0.01) < 1e-6,
        "filtered constant rate {}",
        s.rate
    );
    // A one-step jump of du = 1e-8 m (instantaneous rate 10 m/s) on top: attenuated by dt/window.
    let before = s.rate;
    let e = law.eval(&s, u + 1e-8, dt);
    let expect = before + (1e-8 / dt - before) * (dt / 1e-7);
    assert!(rel(e.rate, expect) < 1e-12, "{} vs {expect}", e.rate);
    assert!(e.rate < 0.2, "spike not attenuated: {}", e.rate);
    // Negative windows are refused.
    let mut bad = RateParams::paper_rdf();
    bad.window = -1.0;
    assert!(CohesiveLaw::from_material(LawKind::RdF, KN, &MaterialLawInputs::pmma(), bad).is_err());
}

/// An undamaged bond (never past delta_1 u*) is the linear spring exactly, whatever its rate and
/// however it unloads, so the step kernel may treat it as a plain spring; the first pass beyond
/// delta_1 u* ends that for good.
#[test]
fn undamaged_bond_is_exactly_the_linear_spring() {
    use dlsm::fracture::{elastic_response, law_response, BondRecord, DamagedShear, LawVariable};
    use dlsm::springs::BondKinematics;
    let ks = -0.3 * KN;
    let step = |law: &CohesiveLaw, rec: &mut BondRecord, un: f64, us: f64, dt: f64| {
        let kin = BondKinematics {
            un,
            us: [us, 0.0, -us],
        };
        let (r, broke, _, _) = law_response(
            law,
            LawVariable::Norm,
            DamagedShear::SameRatio,
            KN,
            ks,
            dt,
            &kin,
            rec,
        );
        (r, broke, elastic_response(KN, ks, &kin))
    };
    for kind in [LawKind::Ri, LawKind::RdP, LawKind::RdF] {
        let law = pmma(kind);
        let u1 = law.params().delta1 * law.params().u_ult;
        let mut rec = BondRecord::default();
        // Loading and unloading below u1 at rates from quasi-static to ~100 m/s, tension and
        // compression, normal and shear parts mixed (the law variable is their norm).
        let mut x = 12345u64;
        let mut off_by_rounding = 0;
        for k in 0..2000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let frac = ((x >> 11) as f64 / (1u64 << 53) as f64) * 1.3 - 0.3;
            let dt = [1e-6, 1e-8, 1e-10][k % 3];
            let (un, us) = (0.8 * frac * u1, 0.4 * frac.abs() * u1);
            let old = rec.state;
            let (r, broke, e) = step(&law, &mut rec, un, us, dt);
            assert!(!broke && law.undamaged(&rec.state), "{kind:?} at {frac} u1");
            assert_eq!(
                r.fnorm.to_bits(),
                e.fnorm.to_bits(),
                "{kind:?} at {frac} u1"
            );
            assert_eq!(r.shear_scale, 1.0, "{kind:?} at {frac} u1");
            // Where the secant ratio f / (k_n u) of the general branch is not 1 in floating
            // point (unloading below u_max), exactness is this branch's doing.
            let u = (un * un + 2.0 * us * us).sqrt();
            if un > 0.0 && u < old.u_max && (old.f_max / old.u_max * u) / (KN * u) != 1.0 {
                off_by_rounding += 1;
            }
        }
        assert!(
            off_by_rounding > 10,
            "{kind:?}: only {off_by_rounding} rounding cases"
        );
        // Just past u1 (in the norm): damaged from now on, also after unloading.
        step(&law, &mut rec, 1.0001 * u1, 0.0, 1e-8);
        assert!(
            !law.undamaged(&rec.state),
            "{kind:?}: still undamaged past u1"
        );
        step(&law, &mut rec, 0.5 * u1, 0.0, 1e-8);
        assert!(
            !law.undamaged(&rec.state),
            "{kind:?}: healed after unloading"
        );
    }
    // The elastic kind never leaves it.
    let el = CohesiveLaw::elastic(KN).unwrap();
    let s = el.eval(&BondState::default(), 1.0, 1e-8).state;
    assert!(el.undamaged(&s));
}

/// The stored energy of a law bond matches the force the law gives it: the linear spring while
/// undamaged, for every damaged-shear rule; once damaged, `NegativeOff` drops the (negative)
/// shear term that `SameRatio` keeps scaled by the secant ratio.
#[test]
fn stored_energy_follows_the_damaged_shear_rule() {
    use dlsm::fracture::{
        elastic_response, law_response, secant_ratio, stored_energy, BondRecord, DamagedShear,
        LawVariable,
    };
    use dlsm::springs::BondKinematics;
    let ks = -0.3 * KN;
    let law = pmma(LawKind::Ri);
    let u1 = law.params().delta1 * law.params().u_ult;
    let kin = |un: f64, us: f64| BondKinematics {
        un,
        us: [us, 0.0, -us],
    };
    let rules = [
        DamagedShear::SameRatio,
        DamagedShear::NegativeSquared,
        DamagedShear::NegativeOff,
    ];
    for ds in rules {
        let mut rec = BondRecord::default();
        // Load to 0.9 u1 and unload to 0.5 u1: undamaged, exactly the linear spring.
        for f in [0.3, 0.6, 0.9, 0.5] {
            let k = kin(f * u1, 0.2 * f * u1);
            law_response(&law, LawVariable::Norm, ds, KN, ks, 1e-8, &k, &mut rec);
            let s = stored_energy(&law, LawVariable::Norm, ds, KN, ks, &k, &rec.state);
            assert_eq!(s, elastic_response(KN, ks, &k).stored, "{ds:?} at {f} u1");
        }
        // Past u1 (the plateau), then unloaded to 0.8 u1: damaged.
        let k = kin(1.3 * u1, 0.2 * u1);
        law_response(&law, LawVariable::Norm, ds, KN, ks, 1e-8, &k, &mut rec);
        let k = kin(0.8 * u1, 0.2 * u1);
        let (r, _, _, _) = law_response(&law, LawVariable::Norm, ds, KN, ks, 1e-8, &k, &mut rec);
        let d = secant_ratio(KN, &rec.state);
        assert!(d < 0.95, "damaged: d = {d}");
        let s = stored_energy(&law, LawVariable::Norm, ds, KN, ks, &k, &rec.state);
        let normal = 0.5 * d * KN * k.un * k.un;
        let us2 = 2.0 * (0.2 * u1) * (0.2 * u1);
        let shear = match ds {
            DamagedShear::SameRatio => 0.5 * d * ks * us2,
            DamagedShear::NegativeSquared => 0.5 * d * d * ks * us2,
            DamagedShear::NegativeOff => 0.0,
        };
        assert!(
            (s - normal - shear).abs() <= 1e-12 * normal,
            "{ds:?}: stored {s}, want {normal} + {shear}"
        );
        // The force is the gradient of that energy at this state (RI: no rate boost).
        let expect_scale = match ds {
            DamagedShear::SameRatio => d,
            DamagedShear::NegativeSquared => d * d,
            DamagedShear::NegativeOff => 0.0,
        };
        assert!(
            (r.shear_scale - expect_scale).abs() < 1e-12,
            "{ds:?}: {}",
            r.shear_scale
        );
    }
}

/// `TensileNorm` damages a bond that is pressed and sheared, where `Norm` (the default) reads
/// only the normal elongation in compression and leaves such a bond in phase I however far it
/// is sheared. The pressed bond's contact stays elastic (k_n u_n), its shear spring follows the
/// damage, the stored energy is what `stored_energy` reports, and a shear of a few u* breaks it.
#[test]
fn tensile_norm_damages_a_pressed_sheared_bond() {
    use dlsm::fracture::{
        law_response, law_variable, start_record, stored_energy, BondRecord, DamagedShear,
        LawVariable,
    };
    use dlsm::springs::BondKinematics;
    let ks = -0.3 * KN;
    let law = pmma(LawKind::Ri);
    let (u1, ult) = (law.params().delta1 * law.params().u_ult, law.params().u_ult);
    let kin = |un: f64, s: f64| BondKinematics {
        un,
        us: [0.0, 0.6 * s, 0.8 * s],
    };
    // The law variables of a pressed, sheared bond.
    let k = kin(-0.1 * u1, 2.0 * u1);
    assert_eq!(law_variable(LawVariable::Norm, &k), -0.1 * u1);
    assert!((law_variable(LawVariable::TensileNorm, &k) / (2.0 * u1) - 1.0).abs() < 1e-15);
    // In tension the two agree.
    let kt = kin(0.5 * u1, 0.5 * u1);
    assert_eq!(
        law_variable(LawVariable::Norm, &kt),
        law_variable(LawVariable::TensileNorm, &kt)
    );
    // Shear the pressed bond slowly from 0 to 0.9 u* (quasi-static, 1 us steps).
    let run = |var: LawVariable, ds: DamagedShear, to: f64| {
        let mut rec = BondRecord::default();
        start_record(var, KN, ks, &kin(-0.1 * u1, 0.0), &mut rec);
        let mut last = None;
        for i in 1..=200 {
            let k = kin(-0.1 * u1, to * i as f64 / 200.0);
            let (r, broke, _, _) = law_response(&law, var, ds, KN, ks, 1e-6, &k, &mut rec);
            last = Some((r, broke, k));
            if broke {
                break;
            }
        }
        let (r, broke, k) = last.unwrap();
        (r, broke, k, rec)
    };
    let (r, broke, _, rec) = run(LawVariable::Norm, DamagedShear::SameRatio, 0.9 * ult);
    assert!(
        !broke && law.undamaged(&rec.state),
        "Norm: the pressed bond stays in phase I"
    );
    assert_eq!(r.shear_scale, 1.0);
    for ds in [DamagedShear::SameRatio, DamagedShear::NegativeOff] {
        let (r, broke, k, rec) = run(LawVariable::TensileNorm, ds, 0.9 * ult);
        assert!(
            !broke && !law.undamaged(&rec.state),
            "{ds:?}: damaged, not broken"
        );
        assert_eq!(r.fnorm, KN * k.un, "{ds:?}: the contact stays elastic");
        let expect = if ds == DamagedShear::NegativeOff {
            0.0
        } else {
            0.5
        };
        assert!(
            r.shear_scale >= 0.0 && r.shear_scale <= expect,
            "{ds:?}: shear scale {}",
            r.shear_scale
        );
        let s = stored_energy(&law, LawVariable::TensileNorm, ds, KN, ks, &k, &rec.state);
        assert!(
            (s - r.stored).abs() <= 1e-12 * r.stored.abs(),
            "{ds:?}: {s} against {}",
            r.stored
        );
        // Sheared past u*, it breaks.
        let (_, broke, _, _) = run(LawVariable::TensileNorm, ds, 1.5 * ult);
        assert!(broke, "{ds:?}: sheared 1.5 u*, the bond breaks");
    }
}
