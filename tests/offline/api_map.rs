//! The public API against its two maps, as `c_header` guards `wire.h`: the modules
//! `src/lib.rs` makes public (a `pub mod` not `#[doc(hidden)]`) are exactly those
//! lib.rs's "Using the library" names and those the README's module map does not
//! mark "not API".

use std::collections::BTreeSet;
use std::path::Path;

fn read(file: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The modules `lib_rs` declares `pub mod x;` without a `#[doc(hidden)]` among the
/// attributes right above (a `#[cfg(...)]` one stays public: `bridge`).
fn public_modules(lib_rs: &str) -> BTreeSet<String> {
    let mut hidden = false;
    let mut public = BTreeSet::new();
    for line in lib_rs.lines().map(str::trim) {
        if line.starts_with("#[") {
            hidden |= line == "#[doc(hidden)]";
            continue;
        }
        if line.starts_with("//") {
            continue;
        }
        if let Some(name) = line
            .strip_prefix("pub mod ")
            .and_then(|l| l.strip_suffix(';'))
        {
            if !hidden {
                public.insert(name.to_string());
            }
        }
        hidden = false;
    }
    public
}

/// The modules of `src/` (a file `x.rs` or a folder `x/`) that "Using the library"
/// names in backticks, between its heading and its first example.
fn named_in_using_the_library(lib_rs: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let section = lib_rs
        .split("//! ## Using the library")
        .nth(1)
        .expect("src/lib.rs has a \"Using the library\" section");
    let prose = section.split("```").next().unwrap_or("");
    prose
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|name| modules.contains(*name))
        .map(str::to_string)
        .collect()
}

/// The README map's top-level entries under `src/` (indentation 2): each name with
/// whether its description marks it "not API".
fn readme_top_level(readme: &str) -> Vec<(String, bool)> {
    let block = crate::module_map::architecture_block(readme);
    let mut in_src = false;
    let mut entries = Vec::new();
    for line in block.lines() {
        let indent = line.len() - line.trim_start().len();
        if indent == 0 {
            in_src = line.trim_end() == "src/";
        }
        if !in_src || indent != 2 {
            continue;
        }
        let (names, description) = line.trim_start().split_once("  ").unwrap_or((line, ""));
        let not_api = description.contains("not API");
        for name in names
            .split(' ')
            .filter(|n| n.ends_with(".rs") || n.ends_with('/'))
        {
            let module = name.trim_end_matches('/').trim_end_matches(".rs");
            entries.push((module.to_string(), not_api));
        }
    }
    entries
}

/// The modules of `src/`: `x.rs` files (not `lib.rs`) and folders `x/`.
fn src_modules() -> BTreeSet<String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    std::fs::read_dir(&src)
        .unwrap_or_else(|e| panic!("{}: {e}", src.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "lib.rs")
        .map(|n| n.trim_end_matches(".rs").to_string())
        .collect()
}

/// Every way the two maps differ from lib.rs's public modules, as sentences.
fn differences(lib_rs: &str, readme: &str) -> Vec<String> {
    let public = public_modules(lib_rs);
    let named = named_in_using_the_library(lib_rs, &src_modules());
    let mapped: BTreeSet<String> = readme_top_level(readme)
        .into_iter()
        .filter(|(_, not_api)| !not_api)
        .map(|(m, _)| m)
        .collect();
    let mut out = Vec::new();
    for (what, set) in [
        ("lib.rs's \"Using the library\"", &named),
        ("the README's map", &mapped),
    ] {
        for m in public.difference(set) {
            out.push(format!("{what} leaves out the public module {m}"));
        }
        for m in set.difference(&public) {
            out.push(format!(
                "{what} lists {m} as API, which src/lib.rs does not make public"
            ));
        }
    }
    out
}

#[test]
fn the_public_modules_are_the_ones_both_maps_list() {
    let lib_rs = read("src/lib.rs");
    assert!(
        public_modules(&lib_rs).len() > 10,
        "{:?}",
        public_modules(&lib_rs)
    );
    assert_eq!(
        differences(&lib_rs, &read("README.md")),
        Vec::<String>::new()
    );
}

#[test]
fn no_test_harness_or_support_module_is_public() {
    let public = public_modules(&read("src/lib.rs"));
    for support in [
        "testbed",
        "atomic_file",
        "host",
        "plot",
        "json_float",
        "toml_file",
        "report_page",
    ] {
        assert!(!public.contains(support), "{support} is in the public API");
    }
}

#[test]
fn a_module_hidden_or_made_public_shows_on_both_maps() {
    // The check must be able to fail: `wire` hidden, and `host` made public.
    let (lib_rs, readme) = (read("src/lib.rs"), read("README.md"));
    let hidden = lib_rs.replace("\npub mod wire;", "\n#[doc(hidden)]\npub mod wire;");
    let found = differences(&hidden, &readme);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        found.iter().all(|d| d.contains("lists wire as API")),
        "{found:?}"
    );
    let opened = lib_rs.replace("#[doc(hidden)]\npub mod host;", "pub mod host;");
    let found = differences(&opened, &readme);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        found
            .iter()
            .all(|d| d.contains("leaves out the public module host")),
        "{found:?}"
    );
}
