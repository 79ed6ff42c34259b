//! The documentation's own checks, plain std and fast:
//! - every relative link in `README.md` and `docs/*.md` (`[text](path)`) points to a file or
//!   folder that exists, and a `#anchor` on a link to a page to one of its headings;
//! - every path a page names in the text that ends in a file extension and lies under `docs/`
//!   (`docs/formulation.md`, `docs/data/pmma_default.csv`, or from a page in `docs/` simply
//!   `data/pmma_default.csv`) exists;
//! - every file in `docs/data/` is cited by at least one page (data nobody explains is removed;
//!   the git history keeps it);
//! - the README stays a front door: at most 250 lines.
//!
//! Paths beginning with `docs/` are read from the repository root, any other from the page's
//! own folder, as a Markdown viewer resolves a link.

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

const README_MAX_LINES: usize = 250;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and docs/*.md (the pages), sorted.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("read docs/")
        .map(|e| e.expect("docs/ entry").path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// `a/./b/../c` -> `a/c`, without touching the file system (a missing file must still resolve).
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// Where a path written on `page` points.
fn resolve(page: &Path, target: &str) -> PathBuf {
    if target.starts_with("docs/") {
        normalize(&root().join(target))
    } else {
        normalize(&page.parent().expect("a page has a folder").join(target))
    }
}

fn rel(p: &Path) -> String {
    p.strip_prefix(root())
        .unwrap_or(p)
        .to_string_lossy()
        .into_owned()
}

/// The targets of `[text](target)` links that are not URLs or in-page anchors, without their
/// `#anchor` or title.
fn link_targets(text: &str) -> Vec<String> {
    links(text).into_iter().map(|(t, _)| t).collect()
}

/// `[text](path#anchor)` links that are not URLs or in-page anchors: (path, anchor).
fn links(text: &str) -> Vec<(String, Option<String>)> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let Some(end) = rest.find(')') else { break };
        let raw = rest[..end].trim();
        let raw = raw.split_whitespace().next().unwrap_or("");
        let raw = raw.trim_start_matches('<').trim_end_matches('>');
        let (target, anchor) = match raw.split_once('#') {
            Some((t, a)) => (t, Some(a.to_string())),
            None => (raw, None),
        };
        if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
            continue;
        }
        out.push((target.to_string(), anchor));
    }
    out
}

/// GitHub's anchor of a heading: lower case, spaces to `-`, only letters, digits, `-`, `_` kept.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a Markdown file's `#` headings (outside code fences).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced && line.starts_with('#') {
            out.insert(slug(line.trim_start_matches('#')));
        }
    }
    out
}

fn is_path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/')
}

const EXTENSIONS: &[&str] = &[".md", ".csv", ".png", ".txt", ".svg", ".json"];

/// Paths named in the text (in code spans or not) that contain `docs/` or `data/` and end in
/// a file extension: `docs/c-api.md`, `docs/data/sweep.csv`, `data/sweep.csv`.
fn named_paths(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for key in ["docs/", "data/"] {
        for (i, _) in text.match_indices(key) {
            let start = text[..i]
                .char_indices()
                .rev()
                .take_while(|&(_, c)| is_path_char(c))
                .last()
                .map_or(i, |(j, _)| j);
            let end = i + text[i..]
                .char_indices()
                .find(|&(_, c)| !is_path_char(c))
                .map_or(text.len() - i, |(j, _)| j);
            let token = text[start..end].trim_end_matches('.');
            if EXTENSIONS.iter().any(|e| token.ends_with(e)) {
                out.insert(token.to_string());
            }
        }
    }
    out
}

#[test]
fn relative_links_and_named_paths_exist_and_every_data_file_is_cited() {
    let data_dir = root().join("docs").join("data");
    let mut missing = Vec::new();
    let mut cited = BTreeSet::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("read a page");
        for (t, anchor) in links(&text) {
            let p = resolve(&page, &t);
            if !p.exists() {
                missing.push(format!(
                    "{}: link to `{t}` ({} is missing)",
                    rel(&page),
                    rel(&p)
                ));
            } else if let (Some(a), true) = (&anchor, t.ends_with(".md")) {
                let target = std::fs::read_to_string(&p).expect("read a linked page");
                if !anchors(&target).contains(a) {
                    missing.push(format!(
                        "{}: link to `{t}#{a}` (no such heading)",
                        rel(&page)
                    ));
                }
            }
            if p.starts_with(&data_dir) {
                cited.insert(p);
            }
        }
        for t in named_paths(&text) {
            let p = resolve(&page, &t);
            if p.starts_with(root().join("docs")) && !p.exists() {
                missing.push(format!(
                    "{}: names `{t}` ({} is missing)",
                    rel(&page),
                    rel(&p)
                ));
            }
            if p.starts_with(&data_dir) {
                cited.insert(p);
            }
        }
    }
    let mut uncited = Vec::new();
    if let Ok(entries) = std::fs::read_dir(&data_dir) {
        let mut files: Vec<PathBuf> = entries.map(|e| e.expect("data entry").path()).collect();
        files.sort();
        for f in files {
            if !cited.contains(&f) {
                uncited.push(rel(&f));
            }
        }
    }
    let mut problems = Vec::new();
    if !missing.is_empty() {
        problems.push(format!("missing targets:\n  {}", missing.join("\n  ")));
    }
    if !uncited.is_empty() {
        problems.push(format!(
            "files in docs/data/ that no page cites (cite them or `git rm` them):\n  {}",
            uncited.join("\n  ")
        ));
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn readme_is_at_most_250_lines() {
    let text = std::fs::read_to_string(root().join("README.md")).expect("read README.md");
    let n = text.lines().count();
    assert!(
        n <= README_MAX_LINES,
        "README.md has {n} lines, at most {README_MAX_LINES}: move detail into docs/"
    );
}

#[test]
fn the_scanners_find_what_they_should() {
    let t = "see [the API](docs/c-api.md#errors), [site](https://x.org/a.md), [here](#top),\n\
             `docs/data/sweep.csv` and data/pmma_default.csv. Not docs/ alone.";
    assert_eq!(link_targets(t), vec!["docs/c-api.md".to_string()]);
    let named: Vec<String> = named_paths(t).into_iter().collect();
    assert_eq!(
        named,
        vec![
            "data/pmma_default.csv".to_string(),
            "docs/c-api.md".to_string(),
            "docs/data/sweep.csv".to_string()
        ]
    );
    assert!(
        anchors("# Chaos at 0.16 mm\n```\n# not a heading\n```\n## The C API")
            .into_iter()
            .eq(["chaos-at-016-mm".to_string(), "the-c-api".to_string()])
    );
    let page = root().join("docs").join("validation.md");
    assert_eq!(
        resolve(&page, "data/sweep.csv"),
        root().join("docs/data/sweep.csv")
    );
    assert_eq!(resolve(&page, "../README.md"), root().join("README.md"));
}
