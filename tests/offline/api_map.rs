//! The public API against its two maps, as `c_header` guards `wire.h`: the modules
//! `src/lib.rs` makes public (a `pub mod`, or a group folder's module named by `pub use`,
//! not `#[doc(hidden)]`) are exactly those
//! lib.rs's "Using the library" names and those the README's module map does not
//! mark "not API".

use std::collections::BTreeSet;
use std::path::Path;

fn read(file: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The modules `lib_rs` makes public: `pub mod x;`, or a group's `pub use g::x;` /
/// `pub use g::{x, y};`, without a `#[doc(hidden)]` among the attributes right above
/// (a `#[cfg(...)]` one stays public: `bridge`).
fn public_modules(lib_rs: &str) -> BTreeSet<String> {
    let groups = crate::module_map::groups(lib_rs);
    let mut hidden = false;
    let mut public = BTreeSet::new();
    let mut statement = String::new();
    for line in lib_rs.lines().map(str::trim) {
        if line.starts_with("//") || line.is_empty() {
            continue;
        }
        if statement.is_empty() && line.starts_with("#[") {
            hidden |= line == "#[doc(hidden)]";
            continue;
        }
        statement.push_str(line);
        statement.push(' ');
        let Some(item) = statement.trim().strip_suffix(';').map(str::to_string) else {
            continue;
        };
        statement.clear();
        let named: Vec<String> = if let Some(m) = item.strip_prefix("pub mod ") {
            vec![m.to_string()]
        } else if let Some((group, rest)) = item
            .strip_prefix("pub use ")
            .and_then(|u| u.split_once("::"))
        {
            match groups.contains(group) {
                true => rest
                    .trim_matches(|c| c == '{' || c == '}')
                    .split(',')
                    .map(|n| n.trim().to_string())
                    .filter(|n| !n.is_empty())
                    .collect(),
                false => Vec::new(),
            }
        } else {
            Vec::new()
        };
        if !hidden {
            public.extend(named);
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

/// The README map's entries for the crate's top-level modules (under `src/` or in
/// one of its `groups`): each name with whether its description marks it "not API".
fn readme_top_level(readme: &str, groups: &BTreeSet<String>) -> Vec<(String, bool)> {
    let top = |folder: &str| folder.is_empty() || groups.contains(folder.trim_end_matches('/'));
    crate::module_map::map_entries(readme)
        .into_iter()
        .filter_map(|e| {
            let module = e.name.trim_end_matches('/').trim_end_matches(".rs");
            let group = e.folder.is_empty() && groups.contains(module);
            (top(&e.folder) && !group)
                .then(|| (module.to_string(), e.description.contains("not API")))
        })
        .collect()
}

/// The crate's top-level modules in `src/`: `x.rs` files (not `lib.rs`) and folders
/// `x/`, those of the `groups` folders in place of the folders.
fn src_modules(groups: &BTreeSet<String>) -> BTreeSet<String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let names = |dir: &Path| -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != "lib.rs" && n != "mod.rs")
            .map(|n| n.trim_end_matches(".rs").to_string())
            .collect()
    };
    let mut modules = BTreeSet::new();
    for n in names(&src) {
        match groups.contains(&n) {
            true => modules.extend(names(&src.join(&n))),
            false => {
                modules.insert(n);
            }
        }
    }
    modules
}

/// Every way the two maps differ from lib.rs's public modules, as sentences.
fn differences(lib_rs: &str, readme: &str) -> Vec<String> {
    let public = public_modules(lib_rs);
    let groups = crate::module_map::groups(lib_rs);
    let named = named_in_using_the_library(lib_rs, &src_modules(&groups));
    let mapped: BTreeSet<String> = readme_top_level(readme, &groups)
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
    let hidden = lib_rs.replace(
        "pub use runtime::{client, io, kernel, pipeline, wire};",
        "pub use runtime::{client, io, kernel, pipeline};\n#[doc(hidden)]\npub use runtime::wire;",
    );
    assert_ne!(
        hidden, lib_rs,
        "lib.rs no longer names wire as this test expects"
    );
    let found = differences(&hidden, &readme);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        found.iter().all(|d| d.contains("lists wire as API")),
        "{found:?}"
    );
    let opened = lib_rs.replace(
        "pub use support::{atomic_file, host, plot, testbed};",
        "pub use support::{atomic_file, plot, testbed};\npub use support::host;",
    );
    assert_ne!(
        opened, lib_rs,
        "lib.rs no longer names host as this test expects"
    );
    let found = differences(&opened, &readme);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        found
            .iter()
            .all(|d| d.contains("leaves out the public module host")),
        "{found:?}"
    );
}
