//! The layering docs/src/architecture.md promises, checked on the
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

/// The most lines a function may span, outside tests and generated code.
const MAX_FUNCTION_LINES: usize = 120;

/// `src` with comments, string and character literals blanked (their line
/// breaks kept): what is left is code, where braces are braces.
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let keep_lines = |out: &mut String, text: &str| {
        out.push(' ');
        out.extend(text.chars().filter(|&c| c == '\n'));
    };
    let mut i = 0;
    while i < b.len() {
        let rest = &src[i..];
        if rest.starts_with("//") {
            i += rest.find('\n').unwrap_or(rest.len());
        } else if rest.starts_with("/*") {
            let mut depth = 0;
            let mut j = 0;
            while j < rest.len() {
                if rest[j..].starts_with("/*") {
                    depth += 1;
                    j += 2;
                } else if rest[j..].starts_with("*/") {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += rest[j..].chars().next().unwrap().len_utf8();
                }
            }
            keep_lines(&mut out, &rest[..j]);
            i += j;
        } else if let Some(len) = raw_string_len(rest, i == 0 || !is_ident(b[i - 1])) {
            keep_lines(&mut out, &rest[..len]);
            i += len;
        } else if b[i] == b'"' {
            let mut j = 1;
            while j < rest.len() && rest.as_bytes()[j] != b'"' {
                j += if rest.as_bytes()[j] == b'\\' { 2 } else { 1 };
            }
            keep_lines(&mut out, &rest[..(j + 1).min(rest.len())]);
            i += j + 1;
        } else if b[i] == b'\'' && char_literal_len(rest).is_some() {
            out.push_str("' '");
            i += char_literal_len(rest).unwrap();
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The length of a raw (byte) string literal at the start of `s`.
fn raw_string_len(s: &str, at_token_start: bool) -> Option<usize> {
    let body = s.strip_prefix("br").or_else(|| s.strip_prefix('r'))?;
    if !at_token_start {
        return None;
    }
    let hashes = body.len() - body.trim_start_matches('#').len();
    let body = body[hashes..].strip_prefix('"')?;
    let close = format!("\"{}", "#".repeat(hashes));
    let end = body.find(&close)?;
    Some(s.len() - body.len() + end + close.len())
}

/// The length of a character literal at the start of `s` (not a lifetime).
fn char_literal_len(s: &str) -> Option<usize> {
    let mut chars = s.char_indices().skip(1);
    let (_, c) = chars.next()?;
    if c == '\\' {
        let close = s[2..].find('\'')?;
        return Some(close + 3);
    }
    let (at, next) = chars.next()?;
    (next == '\'').then_some(at + 1)
}

/// Every function with a body in `code` (as [`code_only`] leaves it): its
/// name and the lines from `fn` to its closing brace.
fn function_lengths(code: &str) -> Vec<(String, usize)> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(found) = code[at..].find("fn ") {
        let start = at + found;
        at = start + 3;
        if start > 0 && is_ident(b[start - 1]) {
            continue;
        }
        let name: String = code[at..]
            .trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if name.is_empty() {
            continue;
        }
        // The signature ends at its body's brace, or at `;` (no body).
        let mut parens = 0i32;
        let mut j = at;
        while j < b.len() {
            match b[j] {
                b'(' | b'[' => parens += 1,
                b')' | b']' => parens -= 1,
                b'{' | b';' if parens == 0 => break,
                _ => {}
            }
            j += 1;
        }
        if j >= b.len() || b[j] == b';' {
            continue;
        }
        let mut depth = 0;
        let mut k = j;
        while k < b.len() {
            match b[k] {
                b'{' => depth += 1,
                b'}' => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                _ => {}
            }
            k += 1;
        }
        let lines = code[start..k.min(b.len())].matches('\n').count() + 1;
        out.push((name, lines));
    }
    out
}

#[test]
fn the_function_counter_sees_through_strings_comments_and_lifetimes() {
    let body: String = (0..130).map(|i| format!("    let x{i} = 1;\n")).collect();
    let src = format!(
        "fn short<'a>(s: &'a str) -> char {{\n    let _ = \"}}\"; // }}\n    '}}'\n}}\n\
         /* fn hidden() {{ }} */\n\
         fn long(x: [u8; 2]) {{\n    let r = r#\"{{\"#;\n{body}}}\n\
         fn declared();\n"
    );
    let found = function_lengths(&code_only(&src));
    assert_eq!(
        found,
        vec![("short".to_owned(), 4), ("long".to_owned(), 133)],
        "{src}"
    );
}

#[test]
fn no_function_is_over_120_lines() {
    let mut long = Vec::new();
    let mut counted = 0;
    for src in crate_sources() {
        let mut files = Vec::new();
        sources(&src, &mut files);
        for f in files {
            let file = f.file_name().unwrap().to_str().unwrap();
            // Test modules are tests.
            if file == "tests.rs" || file.ends_with("_tests.rs") {
                continue;
            }
            let text = std::fs::read_to_string(&f).unwrap();
            let code = code_only(text.split("#[cfg(test)]").next().unwrap());
            for (name, lines) in function_lengths(&code) {
                counted += 1;
                if lines > MAX_FUNCTION_LINES {
                    long.push(format!("{}: {name} ({lines} lines)", f.display()));
                }
            }
        }
    }
    assert!(
        counted > 500,
        "only {counted} functions found: the counter is broken"
    );
    assert!(
        long.is_empty(),
        "over {MAX_FUNCTION_LINES} lines (split it where its steps are): {long:?}"
    );
}

/// The files that may name robot kinds to tell them apart: the registry
/// and each kind's own module.
const KIND_MODULES: [&str; 5] = [
    "backend/robot/src/kind.rs",
    "backend/robot/src/bridge_kind.rs",
    "backend/sim/src/kinds.rs",
    "backend/franka/src/kind.rs",
    "backend/server/src/kinds.rs",
];

/// Where `line` (code, in a Rust or TypeScript source) tells kind `name`
/// apart by its name: a match arm, a comparison, a `matches!`.
fn tells_kind_apart(line: &str, name: &str, typescript: bool) -> bool {
    let quoted = format!("\"{name}\"");
    if !line.contains(&quoted) {
        return false;
    }
    if typescript {
        return line.contains("kind")
            && [
                format!("=== {quoted}"),
                format!("!== {quoted}"),
                format!("case {quoted}"),
            ]
            .iter()
            .any(|p| line.contains(p.as_str()));
    }
    line.contains("matches!(")
        || [
            format!("{quoted} =>"),
            format!("{quoted} |"),
            format!("| {quoted}"),
            format!("== {quoted}"),
            format!("!= {quoted}"),
            format!("{quoted} =="),
            format!("{quoted} !="),
        ]
        .iter()
        .any(|p| line.contains(p.as_str()))
}

#[test]
fn robot_kinds_are_told_apart_only_in_the_registry() {
    let names = silc_server::kinds::registry(Default::default()).names();
    assert!(names.len() >= 4, "{names:?}");
    let mut files = Vec::new();
    for src in crate_sources() {
        sources(&src, &mut files);
    }
    let ui = root().join("frontend/src");
    for entry in std::fs::read_dir(&ui).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_owned();
        if name.ends_with(".ts") && !name.ends_with(".test.ts") && name != "api-types.ts" {
            files.push(path);
        }
    }
    let mut found = Vec::new();
    for f in files {
        let rel = f.strip_prefix(root()).unwrap().to_str().unwrap().to_owned();
        let file = f.file_name().unwrap().to_str().unwrap();
        if KIND_MODULES.contains(&rel.as_str()) || file == "tests.rs" || file.ends_with("_tests.rs")
        {
            continue;
        }
        let typescript = rel.ends_with(".ts");
        let text = std::fs::read_to_string(&f).unwrap();
        let code = if typescript {
            text.as_str()
        } else {
            text.split("#[cfg(test)]").next().unwrap()
        };
        for (n, line) in code.lines().enumerate() {
            let line = line.trim_start();
            if line.starts_with("//") || line.starts_with('*') || line.starts_with("/*") {
                continue;
            }
            for name in &names {
                if tells_kind_apart(line, name, typescript) {
                    found.push(format!("{rel}:{}: {line}", n + 1));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "a robot kind told apart by its name outside the registry (ask its kind instead): {found:#?}"
    );
}

#[test]
fn the_kind_name_check_sees_a_match_arm_and_a_comparison() {
    assert!(tells_kind_apart(
        r#"    "sim" => RobotSpec::Sim,"#,
        "sim",
        false
    ));
    assert!(tells_kind_apart(
        r#"matches!(kind, "sim" | "arm")"#,
        "arm",
        false
    ));
    assert!(tells_kind_apart(
        r#"if row.kind != "franka" {"#,
        "franka",
        false
    ));
    assert!(tells_kind_apart(
        r#"return kind === "sim" || kind === "arm";"#,
        "sim",
        true
    ));
    assert!(!tells_kind_apart(
        r#"SimRobot::new(&prepared, "sim")?"#,
        "sim",
        false
    ));
    assert!(!tells_kind_apart(
        r#"el.disabled = name !== "arm";"#,
        "arm",
        true
    ));
}

#[test]
fn the_server_tests_are_split_by_resource_each_under_700_lines() {
    let mut files = Vec::new();
    sources(&root().join("tests"), &mut files);
    let server: Vec<_> = files
        .iter()
        .filter(|f| f.starts_with(root().join("tests/server")))
        .collect();
    assert!(server.len() >= 6, "tests/server/ by resource: {server:?}");
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).unwrap().lines().count();
            (n > 700).then(|| format!("{} ({n} lines)", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "test files over 700 lines: {long:?}");
}
