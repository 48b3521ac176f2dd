//! The import layers of `src/`: which top-level modules use which (by their
//! `crate::x` paths outside comments and test modules), and that no two of them use
//! each other, directly or round a longer loop, but the pairs [`KNOWN_CYCLES`] lists.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The import cycles `src/` still has, each as its sorted modules: the ones issue 20
/// did not ask to break.
const KNOWN_CYCLES: &[&[&str]] = &[&["estimate", "segment"]];

/// Top-level module → the top-level modules its code names.
type Graph = BTreeMap<String, BTreeSet<String>>;

/// The code of a source file without its comment lines and its `#[cfg(test)] mod
/// tests` block (the last item of a file, by this crate's style).
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The `x` of every `crate::x` in `code`.
fn crate_paths(code: &str) -> BTreeSet<String> {
    code.match_indices("crate::")
        .map(|(i, m)| {
            let rest = &code[i + m.len()..];
            let end = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            rest[..end].to_string()
        })
        .collect()
}

fn rs_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The graph of `src/`'s top-level modules.
fn graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    // A group folder (`mod calibration;` in lib.rs) only holds modules: a file's
    // module is then the group's entry it is in.
    let groups = crate::module_map::groups(&std::fs::read_to_string(src.join("lib.rs")).unwrap());
    let top = |p: &Path| {
        let mut parts = p.strip_prefix(src).unwrap().components();
        let mut name = parts
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .into_owned();
        if groups.contains(&name) {
            name = parts
                .next()
                .unwrap()
                .as_os_str()
                .to_string_lossy()
                .into_owned();
        }
        name.trim_end_matches(".rs").to_string()
    };
    let tops: BTreeSet<String> = files.iter().map(|p| top(p)).collect();
    let mut g = Graph::new();
    for p in &files {
        let from = top(p);
        let used = crate_paths(&code(&std::fs::read_to_string(p).unwrap()));
        let to: Vec<String> = used
            .into_iter()
            .filter(|t| tops.contains(t) && *t != from)
            .collect();
        g.entry(from).or_default().extend(to);
    }
    g.remove("lib");
    g
}

/// The modules `from` reaches along the graph's edges.
fn reach(g: &Graph, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![from.to_string()];
    while let Some(m) = todo.pop() {
        for n in g.get(&m).into_iter().flatten() {
            if seen.insert(n.clone()) {
                todo.push(n.clone());
            }
        }
    }
    seen
}

/// The groups of modules that reach each other (each sorted, more than one module).
fn cycles(g: &Graph) -> BTreeSet<Vec<String>> {
    let reached: BTreeMap<&String, BTreeSet<String>> = g.keys().map(|m| (m, reach(g, m))).collect();
    g.keys()
        .map(|m| {
            let mut group: Vec<String> = reached[m]
                .iter()
                .filter(|n| *n == m || reached.get(n).is_some_and(|r| r.contains(m)))
                .cloned()
                .collect();
            group.sort();
            group
        })
        .filter(|group| group.len() > 1)
        .collect()
}

fn src() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn the_top_level_modules_have_no_import_cycle_but_the_known_ones() {
    let found = cycles(&graph(&src()));
    let known: BTreeSet<Vec<String>> = KNOWN_CYCLES
        .iter()
        .map(|c| c.iter().map(|m| m.to_string()).collect())
        .collect();
    assert_eq!(found, known, "import cycles among src/'s top-level modules");
}

#[test]
fn the_kernels_and_the_csv_toolkit_use_no_higher_layer() {
    let g = graph(&src());
    let uses = |m: &str| g.get(m).cloned().unwrap_or_default();
    assert!(!uses("kernel").contains("simulate"), "{:?}", uses("kernel"));
    assert!(uses("csv_fields").is_empty(), "{:?}", uses("csv_fields"));
    assert!(!uses("record").contains("raw_log"), "{:?}", uses("record"));
    assert!(!uses("io").contains("pipeline"), "{:?}", uses("io"));
}

#[test]
fn the_cycle_finder_sees_a_loop_of_three() {
    // The checks above must be able to fail: a → b → c → a, and d alone.
    let mut g = Graph::new();
    for (from, to) in [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")] {
        g.entry(from.into()).or_default().insert(to.into());
    }
    let abc: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
    assert_eq!(cycles(&g), BTreeSet::from([abc]));
    assert_eq!(
        crate_paths("use crate::x::y; crate::zz_1()"),
        BTreeSet::from(["x".to_string(), "zz_1".to_string()])
    );
}
