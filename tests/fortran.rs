//! The Fortran bindings, `fortran/dlsm.f90` (module `dlsm`):
//! - `module_matches_header`: every `bind(C)` interface of the module against its prototype in
//!   `include/dlsm.h` (the name exists, the number of arguments, each argument's Fortran type
//!   and kind for its C type, by value or by reference, and the result), every `bind(C)`
//!   derived type against the header's struct (field names, order and types), every constant
//!   against the header's enum value, and that the module binds the whole law API and lattice
//!   life cycle (`REQUIRED`). Plain std: a small parser of both files' regular layout.
//! - `umat_example_runs`, `lattice_example_runs`: gfortran compiles the module and
//!   `examples_f/umat_cohesive.f90` (or `lattice_pull.f90`, the lattice life cycle)
//!   against the static library of this build; each example checks its own physics (peak force
//!   and work to break against the law's queries, batch equal to per-point calls; face motion,
//!   energy balance, checkpoint round trip) and must end with `<name>: OK`. Skipped without
//!   gfortran, failed when `CI` is set.
//! - `readme_fortran_sample_runs`: the README's Fortran sample, wrapped in a program, compiles
//!   (as strictly) and runs.
//! - `drift_check_catches_wrong_interfaces`: the checker reports each of five deliberate errors.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Functions the module must bind: the law API, the lattice life cycle and its common queries,
/// errors and versions.
const REQUIRED: &[&str] = &[
    "dlsm_law_new",
    "dlsm_law_new_from_material",
    "dlsm_law_free",
    "dlsm_law_get_kind",
    "dlsm_law_eval",
    "dlsm_law_eval_rate",
    "dlsm_law_eval_batch",
    "dlsm_law_params",
    "dlsm_law_rate_values",
    "dlsm_law_state_init",
    "dlsm_law_work_to_break",
    "dlsm_status_str",
    "dlsm_last_error_message",
    "dlsm_version",
    "dlsm_abi_version",
    "dlsm_lattice_new_box",
    "dlsm_lattice_new_from_points",
    "dlsm_lattice_free",
    "dlsm_lattice_set_material",
    "dlsm_lattice_new_law",
    "dlsm_lattice_set_law",
    "dlsm_lattice_set_fracture",
    "dlsm_lattice_set_breakable_all",
    "dlsm_lattice_set_breakable_plane",
    "dlsm_lattice_set_breakable_box",
    "dlsm_lattice_prescribe",
    "dlsm_lattice_select_face",
    "dlsm_lattice_select_box",
    "dlsm_lattice_set_dt",
    "dlsm_lattice_critical_dt",
    "dlsm_lattice_static_solve",
    "dlsm_lattice_step",
    "dlsm_lattice_num_broken",
    "dlsm_lattice_broken_bonds",
    "dlsm_lattice_num_particles",
    "dlsm_lattice_positions",
    "dlsm_lattice_displacements",
    "dlsm_lattice_velocities",
    "dlsm_lattice_damage",
    "dlsm_lattice_energies",
    "dlsm_lattice_save",
    "dlsm_lattice_load",
];

/// One argument or struct field as the Fortran side must declare it: the type with its kind
/// (`real(c_double)`, `integer(c_size_t)`, `type(c_ptr)`, `type(dlsm_bond_state)`, ...) and
/// whether it is passed by value.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Slot {
    ty: String,
    by_value: bool,
}

#[derive(Debug)]
struct Proto {
    args: Vec<(String, Slot)>,
    /// None for a C `void` function (a Fortran subroutine).
    result: Option<String>,
}

struct Header {
    functions: BTreeMap<String, Proto>,
    structs: BTreeMap<String, Vec<(String, Slot)>>,
    constants: BTreeMap<String, i64>,
    abi: u32,
}

/// Removes `/* */` and `//` comments.
fn strip_c_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    loop {
        let block = rest.find("/*");
        let line = rest.find("//");
        match (block, line) {
            (Some(b), l) if l.is_none_or(|l| b < l) => {
                out.push_str(&rest[..b]);
                let end = rest[b..].find("*/").expect("closed comment") + b + 2;
                rest = &rest[end..];
            }
            (_, Some(l)) => {
                out.push_str(&rest[..l]);
                rest = &rest[l..];
                rest = &rest[rest.find('\n').unwrap_or(rest.len())..];
            }
            _ => {
                out.push_str(rest);
                return out;
            }
        }
    }
}

/// The Fortran declaration of a C type (`const double *`, `size_t`, `dlsm_lattice **`, ...),
/// given the header's enum typedefs and handle (opaque struct) names.
fn fortran_slot(c_type: &str, enums: &[String], handles: &[String]) -> Slot {
    let stars = c_type.matches('*').count();
    let base = c_type
        .replace("const", "")
        .replace('*', "")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    if handles.contains(&base) {
        assert!(stars >= 1, "opaque {base} by value");
        return Slot {
            ty: "type(c_ptr)".into(),
            by_value: stars == 1,
        };
    }
    let ty = match base.as_str() {
        "double" => "real(c_double)".to_string(),
        "float" => "real(c_float)".to_string(),
        "size_t" => "integer(c_size_t)".to_string(),
        "int32_t" | "uint32_t" => "integer(c_int32_t)".to_string(),
        "int64_t" | "uint64_t" => "integer(c_int64_t)".to_string(),
        "uint8_t" | "int8_t" => "integer(c_int8_t)".to_string(),
        "char" => "character(kind=c_char)".to_string(),
        b if enums.iter().any(|e| e == b) => "integer(c_int32_t)".to_string(),
        b if b.starts_with("dlsm_") => format!("type({b})"),
        b => panic!("no Fortran mapping for the C type {b}"),
    };
    assert!(stars <= 1, "{c_type}: a pointer to a pointer to data");
    Slot {
        ty,
        by_value: stars == 0,
    }
}

fn parse_header(text: &str) -> Header {
    let abi = text
        .lines()
        .find_map(|l| l.strip_prefix("#define DLSM_ABI_VERSION "))
        .expect("DLSM_ABI_VERSION")
        .trim()
        .parse()
        .unwrap();
    let code = strip_c_comments(text);
    let code: String = code
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n");
    let mut enums = Vec::new();
    let mut handles = Vec::new();
    let mut constants = BTreeMap::new();
    // Statements up to `;` (enum and struct bodies contain none but their closing one).
    let mut struct_bodies = Vec::new();
    for stmt in code.split(';') {
        let s = stmt.split_whitespace().collect::<Vec<_>>().join(" ");
        if let Some(rest) = s.strip_prefix("typedef int32_t ") {
            enums.push(rest.trim().to_string());
        } else if let Some(rest) = s.strip_prefix("typedef struct ") {
            if let Some(name) = rest
                .split_whitespace()
                .next()
                .filter(|_| !rest.contains('{'))
            {
                handles.push(name.to_string());
            }
        }
    }
    // Enum bodies: `enum name : int32_t { A = 0, B = 1, }` (the C++ underlying type is
    // inside #ifdef, removed above).
    let mut rest = code.as_str();
    while let Some(i) = rest.find("enum ") {
        rest = &rest[i..];
        let open = rest.find('{').unwrap();
        let close = rest.find('}').unwrap();
        for item in rest[open + 1..close].split(',') {
            if let Some((k, v)) = item.split_once('=') {
                constants.insert(k.trim().to_string(), v.trim().parse::<i64>().unwrap());
            }
        }
        rest = &rest[close..];
    }
    // Struct bodies: `typedef struct { fields } name;`.
    let mut rest = code.as_str();
    while let Some(i) = rest.find("typedef struct {") {
        rest = &rest[i + "typedef struct {".len()..];
        let close = rest.find('}').unwrap();
        let body = &rest[..close];
        let name = rest[close + 1..]
            .split(';')
            .next()
            .unwrap()
            .trim()
            .to_string();
        struct_bodies.push((name, body.to_string()));
        rest = &rest[close..];
    }
    let mut structs = BTreeMap::new();
    for (name, body) in struct_bodies {
        let mut fields = Vec::new();
        for decl in body.split(';').map(str::trim).filter(|d| !d.is_empty()) {
            let (ty, field) = split_decl(decl);
            // Arrays (`double midpoint[3]`) keep their name; the Fortran side has `(3)`.
            let field = field.split('[').next().unwrap().to_string();
            fields.push((field, fortran_slot(&ty, &enums, &handles)));
        }
        structs.insert(name, fields);
    }
    // Prototypes: `ret dlsm_name(args)` inside extern "C".
    let start = code.find("extern \"C\"").expect("extern C");
    let mut functions = BTreeMap::new();
    for stmt in code[start..].split(';') {
        let s = stmt.split_whitespace().collect::<Vec<_>>().join(" ");
        let Some(open) = s
            .find("dlsm_")
            .and_then(|i| s[i..].find('(').map(|j| i + j))
        else {
            continue;
        };
        let head = &s[..open];
        let name_at = head
            .rfind(|c: char| !(c.is_alphanumeric() || c == '_'))
            .map_or(0, |i| i + 1);
        let name = head[name_at..].to_string();
        let ret = head[..name_at]
            .trim()
            .trim_start_matches("extern \"C\" {")
            .trim()
            .to_string();
        let inner = &s[open + 1..s.rfind(')').unwrap()];
        let args = if inner.trim() == "void" {
            Vec::new()
        } else {
            inner
                .split(',')
                .map(|a| {
                    let (ty, n) = split_decl(a.trim());
                    (n, fortran_slot(&ty, &enums, &handles))
                })
                .collect()
        };
        let result = match ret.as_str() {
            "void" => None,
            "const char *" | "char *" => Some("type(c_ptr)".to_string()),
            r => Some(fortran_slot(r, &enums, &handles).ty),
        };
        functions.insert(name, Proto { args, result });
    }
    Header {
        functions,
        structs,
        constants,
        abi,
    }
}

/// `const double *lo` -> ("const double *", "lo").
fn split_decl(decl: &str) -> (String, String) {
    let at = decl
        .rfind(|c: char| !(c.is_alphanumeric() || c == '_' || c == '[' || c == ']'))
        .expect("a type before the name");
    (decl[..=at].trim().to_string(), decl[at + 1..].to_string())
}

/// One `bind(C)` interface: the argument names in order, their declarations, the result type
/// (None for a subroutine).
type Interface = (Vec<String>, BTreeMap<String, Slot>, Option<String>);

struct Module {
    /// bind(C) name -> its interface.
    interfaces: BTreeMap<String, Interface>,
    types: BTreeMap<String, Vec<(String, Slot)>>,
    constants: BTreeMap<String, i64>,
}

/// Fortran lines with `!` comments removed, continuation lines (`&`) joined, lower case.
fn fortran_lines(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for raw in text.lines() {
        // A `!` outside a "string" starts a comment.
        let mut quoted = false;
        let cut = raw
            .char_indices()
            .find(|&(_, c)| {
                if c == '"' {
                    quoted = !quoted;
                }
                c == '!' && !quoted
            })
            .map_or(raw.len(), |(i, _)| i);
        let line = &raw[..cut];
        let line = line.trim();
        let line = line.strip_prefix('&').unwrap_or(line).trim();
        if let Some(head) = line.strip_suffix('&') {
            cur.push_str(head);
            cur.push(' ');
            continue;
        }
        cur.push_str(line);
        if !cur.trim().is_empty() {
            out.push(cur.trim().to_lowercase());
        }
        cur.clear();
    }
    out
}

/// `real(c_double), value, intent(in) :: a, b(*)` -> [(a, slot), (b, slot)].
fn fortran_decl(line: &str) -> Vec<(String, Slot)> {
    let (attrs, names) = line.split_once("::").expect("a declaration with ::");
    let attrs: String = attrs.split_whitespace().collect::<Vec<_>>().join("");
    let ty_end = attrs.find(')').map_or(attrs.len(), |i| i + 1);
    let ty = attrs[..ty_end].to_string();
    let by_value = attrs[ty_end..].split(',').any(|a| a == "value");
    let mut out = Vec::new();
    let mut depth = 0;
    let mut name = String::new();
    for c in names.chars().chain(std::iter::once(',')) {
        match c {
            '(' => {
                depth += 1;
                continue;
            }
            ')' => {
                depth -= 1;
                continue;
            }
            ',' if depth == 0 => {
                let n = name.split(['(', '=']).next().unwrap().trim().to_string();
                if !n.is_empty() {
                    out.push((
                        n,
                        Slot {
                            ty: ty.clone(),
                            by_value,
                        },
                    ));
                }
                name.clear();
                continue;
            }
            _ => {}
        }
        if depth == 0 {
            name.push(c);
        }
    }
    out
}

fn parse_module(text: &str) -> Module {
    let lines = fortran_lines(text);
    let mut interfaces = BTreeMap::new();
    let mut types = BTreeMap::new();
    let mut constants = BTreeMap::new();
    let mut i = 0;
    while i < lines.len() {
        let l = &lines[i];
        if l.starts_with("integer(c_int32_t), parameter ::") {
            let (k, v) = l.split_once("::").unwrap().1.split_once('=').unwrap();
            constants.insert(k.trim().to_uppercase(), v.trim().parse().unwrap());
        } else if let Some(rest) = l.strip_prefix("type, bind(c) ::") {
            let name = rest.trim().to_string();
            let mut fields = Vec::new();
            i += 1;
            while !lines[i].starts_with("end type") {
                fields.extend(fortran_decl(&lines[i]));
                i += 1;
            }
            types.insert(name, fields);
        } else if (l.starts_with("function ") || l.starts_with("subroutine "))
            && l.contains("bind(c")
        {
            let is_fn = l.starts_with("function ");
            let open = l.find('(').unwrap();
            let close = open + l[open..].find(')').unwrap();
            let args: Vec<String> = l[open + 1..close]
                .split(',')
                .map(|a| a.trim().to_string())
                .filter(|a| !a.is_empty())
                .collect();
            let bind_name = l
                .split("name=\"")
                .nth(1)
                .and_then(|r| r.split('"').next())
                .unwrap_or_else(|| panic!("bind(C) without name=: {l}"))
                .to_string();
            let result_var = if is_fn {
                l.split("result(")
                    .nth(1)
                    .map(|r| r.split(')').next().unwrap().trim().to_string())
                    .unwrap_or_else(|| l["function ".len()..open].trim().to_string())
            } else {
                String::new()
            };
            let mut decls = BTreeMap::new();
            i += 1;
            while !lines[i].starts_with("end function") && !lines[i].starts_with("end subroutine") {
                if lines[i].contains("::") && !lines[i].starts_with("import") {
                    for (n, s) in fortran_decl(&lines[i]) {
                        decls.insert(n, s);
                    }
                }
                i += 1;
            }
            let result = if is_fn {
                Some(
                    decls
                        .remove(&result_var)
                        .unwrap_or_else(|| panic!("{bind_name}: result {result_var} undeclared"))
                        .ty,
                )
            } else {
                None
            };
            assert!(
                interfaces
                    .insert(bind_name.clone(), (args, decls, result))
                    .is_none(),
                "{bind_name} bound twice"
            );
        }
        i += 1;
    }
    Module {
        interfaces,
        types,
        constants,
    }
}

/// Every difference between the module and the header, as readable lines.
fn drift(module_src: &str, header_src: &str) -> Vec<String> {
    let h = parse_header(header_src);
    let m = parse_module(module_src);
    let mut errors = Vec::new();
    for name in REQUIRED {
        if !m.interfaces.contains_key(*name) {
            errors.push(format!("{name}: not bound by the module"));
        }
    }
    for (name, (args, decls, result)) in &m.interfaces {
        let Some(proto) = h.functions.get(name) else {
            errors.push(format!("{name}: bound by the module, not in the header"));
            continue;
        };
        if result != &proto.result {
            errors.push(format!(
                "{name}: result {result:?} in the module, {:?} in the header",
                proto.result
            ));
        }
        if args.len() != proto.args.len() {
            errors.push(format!(
                "{name}: {} arguments in the module, {} in the header",
                args.len(),
                proto.args.len()
            ));
            continue;
        }
        for (k, (arg, (c_name, want))) in args.iter().zip(&proto.args).enumerate() {
            match decls.get(arg) {
                None => errors.push(format!("{name}: argument {arg} undeclared")),
                Some(got) if got != want => errors.push(format!(
                    "{name}: argument {} ({arg}; C {c_name}) is {}{} in the module, the header \
                     needs {}{}",
                    k + 1,
                    got.ty,
                    if got.by_value { ", value" } else { "" },
                    want.ty,
                    if want.by_value { ", value" } else { "" }
                )),
                _ => {}
            }
        }
    }
    for (name, fields) in &m.types {
        match h.structs.get(name) {
            None => errors.push(format!("type {name}: not a struct of the header")),
            Some(want) => {
                // Fortran fields are never `value`; compare names and types.
                let got: Vec<(String, String)> = fields
                    .iter()
                    .map(|(n, s)| (n.clone(), s.ty.clone()))
                    .collect();
                let want: Vec<(String, String)> = want
                    .iter()
                    .map(|(n, s)| (n.clone(), s.ty.clone()))
                    .collect();
                if got != want {
                    errors.push(format!("type {name}: fields {got:?}, header {want:?}"));
                }
            }
        }
    }
    for (name, value) in &h.constants {
        match m.constants.get(name) {
            None => errors.push(format!("{name}: no Fortran parameter")),
            Some(v) if v != value => {
                errors.push(format!("{name} = {v} in the module, {value} in the header"))
            }
            _ => {}
        }
    }
    // The module's ABI must be the header's (a #define, not an enum constant).
    match m.constants.get("DLSM_MODULE_ABI_VERSION") {
        Some(&v) if v == i64::from(h.abi) => {}
        got => errors.push(format!(
            "DLSM_MODULE_ABI_VERSION: {got:?} in the module, DLSM_ABI_VERSION {} in the header",
            h.abi
        )),
    }
    for name in m.constants.keys() {
        if name != "DLSM_MODULE_ABI_VERSION" && !h.constants.contains_key(name) {
            errors.push(format!(
                "{name}: a Fortran parameter the header does not define"
            ));
        }
    }
    errors
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

#[test]
fn module_matches_header() {
    let errors = drift(&read("fortran/dlsm.f90"), &read("include/dlsm.h"));
    assert!(
        errors.is_empty(),
        "fortran/dlsm.f90 and include/dlsm.h differ:\n  {}",
        errors.join("\n  ")
    );
    let m = parse_module(&read("fortran/dlsm.f90"));
    assert!(m.interfaces.len() >= REQUIRED.len() && !m.constants.is_empty());
}

/// The checker itself: a wrong kind, a lost `value`, a missing argument, a wrong constant and
/// a wrong field are each reported.
#[test]
fn drift_check_catches_wrong_interfaces() {
    let module = read("fortran/dlsm.f90");
    let header = read("include/dlsm.h");
    // (the interface or type changed, text in it, its replacement, the report expected)
    let broken = [
        (
            "name=\"dlsm_lattice_step\"",
            "integer(c_int64_t), value :: n_steps",
            "integer(c_int32_t), value :: n_steps",
            "dlsm_lattice_step: argument 2",
        ),
        (
            "name=\"dlsm_lattice_set_stiffness\"",
            "real(c_double), value :: ks",
            "real(c_double) :: ks",
            "dlsm_lattice_set_stiffness: argument 3",
        ),
        (
            "function dlsm_law_work_to_break(",
            "law, rate, work_J",
            "law, work_J",
            "dlsm_law_work_to_break: 2 arguments",
        ),
        (
            "! dlsm_status",
            "DLSM_STATUS_BUFFER_TOO_SMALL = 3",
            "DLSM_STATUS_BUFFER_TOO_SMALL = 4",
            "DLSM_STATUS_BUFFER_TOO_SMALL = 4 in the module",
        ),
        (
            "type, bind(C) :: dlsm_rate_params",
            "real(c_double) :: eta",
            "real(c_float) :: eta",
            "type dlsm_rate_params",
        ),
    ];
    for (anchor, from, to, expect) in broken {
        let start = module
            .find(anchor)
            .unwrap_or_else(|| panic!("the module no longer contains {anchor:?}"));
        let at = start
            + module[start..]
                .find(from)
                .unwrap_or_else(|| panic!("no {from:?} after {anchor:?}"));
        let mut wrong = module.clone();
        wrong.replace_range(at..at + from.len(), to);
        let errors = drift(&wrong, &header);
        assert!(
            errors.iter().any(|e| e.contains(expect)),
            "changing {from:?} to {to:?} was not reported as {expect:?}: {errors:?}"
        );
    }
}

/// The Fortran compiler (`FC`, else gfortran), or None (skip) when it is missing outside CI.
fn fortran_compiler() -> Option<String> {
    let fc = std::env::var("FC").unwrap_or_else(|_| "gfortran".into());
    let found = Command::new(&fc)
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if found {
        return Some(fc);
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but the Fortran compiler {fc} is missing: .ci/run installs gfortran");
    }
    eprintln!("skipped: no Fortran compiler {fc} (set FC or install gfortran)");
    None
}

/// `target/<profile>/deps`, where this build's `libdlsm.a` is (see `tests/c_examples.rs`).
fn deps_dir() -> PathBuf {
    std::env::current_exe()
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Compiles the module and `sources` into `work/name` against this build's static library.
fn build_fortran(fc: &str, work: &std::path::Path, sources: &[PathBuf], name: &str) -> PathBuf {
    let exe = work.join(name);
    let out = Command::new(fc)
        .args(["-std=f2018", "-Wall", "-Wextra", "-Werror", "-O2", "-J"])
        .arg(work)
        .arg(root().join("fortran/dlsm.f90"))
        .args(sources)
        .arg(deps_dir().join("libdlsm.a"))
        .args(["-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl"])
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{fc} failed on {sources:?}:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

/// A fresh scratch folder under the target directory.
fn scratch(name: &str) -> PathBuf {
    let work = deps_dir()
        .parent()
        .unwrap()
        .join("fortran-test")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    work
}

/// The README's Fortran sample, wrapped in a program, compiles, runs and exits 0.
#[test]
fn readme_fortran_sample_runs() {
    let Some(fc) = fortran_compiler() else {
        return;
    };
    let readme = read("README.md");
    let start = readme
        .find("```fortran\n")
        .expect("the README has a ```fortran sample")
        + "```fortran\n".len();
    let body = &readme[start..start + readme[start..].find("```").unwrap()];
    let (uses, rest) = body.split_once('\n').unwrap();
    let work = scratch("readme");
    let src = work.join("readme_sample.f90");
    std::fs::write(
        &src,
        format!(
            "program readme_sample\n{uses}\nimplicit none\n{rest}\
             print '(a)', 'readme_sample: OK'\nend program readme_sample\n"
        ),
    )
    .unwrap();
    let exe = build_fortran(&fc, &work, &[src], "readme_sample");
    let run = Command::new(&exe).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success() && stdout.trim_end().ends_with("readme_sample: OK"),
        "the README's Fortran sample failed ({}):\n{stdout}\n{}",
        run.status,
        String::from_utf8_lossy(&run.stderr)
    );
    let _ = std::fs::remove_dir_all(&work);
}

/// Builds `examples_f/<name>.f90`, runs it in a scratch folder and checks its last line is
/// `<name>: OK`; returns its stdout.
fn run_example(name: &str) -> Option<String> {
    let fc = fortran_compiler()?;
    let work = scratch(name);
    let exe = build_fortran(
        &fc,
        &work,
        &[root().join(format!("examples_f/{name}.f90"))],
        name,
    );
    let run = Command::new(&exe).current_dir(&work).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success() && stdout.lines().last() == Some(&format!("{name}: OK")),
        "{name} failed ({}):\n{stdout}\n{}",
        run.status,
        String::from_utf8_lossy(&run.stderr)
    );
    let _ = std::fs::remove_dir_all(&work);
    Some(stdout)
}

#[test]
fn umat_example_runs() {
    let Some(stdout) = run_example("umat_cohesive") else {
        return;
    };
    // Five lines of checks (one point, four batched) and the bit-for-bit comparison.
    assert_eq!(
        stdout.lines().filter(|l| l.ends_with(" ok")).count(),
        5,
        "{stdout}"
    );
    assert!(stdout.contains("bit for bit: T"), "{stdout}");
}

/// The lattice life cycle from Fortran: new_box, material, prescribe on selected faces, step,
/// queries, save and load (the example checks the face motion, the energy balance and the
/// reloaded state).
#[test]
fn lattice_example_runs() {
    let Some(stdout) = run_example("lattice_pull") else {
        return;
    };
    assert!(stdout.contains("particles = 216 "), "{stdout}");
}
