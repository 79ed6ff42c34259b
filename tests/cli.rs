//! The `dlsm` command line: `dlsm params` prints the paper's numbers, `dlsm bench` its CSV, and
//! every subcommand answers `--help`.

use std::collections::HashMap;
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dlsm"))
        .args(args)
        .output()
        .expect("run dlsm");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn values(stdout: &str) -> HashMap<String, f64> {
    stdout
        .lines()
        .filter_map(|l| {
            let (k, v) = l.split_once(" = ")?;
            Some((k.trim().to_string(), v.trim().parse::<f64>().ok()?))
        })
        .collect()
}

fn near(v: &HashMap<String, f64>, key: &str, want: f64, tol: f64) {
    let got = *v.get(key).unwrap_or_else(|| panic!("`{key}` not printed"));
    assert!(
        ((got - want) / want).abs() <= tol,
        "{key} = {got}, want {want} within {tol}"
    );
}

#[test]
fn params_prints_the_paper_plate() {
    let (code, out, err) = run(&["params"]);
    assert_eq!(code, 0, "{err}");
    let v = values(&out);
    assert_eq!(v["particles"], 512_000.0);
    assert_eq!(v["bonds"], 4_328_980.0);
    near(&v, "alpha_per_m", 140.19e3, 1e-4);
    near(&v, "kn_N_per_m", 220.4e3, 1e-3);
    near(&v, "ks_N_per_m", -65.3e3, 1e-3);
    near(&v, "mass_kg", 1.18e-9, 1e-6);
    assert!(
        v["dt_crit_s"] > 1e-8 && v["dt_crit_s"] < 1e-7,
        "the paper's 0.01 us must be stable"
    );
    near(&v, "u_ult_m", 6.79e-6, 5e-3);
    near(&v, "delta1", 0.3575, 1.5e-3);
    near(&v, "kred_over_kn", 0.667, 1.5e-3);
    near(&v, "alpha_eq13", 0.4213, 5e-4);
    near(&v, "gf_N_per_m", 300.0, 1e-3);
    // Peak force of the rate-independent law: the plateau k_n delta1 u* = k_n (sigma/E) l*.
    near(
        &v,
        "peak_force_N",
        v["kn_N_per_m"] * 75e6 / 3.09e9 * 1e-4,
        2e-6,
    );
    // The rate filter's default time constant: a spacing over the shear-wave speed.
    near(&v, "rate_window_s", 1e-4 / v["c_s_m_s"], 1e-5);
    near(&v, "rate_window_s", 1.0154e-7, 1e-4);
}

/// The paper's ten-layer plate and the default's two-layer one are not PMMA in plane stress
/// (906.9 m/s): their own Rayleigh speeds are 948 and 1,091 m/s; matched springs give the
/// two-layer plate E and nu (README, the plate section).
#[test]
fn params_prints_the_plate_moduli_and_rayleigh_speed() {
    let (code, out, err) = run(&["params"]);
    assert_eq!(code, 0, "{err}");
    let v = values(&out);
    near(&v, "c_rayleigh_plane_stress_m_s", 906.9, 2e-3);
    near(&v, "plate_c_rayleigh_m_s", 947.9, 2e-3);
    near(&v, "plate_youngs_y_Pa", 1.033 * 3.09e9, 2e-3);
    let (code, out, err) = run(&["params", "--nz", "2"]);
    assert_eq!(code, 0, "{err}");
    let v = values(&out);
    near(&v, "plate_c_rayleigh_m_s", 1091.2, 2e-3);
    near(&v, "plate_poisson", 0.555, 2e-3);
    let (code, out, err) = run(&["params", "--nz", "2", "--springs", "plate"]);
    assert_eq!(code, 0, "{err}");
    let v = values(&out);
    near(&v, "plate_youngs_y_Pa", 3.09e9, 1e-6);
    near(&v, "plate_poisson", 0.35, 1e-5);
    near(&v, "plate_c_rayleigh_m_s", 988.3, 2e-3);
    assert!(v["ks_N_per_m"] > 0.0, "two matched layers have k_s > 0");
}

#[test]
fn params_refuses_bad_input_with_a_message() {
    let (code, _, err) = run(&["params", "--spacing-mm", "0.4"]);
    assert_eq!(code, 2);
    assert!(err.contains("delta1") && err.contains("delta2"), "{err}");
    let (code, _, err) = run(&["params", "--nu", "0.5"]);
    assert_eq!(code, 2);
    assert!(err.contains("Poisson"), "{err}");
    let (code, _, err) = run(&["params", "--bogus", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown option"), "{err}");
}

#[test]
fn bench_writes_its_csv_contract() {
    let dir = std::env::temp_dir().join(format!("dlsm-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("bench.csv");
    let (code, out, err) = run(&[
        "bench",
        "--sizes",
        "40x20x2",
        "--threads",
        "1,2",
        "--steps",
        "2",
        "--rounds",
        "1",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ms_per_step"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("particles,bonds,threads,ms_per_step,bond_steps_per_s,bytes_per_particle")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    for (r, th) in rows.iter().zip([1.0, 2.0]) {
        assert_eq!(r[0], 1600.0);
        assert_eq!(r[2], th);
        assert!(r[3] > 0.0 && r[4] > 0.0);
        // bond-steps per second is bonds over the step time
        assert!(((r[4] * r[3] * 1e-3) / r[1] - 1.0).abs() < 1e-3);
        assert!(r[5] > 100.0 && r[5] < 1e5, "bytes per particle {}", r[5]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_times_every_bond_breakable_and_refuses_a_bad_set() {
    let args = [
        "bench",
        "--sizes",
        "40x20x2",
        "--threads",
        "1",
        "--steps",
        "2",
        "--rounds",
        "1",
    ];
    let (code, out, err) = run(&[&args[..], &["--breakable", "all"]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ms_per_step"), "{out}");
    let (code, _, err) = run(&[&args[..], &["--breakable", "some"]].concat());
    assert_ne!(code, 0);
    assert!(
        err.contains("--breakable must be paper, plane or all"),
        "{err}"
    );
}

/// Every subcommand answers `--help` and `-h` with its usage and its options on stdout and exits
/// 0, running nothing; `dlsm --help` lists the subcommands; an unknown one is refused.
#[test]
fn every_subcommand_answers_help() {
    for (cmd, opt) in [
        ("params", "--spacing-mm"),
        ("bench", "--sizes"),
        ("sweep", "--tolerance-pct"),
        ("calibrate", "--evals"),
        ("pmma", "--law"),
    ] {
        for flag in ["--help", "-h"] {
            let (code, stdout, stderr) = run(&[cmd, flag]);
            assert_eq!(code, 0, "{cmd} {flag}: {stderr}");
            assert!(
                stdout.starts_with(&format!("usage: dlsm {cmd}")),
                "{cmd} {flag}: {stdout}"
            );
            assert!(stdout.contains(opt), "{cmd} {flag} lists {opt}: {stdout}");
            assert!(stderr.is_empty(), "{cmd} {flag}: {stderr}");
        }
        // Among other options too, and before a bad one.
        let (code, stdout, _) = run(&[cmd, "--bogus", "--help"]);
        assert_eq!(code, 0, "{cmd}");
        assert!(stdout.starts_with(&format!("usage: dlsm {cmd}")), "{cmd}");
    }
    for flag in ["--help", "-h", "help"] {
        let (code, stdout, _) = run(&[flag]);
        assert_eq!(code, 0, "{flag}");
        for cmd in ["params", "bench", "sweep", "calibrate", "pmma"] {
            assert!(
                stdout.contains(&format!("  {cmd} ")),
                "{flag} lists {cmd}: {stdout}"
            );
        }
    }
    let (code, _, stderr) = run(&["nonsense"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("unknown command `nonsense`"), "{stderr}");
}
