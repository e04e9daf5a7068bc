//! The layering the README's architecture table promises, checked on the
//! sources: which crate may depend on which, no import cycle between the
//! modules of a crate, no source file past 700 lines unless it says at its
//! top why it is one cohesive thing.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `silc-*` crates a manifest's `[dependencies]` name.
fn silc_dependencies(manifest: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(manifest).unwrap();
    let mut in_deps = false;
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
            continue;
        }
        if in_deps && line.starts_with("silc-") {
            out.insert(line.split(['.', ' ', '=']).next().unwrap().to_owned());
        }
    }
    out
}

fn workspace_graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut g = BTreeMap::new();
    for entry in std::fs::read_dir(root().join("backend")).unwrap() {
        let dir = entry.unwrap().path();
        let manifest = dir.join("Cargo.toml");
        if manifest.is_file() {
            let name = format!("silc-{}", dir.file_name().unwrap().to_str().unwrap());
            g.insert(name, silc_dependencies(&manifest));
        }
    }
    g
}

fn closure(g: &BTreeMap<String, BTreeSet<String>>, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![from.to_owned()];
    while let Some(c) = todo.pop() {
        for d in g.get(&c).into_iter().flatten() {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn nothing_below_the_server_depends_on_the_simulator() {
    let g = workspace_graph();
    for krate in [
        "silc-robot",
        "silc-storage",
        "silc-export",
        "silc-learner",
        "silc-franka",
    ] {
        let deps = closure(&g, krate);
        assert!(
            !deps.contains("silc-sim"),
            "{krate} depends on silc-sim: {deps:?}"
        );
    }
    // The core depends on no other crate of the workspace.
    assert!(closure(&g, "silc-learner").is_empty());
    // The robots know the core only; the simulator is an adapter above them.
    assert_eq!(
        closure(&g, "silc-robot"),
        BTreeSet::from(["silc-learner".to_owned()])
    );
    assert!(g["silc-sim"].contains("silc-robot"));
    // A vendor's adapter is an adapter like the simulator: above the robots,
    // below the server, beside everything else.
    assert_eq!(
        closure(&g, "silc-franka"),
        BTreeSet::from(["silc-learner".to_owned(), "silc-robot".to_owned()])
    );
    assert!(g["silc-server"].contains("silc-franka"));
}

#[test]
fn the_core_is_pure() {
    let text = std::fs::read_to_string(root().join("backend/learner/Cargo.toml")).unwrap();
    let deps = text
        .split("[dependencies]")
        .nth(1)
        .unwrap()
        .split("\n[")
        .next()
        .unwrap();
    for banned in ["tokio", "sqlx", "wgpu", "axum", "async", "futures"] {
        assert!(!deps.contains(banned), "silc-learner depends on {banned}");
    }
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// A crate's `src/`: its modules (by path, `a::b`) and whom they use.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    sources(src, &mut files);
    let name = |p: &Path| {
        let rel = p.strip_prefix(src).unwrap().with_extension("");
        let s = rel.to_str().unwrap().replace('/', "::");
        s.strip_suffix("::mod").map(str::to_owned).unwrap_or(s)
    };
    let modules: BTreeSet<String> = files.iter().map(|f| name(f)).collect();
    let mut g = BTreeMap::new();
    for f in &files {
        let m = name(f);
        if m == "lib" || m == "main" {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        // Tests may reach anywhere; comments are not dependencies.
        let code = text.split("#[cfg(test)]").next().unwrap();
        let mut uses = BTreeSet::new();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                let rest = &line[i + "crate::".len()..];
                let top: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                let top_module = m.split("::").next().unwrap();
                if modules.contains(&top) && top != top_module {
                    uses.insert(top);
                }
            }
        }
        g.insert(m.split("::").next().unwrap().to_owned(), uses);
    }
    g
}

fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        n: &str,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = stack.iter().position(|s| s == n) {
            let mut c = stack[i..].to_vec();
            c.push(n.to_owned());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        stack.push(n.to_owned());
        for d in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(g, d, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(n.to_owned());
        None
    }
    let mut done = BTreeSet::new();
    g.keys()
        .find_map(|n| visit(g, n, &mut Vec::new(), &mut done))
}

fn crate_sources() -> Vec<PathBuf> {
    let mut dirs = vec![root().join("src")];
    for entry in std::fs::read_dir(root().join("backend")).unwrap() {
        let src = entry.unwrap().path().join("src");
        if src.is_dir() {
            dirs.push(src);
        }
    }
    dirs
}

#[test]
fn no_import_cycle_between_the_modules_of_a_crate() {
    for src in crate_sources() {
        let g = module_graph(&src);
        assert!(
            g.len() > 1 || src.ends_with("src"),
            "{}: no modules",
            src.display()
        );
        if let Some(c) = cycle(&g) {
            panic!(
                "{}: modules import each other: {}",
                src.display(),
                c.join(" → ")
            );
        }
    }
}

#[test]
fn no_source_file_is_a_grab_bag() {
    let mut long = Vec::new();
    for src in crate_sources() {
        let mut files = Vec::new();
        sources(&src, &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let cohesive = text
                .lines()
                .take(12)
                .any(|l| l.starts_with("//!") && l.contains("one cohesive thing"));
            if text.lines().count() > 700 && !cohesive {
                long.push(format!("{} ({} lines)", f.display(), text.lines().count()));
            }
        }
    }
    assert!(long.is_empty(), "over 700 lines: {long:?}");
}
