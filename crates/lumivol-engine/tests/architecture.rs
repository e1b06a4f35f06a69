//! The workspace's shape, checked from its sources: no crate's modules import each other in a
//! circle, the front ends reach the backends only through the engine, and each crate keeps out
//! of what its README row says it must not depend on.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn crates_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without its comments and its `#[cfg(test)]` tail.
fn code(p: &Path) -> String {
    let s = std::fs::read_to_string(p).unwrap();
    let s = s.split("#[cfg(test)]").next().unwrap_or_default();
    s.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

/// The top-level module a file of `src` belongs to (`crate` for lib.rs and main.rs).
fn top_module(src: &Path, p: &Path) -> String {
    let rel = p.strip_prefix(src).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
    let first = first.trim_end_matches(".rs").to_string();
    if first == "lib" || first == "main" {
        "crate".into()
    } else {
        first
    }
}

/// The top-level modules a piece of code names through `crate::a…` or `crate::{a, b…}`.
fn named_modules(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + 7..];
        let names: Vec<&str> = if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            group[..end].split(',').collect()
        } else {
            vec![rest]
        };
        for n in names {
            let n: String = n.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !n.is_empty() {
                out.insert(n);
            }
        }
    }
    out
}

/// A circle in `graph`, if there is one.
fn circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        u: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == u) {
            let mut c = path[i..].to_vec();
            c.push(u.to_string());
            return Some(c);
        }
        if !done.insert(u.to_string()) {
            return None;
        }
        path.push(u.to_string());
        for v in g.get(u).into_iter().flatten() {
            if let Some(c) = visit(g, v, path, done) {
                return Some(c);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    graph.keys().find_map(|u| visit(graph, u, &mut Vec::new(), &mut done))
}

#[test]
fn no_crate_imports_its_own_modules_in_a_circle() {
    let mut checked = 0;
    for e in std::fs::read_dir(crates_dir()).unwrap().flatten() {
        let src = e.path().join("src");
        if !src.is_dir() {
            continue;
        }
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        let modules: BTreeSet<String> = files.iter().map(|f| top_module(&src, f)).collect();
        let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for f in &files {
            let m = top_module(&src, f);
            for n in named_modules(&code(f)) {
                if n != m && m != "crate" && modules.contains(&n) {
                    graph.entry(m.clone()).or_default().insert(n);
                }
            }
        }
        assert_eq!(circle(&graph), None, "{}: modules import each other in a circle", e.path().display());
        checked += 1;
    }
    assert!(checked >= 7, "found only {checked} crates");
    // The check itself: a circle is found.
    let g: BTreeMap<String, BTreeSet<String>> = [("a", "b"), ("b", "c"), ("c", "a")]
        .into_iter()
        .map(|(x, y)| (x.to_string(), BTreeSet::from([y.to_string()])))
        .collect();
    assert_eq!(circle(&g).map(|c| c.len()), Some(4));
}

/// The front ends talk to the engine only: no `lumivol_cpu`/`lumivol_gpu` in their code, and
/// neither backend among their dependencies.
#[test]
fn front_ends_reach_the_backends_through_the_engine_only() {
    for front in ["lumivol-cli", "lumivol-viewer"] {
        let dir = crates_dir().join(front);
        let mut files = Vec::new();
        rust_files(&dir.join("src"), &mut files);
        for f in files {
            let c = code(&f);
            for backend in ["lumivol_cpu", "lumivol_gpu"] {
                assert!(!c.contains(backend), "{} names {backend}: go through lumivol_engine", f.display());
            }
        }
        let manifest = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
        let deps = manifest.split("[dev-dependencies]").next().unwrap_or_default();
        for backend in ["lumivol-cpu", "lumivol-gpu"] {
            assert!(!deps.contains(backend), "{front} depends on {backend}");
        }
    }
}

/// What each crate must not depend on (the README's architecture table), from its manifest's
/// `[dependencies]`.
#[test]
fn crates_keep_out_of_what_they_must_not_depend_on() {
    let rules: [(&str, &[&str]); 5] = [
        ("lumivol-core", &["wgpu", "rayon", "lumivol-io", "lumivol-cpu", "lumivol-gpu", "clap", "indicatif"]),
        ("lumivol-io", &["wgpu", "lumivol-cpu", "lumivol-gpu", "lumivol-engine"]),
        ("lumivol-cpu", &["wgpu", "lumivol-io", "lumivol-gpu", "clap", "indicatif"]),
        ("lumivol-gpu", &["lumivol-cpu", "lumivol-io", "lumivol-engine", "clap", "indicatif", "eframe"]),
        ("lumivol-engine", &["clap", "indicatif", "eframe", "egui", "pyo3", "lumivol-viewer", "lumivol-cli"]),
    ];
    for (krate, banned) in rules {
        let manifest = std::fs::read_to_string(crates_dir().join(krate).join("Cargo.toml")).unwrap();
        let deps = manifest.split("[dependencies]").nth(1).unwrap_or_default();
        let deps = deps.split("\n[").next().unwrap_or_default();
        for line in deps.lines() {
            let name = line.split(['=', '.', ' ']).next().unwrap_or_default().trim();
            assert!(!banned.contains(&name), "{krate} depends on {name}");
        }
    }
}
