//! The README's module map ("Architecture") against `src/`, as `tests/c_header.rs`
//! guards `wire.h`: every module of `src/` and of every folder the map opens is on
//! the map, and everything on the map exists.

use std::collections::BTreeSet;

/// The README's module map: the ```text block of its "Architecture" section.
pub fn architecture_block(readme: &str) -> &str {
    let arch = readme
        .split("## Architecture")
        .nth(1)
        .expect("README has an Architecture section");
    arch.split("```text\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("the Architecture section has a ```text block")
}
use std::path::Path;

/// The folders of `src/` that only group modules: those `lib_rs` declares `mod x;`
/// (private), whose modules it names at the root.
pub fn groups(lib_rs: &str) -> BTreeSet<String> {
    lib_rs
        .lines()
        .filter_map(|l| l.trim().strip_prefix("mod ")?.strip_suffix(';'))
        .map(str::to_string)
        .collect()
}

/// One name on the map.
#[derive(Debug, Clone)]
pub struct MapEntry {
    /// Folder under `src/`, ending in `/` unless empty.
    pub folder: String,
    /// A file `x.rs` or a folder `x/`.
    pub name: String,
    /// The description of its line.
    pub description: String,
}

/// The map's entries. A line is indentation (two spaces a level: a line one level in
/// is inside the folder the last line above it named first), then names separated by
/// one space, then two or more spaces and the description.
pub fn map_entries(readme: &str) -> Vec<MapEntry> {
    let block = architecture_block(readme);
    let mut entries = Vec::new();
    let mut in_src = false;
    // The folders the current line is inside, one per level.
    let mut parents: Vec<String> = Vec::new();
    for line in block.lines() {
        let indent = line.len() - line.trim_start().len();
        if indent == 0 {
            in_src = line.trim_end() == "src/";
            parents.clear();
            continue;
        }
        if !in_src {
            continue;
        }
        let text = line.trim_start();
        let (names, description) = text.split_once("  ").unwrap_or((text, ""));
        let names: Vec<&str> = names
            .split(' ')
            .filter(|n| n.ends_with(".rs") || n.ends_with('/'))
            .collect();
        assert!(!names.is_empty(), "a map line names no module: {line:?}");
        assert!(
            indent % 2 == 0 && indent / 2 <= parents.len() + 1,
            "unexpected indentation {indent} in {line:?}"
        );
        let level = indent / 2 - 1;
        parents.truncate(level);
        let folder = parents.concat();
        entries.extend(names.iter().map(|n| MapEntry {
            folder: folder.clone(),
            name: n.to_string(),
            description: description.trim().to_string(),
        }));
        parents.push(names[0].to_string());
    }
    entries
}

/// The modules of `dir`: `x.rs` files (not `lib.rs`, `mod.rs`) and folders `x/`.
fn modules(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            match e.file_type().unwrap().is_dir() {
                true => Some(format!("{name}/")),
                false if name.ends_with(".rs") && name != "lib.rs" && name != "mod.rs" => {
                    Some(name)
                }
                false => None,
            }
        })
        .collect()
}

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap()
}

#[test]
fn every_entry_on_the_readmes_module_map_exists() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let entries = map_entries(&readme());
    assert!(entries.len() > 20, "{entries:?}");
    for MapEntry { folder, name, .. } in &entries {
        let path = src.join(folder).join(name.trim_end_matches('/'));
        assert!(
            path.exists(),
            "the README maps {folder}{name}, which is not in src/"
        );
    }
}

#[test]
fn every_module_of_src_and_of_every_folder_the_map_opens_is_on_the_map() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let entries = map_entries(&readme());
    // src/ itself and every folder the map lists entries inside.
    let opened: BTreeSet<String> = entries.iter().map(|e| e.folder.clone()).collect();
    assert!(
        opened.contains("runtime/pipeline/roles/"),
        "the map opens {opened:?}"
    );
    for folder in &opened {
        let mapped: BTreeSet<String> = entries
            .iter()
            .filter(|e| &e.folder == folder)
            .map(|e| e.name.clone())
            .collect();
        let missing: Vec<_> = modules(&src.join(folder))
            .difference(&mapped)
            .cloned()
            .collect();
        assert!(
            missing.is_empty(),
            "src/{folder} has modules the README's map leaves out: {missing:?}"
        );
    }
}

#[test]
fn the_map_reader_sees_a_module_left_out() {
    // The checks above must be able to fail: a map without `wire.rs`.
    let map = readme().replace("  wire.rs ", "  wyre.rs ");
    let names: BTreeSet<_> = map_entries(&map).into_iter().map(|e| e.name).collect();
    assert!(names.contains("wyre.rs") && !names.contains("wire.rs"));
}
