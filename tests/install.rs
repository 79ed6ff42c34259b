//! The install step as a host uses it: `scripts/install.sh` installs the libraries this test binary was
//! built with into a temporary prefix, the prefix is moved (the pkg-config file and the CMake
//! package must not hold the path they were installed at), and then
//! - a CMake project outside the repository finds the package with `find_package(dlsm CONFIG
//!   REQUIRED)` and links one C example with `dlsm::dlsm`, one with `dlsm::dlsm_static`, and
//!   the UMAT Fortran example with the installed module source (`dlsm_FORTRAN_MODULE_SOURCE`);
//! - one C example is compiled with `cc $(pkg-config --cflags --libs dlsm)` and an rpath to the
//!   prefix's `lib/` (what a host installing outside the loader's paths does);
//! - the UMAT Fortran example is compiled from the installed module source the same way;
//!
//! and each runs with no `LD_LIBRARY_PATH` and ends with its `OK` line. The libraries must
//! carry the SONAME `libdlsm.so.<ABI>` (the ordinary build sets it, `build.rs`), the installed
//! ones no debug information, and the programs must name `libdlsm.so.<ABI>`, not a path, as
//! DT_NEEDED. cmake, pkg-config, gfortran and readelf are needed: without one the test is
//! skipped, but fails when `CI` is set (`.ci/run` installs them).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The folder with `libdlsm.so` and `libdlsm.a` of this test binary's build (`target/<profile>/
/// deps`, where every build of the library writes them; see `tests/c_examples.rs`).
fn build_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent().expect("deps dir").to_path_buf()
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// The tools this test needs, or None (skip) when one is missing outside CI.
fn tools_or_skip(tools: &[&str]) -> Option<()> {
    let missing: Vec<&str> = tools.iter().copied().filter(|t| !have(t)).collect();
    if missing.is_empty() {
        return Some(());
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but {missing:?} not found: .ci/run installs them");
    }
    eprintln!("skipped: {missing:?} not found (install them; CI fails without them)");
    None
}

/// Runs `cmd`, panicking with its output when it fails; returns stdout.
fn run(cmd: &mut Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        panic!(
            "{what} failed ({}):\n{stdout}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    stdout
}

/// Runs a built program without LD_LIBRARY_PATH and checks its last line is `<name>: OK`.
fn run_ok(exe: &Path, name: &str) {
    let out = run(
        Command::new(exe).env_remove("LD_LIBRARY_PATH"),
        &format!("running {}", exe.display()),
    );
    let last = out.lines().last().unwrap_or("");
    assert_eq!(last, format!("{name}: OK"), "{}:\n{out}", exe.display());
}

fn readelf_dynamic(file: &Path) -> String {
    run(Command::new("readelf").arg("-d").arg(file), "readelf -d")
}

/// The DT_NEEDED entries that name libdlsm, and the RUNPATH/RPATH, of an executable.
fn needed_and_runpath(exe: &Path) -> (Vec<String>, String) {
    let d = readelf_dynamic(exe);
    let bracket = |l: &str| {
        l.split('[')
            .nth(1)
            .unwrap_or("")
            .trim_end_matches(']')
            .to_string()
    };
    let needed = d
        .lines()
        .filter(|l| l.contains("(NEEDED)") && l.contains("dlsm"))
        .map(bracket)
        .collect();
    let runpath = d
        .lines()
        .filter(|l| l.contains("(RUNPATH)") || l.contains("(RPATH)"))
        .map(bracket)
        .collect::<Vec<_>>()
        .join(":");
    (needed, runpath)
}

fn soname(lib: &Path) -> String {
    readelf_dynamic(lib)
        .lines()
        .find(|l| l.contains("(SONAME)"))
        .map(|l| {
            l.split('[')
                .nth(1)
                .unwrap()
                .trim_end_matches(']')
                .to_string()
        })
        .unwrap_or_else(|| panic!("{} has no SONAME", lib.display()))
}

fn has_debug_info(file: &Path) -> bool {
    run(
        Command::new("readelf").arg("-S").arg("-W").arg(file),
        "readelf -S",
    )
    .contains(".debug_info")
}

/// A fresh folder under the target directory for this test.
fn scratch(name: &str) -> PathBuf {
    let dir = build_dir()
        .parent()
        .expect("profile dir")
        .join("install-test")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The build tree's library has the SONAME, and a program linked from the build tree with
/// `-L<dir> -ldlsm` and an rpath runs: `build.rs` gives the tree the name `libdlsm.so.<ABI>`
/// the program asks for.
#[test]
fn ordinary_build_has_the_abi_soname() {
    if tools_or_skip(&["readelf", "cc"]).is_none() {
        return;
    }
    let abi = dlsm::capi::common::dlsm_abi_version();
    assert_eq!(
        soname(&build_dir().join("libdlsm.so")),
        format!("libdlsm.so.{abi}")
    );
    let work = scratch("build-tree");
    let exe = work.join("law_bar");
    let dir = build_dir();
    run(
        Command::new("cc")
            .arg("-std=c99")
            .arg(format!("-I{}", root().join("include").display()))
            .arg(root().join("examples_c/law_bar.c"))
            .arg(format!("-L{}", dir.display()))
            .arg("-ldlsm")
            .arg(format!("-Wl,-rpath,{}", dir.display()))
            .arg("-lm")
            .arg("-o")
            .arg(&exe),
        "cc -Ltarget/... -ldlsm",
    );
    assert_eq!(
        needed_and_runpath(&exe).0,
        vec![format!("libdlsm.so.{abi}")]
    );
    run_ok(&exe, "law_bar");
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn install_then_cmake_pkg_config_and_fortran_hosts() {
    if tools_or_skip(&["cmake", "pkg-config", "gfortran", "readelf", "cc"]).is_none() {
        return;
    }
    let abi = dlsm::capi::common::dlsm_abi_version();
    let work = scratch("prefix");
    let staged = work.join("staged");
    run(
        Command::new("bash")
            .arg(root().join("scripts/install.sh"))
            .arg("--prefix")
            .arg(&staged)
            .arg("--from")
            .arg(build_dir()),
        "install.sh",
    );
    // Moved after installing: nothing may point back at the staged path.
    let prefix = work.join("moved");
    std::fs::rename(&staged, &prefix).unwrap();
    let lib = prefix.join("lib");

    // The files, the symlink chain and the SONAME; no debug information.
    let version = env!("CARGO_PKG_VERSION");
    let real = format!(
        "libdlsm.so.{abi}.{}",
        version.split_once('.').expect("x.y.z").1
    );
    let link = |p: &str| {
        std::fs::read_link(lib.join(p))
            .unwrap()
            .display()
            .to_string()
    };
    assert_eq!(link("libdlsm.so"), format!("libdlsm.so.{abi}"));
    assert_eq!(link(&format!("libdlsm.so.{abi}")), real);
    assert_eq!(soname(&lib.join(&real)), format!("libdlsm.so.{abi}"));
    for f in [lib.join(&real), lib.join("libdlsm.a")] {
        assert!(!has_debug_info(&f), "{} has debug information", f.display());
    }
    for f in [
        "include/dlsm.h",
        "lib/pkgconfig/dlsm.pc",
        "lib/cmake/dlsm/dlsmConfig.cmake",
        "lib/cmake/dlsm/dlsmConfigVersion.cmake",
        "share/dlsm/fortran/dlsm.f90",
    ] {
        assert!(prefix.join(f).is_file(), "{f} not installed");
    }
    let staged_str = staged.display().to_string();
    for f in ["lib/pkgconfig/dlsm.pc", "lib/cmake/dlsm/dlsmConfig.cmake"] {
        let text = std::fs::read_to_string(prefix.join(f)).unwrap();
        assert!(!text.contains(&staged_str), "{f} holds the install path");
    }
    let size = |p: &Path| std::fs::metadata(p).unwrap().len() as f64 / 1e6;
    eprintln!(
        "installed sizes: {real} {:.2} MB, libdlsm.a {:.2} MB",
        size(&lib.join(&real)),
        size(&lib.join("libdlsm.a"))
    );

    // CMake: find_package + dlsm::dlsm (shared) and dlsm::dlsm_static.
    let project = work.join("cmake-host");
    std::fs::create_dir_all(&project).unwrap();
    let examples = root().join("examples_c");
    std::fs::write(
        project.join("CMakeLists.txt"),
        format!(
            "cmake_minimum_required(VERSION 3.13)\n\
             project(dlsm_host C Fortran)\n\
             find_package(dlsm 0.1 CONFIG REQUIRED)\n\
             add_executable(law_bar \"{0}/law_bar.c\")\n\
             target_link_libraries(law_bar dlsm::dlsm m)\n\
             add_executable(fracture_demo \"{0}/fracture_demo.c\")\n\
             target_link_libraries(fracture_demo dlsm::dlsm_static)\n\
             add_library(dlsm_fortran STATIC \"${{dlsm_FORTRAN_MODULE_SOURCE}}\")\n\
             add_executable(umat_cohesive \"{1}\")\n\
             target_link_libraries(umat_cohesive dlsm_fortran dlsm::dlsm)\n",
            examples.display(),
            root().join("examples_f/umat_cohesive.f90").display()
        ),
    )
    .unwrap();
    let build = project.join("build");
    run(
        Command::new("cmake")
            .arg("-S")
            .arg(&project)
            .arg("-B")
            .arg(&build)
            .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display()))
            .arg("-DCMAKE_BUILD_TYPE=Release"),
        "cmake configure",
    );
    run(
        Command::new("cmake").arg("--build").arg(&build),
        "cmake --build",
    );
    let (needed, runpath) = needed_and_runpath(&build.join("law_bar"));
    assert_eq!(
        needed,
        vec![format!("libdlsm.so.{abi}")],
        "DT_NEEDED of law_bar"
    );
    assert!(
        runpath.contains(&lib.display().to_string()),
        "CMake's build rpath should name {}: {runpath}",
        lib.display()
    );
    run_ok(&build.join("law_bar"), "law_bar");
    let (needed, _) = needed_and_runpath(&build.join("fracture_demo"));
    assert!(needed.is_empty(), "the static build needs {needed:?}");
    run_ok(&build.join("fracture_demo"), "fracture_demo");
    run_ok(&build.join("umat_cohesive"), "umat_cohesive");

    // pkg-config with a plain cc, and the Fortran module from the installed source.
    let pc = |args: &[&str]| -> Vec<String> {
        run(
            Command::new("pkg-config")
                .args(args)
                .arg("dlsm")
                .env("PKG_CONFIG_PATH", lib.join("pkgconfig")),
            "pkg-config",
        )
        .split_whitespace()
        .map(str::to_string)
        .collect()
    };
    let flags = pc(&["--cflags", "--libs"]);
    let libdir = pc(&["--variable=libdir"]).join("");
    let rpath = format!("-Wl,-rpath,{libdir}");
    let exe = work.join("law_bar_pc");
    run(
        Command::new("cc")
            .arg("-std=c99")
            .arg(examples.join("law_bar.c"))
            .args(&flags)
            .arg(&rpath)
            // law_bar.c calls sqrt itself.
            .arg("-lm")
            .arg("-o")
            .arg(&exe),
        "cc $(pkg-config --cflags --libs dlsm)",
    );
    assert_eq!(
        needed_and_runpath(&exe).0,
        vec![format!("libdlsm.so.{abi}")]
    );
    run_ok(&exe, "law_bar");

    let fexe = work.join("umat_cohesive");
    run(
        Command::new("gfortran")
            .arg("-J")
            .arg(&work)
            .arg(prefix.join("share/dlsm/fortran/dlsm.f90"))
            .arg(root().join("examples_f/umat_cohesive.f90"))
            .args(pc(&["--libs"]))
            .arg(&rpath)
            .arg("-o")
            .arg(&fexe),
        "gfortran dlsm.f90 umat_cohesive.f90 $(pkg-config --libs dlsm)",
    );
    run_ok(&fexe, "umat_cohesive");
    let _ = std::fs::remove_dir_all(&work);
}
