//! Every setter of the C API refuses NaN, infinities and out-of-range values before it
//! touches anything: for each setter and bad value, a status other than OK, a message naming
//! the argument, and the state (every query of the lattice, every field of a PMMA
//! configuration) unchanged.

use dlsm::capi::common::dlsm_last_error_message;
use dlsm::capi::dlsm_status;
use dlsm::capi::fracture::*;
use dlsm::capi::lattice::*;
use dlsm::capi::law::{dlsm_law, dlsm_law_free};
use dlsm::capi::scene::*;
use std::ptr::{null, null_mut};

const OK: dlsm_status = dlsm_status::DLSM_STATUS_OK;
const NAN: f64 = f64::NAN;
const INF: f64 = f64::INFINITY;

fn last_message() -> String {
    let mut buf = vec![0u8; 4096];
    let mut needed = 0usize;
    unsafe { dlsm_last_error_message(buf.as_mut_ptr() as *mut _, buf.len(), &mut needed) };
    let end = buf.iter().position(|&c| c == 0).unwrap_or(0);
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// `name` appears in `msg` as a word of its own (case-insensitive).
fn names(msg: &str, name: &str) -> bool {
    let (m, n) = (msg.to_lowercase(), name.to_lowercase());
    let word = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
    m.match_indices(&n)
        .any(|(i, _)| !word(m[..i].chars().next_back()) && !word(m[i + n.len()..].chars().next()))
}

/// Every query of the lattice's state, printed exactly.
unsafe fn state(lat: *mut dlsm_lattice) -> String {
    let mut s = String::new();
    let (mut n, mut nb) = (0usize, 0usize);
    assert_eq!(dlsm_lattice_num_particles(lat, &mut n), OK);
    assert_eq!(dlsm_lattice_num_bonds(lat, &mut nb), OK);
    let mut v3 = vec![0.0; 3 * n];
    let mut v6 = vec![0.0; 6 * n];
    let mut d = vec![0.0; n];
    let mut mask = vec![0i32; nb];
    let mut need = 0usize;
    for q in [
        dlsm_lattice_positions,
        dlsm_lattice_displacements,
        dlsm_lattice_velocities,
    ] {
        assert_eq!(q(lat, v3.as_mut_ptr(), v3.len(), &mut need), OK);
        s += &format!("{v3:?}\n");
    }
    assert_eq!(
        dlsm_lattice_internal_forces(lat, v3.as_mut_ptr(), v3.len(), &mut need),
        OK
    );
    assert_eq!(
        dlsm_lattice_strains(lat, v6.as_mut_ptr(), v6.len(), &mut need),
        OK
    );
    assert_eq!(
        dlsm_lattice_damage(lat, d.as_mut_ptr(), d.len(), &mut need),
        OK
    );
    s += &format!("{v3:?}\n{v6:?}\n{d:?}\n");
    for q in [dlsm_lattice_broken_mask, dlsm_lattice_breakable_mask] {
        assert_eq!(q(lat, mask.as_mut_ptr(), mask.len(), &mut need), OK);
        s += &format!("{mask:?}\n");
    }
    let mut x = [0.0f64; 8];
    let mut conv = dlsm_alpha_convention::DLSM_ALPHA_MODEL;
    assert_eq!(
        dlsm_lattice_get_material(lat, &mut x[0], &mut x[1], &mut x[2], &mut conv),
        OK
    );
    s += &format!("{x:?} {conv:?}\n");
    assert_eq!(
        dlsm_lattice_micro_params(lat, &mut x[0], &mut x[1], &mut x[2], &mut x[3]),
        OK
    );
    assert_eq!(dlsm_lattice_get_dt(lat, &mut x[4]), OK);
    assert_eq!(dlsm_lattice_critical_dt(lat, &mut x[5]), OK);
    assert_eq!(dlsm_lattice_time(lat, &mut x[6]), OK);
    assert_eq!(dlsm_lattice_energy_created(lat, &mut x[7]), OK);
    s += &format!("{x:?}\n");
    let (mut k, mut e, mut dis, mut w, mut dw) = (0.0, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        dlsm_lattice_energy_audit(lat, &mut k, &mut e, &mut dis, &mut w, &mut dw),
        OK
    );
    let (mut paid, mut owed, mut unpaid) = (0.0, 0.0, 0.0);
    assert_eq!(
        dlsm_lattice_energy_payback(lat, &mut paid, &mut owed, &mut unpaid),
        OK
    );
    s += &format!("{k:?} {e:?} {dis:?} {w:?} {dw:?} {paid:?} {owed:?} {unpaid:?}\n");
    let (mut steps, mut threads, mut broken, mut cut) = (0u64, 0usize, 0usize, 0usize);
    let mut shear = dlsm_shear_model::DLSM_SHEAR_MULTIBODY;
    assert_eq!(dlsm_lattice_steps(lat, &mut steps), OK);
    assert_eq!(dlsm_lattice_get_threads(lat, &mut threads), OK);
    assert_eq!(dlsm_lattice_num_broken(lat, &mut broken), OK);
    assert_eq!(dlsm_lattice_num_cut(lat, &mut cut), OK);
    assert_eq!(dlsm_lattice_get_shear_model(lat, &mut shear), OK);
    s += &format!("{steps} {threads} {broken} {cut} {shear:?}\n");
    s
}

/// A small fracturing lattice (RI law, every bond breakable, pulled apart) some steps in.
unsafe fn lattice() -> *mut dlsm_lattice {
    let mut lat = null_mut();
    assert_eq!(dlsm_lattice_new_box(6, 5, 3, 1e-4, &mut lat), OK);
    let mut law: *mut dlsm_law = null_mut();
    assert_eq!(
        dlsm_lattice_new_law(lat, 1, 75e6, 300.0, 0.0, 0.536, null(), &mut law),
        OK
    );
    assert_eq!(dlsm_lattice_set_law(lat, law), OK);
    dlsm_law_free(law);
    assert_eq!(dlsm_lattice_set_fracture(lat, 1), OK);
    let (mut n, mut sel) = (0usize, vec![0usize; 64]);
    for (upper, vel) in [(0i32, -2.0), (1, 2.0)] {
        assert_eq!(
            dlsm_lattice_select_face(lat, 1, upper, sel.as_mut_ptr(), sel.len(), &mut n),
            OK
        );
        assert_eq!(dlsm_lattice_prescribe(lat, sel.as_ptr(), n, 1, 2, vel), OK);
    }
    assert_eq!(dlsm_lattice_step(lat, 30), OK);
    lat
}

type LatSetter = unsafe fn(*mut dlsm_lattice, f64) -> dlsm_status;

/// The lattice setters: (what, the argument the message must name, the call with the bad
/// value in that argument, the bad values).
fn lattice_table() -> Vec<(&'static str, &'static str, LatSetter, Vec<f64>)> {
    let non_finite = vec![NAN, INF, -INF];
    let not_positive = vec![NAN, INF, -INF, 0.0, -1.0];
    let bad_enum = vec![-1.0, 99.0];
    vec![
        (
            "set_material e",
            "Young's modulus",
            |l, x| unsafe { dlsm_lattice_set_material(l, x, 0.35, 1180.0, 0) },
            not_positive.clone(),
        ),
        (
            "set_material nu",
            "Poisson ratio",
            |l, x| unsafe { dlsm_lattice_set_material(l, 3e9, x, 1180.0, 0) },
            vec![NAN, INF, -INF, 0.5, -1.0, 2.0],
        ),
        (
            "set_material rho",
            "density",
            |l, x| unsafe { dlsm_lattice_set_material(l, 3e9, 0.35, x, 0) },
            not_positive.clone(),
        ),
        (
            "set_material alpha_convention",
            "alpha_convention",
            |l, x| unsafe { dlsm_lattice_set_material(l, 3e9, 0.35, 1180.0, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_stiffness kn",
            "k_n",
            |l, x| unsafe { dlsm_lattice_set_stiffness(l, x, 1.0) },
            not_positive.clone(),
        ),
        (
            "set_stiffness ks",
            "k_s",
            |l, x| unsafe { dlsm_lattice_set_stiffness(l, 1e5, x) },
            non_finite.clone(),
        ),
        (
            "set_shear_model",
            "shear_model",
            |l, x| unsafe { dlsm_lattice_set_shear_model(l, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_dt",
            "time step",
            |l, x| unsafe { dlsm_lattice_set_dt(l, x) },
            vec![NAN, INF, -INF, 0.0, -1.0, 1.0],
        ),
        (
            "set_damping mass_proportional",
            "mass-proportional damping",
            |l, x| unsafe { dlsm_lattice_set_damping(l, x, 0.0) },
            vec![NAN, INF, -INF, -1.0],
        ),
        (
            "set_damping local",
            "local damping",
            |l, x| unsafe { dlsm_lattice_set_damping(l, 0.0, x) },
            vec![NAN, INF, -INF, -0.1, 1.0],
        ),
        (
            "set_threads",
            "thread count",
            |l, x| unsafe { dlsm_lattice_set_threads(l, x as usize) },
            vec![1025.0, 1e9],
        ),
        (
            "prescribe value",
            "value",
            |l, x| unsafe { dlsm_lattice_prescribe(l, [0usize].as_ptr(), 1, 0, 1, x) },
            non_finite.clone(),
        ),
        (
            "prescribe velocity",
            "value",
            |l, x| unsafe { dlsm_lattice_prescribe(l, [0usize].as_ptr(), 1, 0, 2, x) },
            non_finite.clone(),
        ),
        (
            "prescribe axis",
            "axis",
            |l, x| unsafe { dlsm_lattice_prescribe(l, [0usize].as_ptr(), 1, x as i32, 1, 0.0) },
            vec![-1.0, 3.0],
        ),
        (
            "prescribe kind",
            "kind",
            |l, x| unsafe { dlsm_lattice_prescribe(l, [0usize].as_ptr(), 1, 0, x as i32, 0.0) },
            bad_enum.clone(),
        ),
        (
            "prescribe particles",
            "particles",
            |l, x| unsafe { dlsm_lattice_prescribe(l, [x as usize].as_ptr(), 1, 0, 1, 0.0) },
            vec![90.0, 1e12],
        ),
        (
            "set_external_forces forces",
            "forces",
            |l, x| unsafe {
                dlsm_lattice_set_external_forces(l, [0usize].as_ptr(), 1, [0.0, x, 0.0].as_ptr())
            },
            non_finite.clone(),
        ),
        (
            "set_external_forces particles",
            "particles",
            |l, x| unsafe {
                dlsm_lattice_set_external_forces(l, [x as usize].as_ptr(), 1, [0.0; 3].as_ptr())
            },
            vec![90.0],
        ),
        (
            "set_displacements",
            "displacements",
            |l, x| unsafe {
                let mut u = vec![0.0; 270];
                u[100] = x;
                dlsm_lattice_set_displacements(l, u.as_ptr(), 90)
            },
            non_finite.clone(),
        ),
        (
            "set_displacements n",
            "n",
            |l, x| unsafe {
                let u = vec![0.0; 300];
                dlsm_lattice_set_displacements(l, u.as_ptr(), x as usize)
            },
            vec![0.0, 89.0, 91.0],
        ),
        (
            "set_velocities",
            "velocities",
            |l, x| unsafe {
                let mut v = vec![0.0; 270];
                v[100] = x;
                dlsm_lattice_set_velocities(l, v.as_ptr(), 90)
            },
            non_finite.clone(),
        ),
        (
            "set_law",
            "law",
            |l, _| unsafe { dlsm_lattice_set_law(l, null()) },
            vec![0.0],
        ),
        (
            "set_law_variable",
            "variable",
            |l, x| unsafe { dlsm_lattice_set_law_variable(l, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_fit_weight",
            "weight",
            |l, x| unsafe { dlsm_lattice_set_fit_weight(l, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_damaged_shear",
            "mode",
            |l, x| unsafe { dlsm_lattice_set_damaged_shear(l, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_energy_payback",
            "on",
            |l, x| unsafe { dlsm_lattice_set_energy_payback(l, x as i32) },
            vec![-1.0, 2.0],
        ),
        (
            "set_fit_update",
            "update",
            |l, x| unsafe { dlsm_lattice_set_fit_update(l, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_fracture",
            "on",
            |l, x| unsafe { dlsm_lattice_set_fracture(l, x as i32) },
            vec![-1.0, 2.0, 255.0],
        ),
        (
            "set_breakable_plane axis",
            "axis",
            |l, x| unsafe { dlsm_lattice_set_breakable_plane(l, x as i32, 0.0) },
            vec![-1.0, 3.0],
        ),
        (
            "set_breakable_plane value",
            "value",
            |l, x| unsafe { dlsm_lattice_set_breakable_plane(l, 1, x) },
            non_finite.clone(),
        ),
        (
            "set_breakable_box lo",
            "lo",
            |l, x| unsafe {
                dlsm_lattice_set_breakable_box(l, [0.0, x, 0.0].as_ptr(), [1.0; 3].as_ptr())
            },
            vec![NAN, INF, 2.0],
        ),
        (
            "set_breakable_box hi",
            "hi",
            |l, x| unsafe {
                dlsm_lattice_set_breakable_box(l, [0.0; 3].as_ptr(), [1.0, 1.0, x].as_ptr())
            },
            vec![NAN, -INF],
        ),
        (
            "cut_rectangle axis",
            "axis",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle(
                    l,
                    x as i32,
                    2e-4,
                    [-1.0; 3].as_ptr(),
                    [1.0; 3].as_ptr(),
                    null_mut(),
                )
            },
            vec![-1.0, 3.0],
        ),
        (
            "cut_rectangle value",
            "value",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle(
                    l,
                    1,
                    x,
                    [-1.0; 3].as_ptr(),
                    [1.0; 3].as_ptr(),
                    null_mut(),
                )
            },
            non_finite.clone(),
        ),
        (
            "cut_rectangle lo",
            "lo",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle(
                    l,
                    1,
                    2e-4,
                    [x, 0.0, -1.0].as_ptr(),
                    [1.0; 3].as_ptr(),
                    null_mut(),
                )
            },
            vec![NAN, INF, -INF, 2.0],
        ),
        (
            "cut_rectangle hi",
            "hi",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle(
                    l,
                    1,
                    2e-4,
                    [-1.0; 3].as_ptr(),
                    [1.0, 0.0, x].as_ptr(),
                    null_mut(),
                )
            },
            vec![NAN, INF, -INF, -2.0],
        ),
        (
            "cut_rectangle_loaded value",
            "value",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle_loaded(
                    l,
                    1,
                    x,
                    [-1.0; 3].as_ptr(),
                    [1.0; 3].as_ptr(),
                    null_mut(),
                    null_mut(),
                )
            },
            non_finite.clone(),
        ),
        (
            "cut_rectangle_loaded lo",
            "lo",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle_loaded(
                    l,
                    1,
                    2e-4,
                    [x, 0.0, -1.0].as_ptr(),
                    [1.0; 3].as_ptr(),
                    null_mut(),
                    null_mut(),
                )
            },
            vec![NAN, INF, 2.0],
        ),
        (
            "cut_rectangle_loaded axis",
            "axis",
            |l, x| unsafe {
                dlsm_lattice_cut_rectangle_loaded(
                    l,
                    x as i32,
                    2e-4,
                    [-1.0; 3].as_ptr(),
                    [1.0; 3].as_ptr(),
                    null_mut(),
                    null_mut(),
                )
            },
            vec![3.0],
        ),
        (
            "static_solve tol",
            "tolerance",
            |l, x| unsafe { dlsm_lattice_static_solve(l, x, 100, null_mut(), null_mut()) },
            not_positive,
        ),
    ]
}

#[test]
fn every_lattice_setter_refuses_bad_values_and_changes_nothing() {
    unsafe {
        let lat = lattice();
        let mut tried = 0;
        for (what, arg, set, bad) in lattice_table() {
            for x in bad {
                let before = state(lat);
                let st = set(lat, x);
                let msg = last_message();
                assert_ne!(st, OK, "{what} accepted {x}");
                assert!(
                    names(&msg, arg),
                    "{what} ({x}): the message `{msg}` does not name `{arg}`"
                );
                assert!(state(lat) == before, "{what} ({x}) changed the state");
                tried += 1;
            }
        }
        assert!(tried > 110, "{tried} cases");
        // The lattice still steps: nothing was left half-set.
        assert_eq!(dlsm_lattice_step(lat, 5), OK);
        dlsm_lattice_free(lat);
    }
}

type CfgSetter = unsafe fn(*mut dlsm_pmma_config, f64) -> dlsm_status;

#[test]
fn every_pmma_config_setter_refuses_bad_values_and_changes_nothing() {
    let non_finite = vec![NAN, INF, -INF];
    let not_positive = vec![NAN, INF, -INF, 0.0, -1.0];
    let bad_enum = vec![-1.0, 99.0];
    let table: Vec<(&str, &str, CfgSetter, Vec<f64>)> = vec![
        (
            "set_spacing",
            "spacing",
            |c, x| unsafe { dlsm_pmma_config_set_spacing(c, x) },
            not_positive.clone(),
        ),
        (
            "set_layers",
            "layers",
            |c, x| unsafe { dlsm_pmma_config_set_layers(c, x as usize) },
            vec![0.0],
        ),
        (
            "set_plate length",
            "length",
            |c, x| unsafe { dlsm_pmma_config_set_plate(c, x, 16e-3, 4e-3) },
            vec![NAN, INF, -INF, 0.0, -1.0, 3e-3],
        ),
        (
            "set_plate height",
            "height",
            |c, x| unsafe { dlsm_pmma_config_set_plate(c, 32e-3, x, 4e-3) },
            not_positive.clone(),
        ),
        (
            "set_plate crack_length",
            "crack_length",
            |c, x| unsafe { dlsm_pmma_config_set_plate(c, 32e-3, 16e-3, x) },
            vec![NAN, INF, -INF, 0.0, -1.0, 32e-3],
        ),
        (
            "set_window a",
            "a",
            |c, x| unsafe { dlsm_pmma_config_set_window(c, x, 28e-3) },
            vec![NAN, INF, -INF, -1e-3, 30e-3],
        ),
        (
            "set_window b",
            "b",
            |c, x| unsafe { dlsm_pmma_config_set_window(c, 8e-3, x) },
            vec![NAN, INF, -INF, 1e-3],
        ),
        (
            "set_dt",
            "dt",
            |c, x| unsafe { dlsm_pmma_config_set_dt(c, x) },
            non_finite.clone(),
        ),
        (
            "set_dt_fraction",
            "f",
            |c, x| unsafe { dlsm_pmma_config_set_dt_fraction(c, x) },
            vec![NAN, INF, -INF, 0.0, -1.0, 1.5],
        ),
        (
            "set_perturbation",
            "amplitude",
            |c, x| unsafe { dlsm_pmma_config_set_perturbation(c, 1, x) },
            vec![NAN, INF, -INF, -1e-9],
        ),
        (
            "set_threads",
            "threads",
            |c, x| unsafe { dlsm_pmma_config_set_threads(c, x as usize) },
            vec![1025.0, 1e9],
        ),
        (
            "set_max_time",
            "max_time",
            |c, x| unsafe { dlsm_pmma_config_set_max_time(c, x) },
            not_positive.clone(),
        ),
        (
            "set_law_variable",
            "variable",
            |c, x| unsafe { dlsm_pmma_config_set_law_variable(c, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_fit_weight",
            "weight",
            |c, x| unsafe { dlsm_pmma_config_set_fit_weight(c, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_damaged_shear",
            "mode",
            |c, x| unsafe { dlsm_pmma_config_set_damaged_shear(c, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_energy_payback",
            "on",
            |c, x| unsafe { dlsm_pmma_config_set_energy_payback(c, x as i32) },
            vec![-1.0, 2.0],
        ),
        (
            "set_springs",
            "springs",
            |c, x| unsafe { dlsm_pmma_config_set_springs(c, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_rate_window kind",
            "kind",
            |c, x| unsafe { dlsm_pmma_config_set_rate_window(c, x as i32, 1e-6) },
            bad_enum.clone(),
        ),
        (
            "set_rate_window seconds",
            "seconds",
            |c, x| unsafe { dlsm_pmma_config_set_rate_window(c, 2, x) },
            not_positive.clone(),
        ),
        (
            "set_breakable",
            "breakable",
            |c, x| unsafe { dlsm_pmma_config_set_breakable(c, x as i32) },
            bad_enum.clone(),
        ),
        (
            "set_precrack",
            "precrack",
            |c, x| unsafe { dlsm_pmma_config_set_precrack(c, x as i32) },
            bad_enum,
        ),
    ];
    unsafe {
        let mut cfg = null_mut();
        assert_eq!(dlsm_pmma_config_new(3, 0.1e-3, &mut cfg), OK);
        // A configuration away from the defaults, so a reset to them would show.
        assert_eq!(dlsm_pmma_config_set_spacing(cfg, 2e-4), OK);
        assert_eq!(dlsm_pmma_config_set_rate_window(cfg, 2, 3e-7), OK);
        assert_eq!(dlsm_pmma_config_set_dt_fraction(cfg, 0.5), OK);
        let mut tried = 0;
        for (what, arg, set, bad) in table {
            for x in bad {
                let before = (*cfg).describe();
                let st = set(cfg, x);
                let msg = last_message();
                assert_ne!(st, OK, "{what} accepted {x}");
                assert!(
                    names(&msg, arg),
                    "{what} ({x}): the message `{msg}` does not name `{arg}`"
                );
                assert!(
                    (*cfg).describe() == before,
                    "{what} ({x}) changed the configuration"
                );
                tried += 1;
            }
        }
        assert!(tried > 60, "{tried} cases");
        dlsm_pmma_config_free(cfg);
    }
}
