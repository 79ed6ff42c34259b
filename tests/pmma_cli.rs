//! `dlsm pmma` on a small plate: the CSV contract, the tip history, the charts and the VTK files.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const HEADER: &str =
    "law,delta_mm,W_N_per_m,v_exp_m_s,v_sim_m_s,error_pct,arrested,branched,particles,bonds,steps,wall_s,status,energy_error_pct";
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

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

/// The small plate of the quick sweep and calibrate checks (mm): length, height, pre-crack.
const SMALL_PLATE: [&str; 6] = ["--length-mm", "8", "--height-mm", "4", "--crack-mm", "1.5"];

/// An 8 x 4 mm plate with a 1 mm crack, the speed window and a time limit (quick runs).
const RUNNING_PLATE: [&str; 10] = [
    "--length-mm",
    "8",
    "--height-mm",
    "4",
    "--crack-mm",
    "1",
    "--window-mm",
    "2,7",
    "--max-time-us",
    "40",
];

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dlsm_pmma_cli_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Rows of a CSV file as header-keyed maps, and the header line.
fn csv(path: &Path) -> (String, Vec<HashMap<String, String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("header").to_string();
    let keys: Vec<&str> = header.split(',').collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            assert_eq!(
                v.len(),
                keys.len(),
                "row `{l}` has {} fields, header {}",
                v.len(),
                keys.len()
            );
            keys.iter()
                .zip(v)
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        })
        .collect();
    (header, rows)
}

fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    let v = &row[key];
    v.parse::<f64>()
        .unwrap_or_else(|_| panic!("{key} = `{v}` is not a number"))
}

fn eq1(w: f64) -> f64 {
    (675.0 * (1.0 - 1000.0 / w)).max(0.0)
}

fn assert_png(path: &Path) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        b.len() > 1000,
        "{} is only {} bytes",
        path.display(),
        b.len()
    );
    assert_eq!(b[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
}

/// Tip CSV: the header, and t and tip non-decreasing, the first at the crack length.
fn check_tip(path: &Path, crack_mm: f64) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_us,tip_mm"));
    let pts: Vec<(f64, f64)> = lines
        .map(|l| {
            let (t, x) = l.split_once(',').expect("two columns");
            (t.parse().unwrap(), x.parse().unwrap())
        })
        .collect();
    assert!(!pts.is_empty());
    assert!(
        (pts[0].1 - crack_mm).abs() < 1e-9,
        "the tip starts at the crack: {:?}",
        pts[0]
    );
    for w in pts.windows(2) {
        assert!(
            w[1].0 >= w[0].0 && w[1].1 >= w[0].1,
            "tip history must not decrease: {w:?}"
        );
    }
    pts
}

/// The VTK files written: each parses, with one point per particle and arrays of the right length.
fn check_vtk(dir: &Path, prefix: &str, particles: usize, ascii: bool) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).expect("vtk folder") {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        assert!(
            name.starts_with(prefix) && name.ends_with(".vtk"),
            "unexpected file {name}"
        );
        let bytes = std::fs::read(&path).unwrap();
        // The header, read here independently of the library's reader.
        let head: Vec<&[u8]> = bytes.splitn(4, |b| *b == b'\n').take(3).collect();
        assert_eq!(head[0], b"# vtk DataFile Version 3.0", "{name}");
        assert_eq!(
            head[2],
            if ascii { &b"ASCII"[..] } else { &b"BINARY"[..] },
            "{name}"
        );
        let p = dlsm::vtk::read(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(p.points.len(), particles, "{name}: POINTS count");
        assert_eq!(p.vertices, particles, "{name}: VERTICES count");
        let want = [
            ("displacement", 3),
            ("velocity", 3),
            ("strain", 9),
            ("eps_xx", 1),
            ("eps_yy", 1),
            ("eps_xy", 1),
            ("damage", 1),
        ];
        for (k, c) in want {
            let (comps, v) = p
                .point_data
                .get(k)
                .unwrap_or_else(|| panic!("{name}: no `{k}`"));
            assert_eq!(*comps, c, "{name}: {k} components");
            assert_eq!(v.len(), c * particles, "{name}: {k} length");
            assert!(v.iter().all(|x| x.is_finite()), "{name}: {k} finite");
        }
        assert!(p.point_data["damage"]
            .1
            .iter()
            .all(|d| (0.0..=1.0).contains(d)));
        assert!(p.field.contains_key("TIME"));
        n += 1;
    }
    n
}

#[test]
fn pmma_small_plate_writes_the_contract() {
    let out = tmpdir("contract");
    let o = out.to_str().unwrap();
    let mut args = vec![
        "pmma",
        "--law",
        "ri",
        "--delta",
        "0.10",
        "--spacing-mm",
        "0.1",
        "--layers",
        "1",
    ];
    args.extend(RUNNING_PLATE);
    args.extend(["--vtk-every", "10", "--threads", "1", "--out", o, "--quiet"]);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(
        !stderr.contains("steps/s")
            && !stderr.contains("static preload")
            && !stderr.contains(" %  t ="),
        "--quiet prints no progress: {stderr}"
    );
    // The table: a header and one row.
    let table: Vec<&str> = stdout.lines().collect();
    assert_eq!(table.len(), 2, "{stdout}");
    assert!(
        table[0].contains("v_sim") && table[1].starts_with("ri"),
        "{stdout}"
    );

    let (header, rows) = csv(&out.join("pmma.csv"));
    assert_eq!(header, HEADER);
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(r["law"], "ri");
    assert_eq!(r["delta_mm"], "0.10");
    // Eq. 17 for h = 4 mm: 2 E Delta^2 / h.
    let w = 2.0 * 3.09e9 * 0.1e-3f64.powi(2) / 4e-3;
    let got_w = num(r, "W_N_per_m");
    assert!(
        got_w.is_finite() && ((got_w - w) / w).abs() < 1e-9,
        "W = {got_w}, want {w}"
    );
    assert!((num(r, "v_exp_m_s") - eq1(w)).abs() < 1e-6 * eq1(w));
    let v_sim = num(r, "v_sim_m_s");
    let err = num(r, "error_pct");
    if v_sim.is_nan() {
        assert_eq!(r["v_sim_m_s"], "nan");
        assert!(err.is_nan());
    } else {
        assert!((err - 100.0 * (v_sim / eq1(w) - 1.0)).abs() < 1e-6);
    }
    for k in ["arrested", "branched"] {
        assert!(r[k] == "true" || r[k] == "false", "{k} = {}", r[k]);
    }
    assert_eq!(num(r, "particles"), 80.0 * 40.0);
    assert!(num(r, "bonds") > 0.0 && num(r, "steps") > 0.0 && num(r, "wall_s") >= 0.0);
    assert!(
        ["ok", "unstable", "runaway", "timeout", "short"].contains(&r["status"].as_str()),
        "{}",
        r["status"]
    );
    assert!(!r["energy_error_pct"].is_empty());

    // The extra CSV: a documented header with the lattice's own W, and one row.
    let (eh, er) = csv(&out.join("pmma_extra.csv"));
    assert!(
        eh.starts_with("law,delta_mm,")
            && eh.contains("w_lattice")
            && eh.contains("w_ratio")
            && eh.contains("static_iterations")
    );
    assert_eq!(er.len(), 1);
    let ratio = num(&er[0], "w_ratio");
    assert!((ratio - num(&er[0], "w_lattice_N_per_m") / w).abs() < 1e-9 * ratio.abs().max(1.0));

    check_tip(&out.join("tip_ri_0.10.csv"), 1.0);
    assert_png(&out.join("v_vs_W.png"));
    assert_png(&out.join("tip_ri.png"));
    // An RI run at 0.10 mm draws no eps_yy maps (those belong to RD-F at 0.16 mm).
    assert!(!out.join("eps_yy_5us.png").exists());
    let files = check_vtk(&out.join("vtk"), "ri_0.10_", 3200, false);
    assert!(files >= 1, "at least the t = 0 snapshot");
    assert!(out.join("vtk/ri_0.10_0.vtk").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// `dlsm pmma --law rdf --delta 0.03 <extra>` on the running plate, one thread, quiet, into
/// a fresh folder `name`: (its folder, pmma.csv's rows, pmma_extra.csv's header and rows).
#[allow(clippy::type_complexity)]
fn run_rdf_003(
    name: &str,
    extra: &[&str],
) -> (
    PathBuf,
    Vec<HashMap<String, String>>,
    String,
    Vec<HashMap<String, String>>,
) {
    let (out, _) = run_rdf_003_on(name, extra, "1");
    let (_, r) = csv(&out.join("pmma.csv"));
    let (eh, er) = csv(&out.join("pmma_extra.csv"));
    (out, r, eh, er)
}

/// `dlsm pmma --law rdf --delta 0.03 <extra>` on the running plate on `threads` threads, quiet,
/// into a fresh folder `name`, which must succeed: (its folder, its stdout).
fn run_rdf_003_on(name: &str, extra: &[&str], threads: &str) -> (PathBuf, String) {
    let out = tmpdir(name);
    let o = out.to_str().unwrap();
    let mut args = vec!["pmma", "--law", "rdf", "--delta", "0.03"];
    args.extend(extra);
    args.extend(RUNNING_PLATE);
    args.extend(["--threads", threads, "--out", o, "--quiet"]);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    (out, stdout)
}

/// `--rate-window`: the filter's time constant is recorded (d / c_S by default, 0 for the
/// paper's instantaneous rate, a given time) and reaches the law (the speeds differ).
#[test]
fn pmma_rate_window_is_recorded_and_used() {
    let mut got = Vec::new();
    for w in ["shear", "instant", "1"] {
        let (out, r, eh, er) = run_rdf_003(&format!("rate_window_{w}"), &["--rate-window", w]);
        assert!(
            eh.ends_with(
                ",c_rayleigh_m_s,rate_window_s,v_path_m_s,v_path_front_m_s,final_path_mm,\
                 branch_above_mm,branch_above_v_m_s,branch_below_mm,branch_below_v_m_s,\
                 branch_above_from_x_mm,branch_above_main_mm,branch_below_from_x_mm,\
                 branch_below_main_mm,energy_payback,energy_paid_pct,energy_unpaid_pct,\
                 poisson_ratio,perturbation_seed,perturbation_m"
            ),
            "{eh}"
        );
        // On the crack plane the crack's path is its advance in x (the two windows may
        // differ by a sample at their edges, by rounding).
        let (v, vp) = (num(&r[0], "v_sim_m_s"), num(&er[0], "v_path_m_s"));
        assert!((vp - v).abs() <= 5e-3 * v, "v_path {vp} against v_sim {v}");
        got.push((num(&er[0], "rate_window_s"), v));
        let _ = std::fs::remove_dir_all(&out);
    }
    // d / c_S: 0.1 mm over PMMA's shear-wave speed, 985 m/s.
    let c_s = (3.09e9 / (2.0 * 1.35) / 1180.0f64).sqrt();
    assert!((got[0].0 - 1e-4 / c_s).abs() < 1e-6 * got[0].0, "{got:?}");
    assert_eq!(got[1].0, 0.0);
    assert!((got[2].0 - 1e-6).abs() < 1e-15, "{got:?}");
    for (w, v) in &got {
        assert!(v.is_finite() && *v > 0.0, "window {w} s: v = {v}");
    }
    // A 1 us filter smooths the rate peaks of a running crack's bonds away (a weaker rate
    // boost): the crack runs faster than with d / c_S, ten times shorter.
    assert!(got[2].1 > got[0].1 && got[0].1 != got[1].1, "{got:?}");
}

/// `--poisson` is recorded in `pmma_extra.csv` (0.35 by default), and the default rate
/// window d / c_S follows it through the shear-wave speed.
#[test]
fn pmma_records_the_poisson_ratio() {
    for (nu, arg) in [(0.35, None), (0.25, Some("0.25"))] {
        let extra: Vec<&str> = arg.map(|a| vec!["--poisson", a]).unwrap_or_default();
        let (out, r, _, er) = run_rdf_003(&format!("poisson_{nu}"), &extra);
        assert_eq!(r[0]["status"], "ok");
        assert_eq!(num(&er[0], "poisson_ratio"), nu);
        let c_s = (3.09e9 / (2.0 * (1.0 + nu)) / 1180.0f64).sqrt();
        let w = num(&er[0], "rate_window_s");
        assert!((w - 1e-4 / c_s).abs() < 1e-6 * w, "nu {nu}: window {w}");
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// `--seed`: the perturbation is recorded (seed and amplitude in m), reaches the run (the
/// energy audit's continuous figures move) and stays a perturbation (on the crack plane, where
/// the crack is not chaotic, the speed moves by under 2 %); a seed gives the same run at any
/// thread count, and another seed another run.
#[test]
fn pmma_seed_perturbs_the_plate_reproducibly() {
    let mut got = Vec::new();
    for (name, extra) in [
        ("none", &[][..]),
        ("seed1", &["--seed", "1"][..]),
        ("seed2", &["--seed", "2", "--perturb", "1e-6"][..]),
    ] {
        let (out, r, _, er) = run_rdf_003(&format!("seed_{name}"), extra);
        assert_eq!(r[0]["status"], "ok", "{name}");
        got.push((r[0].clone(), er[0].clone()));
        let _ = std::fs::remove_dir_all(&out);
    }
    // The seed-1 run again, on two threads.
    let (out, _) = run_rdf_003_on("seed_seed1_threads2", &["--seed", "1"], "2");
    let (_, r2) = csv(&out.join("pmma.csv"));
    let (_, e2) = csv(&out.join("pmma_extra.csv"));
    let _ = std::fs::remove_dir_all(&out);

    let seed =
        |e: &HashMap<String, String>| (num(e, "perturbation_seed"), num(e, "perturbation_m"));
    assert_eq!(seed(&got[0].1), (0.0, 0.0));
    assert_eq!(seed(&got[1].1), (1.0, 1e-9 * 1e-4));
    assert_eq!(seed(&got[2].1), (2.0, 1e-6 * 1e-4));
    // Same seed, other thread count: the same run, to the last bit.
    for key in ["v_sim_m_s", "energy_error_pct", "steps"] {
        assert_eq!(got[1].0[key], r2[0][key], "{key}");
    }
    for key in [
        "negative_dissipation_pct",
        "energy_created_pct",
        "final_tip_mm",
    ] {
        assert_eq!(got[1].1[key], e2[0][key], "{key}");
    }
    // The perturbation reaches the dynamics: the audit's figure differs from the unperturbed
    // run's and between the seeds.
    let audit = |k: usize| num(&got[k].0, "energy_error_pct");
    assert!(
        audit(0) != audit(1) && audit(1) != audit(2),
        "{} {} {}",
        audit(0),
        audit(1),
        audit(2)
    );
    // Several seeds: one run per seed, files ending in _s<seed>, the same runs as one seed at a
    // time, and pmma_ensemble.csv with their mean, sample deviation and standard error.
    let (out, stdout) = run_rdf_003_on("seed_ensemble", &["--seed", "2,1,3-4"], "1");
    assert!(stdout.contains("v_mean_m/s"), "{stdout}");
    let (_, rows) = csv(&out.join("pmma.csv"));
    let (_, extra) = csv(&out.join("pmma_extra.csv"));
    let seeds: Vec<f64> = extra.iter().map(|e| num(e, "perturbation_seed")).collect();
    assert_eq!(seeds, [2.0, 1.0, 3.0, 4.0]);
    for s in [1, 2, 3, 4] {
        assert!(
            out.join(format!("tip_rdf_0.03_s{s}.csv")).exists(),
            "seed {s}"
        );
    }
    assert!(!out.join("tip_rdf_0.03.csv").exists());
    // The charts draw the ensemble (its mean with a bar of one standard error on v(W); one
    // colour and one legend entry per load on the tip chart).
    assert_png(&out.join("v_vs_W.png"));
    assert_png(&out.join("tip_rdf.png"));
    assert_ne!(
        rows[0]["v_sim_m_s"], got[2].0["v_sim_m_s"],
        "seed 2 at 1e-9 and at 1e-6 of the spacing are two runs"
    );
    assert_ne!(rows[0]["v_sim_m_s"], rows[1]["v_sim_m_s"]);
    assert_eq!(
        rows[1]["v_sim_m_s"], got[1].0["v_sim_m_s"],
        "seed 1 alone and in a list"
    );
    let (eh, ens) = csv(&out.join("pmma_ensemble.csv"));
    assert!(
        eh.starts_with(
            "law,delta_mm,runs,ok_runs,v_exp_m_s,v_mean_m_s,v_sd_m_s,v_se_m_s,error_pct"
        ),
        "{eh}"
    );
    assert_eq!(ens.len(), 1);
    let v: Vec<f64> = rows.iter().map(|r| num(r, "v_sim_m_s")).collect();
    let mean = v.iter().sum::<f64>() / 4.0;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
    assert_eq!((num(&ens[0], "runs"), num(&ens[0], "ok_runs")), (4.0, 4.0));
    assert!((num(&ens[0], "v_mean_m_s") - mean).abs() < 1e-9 * mean);
    assert!((num(&ens[0], "v_sd_m_s") - sd).abs() < 1e-9 * mean, "{sd}");
    assert!((num(&ens[0], "v_se_m_s") - sd / 2.0).abs() < 1e-9 * mean);
    let v_exp = num(&rows[0], "v_exp_m_s");
    assert!((num(&ens[0], "error_pct") - 100.0 * (mean / v_exp - 1.0)).abs() < 1e-9);
    let _ = std::fs::remove_dir_all(&out);

    // It does not change the physics of a crack that is not chaotic: on this small plate the
    // speed of a crack-plane run is a draw with a spread of about 0.5 % (seeds 1-3 at 1e-9 and
    // 2 at 1e-6: 273.0-275.6 m/s against 276.8 unperturbed), from the block-by-block tip
    // samples of a 5 mm window.
    let v0 = num(&got[0].0, "v_sim_m_s");
    for (k, (r, _)) in got.iter().enumerate().skip(1) {
        let v = num(r, "v_sim_m_s");
        assert!(
            (v / v0 - 1.0).abs() < 0.02,
            "seed run {k}: {v} against {v0} m/s"
        );
    }
}

/// Runs at once (`--jobs`) change neither a number nor the order of the rows: the CSV files
/// keep law-by-law, load-by-load order although the all-breakable runs start first, and the
/// static reference solve counts in the table's first run either way.
#[test]
fn pmma_jobs_give_the_same_rows_in_table_order() {
    let mut got = Vec::new();
    for jobs in ["1", "3"] {
        let out = tmpdir(&format!("jobs{jobs}"));
        let o = out.to_str().unwrap();
        let mut args = vec![
            "pmma",
            "--law",
            "ri,rdf",
            "--delta",
            "0.03,0.16",
            "--layers",
            "1",
        ];
        args.extend(RUNNING_PLATE);
        args.extend(["--jobs", jobs, "--threads", "1"]);
        args.extend(["--out", o]);
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
        let table: Vec<String> = stdout
            .lines()
            .skip(1)
            .map(|l| l.split_whitespace().take(2).collect::<Vec<_>>().join(" "))
            .collect();
        assert_eq!(
            table,
            ["ri 0.03", "ri 0.16", "rdf 0.03", "rdf 0.16"],
            "jobs {jobs}:\n{stdout}"
        );
        // Several at once, the all-breakable runs start first; one at a time, the table's order.
        let first = stderr
            .lines()
            .find(|l| l.contains("then dynamics"))
            .unwrap_or("");
        let want = if jobs == "3" { "0.16]" } else { "[ri 0.03]" };
        assert!(
            first.contains(want),
            "jobs {jobs} starts with {want}: {stderr}"
        );
        let (_, rows) = csv(&out.join("pmma.csv"));
        let (_, extra) = csv(&out.join("pmma_extra.csv"));
        assert_eq!(rows.len(), 4);
        let order: Vec<String> = rows
            .iter()
            .map(|r| format!("{} {}", r["law"], r["delta_mm"]))
            .collect();
        assert_eq!(order, ["ri 0.03", "ri 0.16", "rdf 0.03", "rdf 0.16"]);
        // Everything but the timings.
        let strip = |rs: &[HashMap<String, String>], drop: &[&str]| -> Vec<Vec<(String, String)>> {
            rs.iter()
                .map(|r| {
                    let mut v: Vec<(String, String)> = r
                        .iter()
                        .filter(|(k, _)| !drop.contains(&k.as_str()))
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect();
                    v.sort();
                    v
                })
                .collect()
        };
        // The branch tips: a file for each all-breakable run only, whose last row is the
        // extra CSV's longest branches.
        for r in &extra {
            let stem = format!("{}_{}", r["law"], r["delta_mm"]);
            let path = out.join(format!("branches_{stem}.csv"));
            if r["delta_mm"] == "0.03" {
                assert!(!path.exists(), "{}", path.display());
                assert_eq!(num(r, "branch_above_mm"), 0.0);
                continue;
            }
            let (bh, br) = csv(&path);
            assert_eq!(
                bh,
                "t_us,tip_mm,above_x_mm,above_y_mm,above_length_mm,above_from_x_mm,below_x_mm,\
                 below_y_mm,below_length_mm,below_from_x_mm"
            );
            let last = br.last().unwrap_or_else(|| panic!("{stem}: no samples"));
            for side in ["above", "below"] {
                let want = num(r, &format!("branch_{side}_mm"));
                let got = last[&format!("{side}_length_mm")]
                    .parse::<f64>()
                    .unwrap_or(0.0);
                assert!(
                    (got - want).abs() <= 1e-9 * want.max(1.0),
                    "{stem} {side}: {got} {want}"
                );
            }
        }
        let iters: Vec<f64> = extra.iter().map(|r| num(r, "static_iterations")).collect();
        got.push((
            strip(&rows, &["wall_s"]),
            strip(&extra, &["static_wall_s"]),
            iters,
        ));
        let _ = std::fs::remove_dir_all(&out);
    }
    assert!(
        got[0].0 == got[1].0,
        "pmma.csv differs between --jobs 1 and 3"
    );
    assert!(
        got[0].1 == got[1].1,
        "pmma_extra.csv differs between --jobs 1 and 3"
    );
    // The reference solve (hundreds of CG iterations) is in the first row only; the other
    // runs start from its scaled solution.
    let it = &got[1].2;
    assert!(
        it[0] > 3.0 * it[1..].iter().cloned().fold(0.0, f64::max),
        "{it:?}"
    );
}

#[test]
fn pmma_crack_runs_and_ascii_vtk_series() {
    // Delta = 0.03 mm on the 4 mm plate is below the failure strain: the crack has to run.
    let out = tmpdir("run");
    let o = out.to_str().unwrap();
    let mut args = vec!["pmma", "--law", "rdf", "--delta", "0.03"];
    args.extend(RUNNING_PLATE);
    args.extend([
        "--vtk-every",
        "5",
        "--vtk-format",
        "ascii",
        "--threads",
        "2",
        "--out",
        o,
    ]);
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let (_, rows) = csv(&out.join("pmma.csv"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["law"], "rdf");
    assert_eq!(rows[0]["delta_mm"], "0.03");
    let pts = check_tip(&out.join("tip_rdf_0.03.csv"), 1.0);
    assert!(
        pts.last().unwrap().1 > 2.0,
        "the crack ran: {:?}",
        pts.last()
    );
    let v = num(&rows[0], "v_sim_m_s");
    assert!(v.is_finite() && v > 0.0, "v_sim = {v}");
    // The defaults (README: the sweep's pick): two layers, fit `ultimate`, shear `off`.
    let (_, extra) = csv(&out.join("pmma_extra.csv"));
    assert_eq!(extra[0]["layers"], "2");
    assert_eq!(extra[0]["fit_weight"], "ultimate");
    assert_eq!(extra[0]["damaged_shear"], "off");
    assert_eq!(rows[0]["particles"], "6400");
    let files = check_vtk(&out.join("vtk"), "rdf_0.03_", 6400, true);
    assert!(files >= 3, "{files} VTK files");
    assert!(out.join("vtk/rdf_0.03_5.vtk").exists());
    assert_png(&out.join("tip_rdf.png"));
    let _ = std::fs::remove_dir_all(&out);
}

/// `--springs plate`: the two-layer plate then stores Eq. 17's W (the default's Eq. 2 springs
/// store 1.13 x), its Rayleigh speed (`c_rayleigh_m_s`) falls from 1,091 to 988 m/s, and with
/// k_s > 0 the crack-plane run creates under a tenth of the energy the default creates.
#[test]
fn pmma_plate_springs_store_eq17_and_lower_the_rayleigh_speed() {
    let mut got = Vec::new();
    for springs in ["eq2", "plate"] {
        let out = tmpdir(&format!("springs_{springs}"));
        let o = out.to_str().unwrap();
        let mut args = vec!["pmma", "--law", "rdf", "--delta", "0.03", "--layers", "2"];
        args.extend(RUNNING_PLATE);
        args.extend([
            "--threads",
            "1",
            "--springs",
            springs,
            "--out",
            o,
            "--quiet",
        ]);
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
        let (_, r) = csv(&out.join("pmma.csv"));
        let (_, er) = csv(&out.join("pmma_extra.csv"));
        assert_eq!(er[0]["springs"], springs);
        assert_eq!(r[0]["status"], "ok", "{springs}");
        got.push((
            num(&er[0], "w_ratio"),
            num(&er[0], "c_rayleigh_m_s"),
            num(&er[0], "energy_created_pct"),
        ));
        let _ = std::fs::remove_dir_all(&out);
    }
    let ((w_eq2, c_eq2, _), (w_plate, c_plate, created)) = (got[0], got[1]);
    // The 8 x 4 mm plate's model-wide alpha differs a little from the 32 x 16 mm plate's.
    assert!(
        w_eq2 > 1.08 && c_eq2 > 1060.0,
        "eq2: w_ratio {w_eq2}, c_R {c_eq2}"
    );
    assert!((w_plate - 1.0).abs() < 0.02, "plate: w_ratio {w_plate}");
    assert!((c_plate - 988.3).abs() < 1.0, "plate: c_R {c_plate}");
    assert!(
        (0.0..0.1).contains(&created) && created < 0.1 * got[0].2,
        "plate: created {created} %, eq2 {} %",
        got[0].2
    );
    // --rate-rdf reaches the law: a lower u-dot_ref^u boosts the bonds more and slows the crack.
    let speed = |extra: &[&str]| {
        let out = tmpdir(&format!("rate_{}", extra.len()));
        let o = out.to_str().unwrap();
        let mut args = vec!["pmma", "--law", "rdf", "--delta", "0.03", "--layers", "2"];
        args.extend(RUNNING_PLATE);
        args.extend(["--threads", "1", "--out", o, "--quiet"]);
        args.extend(extra);
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
        let (_, r) = csv(&out.join("pmma.csv"));
        let _ = std::fs::remove_dir_all(&out);
        num(&r[0], "v_sim_m_s")
    };
    let (paper, slow) = (speed(&[]), speed(&["--rate-rdf", "20,5,4,0.2"]));
    assert!(
        slow < 0.97 * paper,
        "--rate-rdf 20,5,4,0.2: {slow} m/s, the paper's: {paper}"
    );
    let (code, _, err) = run(&["pmma", "--rate-rdf", "40,5,4"]);
    assert_eq!(code, 2);
    assert!(err.contains("--rate-rdf"), "{err}");
    let (code, _, err) = run(&["pmma", "--springs", "bulk"]);
    assert_eq!(code, 2);
    assert!(err.contains("--springs"), "{err}");
}

/// The pre-crack cut at t = 0 in the preloaded intact plate: the run goes, the extra CSV says
/// so, and it differs from the plate preloaded with its crack (whose tip starts overloaded).
#[test]
fn pmma_dynamic_precrack_runs_and_is_recorded() {
    let mut rows = Vec::new();
    for pc in ["static", "dynamic"] {
        let out = tmpdir(&format!("precrack_{pc}"));
        let o = out.to_str().unwrap();
        let mut args = vec!["pmma", "--law", "rdf", "--delta", "0.03"];
        args.extend(RUNNING_PLATE);
        args.extend(["--threads", "1", "--precrack", pc, "--out", o, "--quiet"]);
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
        let (_, r) = csv(&out.join("pmma.csv"));
        let (eh, er) = csv(&out.join("pmma_extra.csv"));
        assert!(
            eh.contains(
                ",precrack,negative_dissipation_pct,damaged_shear,energy_created_pct,springs,c_rayleigh_m_s,rate_window_s,"
            ),
            "{eh}"
        );
        assert_eq!(er[0]["precrack"], pc);
        let created = num(&er[0], "negative_dissipation_pct");
        assert!((0.0..1.0).contains(&created), "{pc}: created {created} %");
        // Step by step the dropped negative shear springs of the default rule show: more than
        // the net figure (the bonds that broke paid it back), and still small.
        let stepwise = num(&er[0], "energy_created_pct");
        assert!(
            stepwise >= created && stepwise > 0.0 && stepwise < 10.0,
            "{pc}: created step by step {stepwise} %, net {created} %"
        );
        assert_eq!(r[0]["status"], "ok", "{pc}");
        let tip = check_tip(&out.join("tip_rdf_0.03.csv"), 1.0);
        assert!(
            tip.last().unwrap().1 > 6.0,
            "{pc}: the crack ran: {:?}",
            tip.last()
        );
        // The preload is the same plate's (w_lattice from its far half, where no crack is).
        rows.push((num(&r[0], "v_sim_m_s"), num(&er[0], "w_lattice_N_per_m")));
        let _ = std::fs::remove_dir_all(&out);
    }
    let ((vs, ws), (vd, wd)) = (rows[0], rows[1]);
    assert!(((ws - wd) / ws).abs() < 0.02, "far-field W: {ws} vs {wd}");
    assert!(vs.is_finite() && vd.is_finite() && vs != vd, "{vs} vs {vd}");
}

#[test]
fn pmma_help_and_bad_options() {
    let (code, stdout, _) = run(&["pmma", "--help"]);
    assert_eq!(code, 0);
    for opt in [
        "--law",
        "--delta",
        "--spacing-mm",
        "--layers",
        "--out",
        "--threads",
        "--jobs",
        "--quiet",
        "--length-mm",
        "--height-mm",
        "--crack-mm",
        "--window-mm",
        "--vtk-every",
        "--springs",
        "--rate-rdf",
        "--rate-window",
        "--seed",
        "--perturb",
    ] {
        assert!(stdout.contains(opt), "--help lists {opt}");
    }
    let (code, _, err) = run(&["pmma", "--law", "xyz"]);
    assert_eq!(code, 2);
    assert!(err.contains("--law"), "{err}");
    let (code, _, err) = run(&["pmma", "--bogus", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown option"), "{err}");
    let (code, _, err) = run(&["pmma", "--dt-us", "0.01", "--dt-frac", "0.5"]);
    assert_eq!(code, 2);
    assert!(err.contains("not both"), "{err}");
    for (opt, val) in [
        ("--precrack", "later"),
        ("--poisson", "0.5"),
        ("--shear", "threebody"),
        ("--damaged-shear", "none"),
        ("--jobs", "0"),
        ("--rate-window", "-1"),
        ("--threads", "0"),
        ("--seed", "0"),
        ("--seed", "x"),
    ] {
        let (code, _, err) = run(&["pmma", opt, val]);
        assert_eq!(code, 2, "{opt} {val}");
        assert!(err.contains(opt), "{opt} {val}: {err}");
    }
    // --perturb needs --seed, and stays a perturbation (at most 1 % of the spacing).
    for args in [
        &["pmma", "--perturb", "1e-9"][..],
        &["pmma", "--seed", "1", "--perturb", "0.02"][..],
        &["pmma", "--seed", "1", "--perturb", "-1e-9"][..],
    ] {
        let (code, _, err) = run(args);
        assert_eq!(code, 2, "{args:?}");
        assert!(err.contains("--perturb"), "{args:?}: {err}");
    }
    for list in ["3-1", "1,2,1", "1-5000", "1,", "2-x"] {
        let (code, _, err) = run(&["pmma", "--seed", list]);
        assert_eq!(code, 2, "--seed {list}");
        assert!(err.contains("--seed"), "--seed {list}: {err}");
    }
    // The top-level help names the subcommand; `params` is untouched.
    let (code, stdout, _) = run(&["--help"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("pmma") && stdout.contains("params"));
}

/// `dlsm sweep` on a small plate: one CSV row per configuration, coarse spacings without a
/// solution of Eqs. 12-14 flagged, errors against the finest run, the Pareto chart.
#[test]
fn sweep_writes_rows_errors_and_chart() {
    let dir = tmpdir("sweep");
    let d = dir.to_str().unwrap();
    let args = [
        "--delta",
        "0.04",
        "--spacing-mm",
        "0.4,0.2,0.1",
        "--layers",
        "1",
        "--dt",
        "0.01,0.9crit",
        "--out",
        d,
        "--quiet",
    ];
    let (code, stdout, stderr) = run(&[&["sweep"][..], &SMALL_PLATE, &args].concat());
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let (header, rows) = csv(&dir.join("sweep.csv"));
    assert!(
        header.starts_with("law,delta_mm,spacing_mm,layers,dt_us"),
        "{header}"
    );
    assert_eq!(rows.len(), 6);
    for r in &rows {
        let infeasible = r["spacing_mm"] == "0.4";
        assert_eq!(r["status"] == "infeasible", infeasible, "{r:?}");
        if !infeasible {
            assert_eq!(r["status"], "ok", "{r:?}");
            assert!(num(r, "v_sim_m_s") > 100.0 && num(r, "wall_s") > 0.0);
        }
    }
    // The finest run (0.1 mm, dt 0.01 us) is the reference: error 0 there, finite elsewhere.
    let finest = rows
        .iter()
        .find(|r| r["spacing_mm"] == "0.1" && r["dt_label"] == "0.01")
        .unwrap();
    assert_eq!(num(finest, "err_vs_finest_pct"), 0.0);
    let coarse = rows
        .iter()
        .find(|r| r["spacing_mm"] == "0.2" && r["dt_label"] == "0.01")
        .unwrap();
    // delta_2 rule at 0.2 mm: midpoint between the feasibility bound 0.607 and 1.
    assert!((num(coarse, "delta2") - 0.8034).abs() < 1e-3, "{coarse:?}");
    assert!(num(coarse, "err_vs_finest_pct").is_finite());
    assert!(
        stdout.contains("cheapest within 3 %") || stdout.contains("no configuration is within")
    );
    let png = std::fs::read(dir.join("sweep.png")).unwrap();
    assert_eq!(png[..8], PNG_SIGNATURE);
}

/// `--delta2 X` holds delta_2 fixed across spacings: kept where Eqs. 12-14 allow it, the run
/// listed `infeasible` where they need more (no silent substitution); out-of-range refused.
#[test]
fn sweep_delta2_is_one_value_for_every_spacing() {
    let dir = tmpdir("sweep_delta2");
    let d = dir.to_str().unwrap();
    let args = [
        "--delta",
        "0.04",
        "--spacing-mm",
        "0.2,0.1",
        "--layers",
        "1",
        "--dt",
        "0.9crit",
        "--out",
        d,
        "--quiet",
    ];
    let base = [&["sweep"][..], &SMALL_PLATE, &args].concat();
    let (code, stdout, stderr) = run(&[&base[..], &["--delta2", "0.7"]].concat());
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let (_, rows) = csv(&dir.join("sweep.csv"));
    assert_eq!(rows.len(), 2);
    for r in &rows {
        if r["spacing_mm"] == "0.2" {
            // 0.7 is above the bound 0.607 at 0.2 mm: kept, not the rule's 0.80.
            assert_eq!(r["status"], "ok", "{r:?}");
            assert_eq!(num(r, "delta2"), 0.7, "{r:?}");
        } else {
            assert_eq!(num(r, "delta2"), 0.7, "{r:?}");
        }
    }
    let (code, _, _) = run(&[&base[..], &["--delta2", "0.5"]].concat());
    assert_eq!(code, 0);
    let (_, rows) = csv(&dir.join("sweep.csv"));
    let at02 = rows.iter().find(|r| r["spacing_mm"] == "0.2").unwrap();
    assert_eq!(at02["status"], "infeasible", "{at02:?}");
    let (code, _, stderr) = run(&[&base[..], &["--delta2", "1.5"]].concat());
    assert_ne!(code, 0);
    assert!(stderr.contains("--delta2"), "{stderr}");
    // The sweep takes dlsm pmma's fit rules.
    let (code, stdout, stderr) = run(&[&base[..], &["--fit-weight", "ultimate"]].concat());
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let (code, _, stderr) = run(&[&base[..], &["--fit-weight", "bogus"]].concat());
    assert_ne!(code, 0);
    assert!(stderr.contains("--fit-weight"), "{stderr}");
    // And its shear rule: the default (off) and the paper's (same) give different runs.
    let speed = |extra: &[&str]| {
        let (code, stdout, stderr) = run(&[&base[..], extra].concat());
        assert_eq!(code, 0, "{stdout}\n{stderr}");
        let (_, rows) = csv(&dir.join("sweep.csv"));
        let r = rows
            .iter()
            .find(|r| r["spacing_mm"] == "0.1")
            .unwrap()
            .clone();
        num(&r, "v_sim_m_s")
    };
    let (v_off, v_same) = (speed(&[]), speed(&["--damaged-shear", "same"]));
    assert!(
        v_off.is_finite() && v_same.is_finite() && v_off != v_same,
        "{v_off} vs {v_same}"
    );
    assert_eq!(speed(&["--damaged-shear", "off"]), v_off);
    let (code, _, stderr) = run(&[&base[..], &["--damaged-shear", "bogus"]].concat());
    assert_ne!(code, 0);
    assert!(stderr.contains("--damaged-shear"), "{stderr}");
}

/// `dlsm calibrate` on a small plate: it starts at the paper's parameters, keeps the best
/// evaluation (never worse than the start) and writes one CSV row per evaluation.
#[test]
fn calibrate_records_evaluations_and_keeps_the_best() {
    let dir = tmpdir("calibrate");
    let d = dir.to_str().unwrap();
    let args = [
        "--delta",
        "0.04,0.05",
        "--evals",
        "5",
        "--out",
        d,
        "--quiet",
    ];
    let (code, stdout, stderr) = run(&[&["calibrate"][..], &SMALL_PLATE, &args].concat());
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let (header, rows) = csv(&dir.join("calibrate.csv"));
    assert_eq!(
        header,
        "eval,udot_ref_u_m_s,udot_ref_k_m_s,eta,xi,residual_pct,v_0.04_m_s,v_0.05_m_s"
    );
    assert_eq!(rows.len(), 5);
    // The start is the paper's parameters exactly, so its run is the one `dlsm pmma` makes.
    assert_eq!(num(&rows[0], "udot_ref_u_m_s"), 40.0);
    assert_eq!(num(&rows[0], "udot_ref_k_m_s"), 5.0);
    assert_eq!(num(&rows[0], "eta"), 4.0);
    assert_eq!(num(&rows[0], "xi"), 0.2);
    let pdir = tmpdir("calibrate_pmma");
    let args = [
        "--law",
        "rdf",
        "--delta",
        "0.04",
        "--out",
        pdir.to_str().unwrap(),
        "--quiet",
    ];
    let (code, out, err) = run(&[&["pmma"][..], &SMALL_PLATE, &args].concat());
    assert_eq!(code, 0, "{out}\n{err}");
    let (_, prow) = csv(&pdir.join("pmma.csv"));
    assert!(
        (num(&prow[0], "v_sim_m_s") - num(&rows[0], "v_0.04_m_s")).abs() < 0.01,
        "pmma {} vs calibrate {}",
        num(&prow[0], "v_sim_m_s"),
        num(&rows[0], "v_0.04_m_s")
    );
    let best = rows
        .iter()
        .map(|r| num(r, "residual_pct"))
        .fold(f64::INFINITY, f64::min);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("best of 5 evaluations"))
        .expect("best line");
    // The line prints the residual to 2 decimals, the CSV to more: compare as numbers.
    let printed: f64 = line
        .split("residual ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .expect("residual on the best line");
    assert!((printed - best).abs() <= 0.0051, "{line} vs {best}");
    // The residual is the RMS of the two relative errors it lists.
    let r0 = &rows[0];
    let e = |v: f64, w: f64| v / (675.0 * (1.0 - 1000.0 / w)) - 1.0;
    let rms = 100.0
        * ((e(num(r0, "v_0.04_m_s"), 2472.0).powi(2) + e(num(r0, "v_0.05_m_s"), 3862.5).powi(2))
            / 2.0)
            .sqrt();
    assert!(
        (rms - num(r0, "residual_pct")).abs() < 0.05,
        "{rms} vs {}",
        num(r0, "residual_pct")
    );
}

/// `dlsm calibrate --fit-weight` runs the plate with that fit rule: its first evaluation (the
/// paper's parameters) is the run `dlsm pmma` makes with the same rule, and differs from the
/// binary one. The rate filter and the energy payback reach calibrate's runs the same way.
#[test]
fn calibrate_takes_the_fit_weight() {
    let speed_with = |cmd: &str, fit: &str, window: &str, payback: &str| {
        let dir = tmpdir(&format!("fitw_{cmd}_{fit}_{window}_{payback}"));
        let mut args = vec![cmd];
        args.extend_from_slice(&SMALL_PLATE);
        let d = dir.to_str().unwrap().to_string();
        args.extend_from_slice(&["--delta", "0.05", "--layers", "2", "--fit-weight", fit]);
        args.extend_from_slice(&["--rate-window", window, "--energy-payback", payback]);
        args.extend_from_slice(&["--out", &d, "--quiet"]);
        if cmd == "calibrate" {
            args.extend_from_slice(&["--evals", "1"]);
        } else {
            args.extend_from_slice(&["--law", "rdf"]);
        }
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "{out}\n{err}");
        let (file, col) = if cmd == "calibrate" {
            ("calibrate.csv", "v_0.05_m_s")
        } else {
            ("pmma.csv", "v_sim_m_s")
        };
        let (_, rows) = csv(&dir.join(file));
        num(&rows[0], col)
    };
    let speed = |cmd: &str, fit: &str, window: &str| speed_with(cmd, fit, window, "off");
    let (cu, pu) = (
        speed("calibrate", "ultimate", "shear"),
        speed("pmma", "ultimate", "shear"),
    );
    assert!((cu - pu).abs() < 0.01, "calibrate {cu} vs pmma {pu}");
    let pb = speed("pmma", "binary", "shear");
    assert!(
        (pu - pb).abs() > 0.01,
        "ultimate {pu} and binary {pb} should differ"
    );
    // An option reaches calibrate's runs when its run is pmma's and differs from the default.
    let agree_and_change = |what: &str, c: f64, p: f64| {
        assert!((c - p).abs() < 0.01, "{what}: calibrate {c} vs pmma {p}");
        assert!(
            (p - pu).abs() > 0.01,
            "{what} should change the speed: {p} vs {pu}"
        );
    };
    // The rate filter,
    let pw = speed("pmma", "ultimate", "1");
    agree_and_change("--rate-window 1", speed("calibrate", "ultimate", "1"), pw);
    let (code, _, err) = run(&["sweep", "--rate-window", "never"]);
    assert_eq!(code, 2);
    assert!(err.contains("--rate-window"), "{err}");
    // and the energy payback, in calibrate and in sweep.
    let pp = speed_with("pmma", "ultimate", "shear", "on");
    let cp = speed_with("calibrate", "ultimate", "shear", "on");
    agree_and_change("--energy-payback on", cp, pp);
    let dir = tmpdir("sweep_payback");
    let d = dir.to_str().unwrap();
    let mut args: Vec<&str> = vec!["sweep"];
    args.extend(SMALL_PLATE);
    args.extend("--delta 0.05 --spacing-mm 0.1 --layers 2 --dt 0.9crit --quiet".split(' '));
    args.extend(["--energy-payback", "on", "--out", d]);
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    let (_, rows) = csv(&dir.join("sweep.csv"));
    let sp = num(&rows[0], "v_fit_m_s");
    assert!(
        (sp - pp).abs() < 0.01,
        "--energy-payback on: sweep {sp} vs pmma {pp}"
    );
    for cmd in ["sweep", "calibrate"] {
        let (code, _, err) = run(&[cmd, "--energy-payback", "yes"]);
        assert_eq!(code, 2, "{cmd}");
        assert!(
            err.contains("--energy-payback must be off or on"),
            "{cmd}: {err}"
        );
    }
}

/// A load whose finest configuration was skipped (every bond breakable above
/// `--max-particles-all`) says so: its errors are against a coarser run.
#[test]
fn sweep_notes_a_skipped_finest_configuration() {
    let dir = tmpdir("sweep_skipped");
    let d = dir.to_str().unwrap();
    // The paper's plate at 0.2 mm: 12,800 particles a layer, so two layers exceed 20,000.
    let args = [
        "sweep",
        "--delta",
        "0.16",
        "--spacing-mm",
        "0.2",
        "--layers",
        "1,2",
        "--dt",
        "0.9crit",
        "--max-particles-all",
        "20000",
        "--out",
        d,
        "--quiet",
    ];
    let (code, stdout, stderr) = run(&args);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let (_, rows) = csv(&dir.join("sweep.csv"));
    let status = |l: &str| rows.iter().find(|r| r["layers"] == l).unwrap()["status"].clone();
    assert_eq!(status("1"), "ok");
    assert_eq!(status("2"), "skipped");
    assert!(
        stdout.contains("finest run at 0.16 mm: d 0.2 mm, 1 layers")
            && stdout.contains(
                "note: at 0.16 mm the finest configuration, d 0.2 mm with 2 layers, has no result (status skipped)"
            ),
        "{stdout}"
    );
}

/// `--energy-payback`: off by default (nothing paid), on pays back what the bonds create
/// (with `dlsm pmma`'s dropped negative shear springs the crack-plane bonds create some, step
/// by step), and anything else is refused.
#[test]
fn pmma_energy_payback_is_recorded_and_pays() {
    let mut paid = Vec::new();
    for p in ["off", "on"] {
        let (out, r, _, er) = run_rdf_003(&format!("payback_{p}"), &["--energy-payback", p]);
        assert_eq!(er[0]["energy_payback"], p);
        if p == "off" {
            // Written as 0, not -0 (an empty f64 sum is -0.0).
            assert_eq!(er[0]["energy_unpaid_pct"], "0");
        }
        assert_eq!(r[0]["status"], "ok");
        let created = num(&er[0], "energy_created_pct");
        let (pd, unpaid) = (
            num(&er[0], "energy_paid_pct"),
            num(&er[0], "energy_unpaid_pct"),
        );
        assert!(
            created > 0.0,
            "{p}: the bonds created nothing ({created} %)"
        );
        assert!(
            pd >= 0.0 && pd <= created && unpaid >= 0.0,
            "{p}: paid {pd} unpaid {unpaid}"
        );
        paid.push(pd);
        let _ = std::fs::remove_dir_all(&out);
    }
    assert_eq!(paid[0], 0.0, "off paid {}", paid[0]);
    assert!(paid[1] > 0.0, "on paid nothing");
    let (code, _, stderr) = run(&["pmma", "--energy-payback", "yes"]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("--energy-payback must be off or on"),
        "{stderr}"
    );
}

/// `--checkpoint-every` and `--resume`: a command killed with SIGKILL while its second run is
/// under way (its first run finished, the second's first checkpoint written) and resumed
/// writes the rows and tip histories of a command never killed (but for the wall times); the
/// finished run is read back, not run again, and the other continues from its checkpoint.
#[test]
fn a_killed_run_resumed_writes_the_same_rows() {
    let mut common: Vec<String> = vec!["pmma".into()];
    common.extend(RUNNING_PLATE.iter().map(|s| s.to_string()));
    for a in [
        "--law",
        "ri,rdf",
        "--delta",
        "0.16",
        "--layers",
        "1",
        "--threads",
        "1",
    ] {
        common.push(a.into());
    }
    let with = |extra: &[&str]| -> Vec<String> {
        let mut v = common.clone();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let whole = tmpdir("resume_whole");
    let cut = tmpdir("resume_cut");
    let (w, c) = (whole.to_str().unwrap(), cut.to_str().unwrap());
    let args = with(&["--out", w, "--quiet"]);
    let (rc, _, err) = run(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(rc, 0, "{err}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dlsm"))
        .args(with(&["--out", c, "--quiet", "--checkpoint-every", "1"]))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start dlsm");
    let dir = cut.join("checkpoints");
    let t0 = std::time::Instant::now();
    while !dir.join("rdf_0.16.ckpt").exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the command finished before its second run's first checkpoint"
        );
        assert!(t0.elapsed().as_secs() < 300, "no checkpoint after 300 s");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(dir.join("ri_0.16.done").exists());
    let (rows_killed, _) = {
        let (_, r) = csv(&cut.join("pmma.csv"));
        (r, ())
    };
    assert_eq!(
        rows_killed.len(),
        1,
        "the killed command had written the first run's row"
    );
    let args = with(&["--resume", c]);
    let (rc, _, err) = run(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(rc, 0, "{err}");
    assert!(err.contains("[ri 0.16] finished before"), "{err}");
    assert!(err.contains("[rdf 0.16] resumed from"), "{err}");
    let strip = |path: &Path, drop: &str| -> Vec<Vec<(String, String)>> {
        let (_, rows) = csv(path);
        rows.into_iter()
            .map(|r| {
                let mut v: Vec<(String, String)> =
                    r.into_iter().filter(|(k, _)| k != drop).collect();
                v.sort();
                v
            })
            .collect()
    };
    for (file, drop) in [("pmma.csv", "wall_s"), ("pmma_extra.csv", "static_wall_s")] {
        let (a, b) = (strip(&whole.join(file), drop), strip(&cut.join(file), drop));
        assert_eq!(a.len(), 2, "{file}");
        assert!(a == b, "{file} differs after the kill and resume");
    }
    for file in ["tip_ri_0.16.csv", "tip_rdf_0.16.csv"] {
        let a = std::fs::read(whole.join(file)).unwrap();
        assert_eq!(a, std::fs::read(cut.join(file)).unwrap(), "{file}");
    }
    // No temporary file is left behind.
    for e in std::fs::read_dir(&cut).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.starts_with('.'), "{name} left in {}", cut.display());
    }
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}
