//! The C header: it is up to date with the sources, compiles alone as C and C++ with warnings
//! as errors, carries the crate's version, and every `#[repr(C)]` struct it declares has the
//! same size, alignment and field offsets in C, in C++ and in Rust.

use std::mem::{align_of, offset_of, size_of};
use std::path::PathBuf;
use std::process::Command;

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn committed_header() -> String {
    let p = manifest_dir().join("include/dlsm.h");
    std::fs::read_to_string(&p).unwrap_or_else(|e| {
        panic!(
            "cannot read {}: {e}; include/dlsm.h is stale: run DLSM_UPDATE_HEADER=1 cargo build",
            p.display()
        )
    })
}

fn work_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("header");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The host triple (tests run on the host): `TARGET`, else `rustc -vV`, else a guess.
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

/// The compiler the `cc` crate picks (CC / CXX respected). Outside a build script cargo sets
/// no TARGET / HOST / OPT_LEVEL, so they are given here.
fn compiler(cpp: bool) -> Command {
    let triple = target_triple();
    cc::Build::new()
        .target(&triple)
        .host(&triple)
        .opt_level(0)
        .debug(false)
        .cargo_metadata(false)
        .warnings(false)
        .cpp(cpp)
        .try_get_compiler()
        .unwrap_or_else(|e| panic!("no C{} compiler: {e}", if cpp { "++" } else { "" }))
        .to_command()
}

fn run_ok(mut cmd: Command, what: &str) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{cmd:?}\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn committed_header_is_fresh() {
    let fresh_path = env!("DLSM_GENERATED_HEADER");
    let fresh = std::fs::read_to_string(fresh_path)
        .unwrap_or_else(|e| panic!("cannot read {fresh_path}: {e}"));
    let committed = committed_header();
    if fresh != committed {
        let (n, a, b) = fresh
            .lines()
            .zip(committed.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(n, (a, b))| (n + 1, a.to_string(), b.to_string()))
            .unwrap_or((
                fresh.lines().count().min(committed.lines().count()) + 1,
                "<end>".into(),
                "<end>".into(),
            ));
        panic!(
            "include/dlsm.h is stale: run DLSM_UPDATE_HEADER=1 cargo build\n\
             first difference at line {n}:\n  include/dlsm.h: {b}\n  generated:      {a}"
        );
    }
}

#[test]
fn header_compiles_alone_as_c_and_cpp() {
    let header = manifest_dir().join("include/dlsm.h");
    let cases: [(bool, &[&str]); 5] = [
        (
            false,
            &["-std=c89", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        ),
        (
            false,
            &["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        ),
        (
            false,
            &["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        ),
        (
            true,
            &["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        ),
        (true, &["-Wall", "-Werror"]),
    ];
    for (cpp, flags) in cases {
        let mut cmd = compiler(cpp);
        cmd.args(flags)
            .args(["-fsyntax-only", "-x", if cpp { "c++" } else { "c" }])
            .arg(&header);
        run_ok(
            cmd,
            &format!("compiling include/dlsm.h alone with {flags:?}"),
        );
    }
}

/// A host's translation unit: the header included and a few of its names used (a function,
/// a struct, an enum constant and the version macro), compiled as strict C89, C99 and C++11
/// with warnings as errors.
#[test]
fn a_host_unit_compiles_as_c89_c99_and_cpp() {
    let dir = work_dir();
    let src = dir.join("host_unit.c");
    std::fs::write(
        &src,
        "#include \"dlsm.h\"\n\
         int host_check(void);\n\
         int host_check(void) {\n\
         \x20   dlsm_broken_bond b;\n\
         \x20   size_t needed = 0;\n\
         \x20   b.i = 0;\n\
         \x20   if (dlsm_last_error_message(NULL, 0, &needed) != DLSM_STATUS_OK) return 1;\n\
         \x20   return (int)b.i + (dlsm_abi_version() == DLSM_ABI_VERSION ? 0 : 1);\n\
         }\n",
    )
    .unwrap();
    let include = manifest_dir().join("include");
    for (cpp, std) in [
        (false, "-std=c89"),
        (false, "-std=c99"),
        (true, "-std=c++11"),
    ] {
        let mut cmd = compiler(cpp);
        cmd.args([
            std,
            "-pedantic",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsyntax-only",
        ])
        .args(["-x", if cpp { "c++" } else { "c" }])
        .arg("-I")
        .arg(&include)
        .arg(&src);
        run_ok(cmd, &format!("compiling a host unit with {std}"));
    }
}

/// The name of the function a header line declares (`... dlsm_name(`), if it is one.
fn declared_function(line: &str) -> Option<&str> {
    if line.starts_with(' ') || line.starts_with('#') || line.starts_with('/') {
        return None;
    }
    let open = line.find('(')?;
    let name = line[..open].rsplit([' ', '*']).next()?;
    name.starts_with("dlsm_").then_some(name)
}

/// Every exported function and every struct field of the header has a doc comment right above
/// it, and the header has no `//` comment (a C89 host rejects them).
#[test]
fn every_function_and_field_has_a_doc_comment() {
    let h = committed_header();
    let lines: Vec<&str> = h.lines().collect();
    let documented = |k: usize| {
        lines[..k]
            .iter()
            .rev()
            .find(|l| !l.trim().is_empty())
            .is_some_and(|l| l.trim_end().ends_with("*/"))
    };
    let mut missing = Vec::new();
    let mut functions = 0;
    for (k, l) in lines.iter().enumerate() {
        if let Some(name) = declared_function(l) {
            functions += 1;
            if !documented(k) {
                missing.push(format!("function {name}"));
            }
        }
    }
    assert!(
        functions > 80,
        "only {functions} functions found in the header"
    );
    let mut fields = 0;
    for (name, _) in header_structs(&h) {
        // The struct's lines: from its `typedef struct {` to the `} name;` that closes it.
        let end = lines
            .iter()
            .position(|l| l.trim() == format!("}} {name};"))
            .unwrap_or_else(|| panic!("struct {name} has no closing line"));
        let start = lines[..end]
            .iter()
            .rposition(|l| l.trim_end().ends_with('{'))
            .unwrap();
        for (k, line) in lines.iter().enumerate().take(end).skip(start + 1) {
            let t = line.trim();
            if t.ends_with(';') && !t.starts_with('*') && !t.starts_with("/*") {
                fields += 1;
                if !documented(k) {
                    missing.push(format!("field {name}.{t}"));
                }
            }
        }
    }
    assert!(
        fields > 40,
        "only {fields} struct fields found in the header"
    );
    assert!(missing.is_empty(), "no doc comment: {missing:#?}");
    let slashes: Vec<_> = lines
        .iter()
        .filter(|l| l.contains("//") && !l.trim_start().starts_with('*'))
        .collect();
    assert!(
        slashes.is_empty(),
        "`//` comments in the header: {slashes:#?}"
    );
}

/// The value of `#define NAME value` in the header.
fn define(header: &str, name: &str) -> String {
    header
        .lines()
        .find_map(|l| {
            let mut t = l.split_whitespace();
            (t.next() == Some("#define") && t.next() == Some(name))
                .then(|| t.collect::<Vec<_>>().join(" "))
        })
        .unwrap_or_else(|| panic!("#define {name} not found in include/dlsm.h"))
}

#[test]
fn version_macros_match_cargo_and_runtime() {
    let h = committed_header();
    let major: u32 = define(&h, "DLSM_VERSION_MAJOR").parse().unwrap();
    let minor: u32 = define(&h, "DLSM_VERSION_MINOR").parse().unwrap();
    let patch: u32 = define(&h, "DLSM_VERSION_PATCH").parse().unwrap();
    let abi: u32 = define(&h, "DLSM_ABI_VERSION").parse().unwrap();
    assert_eq!(
        major,
        env!("CARGO_PKG_VERSION_MAJOR").parse::<u32>().unwrap(),
        "DLSM_VERSION_MAJOR vs Cargo.toml"
    );
    assert_eq!(
        minor,
        env!("CARGO_PKG_VERSION_MINOR").parse::<u32>().unwrap(),
        "DLSM_VERSION_MINOR vs Cargo.toml"
    );
    assert_eq!(
        patch,
        env!("CARGO_PKG_VERSION_PATCH").parse::<u32>().unwrap(),
        "DLSM_VERSION_PATCH vs Cargo.toml"
    );
    assert!(
        minor < 100 && patch < 100,
        "dlsm_version() packs minor and patch in two digits each"
    );
    assert_eq!(
        dlsm::capi::common::dlsm_version(),
        major * 10000 + minor * 100 + patch,
        "dlsm_version()"
    );
    assert_eq!(
        dlsm::capi::common::dlsm_abi_version(),
        abi,
        "dlsm_abi_version()"
    );
}

// ---- ABI layout -------------------------------------------------------------------------------

/// Size, alignment and (field, offset, size) of one struct.
#[derive(Debug, PartialEq)]
struct Layout {
    name: String,
    size: usize,
    align: usize,
    fields: Vec<(String, usize, usize)>,
}

fn field_size<T, F>(_: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

macro_rules! layout {
    ($t:ty { $($f:ident),* $(,)? }) => {
        Layout {
            name: stringify!($t).rsplit("::").next().unwrap().trim().to_string(),
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$((stringify!($f).to_string(), offset_of!($t, $f), field_size(|s: &$t| &s.$f))),*],
        }
    };
}

/// Every `#[repr(C)]` struct of the ABI, as Rust sees it. A struct added to the header must be
/// added here (the test names it).
fn rust_layouts() -> Vec<Layout> {
    vec![
        layout!(dlsm::law::dlsm_bond_state {
            u_prev,
            u_max,
            f_max,
            rate,
            broken,
            past_peak
        }),
        layout!(dlsm::capi::law::dlsm_rate_params {
            udot_ref_u,
            udot_ref_k,
            eta,
            xi,
            window
        }),
        layout!(dlsm::capi::law::dlsm_law_point_result {
            struct_size,
            force,
            tangent,
            secant,
            rate,
            dt_ratio,
            rate_jump,
            phases_crossed,
            phase,
            flags,
            broke_now
        }),
        layout!(dlsm::capi::law::dlsm_law_traction_result {
            struct_size,
            traction,
            tangent,
            opening,
            force,
            rate,
            dt_ratio,
            rate_jump,
            phases_crossed,
            phase,
            flags,
            broke_now
        }),
        layout!(dlsm::capi::fracture::dlsm_broken_bond {
            i,
            j,
            time,
            midpoint
        }),
        layout!(dlsm::capi::scene::dlsm_pmma_result {
            struct_size,
            v_sim,
            v_front,
            v_exp,
            w_eq17,
            w_lattice,
            energy_error_pct,
            final_tip,
            wall_s,
            steps,
            particles,
            bonds,
            arrested,
            branched,
            status,
            negative_dissipation_pct,
            energy_created_pct,
            g_lattice,
            split_length,
            onset_x,
            onset_t,
            speed_before,
            c_rayleigh,
            v_path,
            v_path_front,
            final_path,
            branch_above,
            branch_above_speed,
            branch_below,
            branch_below_speed,
            branch_above_from_x,
            branch_below_from_x,
            energy_paid_pct,
            energy_unpaid_pct
        }),
    ]
}

/// Structs with a body in the header: name and field names in order.
fn header_structs(h: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut lines = h.lines();
    while let Some(l) = lines.next() {
        let t = l.trim();
        if !(t.starts_with("typedef struct") || t.starts_with("struct")) || !t.ends_with('{') {
            continue;
        }
        let mut fields = Vec::new();
        let mut name = t
            .trim_end_matches('{')
            .split_whitespace()
            .last()
            .filter(|w| *w != "struct")
            .map(str::to_string);
        for l in lines.by_ref() {
            let t = l.trim();
            if let Some(rest) = t.strip_prefix('}') {
                let n = rest.trim().trim_end_matches(';').trim();
                if !n.is_empty() {
                    name = Some(n.to_string());
                }
                break;
            }
            if t.starts_with("//")
                || t.starts_with("/*")
                || t.starts_with('*')
                || t.starts_with('#')
                || t.is_empty()
            {
                continue;
            }
            if let Some(decl) = t.strip_suffix(';') {
                let last = decl.split_whitespace().last().unwrap_or("");
                let field = last.split('[').next().unwrap().trim_start_matches('*');
                fields.push(field.to_string());
            }
        }
        out.push((name.expect("a struct without a name"), fields));
    }
    out
}

/// Names of the `enum NAME` declarations of the header.
fn header_enums(h: &str) -> Vec<String> {
    h.lines()
        .filter_map(|l| l.trim().strip_prefix("enum "))
        .map(|r| {
            r.split_whitespace()
                .next()
                .unwrap()
                .trim_end_matches('{')
                .to_string()
        })
        .collect()
}

/// Compile and run a program that prints the C (or C++) layout of every struct and the size of
/// every enum type.
fn c_layouts(h: &str, cpp: bool) -> (Vec<Layout>, Vec<(String, usize)>) {
    let structs = header_structs(h);
    let enums = header_enums(h);
    let mut src = String::from(
        "#include <stddef.h>\n#include <stdio.h>\n#include \"dlsm.h\"\n\
         #ifdef __cplusplus\n#define ALIGN_OF(T) alignof(T)\n\
         #else\n#define ALIGN_OF(T) offsetof(struct { char c; T t; }, t)\n#endif\n\
         int main(void) {\n",
    );
    for (name, fields) in &structs {
        src += &format!(
            "  printf(\"struct {name} %zu %zu\\n\", sizeof({name}), (size_t)ALIGN_OF({name}));\n"
        );
        for f in fields {
            src += &format!(
                "  printf(\"field {name} {f} %zu %zu\\n\", offsetof({name}, {f}), sizeof((({name} *)0)->{f}));\n"
            );
        }
    }
    for e in &enums {
        src += &format!("  printf(\"enum {e} %zu\\n\", sizeof({e}));\n");
    }
    src += "  return 0;\n}\n";
    let dir = work_dir();
    let tag = if cpp { "cpp" } else { "c" };
    let file = dir.join(format!("layout.{tag}"));
    let exe = dir.join(format!("layout_{tag}"));
    std::fs::write(&file, src).unwrap();
    let mut cmd = compiler(cpp);
    if cpp {
        cmd.args(["-std=c++11", "-Wall", "-Werror"]);
    } else {
        cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror"]);
    }
    cmd.arg("-I")
        .arg(manifest_dir().join("include"))
        .arg(&file)
        .arg("-o")
        .arg(&exe);
    run_ok(cmd, &format!("compiling the {tag} layout program"));
    let out = run_ok(Command::new(&exe), "running the layout program");
    parse_layouts(&out)
}

fn parse_layouts(out: &str) -> (Vec<Layout>, Vec<(String, usize)>) {
    let mut structs: Vec<Layout> = Vec::new();
    let mut enums = Vec::new();
    for l in out.lines() {
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.as_slice() {
            ["struct", n, s, a] => structs.push(Layout {
                name: n.to_string(),
                size: s.parse().unwrap(),
                align: a.parse().unwrap(),
                fields: Vec::new(),
            }),
            ["field", n, f, o, s] => {
                let st = structs.iter_mut().find(|x| x.name == *n).unwrap();
                st.fields
                    .push((f.to_string(), o.parse().unwrap(), s.parse().unwrap()));
            }
            ["enum", n, s] => enums.push((n.to_string(), s.parse().unwrap())),
            _ => panic!("unexpected layout line `{l}`"),
        }
    }
    (structs, enums)
}

fn compare(lang: &str, c: &[Layout], rust: &[Layout], enums: &[(String, usize)]) {
    assert!(!c.is_empty(), "no structs found in include/dlsm.h");
    for cl in c {
        let rl = rust.iter().find(|r| r.name == cl.name).unwrap_or_else(|| {
            panic!(
                "struct {} is in include/dlsm.h but not in rust_layouts() of tests/header.rs: add it",
                cl.name
            )
        });
        assert_eq!(
            cl, rl,
            "layout of {} differs between {lang} (left) and Rust (right)",
            cl.name
        );
    }
    for rl in rust {
        assert!(
            c.iter().any(|cl| cl.name == rl.name),
            "struct {} is not in include/dlsm.h",
            rl.name
        );
    }
    for (e, s) in enums {
        // Every ABI enum is #[repr(i32)] and passed as int32_t.
        assert_eq!(*s, 4, "sizeof({e}) in {lang} is {s}, expected 4 (int32_t)");
    }
}

#[test]
fn struct_layouts_match_c_and_cpp() {
    let h = committed_header();
    let rust = rust_layouts();
    let (c, ce) = c_layouts(&h, false);
    compare("C", &c, &rust, &ce);
    let (cpp, cppe) = c_layouts(&h, true);
    compare("C++", &cpp, &rust, &cppe);
    assert!(
        ce.iter().any(|(e, _)| e == "dlsm_status"),
        "enum dlsm_status not found"
    );
    eprintln!(
        "checked {} structs and {} enums: {:?}",
        c.len(),
        ce.len(),
        c.iter().map(|l| &l.name).collect::<Vec<_>>()
    );
}
