//! The C boundary's contract on the inputs that used to break it (issue #28): each case gets a
//! status and a message, nothing panics, nothing aborts the process, nothing is printed to
//! stderr, and a refused call leaves the object as it was.

use dlsm::capi::common::dlsm_last_error_message;
use dlsm::capi::dlsm_status::{self, *};
use dlsm::capi::lattice::*;
use dlsm::capi::law::*;
use dlsm::capi::plate::dlsm_plate_moduli;
use dlsm::capi::scene::*;
use dlsm::law::dlsm_bond_state;
use std::ptr::null_mut;

/// The calling thread's last error message.
fn message() -> String {
    let mut buf = vec![0u8; 4096];
    let mut need = 0usize;
    // SAFETY: `buf` holds `buf.len()` bytes.
    let s = unsafe { dlsm_last_error_message(buf.as_mut_ptr().cast(), buf.len(), &mut need) };
    assert_eq!(s, DLSM_STATUS_OK);
    buf.truncate(need.saturating_sub(1));
    String::from_utf8(buf).unwrap()
}

/// `status` is `want` and the message contains every one of `parts`.
#[track_caller]
fn refused(status: dlsm_status, want: dlsm_status, parts: &[&str]) {
    let m = message();
    assert_eq!(status, want, "message: {m}");
    for p in parts {
        assert!(m.contains(p), "message {m:?} lacks {p:?}");
    }
}

struct Lat(*mut dlsm_lattice);

impl Drop for Lat {
    fn drop(&mut self) {
        // SAFETY: made by dlsm_lattice_new_box, freed once.
        unsafe { dlsm_lattice_free(self.0) }
    }
}

fn new_box(nx: usize, ny: usize, nz: usize, d: f64) -> (dlsm_status, Lat) {
    let mut out = null_mut();
    // SAFETY: `out` is a valid pointer.
    let s = unsafe { dlsm_lattice_new_box(nx, ny, nz, d, &mut out) };
    (s, Lat(out))
}

fn small_box() -> Lat {
    let (s, l) = new_box(3, 3, 3, 1e-4);
    assert_eq!(s, DLSM_STATUS_OK, "{}", message());
    l
}

fn dt_of(l: &Lat) -> (f64, f64) {
    let (mut dt, mut crit) = (0.0, 0.0);
    // SAFETY: a live lattice and valid outputs.
    unsafe {
        assert_eq!(dlsm_lattice_get_dt(l.0, &mut dt), DLSM_STATUS_OK);
        assert_eq!(dlsm_lattice_critical_dt(l.0, &mut crit), DLSM_STATUS_OK);
    }
    (dt, crit)
}

// ---- geometry that overflowed ----------------------------------------------------------------

#[test]
fn far_apart_points_are_refused_not_binned() {
    let xyz = [0.0, 0.0, 0.0, 1e20, 0.0, 0.0];
    let mut out = null_mut();
    // SAFETY: `xyz` holds 2 points.
    let s = unsafe { dlsm_lattice_new_from_points(xyz.as_ptr(), 2, 1e-4, 0.0, &mut out) };
    refused(
        s,
        DLSM_STATUS_INVALID_ARGUMENT,
        &[
            "dlsm_lattice_new_from_points",
            "too sparse",
            "1e20 m along x",
        ],
    );
    assert!(out.is_null());
    // Points spanning the whole double range: the extent itself overflows.
    let xyz = [-1e308, 0.0, 0.0, 1e308, 0.0, 0.0];
    // SAFETY: as above.
    let s = unsafe { dlsm_lattice_new_from_points(xyz.as_ptr(), 2, 1e-4, 0.0, &mut out) };
    refused(s, DLSM_STATUS_INVALID_ARGUMENT, &["too sparse"]);
    // Close points still make a lattice.
    let xyz = [0.0, 0.0, 0.0, 1e-4, 0.0, 0.0];
    // SAFETY: as above.
    let s = unsafe { dlsm_lattice_new_from_points(xyz.as_ptr(), 2, 1e-4, 0.0, &mut out) };
    assert_eq!(s, DLSM_STATUS_OK, "{}", message());
    drop(Lat(out));
}

#[test]
fn huge_spacings_are_refused_not_panicking() {
    let (s, l) = new_box(3, 1, 1, 1e308);
    refused(
        s,
        DLSM_STATUS_INVALID_ARGUMENT,
        &["dlsm_lattice_new_box", "spacing 1e308 m is out of range"],
    );
    assert!(l.0.is_null());
    let mut moduli = [0.0; 4];
    // SAFETY: `moduli` holds 4 doubles.
    let s = unsafe { dlsm_plate_moduli(2, 1e308, 1e5, 1e4, moduli.as_mut_ptr()) };
    refused(
        s,
        DLSM_STATUS_INVALID_ARGUMENT,
        &["dlsm_plate_moduli", "out of range"],
    );
    assert_eq!(moduli, [0.0; 4]);
}

// ---- derived quantities ------------------------------------------------------------------------

#[test]
fn a_spacing_whose_mass_or_step_is_not_finite_is_refused() {
    // d = 1e-120: the mass rho d^3 underflows to 0 (the critical step was NaN).
    let (s, l) = new_box(3, 3, 3, 1e-120);
    refused(
        s,
        DLSM_STATUS_INVALID_ARGUMENT,
        &["dlsm_lattice_new_box", "particle mass", "0e0"],
    );
    assert!(l.0.is_null());
    // d = 1e102: the mass overflows (the critical step was inf).
    let (s, l) = new_box(3, 3, 3, 1e102);
    refused(s, DLSM_STATUS_INVALID_ARGUMENT, &["particle mass", "inf"]);
    assert!(l.0.is_null());
}

#[test]
fn a_material_or_stiffness_whose_step_is_not_finite_is_refused_unchanged() {
    let l = small_box();
    let before = dt_of(&l);
    // SAFETY: a live lattice.
    unsafe {
        // rho = 5e-324: the mass is subnormal or 0 (dt was 0).
        let s = dlsm_lattice_set_material(l.0, 3.09e9, 0.35, 5e-324, 0);
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["dlsm_lattice_set_material", "mass"],
        );
        assert_eq!(dt_of(&l), before);
        // E = 5e-324: k_n is subnormal (dt_crit was inf).
        let s = dlsm_lattice_set_material(l.0, 5e-324, 0.35, 1180.0, 0);
        refused(s, DLSM_STATUS_INVALID_ARGUMENT, &["normal stiffness k_n"]);
        assert_eq!(dt_of(&l), before);
        // k_n = DBL_MAX: the critical step comes out 0 or subnormal (dt was 0).
        let s = dlsm_lattice_set_stiffness(l.0, f64::MAX, 0.0);
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["dlsm_lattice_set_stiffness", "critical time step"],
        );
        assert_eq!(dt_of(&l), before);
        // A subnormal time step.
        let s = dlsm_lattice_set_dt(l.0, 5e-324);
        refused(s, DLSM_STATUS_INVALID_ARGUMENT, &["subnormal"]);
        assert_eq!(dt_of(&l), before);
        // Ordinary values are still taken.
        assert_eq!(dlsm_lattice_set_stiffness(l.0, 2e5, 1e4), DLSM_STATUS_OK);
        assert_ne!(dt_of(&l), before);
    }
}

// ---- non-finite states -------------------------------------------------------------------------

/// A 3 x 3 x 3 box whose displacements make the forces overflow.
fn overflowing_box() -> Lat {
    let l = small_box();
    let u: Vec<f64> = (0..81)
        .map(|k| if k % 2 == 0 { 1e300 } else { -1e300 })
        .collect();
    // SAFETY: a live lattice, 27 particles.
    unsafe {
        assert_eq!(
            dlsm_lattice_set_displacements(l.0, u.as_ptr(), 27),
            DLSM_STATUS_OK
        );
    }
    l
}

#[test]
fn a_static_solve_with_a_nan_residual_fails() {
    let l = overflowing_box();
    let (mut it, mut res) = (usize::MAX, -1.0);
    // SAFETY: a live lattice and valid outputs.
    let s = unsafe { dlsm_lattice_static_solve(l.0, 1e-8, 100, &mut it, &mut res) };
    refused(
        s,
        DLSM_STATUS_NUMERICAL,
        &["dlsm_lattice_static_solve", "residual is not finite"],
    );
    assert_eq!((it, res), (usize::MAX, -1.0), "outputs untouched");
}

#[test]
fn energies_and_forces_of_a_non_finite_state_are_refused() {
    let l = overflowing_box();
    let mut e = [-1.0; 5];
    let mut f = vec![-1.0; 81];
    let mut need = 0usize;
    // SAFETY: a live lattice and valid outputs.
    unsafe {
        let s = dlsm_lattice_energies(l.0, &mut e[0], &mut e[1], &mut e[2], &mut e[3]);
        refused(
            s,
            DLSM_STATUS_NUMERICAL,
            &["dlsm_lattice_energies", "state is not finite", "elastic"],
        );
        let s = dlsm::capi::fracture::dlsm_lattice_energy_audit(
            l.0, &mut e[0], &mut e[1], &mut e[2], &mut e[3], &mut e[4],
        );
        refused(
            s,
            DLSM_STATUS_NUMERICAL,
            &["dlsm_lattice_energy_audit", "state is not finite"],
        );
        assert_eq!(e, [-1.0; 5]);
        let s = dlsm_lattice_internal_forces(l.0, f.as_mut_ptr(), 81, &mut need);
        refused(
            s,
            DLSM_STATUS_NUMERICAL,
            &["dlsm_lattice_internal_forces", "state is not finite"],
        );
        assert!(f.iter().all(|&x| x == -1.0));
    }
    // A finite state still reads OK.
    let l = small_box();
    // SAFETY: as above.
    unsafe {
        let s = dlsm_lattice_energies(l.0, &mut e[0], &mut e[1], &mut e[2], &mut e[3]);
        assert_eq!(s, DLSM_STATUS_OK);
        assert_eq!(
            dlsm_lattice_internal_forces(l.0, f.as_mut_ptr(), 81, &mut need),
            DLSM_STATUS_OK
        );
    }
}

// ---- the law's ranges --------------------------------------------------------------------------

fn rdf_law(eta: f64) -> (dlsm_status, *mut dlsm_law) {
    let rate = dlsm_rate_params {
        udot_ref_u: 40.0,
        udot_ref_k: 5.0,
        eta,
        xi: 0.2,
        window: 0.0,
    };
    let mut out = null_mut();
    // SAFETY: valid pointers.
    let s = unsafe { dlsm_law_new(3, 2.2e5, 1e-6, 0.2, 0.5, 1e5, &rate, &mut out) };
    (s, out)
}

#[test]
fn law_evaluations_that_would_overflow_are_refused() {
    let (s, law) = rdf_law(4.0);
    assert_eq!(s, DLSM_STATUS_OK, "{}", message());
    let old = dlsm_bond_state::default();
    let mut st = dlsm_bond_state::default();
    let (mut f, mut sec, mut tan, mut broke) = (-1.0, -1.0, -1.0, 9i32);
    // SAFETY: a live law and valid pointers throughout.
    unsafe {
        let s = dlsm_law_eval(
            law, &old, 1e300, 1e-300, &mut f, &mut sec, &mut tan, &mut st, &mut broke,
        );
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["dlsm_law_eval", "overflow"],
        );
        assert_eq!((f, broke), (-1.0, 9), "outputs untouched");
        // A huge rate at a small u: refused for the rate.
        let s = dlsm_law_eval(
            law, &old, 1e-7, 1e-300, &mut f, &mut sec, &mut tan, &mut st, &mut broke,
        );
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["rate", "beyond the law's range"],
        );
        // A subnormal step.
        let s = dlsm_law_eval(
            law, &old, 1e-7, 5e-324, &mut f, &mut sec, &mut tan, &mut st, &mut broke,
        );
        refused(s, DLSM_STATUS_INVALID_ARGUMENT, &["dt", "subnormal"]);
        let s = dlsm_law_eval_rate(
            law,
            &old,
            1e-7,
            f64::MAX,
            &mut f,
            &mut sec,
            &mut tan,
            &mut st,
            &mut broke,
        );
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["dlsm_law_eval_rate", "beyond the law's range"],
        );
        let (mut uh, mut kh, mut pk) = (-1.0, -1.0, -1.0);
        let s = dlsm_law_rate_values(law, f64::MAX, &mut uh, &mut kh, &mut pk);
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["dlsm_law_rate_values", "beyond the law's range"],
        );
        assert_eq!((uh, kh, pk), (-1.0, -1.0, -1.0));
        // The batch refuses the same bond, and writes nothing.
        let olds = [old, old];
        let us = [1e-7, 1e300];
        let mut news = [dlsm_bond_state::default(); 2];
        let mut fs = [-1.0; 2];
        let s = dlsm_law_eval_batch(
            law,
            2,
            olds.as_ptr(),
            us.as_ptr(),
            1e-300,
            news.as_mut_ptr(),
            fs.as_mut_ptr(),
            null_mut(),
            null_mut(),
        );
        refused(
            s,
            DLSM_STATUS_INVALID_ARGUMENT,
            &["dlsm_law_eval_batch", "bond 0"],
        );
        assert_eq!(fs, [-1.0; 2]);
        // Within the range every output is finite.
        let s = dlsm_law_eval(
            law, &old, 5e-7, 1e-9, &mut f, &mut sec, &mut tan, &mut st, &mut broke,
        );
        assert_eq!(s, DLSM_STATUS_OK, "{}", message());
        assert!(f.is_finite() && f > 0.0 && sec.is_finite() && tan.is_finite());
        let s = dlsm_law_rate_values(law, 1e3, &mut uh, &mut kh, &mut pk);
        assert_eq!(s, DLSM_STATUS_OK);
        assert!(uh.is_finite() && kh.is_finite() && pk.is_finite());
        dlsm_law_free(law);
    }
}

#[test]
fn law_exponents_outside_their_range_are_refused() {
    let (s, law) = rdf_law(1e300);
    refused(
        s,
        DLSM_STATUS_INVALID_ARGUMENT,
        &["dlsm_law_new", "rate.eta", "at most 100"],
    );
    assert!(law.is_null());
    let (s, law) = rdf_law(100.0);
    assert_eq!(s, DLSM_STATUS_OK, "{}", message());
    // SAFETY: made above.
    unsafe { dlsm_law_free(law) };
}

// ---- sizes that do not fit in memory -----------------------------------------------------------

#[test]
fn sizes_that_do_not_fit_in_memory_fail_with_a_status() {
    let t0 = std::time::Instant::now();
    let (s, l) = new_box(1290, 1290, 1290, 1e-4);
    refused(
        s,
        DLSM_STATUS_OUT_OF_MEMORY,
        &["dlsm_lattice_new_box", "2146689000 particles", "bytes"],
    );
    assert!(l.0.is_null());
    let mut moduli = [0.0; 4];
    // SAFETY: `moduli` holds 4 doubles.
    let s = unsafe { dlsm_plate_moduli(1_000_000, 1e-4, 2e5, 1e4, moduli.as_mut_ptr()) };
    refused(
        s,
        DLSM_STATUS_OUT_OF_MEMORY,
        &["dlsm_plate_moduli", "bytes"],
    );
    let mut cfg = null_mut();
    // SAFETY: valid pointers; the config is freed below.
    unsafe {
        assert_eq!(
            dlsm_pmma_config_new(3, 1e-5, &mut cfg),
            DLSM_STATUS_OK,
            "{}",
            message()
        );
        assert_eq!(
            dlsm_pmma_config_set_spacing(cfg, 2e-6),
            DLSM_STATUS_OK,
            "{}",
            message()
        );
        let mut out = null_mut();
        let s = dlsm_pmma_build(cfg, &mut out, null_mut());
        refused(s, DLSM_STATUS_OUT_OF_MEMORY, &["dlsm_pmma_build", "bytes"]);
        assert!(out.is_null());
        dlsm_pmma_config_free(cfg);
    }
    assert!(
        t0.elapsed().as_secs_f64() < 5.0,
        "refused before allocating: {:?}",
        t0.elapsed()
    );
    // The status has a name.
    let name = unsafe { std::ffi::CStr::from_ptr(dlsm::capi::common::dlsm_status_str(7)) };
    assert_eq!(name.to_str().unwrap(), "out of memory");
}

// ---- stderr stays clean ------------------------------------------------------------------------

/// Every case above, run in a child process of this test binary: it passes and writes nothing
/// to stderr (a caught panic used to print its message there).
#[test]
fn nothing_reaches_stderr() {
    if std::env::var_os("DLSM_CONTRACT_CHILD").is_some() {
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let out = std::process::Command::new(exe)
        .args([
            "--test-threads=1",
            "--nocapture",
            "--skip",
            "nothing_reaches_stderr",
        ])
        .env("DLSM_CONTRACT_CHILD", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("test result: ok"), "{stdout}");
    assert!(stderr.trim().is_empty(), "stderr: {stderr}");
}
