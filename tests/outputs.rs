//! The outputs a host reads: per-bond normal force, damage and law state, the particles'
//! virial stress, the VTK file of the C API (parsed back with a real VTK reader), and the
//! energy audit's cost.

mod common;
use common::*;
use dlsm::pmma::{defaults, BreakableSet, PmmaConfig};
use dlsm::*;

/// The 320 x 160 x 1 plate of `dlsm bench` (51,200 particles), RD-F, every bond breakable,
/// fracture on, from the affine field, two steps taken.
fn bench_plate(breakable: BreakableSet) -> Model {
    let mut cfg = PmmaConfig::paper(LawKind::RdF, 0.1e-3);
    cfg.length = cfg.spacing * 320.0;
    cfg.height = cfg.spacing * 160.0;
    cfg.crack_length = cfg.length / 8.0;
    cfg.layers = 1;
    cfg.delta = 0.1e-3 * cfg.height / 16e-3;
    cfg.breakable = breakable;
    let (mut m, _) = dlsm::pmma::build(&cfg).unwrap();
    m.set_fracture(false).unwrap();
    dlsm::pmma::set_affine_preload(&mut m, cfg.delta).unwrap();
    m.set_dt(defaults::DT_FRAC * m.critical_dt()).unwrap();
    m.set_fracture(true).unwrap();
    m.step(2).unwrap();
    m
}

/// The cost of the energy audit and of each output against a step's, one thread, on the bench
/// plate with the paper's breakable bonds (the crack plane) and with every bond breakable:
/// each the best of 5 rounds of 10 calls, the rounds interleaved.
/// `cargo test --release --test outputs -- --ignored --nocapture output_costs`
#[test]
#[ignore]
fn output_costs() {
    let dir = std::env::temp_dir().join(format!("dlsm_output_costs_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("snap.vtk");
    for breakable in [BreakableSet::Paper, BreakableSet::All] {
        let mut m = bench_plate(breakable);
        m.set_threads(1).unwrap();
        type Call = fn(&mut Model, &std::path::Path) -> f64;
        let calls: [(&str, Call); 8] = [
            ("step", |m, _| {
                m.step(1).unwrap();
                0.0
            }),
            ("energy audit", |m, _| m.energies().elastic),
            // The same audit through the generic strain fit and bond pass (the same bits).
            ("audit, generic paths", |m, _| {
                dlsm::model::with_generic_audit(|| m.energies().elastic)
            }),
            ("bond normal forces", |m, _| m.bond_normal_forces()[0]),
            ("bond damage", |m, _| m.bond_damage()[0]),
            ("bond states", |m, _| m.bond_states()[0].u_max),
            ("stresses", |m, _| m.particle_stresses()[0][0]),
            ("write vtk", |m, p| {
                m.write_vtk(p, "cost", 0.0, dlsm::vtk::Format::Binary)
                    .unwrap();
                0.0
            }),
        ];
        let mut best = [f64::INFINITY; 8];
        let mut sink = 0.0;
        for _ in 0..5 {
            for (k, (_, f)) in calls.iter().enumerate() {
                let t = std::time::Instant::now();
                for _ in 0..10 {
                    sink += f(&mut m, &path);
                }
                best[k] = best[k].min(t.elapsed().as_secs_f64() / 10.0);
            }
        }
        assert!(sink.is_finite());
        println!(
            "{breakable:?}: {} particles, {} bonds",
            m.num_particles(),
            m.num_bonds()
        );
        for (k, (name, _)) in calls.iter().enumerate() {
            println!(
                "  {name:>20}: {:7.2} ms = {:5.2} steps",
                best[k] * 1e3,
                best[k] / best[0]
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// An 11 x 11 x 11 block (bulk alpha) under the homogeneous uniaxial-stress stretch
/// u = e (x, -nu y, -nu z): every particle two or more spacings inside reads
/// sigma_xx = E e and no other stress, within 2 % of E e.
#[test]
fn virial_stress_is_the_applied_uniaxial_stress() {
    let n = 11usize;
    let e = 1e-4;
    for nu in [0.2, 0.35] {
        let mut m = block([n; 3], nu, AlphaConvention::Bulk);
        let u: Vec<[f64; 3]> = m
            .positions()
            .iter()
            .map(|x| [e * x[0], -nu * e * x[1], -nu * e * x[2]])
            .collect();
        m.set_displacements(&u).unwrap();
        let sig = m.particle_stresses();
        let want = m.material().youngs_modulus * e;
        let mut inner = 0;
        for (p, s) in sig.iter().enumerate() {
            let c = [p % n, (p / n) % n, p / (n * n)];
            if !c.iter().all(|&k| (2..n - 2).contains(&k)) {
                continue;
            }
            inner += 1;
            assert!(
                (s[0] / want - 1.0).abs() < 0.02,
                "nu = {nu}, particle {p}: sigma_xx = {} Pa, E e = {want} Pa",
                s[0]
            );
            for (a, v) in s.iter().enumerate().skip(1) {
                assert!(
                    v.abs() < 0.02 * want,
                    "nu = {nu}, particle {p}: component {a} = {v} Pa"
                );
            }
        }
        assert_eq!(inner, (n - 4).pow(3));
        // Bond normal forces: k_n (n . eps n) l in the homogeneous strain.
        let f = m.bond_normal_forces();
        let (kn, lat) = (m.micro().kn, m.lattice());
        for (b, &fb) in f.iter().enumerate() {
            let (dir, l) = lat.geom(b);
            let un = l * (e * dir[0] * dir[0] - nu * e * (dir[1] * dir[1] + dir[2] * dir[2]));
            assert!(
                (fb - kn * un).abs() <= 1e-9 * kn * e * l,
                "bond {b}: {fb} N, want {} N",
                kn * un
            );
        }
        assert!(m.bond_damage().iter().all(|&d| d == 0.0));
    }
}

/// A 24 x 12 x 1 block, notched on its centre plane (the only breakable bonds), RD-F, pulled
/// apart until some bonds broke and some are damaged but not yet broken. Returns the model and
/// the number of bonds cut.
fn partly_broken() -> (Model, usize) {
    let (nx, ny, d) = (24usize, 12usize, 1e-4);
    let mut m = Model::new(
        Lattice::new_box(nx, ny, 1, d).unwrap(),
        Material::pmma(),
        AlphaConvention::Model,
    )
    .unwrap();
    let ymid = 0.5 * (ny - 1) as f64 * d;
    m.cut_rectangle(1, ymid, [-1.0, 0.0, -1.0], [5.5 * d, 0.0, 1.0])
        .unwrap();
    m.set_breakable(Breakable::CrossingPlane {
        axis: 1,
        value: ymid,
    })
    .unwrap();
    common::set_pmma_rdf(&mut m);
    m.set_fracture(true).unwrap();
    common::pull_y_faces(&mut m, 2.0);
    m.set_dt(0.5 * m.critical_dt()).unwrap();
    let breakable = m.breakable_mask().iter().filter(|&&b| b != 0).count();
    let cut = m.num_cut();
    let mut damaged_seen = false;
    for _ in 0..400 {
        m.step(10).unwrap();
        let dmg = m.bond_damage();
        damaged_seen |= dmg.iter().any(|&x| x > 0.0 && x < 1.0);
        if m.num_broken() > 0 && damaged_seen {
            break;
        }
    }
    assert!(
        m.num_broken() > 0 && m.num_broken() + cut < breakable,
        "partly broken: {} broken, {cut} cut, {breakable} breakable",
        m.num_broken()
    );
    assert!(damaged_seen, "no bond was ever damaged but not broken");
    (m, cut)
}

/// Over a fracturing run, each bond's damage, normal force and state agree with one another and
/// with the broken mask.
#[test]
fn bond_outputs_agree_over_a_fracturing_run() {
    let (m, cut) = partly_broken();
    let dmg = m.bond_damage();
    let states = m.bond_states();
    let f = m.bond_normal_forces();
    let kn = m.micro().kn;
    let u = m.displacements().to_vec();
    let broken = m.broken_mask().to_vec();
    let lat = m.lattice();
    let (mut damaged, mut broken_n) = (0, 0);
    for b in 0..lat.num_bonds() {
        assert!((0.0..=1.0).contains(&dmg[b]), "bond {b}: damage {}", dmg[b]);
        assert_eq!(
            states[b].broken != 0,
            broken[b] != 0,
            "bond {b}: state and mask"
        );
        assert_eq!(dmg[b] == 1.0, broken[b] != 0, "bond {b}: damage {}", dmg[b]);
        let (i, j) = (lat.bond_i[b] as usize, lat.bond_j[b] as usize);
        let (dir, _) = lat.geom(b);
        let un: f64 = (0..3).map(|a| (u[j][a] - u[i][a]) * dir[a]).sum();
        let want = if broken[b] != 0 {
            broken_n += 1;
            kn * un.min(0.0)
        } else if un > 0.0 {
            kn * (1.0 - dmg[b]) * un
        } else {
            kn * un
        };
        damaged += (dmg[b] > 0.0 && dmg[b] < 1.0) as usize;
        assert!(
            (f[b] - want).abs() <= 1e-9 * kn * un.abs().max(1e-12),
            "bond {b}: force {} N, want {want} N (damage {})",
            f[b],
            dmg[b]
        );
        if dmg[b] > 0.0 && dmg[b] < 1.0 {
            let s = &states[b];
            assert!(
                (1.0 - s.f_max / s.u_max / kn - dmg[b]).abs() < 1e-12,
                "bond {b}: damage from its state"
            );
        }
    }
    assert_eq!(broken_n, m.num_broken() + cut);
    assert!(damaged + broken_n > cut, "nothing damaged");
}

/// A Python with meshio, or None (then the test fails when `CI` is set: CI installs it).
fn meshio_python() -> Option<&'static str> {
    let found = ["python3", "/usr/bin/python3"].into_iter().find(|py| {
        std::process::Command::new(py)
            .args(["-c", "import meshio"])
            .output()
            .is_ok_and(|o| o.status.success())
    });
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set and no python3 imports meshio (Debian: apt-get install python3-meshio)"
        );
        eprintln!("skipped: no python3 with meshio (apt-get install python3-meshio)");
    }
    found
}

/// Read `path` with meshio and return its arrays by name: `points`, `vertex` and `line`
/// (connectivity), and every point and cell data array, flattened.
fn read_with_meshio(
    py: &str,
    path: &std::path::Path,
) -> std::collections::HashMap<String, Vec<f64>> {
    let script = r#"
import sys, meshio
m = meshio.read(sys.argv[1], file_format="vtk")
def put(name, a):
    print(name, *[repr(float(x)) for x in a.ravel()])
put("points", m.points)
for c in m.cells:
    put(c.type, c.data)
for k, v in m.point_data.items():
    put(k, v)
for k, v in m.cell_data.items():
    import numpy
    put(k, numpy.concatenate([x.ravel() for x in v]))
"#;
    let out = std::process::Command::new(py)
        .args(["-c", script])
        .arg(path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "meshio failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let mut w = l.split_whitespace();
            let name = w.next().unwrap().to_string();
            (name, w.map(|x| x.parse::<f64>().unwrap()).collect())
        })
        .collect()
}

/// The VTK snapshot of a partly broken block, binary (as `dlsm_lattice_write_vtk` writes it)
/// and ASCII, read back by meshio: the points, displacements, damage, stress, strain and the
/// broken bonds' lines equal the model's queries (to the file's 32-bit floats).
#[test]
fn vtk_snapshot_reads_back_with_meshio() {
    let Some(py) = meshio_python() else { return };
    let (mut m, _) = partly_broken();
    let dir = std::env::temp_dir().join(format!("dlsm_outputs_vtk_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let n = m.num_particles();
    let u: Vec<f64> = m.displacements().iter().flatten().copied().collect();
    let pos: Vec<f64> = m.positions().iter().flatten().copied().collect();
    let damage = m.damage();
    let stress = m.particle_stresses();
    let strain = m.strains().to_vec();
    let lines = m.broken_bond_cells();
    assert!(!lines.is_empty());
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32 as f64).collect::<Vec<_>>();
    for fmt in [dlsm::vtk::Format::Binary, dlsm::vtk::Format::Ascii] {
        let path = dir.join(format!("snap_{fmt:?}.vtk"));
        m.write_vtk(&path, "test", m.time(), fmt).unwrap();
        let r = read_with_meshio(py, &path);
        assert_eq!(r["points"], f32s(&pos), "{fmt:?}: points");
        assert_eq!(r["vertex"].len(), n, "{fmt:?}: one vertex a particle");
        let want_lines: Vec<f64> = lines
            .iter()
            .flat_map(|l| [l.0 as f64, l.1 as f64])
            .collect();
        assert_eq!(r["line"], want_lines, "{fmt:?}: broken bonds");
        assert_eq!(r["displacement"], f32s(&u), "{fmt:?}: displacement");
        assert_eq!(r["damage"], f32s(&damage), "{fmt:?}: damage");
        let sxx: Vec<f64> = stress.iter().map(|s| s[0]).collect();
        assert_eq!(r["sig_xx"], f32s(&sxx), "{fmt:?}: sig_xx");
        let syz: Vec<f64> = stress.iter().map(|s| s[3]).collect();
        assert_eq!(r["sig_yz"], f32s(&syz), "{fmt:?}: sig_yz");
        // The tensor's (0, 1) entry is the xy component.
        let exy: Vec<f64> = strain.iter().map(|s| s[5]).collect();
        let t: Vec<f64> = r["strain"].chunks(9).map(|c| c[1]).collect();
        assert_eq!(t, f32s(&exy), "{fmt:?}: strain xy");
        let kinds: Vec<f64> = (0..n)
            .map(|_| 0.0)
            .chain(lines.iter().map(|l| l.2 as f64))
            .collect();
        assert_eq!(r["cell_kind"], kinds, "{fmt:?}: cell kinds");
        assert!(kinds.contains(&1.0) && kinds.contains(&2.0));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The C functions: the two-call pattern (`needed` required and set on OK and on
/// BUFFER_TOO_SMALL, which writes nothing else; `buf` NULL only with capacity 0), NULL
/// arguments, and `dlsm_lattice_write_vtk`'s refusals and atomic write.
#[test]
fn the_c_functions_follow_the_two_call_pattern() {
    use dlsm::capi::common::dlsm_last_error_message;
    use dlsm::capi::dlsm_status::{self, *};
    use dlsm::capi::lattice::{
        dlsm_lattice_free, dlsm_lattice_new_box, dlsm_lattice_num_bonds,
        dlsm_lattice_num_particles, dlsm_lattice_step,
    };
    use dlsm::capi::outputs::*;
    use std::ptr::{null, null_mut};
    let message = || {
        let mut buf = [0 as std::ffi::c_char; 512];
        let mut need = 0usize;
        // SAFETY: a 512-byte buffer and a valid out-pointer.
        unsafe { dlsm_last_error_message(buf.as_mut_ptr(), buf.len(), &mut need) };
        // SAFETY: the library NUL-terminates the message.
        unsafe { std::ffi::CStr::from_ptr(buf.as_ptr()) }
            .to_string_lossy()
            .into_owned()
    };
    // SAFETY: every pointer passed is valid or NULL, as each call's contract allows.
    unsafe {
        let mut lat = null_mut();
        assert_eq!(
            dlsm_lattice_new_box(4, 3, 2, 1e-4, &mut lat),
            DLSM_STATUS_OK
        );
        assert_eq!(dlsm_lattice_step(lat, 3), DLSM_STATUS_OK);
        let (mut nb, mut np) = (0usize, 0usize);
        assert_eq!(dlsm_lattice_num_bonds(lat, &mut nb), DLSM_STATUS_OK);
        assert_eq!(dlsm_lattice_num_particles(lat, &mut np), DLSM_STATUS_OK);
        type F = unsafe fn(
            *mut dlsm::capi::lattice::dlsm_lattice,
            *mut f64,
            usize,
            *mut usize,
        ) -> dlsm_status;
        let calls: [(&str, F, usize); 3] = [
            (
                "dlsm_lattice_bond_normal_forces",
                |l, b, c, n| dlsm_lattice_bond_normal_forces(l, b, c, n),
                nb,
            ),
            (
                "dlsm_lattice_bond_damage",
                |l, b, c, n| dlsm_lattice_bond_damage(l, b, c, n),
                nb,
            ),
            (
                "dlsm_lattice_stresses",
                |l, b, c, n| dlsm_lattice_stresses(l, b, c, n),
                6 * np,
            ),
        ];
        for (name, f, want) in calls {
            let mut need = 7usize;
            assert_eq!(
                f(lat, null_mut(), 0, &mut need),
                DLSM_STATUS_BUFFER_TOO_SMALL,
                "{name}"
            );
            assert_eq!(need, want, "{name}");
            assert!(
                message().contains(&format!("{want} are needed")),
                "{name}: {}",
                message()
            );
            let mut buf = vec![-1.0f64; want];
            assert_eq!(
                f(lat, buf.as_mut_ptr(), want - 1, &mut need),
                DLSM_STATUS_BUFFER_TOO_SMALL
            );
            assert!(
                buf.iter().all(|&x| x == -1.0),
                "{name}: BUFFER_TOO_SMALL wrote the buffer"
            );
            assert_eq!(
                f(lat, buf.as_mut_ptr(), want, null_mut()),
                DLSM_STATUS_NULL_ARGUMENT
            );
            assert_eq!(message(), format!("{name}: argument `needed` is NULL"));
            assert_eq!(
                f(lat, null_mut(), want, &mut need),
                DLSM_STATUS_NULL_ARGUMENT
            );
            assert_eq!(
                f(null_mut(), buf.as_mut_ptr(), want, &mut need),
                DLSM_STATUS_NULL_ARGUMENT
            );
            need = 0;
            assert_eq!(
                f(lat, buf.as_mut_ptr(), want + 5, &mut need),
                DLSM_STATUS_OK,
                "{name}"
            );
            assert_eq!(need, want);
            assert!(buf.iter().all(|x| *x != -1.0 && x.is_finite()), "{name}");
        }
        let mut states = vec![dlsm::law::dlsm_bond_state::default(); nb];
        let mut need = 0usize;
        assert_eq!(
            dlsm_lattice_bond_states(lat, states.as_mut_ptr(), nb - 1, &mut need),
            DLSM_STATUS_BUFFER_TOO_SMALL
        );
        assert_eq!(need, nb);
        assert_eq!(
            dlsm_lattice_bond_states(lat, states.as_mut_ptr(), nb, &mut need),
            DLSM_STATUS_OK
        );

        let dir = std::env::temp_dir().join(format!("dlsm_capi_vtk_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = std::ffi::CString::new(dir.join("a.vtk").to_str().unwrap()).unwrap();
        assert_eq!(
            dlsm_lattice_write_vtk(null_mut(), path.as_ptr()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(
            dlsm_lattice_write_vtk(lat, null()),
            DLSM_STATUS_NULL_ARGUMENT
        );
        assert_eq!(message(), "dlsm_lattice_write_vtk: argument `path` is NULL");
        assert_eq!(
            dlsm_lattice_write_vtk(lat, c"".as_ptr()),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        let bad = std::ffi::CString::new(dir.join("missing/a.vtk").to_str().unwrap()).unwrap();
        assert_eq!(
            dlsm_lattice_write_vtk(lat, bad.as_ptr()),
            DLSM_STATUS_INVALID_ARGUMENT
        );
        assert!(
            message().contains("cannot write") && message().contains("missing/a.vtk"),
            "{}",
            message()
        );
        assert_eq!(dlsm_lattice_write_vtk(lat, path.as_ptr()), DLSM_STATUS_OK);
        let bytes = std::fs::read(dir.join("a.vtk")).unwrap();
        let p = dlsm::vtk::read(&bytes).unwrap();
        assert_eq!((p.points.len(), p.vertices), (np, np));
        // Only the file itself: the temporary was renamed over it.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).ok();
        dlsm_lattice_free(lat);
    }
}
