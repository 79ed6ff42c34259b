//! Generates the C header with cbindgen into OUT_DIR/dlsm.h on every build.
//! The committed `include/dlsm.h` is compared with it by `tests/header.rs`; set
//! `DLSM_UPDATE_HEADER=1` to copy the fresh header over the committed one.

use std::path::PathBuf;

fn main() {
    let crate_dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-env-changed=DLSM_UPDATE_HEADER");

    // The shared library's SONAME is libdlsm.so.<ABI version>, so that hosts linked against one
    // ABI never load another; the version is read from its one definition, src/capi/common.rs.
    let abi = abi_version(&crate_dir.join("src/capi/common.rs"));
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libdlsm.so.{abi}");
        soname_links(&out_dir, abi);
    }

    let config =
        cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let generated = out_dir.join("dlsm.h");
    match cbindgen::Builder::new()
        .with_crate(&crate_dir)
        .with_config(config)
        .generate()
    {
        Ok(b) => {
            let mut bytes = Vec::new();
            b.write(&mut bytes);
            let text = String::from_utf8(bytes).expect("cbindgen writes UTF-8");
            std::fs::write(&generated, c89_comments(&text)).expect("write the generated header");
        }
        Err(e) => {
            // A header that cannot be generated is a build error: the C ABI is the product.
            panic!("cbindgen failed: {e}");
        }
    }
    // Tell the header test where the fresh copy is.
    println!(
        "cargo:rustc-env=DLSM_GENERATED_HEADER={}",
        generated.display()
    );
    if std::env::var("DLSM_UPDATE_HEADER")
        .map(|v| v == "1")
        .unwrap_or(false)
    {
        std::fs::create_dir_all(crate_dir.join("include")).unwrap();
        std::fs::copy(&generated, crate_dir.join("include/dlsm.h")).unwrap();
    }
}

/// Make cbindgen's output strict C89 (the doc comments are already `/* */`,
/// `documentation_style = "doxy"`): its own `#endif // __cplusplus` and `}  // extern "C"` line
/// comments become `/* */` ones, and the comma after an enum's last enumerator, which C89
/// `-pedantic` rejects, is dropped. `tests/header.rs` compiles the result as C89, C99 and C++.
fn c89_comments(text: &str) -> String {
    let is_comment = |l: &str| {
        let t = l.trim_start();
        t.starts_with('*') || t.starts_with("/*")
    };
    let mut lines: Vec<String> = Vec::new();
    for line in text.lines() {
        let fixed = match line.find("//") {
            // Only a comment cbindgen itself appends after code or a directive: never inside a
            // doc comment (whose lines start with ` *` or `/*`).
            Some(k) if !is_comment(line) => {
                format!("{} /* {} */", line[..k].trim_end(), line[k + 2..].trim())
            }
            _ => line.to_string(),
        };
        if fixed.trim() == "};" {
            // The enum's (or struct's) last member line, comments and blank lines skipped.
            if let Some(last) = lines
                .iter_mut()
                .rev()
                .find(|l| !l.trim().is_empty() && !is_comment(l))
            {
                if last.ends_with(',') {
                    last.pop();
                }
            }
        }
        lines.push(fixed);
    }
    let mut out = lines.join("\n");
    out.push('\n');
    out
}

/// `N` of `pub const DLSM_ABI_VERSION: u32 = N;` in `path`.
fn abi_version(path: &std::path::Path) -> u32 {
    let text = std::fs::read_to_string(path).expect("read src/capi/common.rs");
    let line = text
        .lines()
        .find(|l| {
            l.trim_start()
                .starts_with("pub const DLSM_ABI_VERSION: u32 =")
        })
        .expect("src/capi/common.rs defines `pub const DLSM_ABI_VERSION: u32 = N;`");
    line.split('=')
        .nth(1)
        .unwrap()
        .trim()
        .trim_end_matches(';')
        .trim()
        .parse()
        .expect("DLSM_ABI_VERSION is an integer")
}

/// A program linked with `-L target/<profile> -ldlsm` records the SONAME `libdlsm.so.<abi>` and
/// asks the loader for that name: give the build tree the name too, a symlink to the
/// `libdlsm.so` cargo writes after this script, in `target/<profile>/` and its `deps/`
/// (OUT_DIR is `target/<profile>/build/dlsm-<hash>/out`). A failure here only loses the link.
fn soname_links(out_dir: &std::path::Path, abi: u32) {
    #[cfg(unix)]
    if let Some(profile) = out_dir.ancestors().nth(3) {
        for dir in [profile.to_path_buf(), profile.join("deps")] {
            let link = dir.join(format!("libdlsm.so.{abi}"));
            if dir.is_dir() && std::fs::symlink_metadata(&link).is_err() {
                let _ = std::os::unix::fs::symlink("libdlsm.so", &link);
            }
        }
    }
    #[cfg(not(unix))]
    let _ = (out_dir, abi);
}
