//! The binary stands on its own: copied into a folder with nothing else,
//! it runs the built-in scenario and says so, with the numbers the
//! repository's files give; `init` writes files that give them again.

use crate::common::{self, run_ok};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The release binary copied into `dir/bin` (as `cargo install` or an
/// image would place it), nothing beside it. The build tree stays where it
/// is, so what shows the binary does not read it is the `<built-in>/...`
/// path each answer names, not the numbers alone.
fn copied_binary(dir: &Path) -> PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir(&bin).unwrap();
    let to = bin.join("needle-twin");
    std::fs::copy(env!("CARGO_BIN_EXE_needle-twin"), &to).unwrap();
    to
}

fn run_in(bin: &Path, cwd: &Path, args: &[&str]) -> Output {
    let out = Command::new(bin)
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?} in {}: {}",
        cwd.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The summary's numbers: everything but where the files went, how long it
/// took and which scenario file was read.
fn numbers(summary: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(summary).unwrap();
    let o = v.as_object_mut().unwrap();
    for k in ["wall_s", "scenario", "results_csv", "recording", "manifest"] {
        o.remove(k);
    }
    v
}

#[test]
fn the_binary_alone_runs_the_built_in_scenario_and_init_writes_files_that_give_the_same_run() {
    let dir = tempfile::tempdir().unwrap();
    let bin = copied_binary(dir.path());
    let empty = dir.path().join("anywhere");
    std::fs::create_dir(&empty).unwrap();
    let args = ["run", "--targets", "3", "--no-record", "--json"];

    let alone = run_in(&bin, &empty, &args);
    let v: serde_json::Value = serde_json::from_slice(&alone.stdout).unwrap();
    assert_eq!(v["scenario"], "<built-in>/assets/scenario.toml", "{v}");
    let note = String::from_utf8_lossy(&alone.stderr);
    assert!(
        note.contains("no assets/scenario.toml in this folder: the built-in scenario"),
        "{note}"
    );
    assert!(note.contains("needle-twin init"), "{note}");
    // Its text form names it too.
    let text = run_in(&bin, &empty, &["run", "--targets", "3", "--no-record"]);
    assert!(
        String::from_utf8_lossy(&text.stdout)
            .starts_with("needle-twin campaign: <built-in>/assets/scenario.toml (seed 20231118)"),
        "{}",
        String::from_utf8_lossy(&text.stdout)
    );

    // The repository's files, read from disk, give the same numbers.
    let repo = run_ok(&args);
    assert_eq!(
        serde_json::from_slice::<serde_json::Value>(&repo.stdout).unwrap()["scenario"],
        "assets/scenario.toml"
    );
    assert!(
        repo.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&repo.stderr)
    );
    assert_eq!(numbers(&alone.stdout), numbers(&repo.stdout));
    assert!(numbers(&repo.stdout)["targets"].as_u64() == Some(8));

    // init writes them out; run there reads them, says nothing, and agrees.
    let project = dir.path().join("project");
    let init = run_in(&bin, &empty, &["init", project.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&init.stdout).contains("wrote 12 files"));
    for f in [
        "assets/scenario.toml",
        "urdf/needle_guide.urdf",
        "assets/phantom.toml",
    ] {
        assert_eq!(
            std::fs::read(project.join(f)).unwrap(),
            std::fs::read(common::root().join(f)).unwrap(),
            "{f}"
        );
    }
    let there = run_in(&bin, &project, &args);
    assert!(
        there.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&there.stderr)
    );
    assert_eq!(numbers(&there.stdout), numbers(&repo.stdout));

    // A second init refuses, and writes nothing: the files stay as edited.
    std::fs::write(project.join("assets/rigid.toml"), "edited").unwrap();
    let again = Command::new(&bin)
        .args(["init", project.to_str().unwrap()])
        .current_dir(&empty)
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("is already there"));
    assert_eq!(
        std::fs::read_to_string(project.join("assets/rigid.toml")).unwrap(),
        "edited"
    );
}

#[test]
fn rom_reach_fk_and_validate_run_from_an_empty_folder_on_built_in_files() {
    let dir = tempfile::tempdir().unwrap();
    let bin = copied_binary(dir.path());
    let empty = dir.path().join("anywhere");
    std::fs::create_dir(&empty).unwrap();
    let fk: Vec<&str> = "fk --translation-mm 0 --rotation-deg 0 --insertion-mm 45"
        .split(' ')
        .collect();
    for args in [
        &["rom", "--json"][..],
        &["reach", "--samples", "2000", "--json"][..],
        &fk[..],
    ] {
        let alone = run_in(&bin, &empty, args);
        let repo = run_ok(args);
        assert_eq!(alone.stdout, repo.stdout, "{args:?}");
        assert!(String::from_utf8_lossy(&alone.stderr).contains("built-in scenario"));
    }
    // validate alone reads the built-in published data and its presets: the
    // same table, the same verdicts and exit code as the repository's files.
    let table = |out: &Output| {
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let rest = text.split_once('\n').map(|(_, r)| r.to_string());
        (out.status.code(), rest)
    };
    let alone = Command::new(&bin)
        .arg("validate")
        .current_dir(&empty)
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&alone.stdout)
            .starts_with("needle-twin validate: <built-in>/assets/validation/published.toml")
    );
    let repo = common::run(&["validate"]);
    assert_eq!(table(&alone), table(&repo));
    assert!(table(&repo).1.unwrap().contains("xu2010"));

    // validate's experiments name their scenarios relative to the data
    // file ("../clinical.toml"): from the built-in data file they resolve to
    // the built-in presets, the same text as the repository's.
    use needle_twin::scenario::Scenario;
    let built = Scenario::from_file(needle_twin::builtin::path(
        "assets/validation/../clinical.toml",
    ))
    .unwrap();
    let disk = Scenario::from_file(common::root().join("assets/clinical.toml")).unwrap();
    assert_eq!(built.text, disk.text);
    assert_eq!(
        built.urdf_path(),
        Path::new("<built-in>/assets/validation/../../urdf/needle_guide.urdf")
    );
    let model = needle_twin::model::RobotModel::from_file(built.urdf_path()).unwrap();
    assert_eq!(model.urdf_text, common::urdf_text());
}

/// The built-in example observations and study are read from the program
/// as the scenario is, so the binary alone calibrates from them and runs
/// the example study: the same registration as the repository's file.
#[test]
fn the_built_in_observations_and_study_are_read_where_no_file_is() {
    let dir = tempfile::tempdir().unwrap();
    let bin = copied_binary(dir.path());
    let empty = dir.path().join("anywhere");
    std::fs::create_dir(&empty).unwrap();
    let built_in = "<built-in>/assets/observations.csv";
    let alone = run_in(
        &bin,
        &empty,
        &["calibrate", "--observations", built_in, "--json"],
    );
    let mut alone: serde_json::Value = serde_json::from_slice(&alone.stdout).unwrap();
    let mut repo = common::json(&["calibrate", "--observations", "assets/observations.csv"]);
    assert_eq!(alone["file"], built_in);
    assert_eq!(repo["observations"], 12);
    // Where the files came from: the observations and the scenario that
    // names the marker noise the outlier threshold is made of.
    for v in [&mut alone, &mut repo] {
        let o = v.as_object_mut().unwrap();
        o.remove("file");
        o.remove("outlier_threshold_from");
    }
    assert_eq!(alone, repo);
    let out = empty.join("study");
    let study = run_in(
        &bin,
        &empty,
        &[
            "sweep",
            "<built-in>/assets/study.toml",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(String::from_utf8_lossy(&study.stdout).contains("plot:"));
    assert!(out.join("study.targets.parquet").exists());
}
