//! ARCHITECTURE.md's crate table is the workspace `cargo metadata`
//! describes: each crate at its path, using the workspace crates the table
//! names and no other, the external crates one row claims named by no
//! other crate's `[dependencies]`, and the modules each `lib.rs` declares.

use crate::common;
use std::collections::{BTreeMap, BTreeSet};

/// One row of the table: its cells, the backticked names of each.
struct Row {
    path: String,
    modules: BTreeSet<String>,
    uses: BTreeSet<String>,
    only: BTreeSet<String>,
}

/// The backticked names of a cell.
fn names(cell: &str) -> BTreeSet<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

fn table() -> BTreeMap<String, Row> {
    let text = std::fs::read_to_string(common::root().join("ARCHITECTURE.md")).unwrap();
    let (begin, end) = ("<!-- crates: begin -->\n", "<!-- crates: end -->");
    let a = text.find(begin).expect("the crate table's begin marker") + begin.len();
    let b = text.find(end).expect("the crate table's end marker");
    text[a..b]
        .lines()
        .skip(2)
        .map(|line| {
            let cells: Vec<&str> = line.trim_matches('|').split(" | ").collect();
            assert_eq!(cells.len(), 5, "a row of five cells: {line}");
            let crate_name = names(cells[0]).into_iter().next().unwrap();
            let path = names(cells[1]).into_iter().next().unwrap();
            let row = Row {
                path,
                modules: names(cells[2]),
                uses: names(cells[3]),
                only: names(cells[4]),
            };
            (crate_name, row)
        })
        .collect()
}

/// The workspace's packages: name -> (path from the root, normal
/// dependencies, of them the workspace's own).
fn workspace() -> BTreeMap<String, (String, BTreeSet<String>, BTreeSet<String>)> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(common::root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let root = std::fs::canonicalize(common::root()).unwrap();
    v["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = std::path::Path::new(p["manifest_path"].as_str().unwrap());
            let dir = manifest.parent().unwrap().strip_prefix(&root).unwrap();
            let path = if dir.as_os_str().is_empty() {
                ".".to_string()
            } else {
                dir.display().to_string()
            };
            let normal: Vec<&serde_json::Value> = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .collect();
            let name = |d: &&serde_json::Value| d["name"].as_str().unwrap().to_string();
            let deps = normal.iter().map(name).collect();
            let own = normal
                .iter()
                .filter(|d| d["path"].is_string())
                .map(name)
                .collect();
            (p["name"].as_str().unwrap().to_string(), (path, deps, own))
        })
        .collect()
}

/// The modules a crate's `lib.rs` declares (`pub mod x;`); the lower
/// crates' modules it re-exports are not its own.
fn declared_modules(lib: &str) -> BTreeSet<String> {
    lib.lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').to_string())
        .collect()
}

#[test]
fn the_crate_table_is_the_workspace_cargo_metadata_describes() {
    let table = table();
    let workspace = workspace();
    assert_eq!(
        table.keys().collect::<Vec<_>>(),
        workspace.keys().collect::<Vec<_>>(),
        "every workspace crate has its row, and no row names another"
    );
    for (name, row) in &table {
        let (path, deps, own) = &workspace[name];
        assert_eq!(&row.path, path, "{name}'s path");
        let said: BTreeSet<String> = row
            .uses
            .iter()
            .filter(|u| workspace.contains_key(*u))
            .cloned()
            .collect();
        assert_eq!(&said, own, "{name}: the workspace crates it uses");
        for external in &row.only {
            assert!(
                deps.contains(external),
                "{name} is said to use {external}, but does not"
            );
            for (other, (_, other_deps, _)) in &workspace {
                assert!(
                    other == name || !other_deps.contains(external),
                    "{other} depends on {external}, which the table gives to {name} alone"
                );
            }
        }
        if row.path != "python" {
            let lib =
                std::fs::read_to_string(common::root().join(&row.path).join("src/lib.rs")).unwrap();
            assert_eq!(declared_modules(&lib), row.modules, "{name}'s modules");
        }
    }
    // What the layers forbid: the domain and the physics know neither
    // Rerun nor Arrow, and only the physics knows Rapier.
    let (_, domain, _) = &workspace["needle-twin-domain"];
    let (_, physics, _) = &workspace["needle-twin-physics"];
    for forbidden in [
        "rerun",
        "parquet",
        "arrow-array",
        "rapier3d",
        "rapier3d-urdf",
        "needle-twin",
    ] {
        assert!(
            !domain.contains(forbidden),
            "the domain depends on {forbidden}"
        );
    }
    for forbidden in ["rerun", "parquet", "arrow-array", "needle-twin"] {
        assert!(
            !physics.contains(forbidden),
            "the physics depends on {forbidden}"
        );
    }
}
