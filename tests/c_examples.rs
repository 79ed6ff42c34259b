//! The C examples harness: compiles every `examples_c/*.c` (C99, -Wall -Wextra -Werror) and
//! every `examples_c/*.cpp` (-Wall -Werror) against `include/dlsm.h` and the static library this
//! test binary was built with, runs each (with a timeout), and checks that it exits with 0 and
//! that its stdout ends with the line `<name>: OK` (`<stem>` for C, `<stem>_cpp` or `<stem>`
//! for C++). Examples listed in `CHECKS` also get their printed values checked.
//!
//! Adding an example: drop the file into `examples_c/`; it is picked up automatically
//! (`mpi_*` examples excepted: they need MPI, and `.ci/mpi` builds and runs them).
//! Adding a check: write `fn check_<name>(stdout: &str) -> Result<(), String>` and add one line
//! to `CHECKS`.
//!
//! `DLSM_C_EXAMPLES=wave_speed,errors cargo test --test c_examples` runs only those examples.

// Negated comparisons are meant: a NaN must fail each check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::collections::HashMap;
use std::ffi::CStr;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A run that takes longer is killed and fails.
const RUN_TIMEOUT: Duration = Duration::from_secs(120);

type Check = fn(&str) -> Result<(), String>;

/// Per-example checks of printed values, by file stem. One line per example.
const CHECKS: &[(&str, Check)] = &[
    ("wave_speed", check_wave_speed),
    ("errors", check_errors),
    ("law_bar", check_law_bar),
    ("law_batch", check_law_batch),
    ("fracture_demo", check_fracture_demo),
    ("pmma_plate", check_pmma_plate),
    ("plate_springs", check_plate_springs),
    ("checkpoint_restart", check_checkpoint_restart),
    ("threads", check_threads),
    ("law_newton", check_law_newton),
    ("outputs", check_outputs),
];

// ---- build and run ------------------------------------------------------------------------

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The target triple of this test binary (tests always run on the host): `TARGET` if set,
/// else the host line of `rustc -vV`, else a guess from the build constants.
fn target_triple() -> String {
    if let Ok(t) = std::env::var("TARGET") {
        return t;
    }
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_string());
    if let Ok(out) = Command::new(rustc).arg("-vV").output() {
        let text = String::from_utf8_lossy(&out.stdout);
        if let Some(h) = text.lines().find_map(|l| l.strip_prefix("host: ")) {
            return h.trim().to_string();
        }
    }
    match std::env::consts::OS {
        "macos" => format!("{}-apple-darwin", std::env::consts::ARCH),
        _ => format!("{}-unknown-linux-gnu", std::env::consts::ARCH),
    }
}

/// The C or C++ compiler the `cc` crate picks (honours CC / CXX / CFLAGS / CXXFLAGS).
/// Outside a build script cargo sets none of TARGET, HOST, OPT_LEVEL: set them here.
fn compiler(cpp: bool) -> cc::Tool {
    let triple = target_triple();
    cc::Build::new()
        .target(&triple)
        .host(&triple)
        .opt_level(2)
        .debug(false)
        .cargo_metadata(false)
        // warnings(false) would add -w, which silences the -Wall -Werror the builds ask for.
        .warnings(true)
        .cpp(cpp)
        .try_get_compiler()
        .unwrap_or_else(|e| panic!("no C{} compiler found: {e}", if cpp { "++" } else { "" }))
}

/// Libraries the Rust standard library needs when linked statically into a C program.
fn system_libs() -> &'static [&'static str] {
    if cfg!(target_os = "macos") {
        &["-lSystem", "-lc", "-lm"]
    } else {
        &[
            "-lgcc_s",
            "-lutil",
            "-lrt",
            "-lpthread",
            "-lm",
            "-ldl",
            "-lc",
        ]
    }
}

/// `libdlsm.a` built together with this test binary's library.
///
/// The crate lists `staticlib` in `crate-type`, so every build of the library (one rustc run)
/// writes `libdlsm.a` next to `libdlsm.rlib` in `target/<profile>/deps/`, the folder of this
/// executable. `cargo test` does not copy them up to `target/<profile>/` (only `cargo build`
/// does), so the copy there may be older or from the dev profile: the one in `deps/` is used,
/// and it must come from the same build as the rlib this test links (same rustc run, so
/// written within seconds of it); otherwise the C examples would test other code than the
/// Rust tests.
fn static_lib() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("deps dir");
    let profile = deps.parent().expect("profile dir");
    let (name, rlib) = if cfg!(windows) {
        ("dlsm.lib", "libdlsm.rlib")
    } else {
        ("libdlsm.a", "libdlsm.rlib")
    };
    let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    for dir in [deps, profile] {
        let (lib, rl) = (dir.join(name), dir.join(rlib));
        let (Some(tl), Some(tr)) = (mtime(&lib), mtime(&rl)) else {
            continue;
        };
        let gap = tl
            .duration_since(tr)
            .or_else(|e| Ok::<_, ()>(e.duration()))
            .unwrap();
        assert!(
            gap < Duration::from_secs(120),
            "{} and {} were written {:.0} s apart: they are not from the same build; \
             run `cargo test` again (or `cargo clean -p dlsm`)",
            lib.display(),
            rl.display(),
            gap.as_secs_f64()
        );
        return lib;
    }
    panic!(
        "{name} not found next to {rlib} in {} or {}: is `staticlib` still in the crate-type?",
        deps.display(),
        profile.display()
    );
}

fn out_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("c_examples");
    std::fs::create_dir_all(&d).expect("create the examples build folder");
    d
}

/// One example source: its stem and language.
#[derive(Clone, Debug)]
struct Example {
    src: PathBuf,
    stem: String,
    cpp: bool,
}

impl Example {
    /// Executable and log names: `<stem>_c` / `<stem>_cpp`, so `x.c` and `x.cpp` may coexist.
    fn id(&self) -> String {
        format!("{}_{}", self.stem, if self.cpp { "cpp" } else { "c" })
    }
    /// Accepted final lines.
    fn ok_lines(&self) -> Vec<String> {
        if self.cpp {
            vec![
                format!("{}_cpp: OK", self.stem),
                format!("{}: OK", self.stem),
            ]
        } else {
            vec![format!("{}: OK", self.stem)]
        }
    }
}

fn examples() -> Vec<Example> {
    let dir = manifest_dir().join("examples_c");
    let mut v: Vec<Example> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .filter_map(|p| {
            let cpp = match p.extension().and_then(|e| e.to_str()) {
                Some("c") => false,
                Some("cpp") => true,
                _ => return None,
            };
            let stem = p.file_stem()?.to_str()?.to_string();
            // The MPI examples need mpicc, mpirun and the `mpi` feature: .ci/mpi builds and
            // runs them.
            if stem.starts_with("mpi_") {
                return None;
            }
            Some(Example { src: p, stem, cpp })
        })
        .collect();
    v.sort_by(|a, b| a.src.cmp(&b.src));
    v
}

/// Compile and link one example; returns the executable.
fn build(ex: &Example, lib: &Path) -> Result<PathBuf, String> {
    let exe = out_dir().join(ex.id());
    let tool = compiler(ex.cpp);
    let mut cmd = tool.to_command();
    if ex.cpp {
        cmd.args(["-Wall", "-Werror"]);
    } else {
        cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror"]);
    }
    cmd.arg("-I")
        .arg(manifest_dir().join("include"))
        .arg(&ex.src)
        .arg(lib)
        .args(system_libs())
        .arg("-o")
        .arg(&exe);
    let out = cmd
        .output()
        .map_err(|e| format!("cannot run {:?}: {e}", tool.path()))?;
    if !out.status.success() {
        return Err(format!(
            "compiling {} failed ({}):\n{:?}\n{}{}",
            ex.src.display(),
            out.status,
            cmd,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(exe)
}

/// Run an executable with a timeout; returns (stdout, stderr) when it exits with 0.
fn run(ex: &Example, exe: &Path) -> Result<(String, String), String> {
    let dir = out_dir();
    let (so, se) = (
        dir.join(format!("{}.stdout", ex.id())),
        dir.join(format!("{}.stderr", ex.id())),
    );
    let mut child = Command::new(exe)
        .current_dir(manifest_dir())
        .stdin(Stdio::null())
        .stdout(File::create(&so).map_err(|e| e.to_string())?)
        .stderr(File::create(&se).map_err(|e| e.to_string())?)
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    let t0 = Instant::now();
    let status = loop {
        match child.try_wait().map_err(|e| e.to_string())? {
            Some(s) => break Some(s),
            None if t0.elapsed() > RUN_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    let stdout = std::fs::read_to_string(&so).unwrap_or_default();
    let stderr = std::fs::read_to_string(&se).unwrap_or_default();
    match status {
        None => Err(format!(
            "timed out after {RUN_TIMEOUT:?}\nstdout:\n{stdout}\nstderr:\n{stderr}"
        )),
        Some(s) if !s.success() => Err(format!(
            "exited with {s}\nstdout:\n{stdout}\nstderr:\n{stderr}"
        )),
        Some(_) => Ok((stdout, stderr)),
    }
}

/// Build, run and check one example; the summary on success, the reason on failure.
fn build_run_check(ex: &Example, lib: &Path) -> Result<String, String> {
    let t0 = Instant::now();
    let exe = build(ex, lib)?;
    let (stdout, stderr) = run(ex, &exe)?;
    let last = stdout
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    if !ex.ok_lines().iter().any(|ok| last.trim_end() == ok) {
        return Err(format!(
            "stdout does not end with `{}` (last line: `{last}`)\nstdout:\n{stdout}\nstderr:\n{stderr}",
            ex.ok_lines()[0]
        ));
    }
    if let Some((_, check)) = CHECKS.iter().find(|(n, _)| *n == ex.stem) {
        check(&stdout).map_err(|e| format!("{e}\nstdout:\n{stdout}"))?;
    }
    Ok(format!("{} ({:.1} s)", ex.id(), t0.elapsed().as_secs_f64()))
}

#[test]
fn c_examples() {
    let lib = static_lib();
    let all = examples();
    for (name, _) in CHECKS {
        assert!(
            all.iter().any(|e| e.stem == *name),
            "CHECKS names `{name}` but examples_c/ has no {name}.c or {name}.cpp"
        );
    }
    let only: Option<Vec<String>> = std::env::var("DLSM_C_EXAMPLES").ok().map(|s| {
        s.split(',')
            .map(|x| x.trim().to_string())
            .filter(|x| !x.is_empty())
            .collect()
    });
    let chosen: Vec<Example> = all
        .into_iter()
        .filter(|e| {
            only.as_ref()
                .is_none_or(|o| o.contains(&e.stem) || o.contains(&e.id()))
        })
        .collect();
    assert!(!chosen.is_empty(), "no C examples selected");
    // Examples run in parallel, each in its own thread (they are separate processes).
    let results: Vec<(String, Result<String, String>)> = std::thread::scope(|s| {
        let handles: Vec<_> = chosen
            .iter()
            .map(|ex| (ex.id(), s.spawn(|| build_run_check(ex, &lib))))
            .collect();
        handles
            .into_iter()
            .map(|(id, h)| {
                (
                    id,
                    h.join()
                        .unwrap_or_else(|_| Err("the check panicked".to_string())),
                )
            })
            .collect()
    });
    let mut failures = Vec::new();
    for (id, r) in &results {
        match r {
            Ok(summary) => eprintln!("c example passed: {summary}"),
            Err(e) => failures.push(format!("==== {id} ====\n{e}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} C examples failed:\n{}",
        failures.len(),
        results.len(),
        failures.join("\n")
    );
}

// ---- parsing helpers ----------------------------------------------------------------------

/// The `key = value` pairs of one line (keys and values are single tokens).
fn pairs(line: &str) -> HashMap<&str, &str> {
    let t: Vec<&str> = line.split_whitespace().collect();
    let mut m = HashMap::new();
    for i in 0..t.len().saturating_sub(2) {
        if t[i + 1] == "=" && t[i] != "=" && t[i + 2] != "=" {
            m.insert(t[i], t[i + 2]);
        }
    }
    m
}

fn num(m: &HashMap<&str, &str>, key: &str, line: &str) -> Result<f64, String> {
    m.get(key)
        .ok_or_else(|| format!("no `{key} = ` in `{line}`"))?
        .parse::<f64>()
        .map_err(|e| format!("`{key}` in `{line}`: {e}"))
}

/// The value of `key = value` on the first line that has it.
fn value_of(stdout: &str, key: &str) -> Result<f64, String> {
    for line in stdout.lines() {
        let m = pairs(line);
        if m.contains_key(key) {
            return num(&m, key, line);
        }
    }
    Err(format!("`{key} = ` was not printed"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

// ---- per-example checks -------------------------------------------------------------------

/// The measured P-wave speed is within 3 % of theory, and the printed theory is the PMMA one.
fn check_wave_speed(stdout: &str) -> Result<(), String> {
    let sim = value_of(stdout, "c_p_sim_m_s")?;
    let theory = value_of(stdout, "c_p_theory_m_s")?;
    let pmma = dlsm::Material::pmma().p_wave_speed();
    if rel(theory, pmma) > 1e-4 {
        return Err(format!(
            "c_p_theory_m_s = {theory}, but PMMA gives {pmma:.1} m/s"
        ));
    }
    if !(rel(sim, theory) < 0.03) {
        return Err(format!(
            "c_p_sim_m_s = {sim} is not within 3 % of c_p_theory_m_s = {theory}"
        ));
    }
    eprintln!(
        "wave_speed: c_p = {sim} m/s against {theory} m/s ({:+.2} %)",
        100.0 * (sim / theory - 1.0)
    );
    Ok(())
}

/// Every expected case was printed with its expected status, the status text is the library's
/// own `dlsm_status_str`, and each message is present; the buffer message states the size.
fn check_errors(stdout: &str) -> Result<(), String> {
    const EXPECTED: &[(&str, &str)] = &[
        ("new_box_null_out", "DLSM_STATUS_NULL_ARGUMENT"),
        ("new_box_nan_spacing", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("new_box_zero_size", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("new_from_points_null_xyz", "DLSM_STATUS_NULL_ARGUMENT"),
        ("set_material_poisson_0_5", "DLSM_STATUS_INVALID_ARGUMENT"),
        (
            "set_material_bad_alpha_convention",
            "DLSM_STATUS_INVALID_ARGUMENT",
        ),
        ("set_shear_model_bad_enum", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("set_damaged_shear_bad_enum", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("set_fit_update_bad_enum", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("set_law_variable_bad_enum", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("energy_created_null_out", "DLSM_STATUS_NULL_ARGUMENT"),
        (
            "set_energy_payback_not_a_flag",
            "DLSM_STATUS_INVALID_ARGUMENT",
        ),
        ("energy_payback_null_lattice", "DLSM_STATUS_NULL_ARGUMENT"),
        ("set_dt_above_critical", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("set_dt_nan", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("set_damping_local_1", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("critical_dt_null_out", "DLSM_STATUS_NULL_ARGUMENT"),
        ("positions_buffer_too_small", "DLSM_STATUS_BUFFER_TOO_SMALL"),
        ("positions_null_buffer", "DLSM_STATUS_NULL_ARGUMENT"),
        ("positions_null_needed", "DLSM_STATUS_NULL_ARGUMENT"),
        ("set_fracture_not_a_flag", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("select_face_count", "DLSM_STATUS_BUFFER_TOO_SMALL"),
        ("select_face_bad_axis", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("select_face_bad_upper", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("prescribe_bad_axis", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("prescribe_bad_kind", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("prescribe_nan_value", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("prescribe_null_particles", "DLSM_STATUS_NULL_ARGUMENT"),
        (
            "prescribe_index_out_of_range",
            "DLSM_STATUS_INVALID_ARGUMENT",
        ),
        (
            "set_displacements_wrong_count",
            "DLSM_STATUS_INVALID_ARGUMENT",
        ),
        ("step_null_lattice", "DLSM_STATUS_NULL_ARGUMENT"),
        ("step_instability", "DLSM_STATUS_NUMERICAL"),
        ("static_solve_not_converged", "DLSM_STATUS_NUMERICAL"),
        ("law_delta1_ge_delta2", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("law_negative_gf", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("law_nan_sigma_max", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("law_zero_reference_rate", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("law_bad_kind", "DLSM_STATUS_INVALID_ARGUMENT"),
        ("law_null_rate", "DLSM_STATUS_NULL_ARGUMENT"),
    ];
    const CHECKS_PRINTED: &[&str] = &[
        "header_matches_library",
        "failed_creation_leaves_out_untouched",
        "buffer_message_states_size",
        "buffer_too_small_sets_needed",
        "select_face_count_written",
        "failed_prescribe_changed_nothing",
        "state_finite_after_instability",
        "free_null_keeps_last_error",
        "failed_law_creation_leaves_out_untouched",
    ];
    let status_text = |code: i32| -> String {
        let p = dlsm::capi::common::dlsm_status_str(code);
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    };
    let codes: HashMap<&str, i32> = [
        ("DLSM_STATUS_OK", 0),
        ("DLSM_STATUS_NULL_ARGUMENT", 1),
        ("DLSM_STATUS_INVALID_ARGUMENT", 2),
        ("DLSM_STATUS_BUFFER_TOO_SMALL", 3),
        ("DLSM_STATUS_INVALID_STATE", 4),
        ("DLSM_STATUS_NUMERICAL", 5),
        ("DLSM_STATUS_INTERNAL", 6),
    ]
    .into_iter()
    .collect();
    let mut problems = Vec::new();
    for (case, status) in EXPECTED {
        let code = codes[status];
        let head = format!(
            "case {case}: status = {status} \"{}\" ({code}): ",
            status_text(code)
        );
        match stdout
            .lines()
            .find(|l| l.starts_with(&format!("case {case}: ")))
        {
            None => problems.push(format!("case `{case}` was not printed")),
            Some(l) if !l.starts_with(&head) => problems.push(format!(
                "case `{case}`: expected a line starting `{head}`, got `{l}`"
            )),
            Some(l) => {
                let msg = &l[head.len()..];
                if !msg.starts_with("dlsm_") {
                    problems.push(format!(
                        "case `{case}`: the message `{msg}` does not name the function"
                    ));
                }
                if *status == "DLSM_STATUS_BUFFER_TOO_SMALL" && !msg.contains("needed") {
                    problems.push(format!(
                        "case `{case}`: the message `{msg}` does not state the size needed"
                    ));
                }
            }
        }
    }
    for c in CHECKS_PRINTED {
        if !stdout
            .lines()
            .any(|l| l.starts_with(&format!("check {c}: ok")))
        {
            problems.push(format!("`check {c}: ok` was not printed"));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// law_bar: the single-bond works equal the same drive in Rust (1e-12 relative, same number of
/// increments); the bar's dissipated energies are at least one element's static work to break,
/// and the fastest pull dissipates more than twice the slowest.
fn check_law_bar(stdout: &str) -> Result<(), String> {
    use dlsm::law::{BondState, CohesiveLaw, LawKind, MaterialLawInputs, RateParams};
    let law = CohesiveLaw::from_material(
        LawKind::RdF,
        2.204e5,
        &MaterialLawInputs::pmma(),
        RateParams::paper_rdf(),
    )
    .map_err(|e| e.to_string())?;
    let drive = |rate: f64| -> (f64, u64) {
        let du = law.params().u_ult / 20000.0;
        let dt = du / rate;
        let mut s = BondState::default();
        let (mut f_prev, mut u_prev, mut w) = (0.0f64, 0.0f64, 0.0f64);
        let mut k = 1u64;
        loop {
            let u = k as f64 * du;
            let e = law.eval(&s, u, dt);
            s = e.state;
            w += 0.5 * (f_prev + e.force) * (u - u_prev);
            if e.broke_now {
                return (w, k);
            }
            f_prev = e.force;
            u_prev = u;
            k += 1;
            assert!(k < 50_000_000, "the Rust drive at {rate} m/s never broke");
        }
    };
    let mut problems = Vec::new();
    let mut singles = 0;
    let mut bar: Vec<(f64, f64)> = Vec::new();
    for line in stdout.lines() {
        let m = pairs(line);
        if m.contains_key("single_rate") {
            singles += 1;
            let rate = num(&m, "single_rate", line)?;
            let w_c = num(&m, "work_J", line)?;
            let k_c = num(&m, "increments", line)? as u64;
            let (w_r, k_r) = drive(rate);
            if !(rel(w_c, w_r) <= 1e-12) {
                problems.push(format!(
                    "rate {rate} m/s: C work_J = {w_c:e}, Rust {w_r:e} (rel {:e})",
                    rel(w_c, w_r)
                ));
            }
            if k_c != k_r {
                problems.push(format!(
                    "rate {rate} m/s: C broke after {k_c} increments, Rust after {k_r}"
                ));
            }
        } else if m.contains_key("rate_m_s") && m.contains_key("dissipated_J") {
            bar.push((num(&m, "rate_m_s", line)?, num(&m, "dissipated_J", line)?));
        }
    }
    if singles == 0 {
        problems.push("no `single_rate = ` lines".to_string());
    }
    if bar.is_empty() {
        problems.push("no `rate_m_s = ... dissipated_J = ` lines".to_string());
    }
    for &(r, w) in &bar {
        if !(w >= 0.0) {
            problems.push(format!("rate {r} m/s: dissipated_J = {w:e} < 0"));
        }
    }
    // Each run breaks one element completely: at least its static work to break is dissipated.
    // (Not monotonic in the rate: at 40 m/s the element next to the driven end breaks after a
    // shorter loading history than the one that breaks at 10 m/s.)
    let w_static = law.work_to_break(0.0);
    for &(r, w) in &bar {
        if !(w >= w_static) {
            problems.push(format!(
                "rate {r} m/s: dissipated_J = {w:e} below one element's static work {w_static:e}"
            ));
        }
    }
    let lo = bar.iter().copied().min_by(|a, b| a.0.total_cmp(&b.0));
    let hi = bar.iter().copied().max_by(|a, b| a.0.total_cmp(&b.0));
    if let (Some(lo), Some(hi)) = (lo, hi) {
        if !(hi.1 > 2.0 * lo.1) {
            problems.push(format!(
                "dissipation at {} m/s ({:e} J) not well above that at {} m/s ({:e} J)",
                hi.0, hi.1, lo.0, lo.1
            ));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// law_newton: the Newton iteration on the consistent tangent converges quadratically (every
/// measured order at least 1.8, median within 0.05 of 2, from at least 10 iterations), and
/// the rate-blind secant does not converge on the same steps (what the consistent tangent is
/// for).
fn check_law_newton(stdout: &str) -> Result<(), String> {
    let n = value_of(stdout, "orders")?;
    let min = value_of(stdout, "order_min")?;
    let median = value_of(stdout, "order_median")?;
    let mut problems = Vec::new();
    if !(n >= 10.0) {
        problems.push(format!("only {n} orders measured"));
    }
    if !(min >= 1.8 && (median - 2.0).abs() < 0.05) {
        problems.push(format!("orders min {min}, median {median}: not quadratic"));
    }
    if !stdout.lines().any(|l| l.starts_with("secant: step")) {
        problems.push(
            "the secant iteration converged: the example no longer shows why the \
                       consistent tangent is needed"
                .to_string(),
        );
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; "))
    }
}

/// law_batch (C++) checks itself bit for bit; its OK line is all there is to see.
fn check_law_batch(_stdout: &str) -> Result<(), String> {
    Ok(())
}

/// fracture_demo: the notched block separates as in Rust (180 broken + 56 cut for this scene),
/// every broken bond is fetched once through the cursor, the energy audit closes within 2 %,
/// and the first break is at the notch tip (x < 1 mm).
fn check_fracture_demo(stdout: &str) -> Result<(), String> {
    let broken = value_of(stdout, "broken")?;
    let cut = value_of(stdout, "cut")?;
    let fetched = value_of(stdout, "fetched")?;
    let dup = value_of(stdout, "duplicates")?;
    let audit = value_of(stdout, "audit_pct")?;
    let x0 = value_of(stdout, "first_break_x_m")?;
    let mut problems = Vec::new();
    if !(broken + cut == 236.0) {
        problems.push(format!(
            "broken + cut = {broken} + {cut}, expected 236 (180 + 56 in Rust)"
        ));
    }
    if !(fetched == broken) {
        problems.push(format!("fetched = {fetched} but broken = {broken}"));
    }
    if !(dup == 0.0) {
        problems.push(format!("duplicates = {dup}"));
    }
    if !(audit < 2.0) {
        problems.push(format!("audit_pct = {audit} is not below 2 %"));
    }
    if !(x0 < 1e-3) {
        problems.push(format!(
            "first_break_x_m = {x0} is not at the notch tip (< 1e-3 m)"
        ));
    }
    eprintln!(
        "fracture_demo: {broken} broken + {cut} cut, audit {audit} %, first break at x = {x0} m"
    );
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// pmma_plate: the crack speed measured stage by stage through the lattice functions agrees
/// within 5 % with `dlsm_pmma_run` on the same configuration, that run ended with status ok,
/// the static stage took iterations, and the energy created by the dropped negative shear
/// springs (`DLSM_DAMAGED_SHEAR_OFF`) is positive and small against the stored energy.
fn check_pmma_plate(stdout: &str) -> Result<(), String> {
    let iterations = value_of(stdout, "static_iterations")?;
    let v_c = value_of(stdout, "v_c_m_s")?;
    let v_run = value_of(stdout, "v_run_m_s")?;
    let created = value_of(stdout, "created_pct")?;
    let status = stdout
        .lines()
        .find_map(|l| pairs(l).get("status").map(|s| s.to_string()))
        .ok_or("`status = ` was not printed")?;
    let mut problems = Vec::new();
    if !(iterations > 0.0) {
        problems.push(format!("static_iterations = {iterations}, expected > 0"));
    }
    if !(v_c > 0.0 && v_run > 0.0 && rel(v_c, v_run) <= 0.05) {
        problems.push(format!(
            "v_c_m_s = {v_c} is not within 5 % of v_run_m_s = {v_run}"
        ));
    }
    if status != "ok" {
        problems.push(format!("dlsm_pmma_run status = {status}, expected ok"));
    }
    if !(created > 0.0 && created < 10.0) {
        problems.push(format!("created_pct = {created}, expected in (0, 10)"));
    }
    eprintln!(
        "pmma_plate: v = {v_c} m/s by hand, {v_run} m/s by dlsm_pmma_run ({:+.3} %), {iterations} static iterations, created {created} % of the stored energy",
        100.0 * (v_c / v_run - 1.0)
    );
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// The plate's moduli and Rayleigh speeds through the C API: PMMA 906 m/s; the two-layer plate
/// with Eq. 2's springs E_y = 1.132 E, nu 0.555, C66 1.82 G, c_R 1,091 m/s (a surface pulse on
/// the lattice runs 1,097-1,102 m/s: examples/plate_rayleigh.rs); matched springs E and nu
/// exactly, k_s > 0, c_R 988 m/s.
fn check_plate_springs(stdout: &str) -> Result<(), String> {
    let line = |name: &str| {
        stdout
            .lines()
            .find(|l| l.starts_with(&format!("{name}:")))
            .map(pairs)
            .ok_or(format!("no `{name}:` line"))
    };
    let c_pmma = value_of(stdout, "c_r_pmma_m_s")?;
    let mut problems = Vec::new();
    if !((c_pmma - 906.0).abs() < 2.0) {
        problems.push(format!("c_r_pmma_m_s = {c_pmma}, expected 906 +- 2"));
    }
    let eq2 = line("eq2")?;
    let matched = line("matched")?;
    let get = |m: &HashMap<&str, &str>, k: &str| num(m, k, k);
    for (m, name, ey, nu, c66g, cr) in [
        (&eq2, "eq2", 1.132, 0.555, 1.82, 1091.0),
        (&matched, "matched", 1.0, 0.35, 1.32, 988.0),
    ] {
        let (a, b, c, d) = (
            get(m, "ey_over_e")?,
            get(m, "nu")?,
            get(m, "c66_over_g")?,
            get(m, "c_r_m_s")?,
        );
        if !((a - ey).abs() < 0.005 && (b - nu).abs() < 0.005 && (c - c66g).abs() < 0.02) {
            problems.push(format!(
                "{name}: E_y/E {a} nu {b} C66/G {c}, expected {ey} {nu} {c66g}"
            ));
        }
        if !((d - cr).abs() < 5.0) {
            problems.push(format!("{name}: c_R {d} m/s, expected {cr} +- 5"));
        }
    }
    if !(get(&matched, "ks_N_m")? > 0.0) {
        problems.push("matched springs at two layers should have k_s > 0".into());
    }
    eprintln!(
        "plate_springs: c_R {} m/s with Eq. 2, {} matched, PMMA {c_pmma}",
        get(&eq2, "c_r_m_s")?,
        get(&matched, "c_r_m_s")?
    );
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// threads: both lattices stepped at once equal their serial runs bit for bit, and both broke
/// bonds (the runs reach fracture); the law shared by two threads gives the serial batches; on
/// Linux the process had its lattices' workers while they lived and one thread after freeing
/// them.
fn check_threads(stdout: &str) -> Result<(), String> {
    let mut problems = Vec::new();
    for key in ["same_state", "same_law"] {
        let v = value_of(stdout, key)?;
        if v != 1.0 {
            problems.push(format!("{key} = {v}, expected 1"));
        }
    }
    let lattices: Vec<_> = stdout
        .lines()
        .filter(|l| l.starts_with("lattice "))
        .map(pairs)
        .collect();
    if lattices.len() != 2 {
        problems.push(format!("{} `lattice` lines, expected 2", lattices.len()));
    }
    for m in &lattices {
        let broken = num(m, "broken", "lattice line")?;
        if !(broken > 0.0) {
            problems.push(format!("a lattice broke {broken} bonds, expected > 0"));
        }
    }
    if cfg!(target_os = "linux") {
        let after = value_of(stdout, "tasks_after_free")?;
        let alive = value_of(stdout, "tasks_alive")?;
        if after != 1.0 || alive < 7.0 {
            problems.push(format!(
                "{alive} threads with the lattices alive, {after} after freeing them (expected >= 7 and 1)"
            ));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

/// The README's C sample is compiled (not run: it sets up the paper's plate) against the header,
/// so the sample cannot drift from the API. Its `#include` lines go first and the rest becomes
/// the body of main.
/// checkpoint_restart: both loaded lattices ended bit for bit where the original did, bonds
/// broke before and after the checkpoint, and each damaged checkpoint was named as such.
fn check_checkpoint_restart(stdout: &str) -> Result<(), String> {
    let mut problems = Vec::new();
    for key in ["same_file", "same_buffer_2threads"] {
        if !(value_of(stdout, key)? == 1.0) {
            problems.push(format!("{key} is not 1"));
        }
    }
    if !(value_of(stdout, "broken_at_end")? > value_of(stdout, "broken_at_save")?) {
        problems.push("no bond broke after the checkpoint".to_string());
    }
    for (label, want) in [
        ("flipped: ", "checksum mismatch"),
        ("truncated: ", "truncated at byte"),
        ("missing: ", "cannot read checkpoint"),
    ] {
        if !stdout
            .lines()
            .any(|l| l.starts_with(label) && l.contains(want))
        {
            problems.push(format!("no `{label}` line saying `{want}`"));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

#[test]
fn readme_c_sample_compiles() {
    let readme = std::fs::read_to_string(manifest_dir().join("README.md")).unwrap();
    let start = readme.find("```c\n").expect("the README has a ```c sample");
    let body = &readme[start + 5..];
    let body = &body[..body.find("```").expect("the sample is closed")];
    let (includes, code): (Vec<&str>, Vec<&str>) = body
        .lines()
        .partition(|l| l.trim_start().starts_with("#include"));
    assert!(
        includes.iter().any(|l| l.contains("dlsm.h")),
        "the sample includes dlsm.h"
    );
    let src = format!(
        "{}\n#include <stdint.h>\n#include <stddef.h>\nint main(void) {{\n{}\nreturn 0;\n}}\n",
        includes.join("\n"),
        code.join("\n")
    );
    let dir = out_dir();
    let file = dir.join("readme_sample.c");
    std::fs::write(&file, src).unwrap();
    let tool = compiler(false);
    let mut cmd = tool.to_command();
    cmd.args([
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-fsyntax-only",
        "-I",
    ])
    .arg(manifest_dir().join("include"))
    .arg(&file);
    let out = cmd.output().expect("run the C compiler");
    assert!(
        out.status.success(),
        "the README's C sample does not compile ({}):\n{}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn check_outputs(stdout: &str) -> Result<(), String> {
    let ratio = value_of(stdout, "sigma_xx_over_Ee")?;
    let other = value_of(stdout, "other_over_Ee")?;
    let cut = value_of(stdout, "cut")?;
    if !((ratio - 1.0).abs() < 0.02) || !(other < 0.02) || !(cut > 0.0) {
        return Err(format!(
            "sigma_xx / (E e) = {ratio}, other / (E e) = {other}, cut = {cut}"
        ));
    }
    Ok(())
}
