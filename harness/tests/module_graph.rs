//! The library's module graph, built from the `crate::...` paths in `src/`: no module reaches
//! itself through others, and `cosim` (the general master) never reaches `pid2018`.
//!
//! A module is a file (`a/mod.rs` is `a`, `a/b.rs` is `a::b`); an edge goes from a file to the
//! longest known module a path of it names (`use crate::a::b::{self, X}`, inline `crate::a::f()`
//! and a parent's `pub use child::X` alike). `super::` is only allowed in inline test modules,
//! so every other reference is seen here.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `src/a/b.rs` -> `a::b`, `src/a/mod.rs` -> `a`, `src/lib.rs` -> `` (the crate root).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().to_string())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts.join("::")
}

/// Source without comments: a reference in a doc link is no dependency.
fn code_lines(text: &str) -> Vec<&str> {
    text.lines()
        .map(|l| {
            let t = l.trim_start();
            if t.starts_with("//") { "" } else { l }
        })
        .collect()
}

/// Every full path `crate::...` in `code` expands to, with `{a, b::{c}}` groups expanded.
fn crate_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        // `$crate::` or a longer identifier ending in `crate` is not the crate root
        let before = rest[..i].chars().next_back();
        let s = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            rest = s;
            continue;
        }
        let used = expand("", s, &mut out);
        rest = &s[used..];
    }
    out
}

/// Read one path (or group) at the start of `s` under `prefix`; returns the bytes used.
fn expand(prefix: &str, s: &str, out: &mut Vec<String>) -> usize {
    let mut path = prefix.to_string();
    let b = s.as_bytes();
    let mut i = 0;
    loop {
        let start = i;
        while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
            i += 1;
        }
        if i > start {
            if !path.is_empty() {
                path.push_str("::");
            }
            path.push_str(&s[start..i]);
        }
        let group = if s[i..].starts_with("::{") {
            Some(3)
        } else if i == start && s[i..].starts_with('{') {
            Some(1)
        } else {
            None
        };
        if let Some(skip) = group {
            i += skip;
            loop {
                while i < b.len() && (b[i] == b' ' || b[i] == b'\n' || b[i] == b',') {
                    i += 1;
                }
                if i >= b.len() || b[i] == b'}' {
                    return i + 1;
                }
                i += expand(&path, &s[i..], out);
            }
        }
        if s[i..].starts_with("::") {
            i += 2;
            continue;
        }
        out.push(path);
        return i;
    }
}

struct Graph {
    edges: BTreeMap<String, BTreeSet<String>>,
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.retain(|f| !f.ends_with("main.rs"));
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut edges = BTreeMap::new();
    for f in &files {
        let me = module_of(&src, f);
        let text = std::fs::read_to_string(f).unwrap();
        let lines = code_lines(&text);
        let tests_from = lines
            .iter()
            .position(|l| l.contains("mod tests {"))
            .unwrap_or(lines.len());
        for (n, l) in lines.iter().enumerate() {
            assert!(
                n > tests_from || !l.contains("super::"),
                "{}:{}: spell the path from `crate::` so this test sees it",
                f.display(),
                n + 1
            );
        }
        // a group may span lines: join them
        let code = lines.join("\n");
        let mut paths = crate_paths(&code);
        // `use child::...` in a parent module names the child without `crate::`
        for l in &lines {
            let l = l.trim_start();
            let Some(rest) = l
                .strip_prefix("pub use ")
                .or_else(|| l.strip_prefix("use "))
            else {
                continue;
            };
            let first: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            let child = if me.is_empty() {
                first
            } else {
                format!("{me}::{first}")
            };
            if modules.contains(&child) {
                expand(
                    "",
                    &format!("{me}::{rest}").replace("::::", "::"),
                    &mut paths,
                );
            }
        }
        let mut to: BTreeSet<String> = BTreeSet::new();
        for p in paths {
            let mut segs: Vec<&str> = p.split("::").collect();
            let target = loop {
                let m = segs.join("::");
                if modules.contains(&m) {
                    break m;
                }
                if segs.pop().is_none() {
                    break String::new();
                }
            };
            if target != me {
                to.insert(target);
            }
        }
        edges.insert(me, to);
    }
    Graph { edges }
}

/// A cycle through `node`, if any (depth first; `path` is the stack).
fn find_cycle(
    g: &Graph,
    node: &str,
    path: &mut Vec<String>,
    done: &mut BTreeSet<String>,
) -> Option<Vec<String>> {
    if let Some(i) = path.iter().position(|p| p == node) {
        let mut c = path[i..].to_vec();
        c.push(node.to_string());
        return Some(c);
    }
    if done.contains(node) {
        return None;
    }
    path.push(node.to_string());
    for next in g.edges.get(node).into_iter().flatten() {
        if let Some(c) = find_cycle(g, next, path, done) {
            return Some(c);
        }
    }
    path.pop();
    done.insert(node.to_string());
    None
}

#[test]
fn the_parser_reads_groups_and_inline_paths() {
    let code = "use crate::a::{self, b::{C, d}, e};\nlet x = crate::f::g(1); $crate::no::x";
    assert_eq!(
        crate_paths(code),
        ["a::self", "a::b::C", "a::b::d", "a::e", "f::g"]
    );
}

#[test]
fn no_module_reaches_itself_through_others() {
    let g = graph();
    assert!(g.edges.len() > 10, "{:?}", g.edges.keys());
    let mut done = BTreeSet::new();
    for m in g.edges.keys() {
        if let Some(c) = find_cycle(&g, m, &mut Vec::new(), &mut done) {
            panic!("import circle: {}", c.join(" -> "));
        }
    }
}

#[test]
fn cosim_depends_on_nothing_of_the_benchmark() {
    let g = graph();
    let cosim: Vec<_> = g.edges.keys().filter(|m| m.starts_with("cosim")).collect();
    assert!(cosim.len() > 3, "{cosim:?}");
    for m in cosim {
        for to in &g.edges[m] {
            assert!(
                to.starts_with("cosim"),
                "`{m}` uses `crate::{to}`: cosim may use only itself and fmi2"
            );
        }
    }
}
