//! A run's outputs as one set: named by its run id, listed in a manifest
//! with their sizes and SHA-256 digests, replaced together, and checked by
//! `inspect`.

use crate::common::{run, run_ok};
use sha2::Digest as _;
use std::collections::BTreeSet;
use std::path::Path;

fn summary(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&run_ok(&[args, &["--json"]].concat()).stdout).unwrap()
}

fn names(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

fn manifest(path: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// SHA-256 as `sha256sum` prints it.
fn sha256(path: &Path) -> String {
    let d = sha2::Sha256::digest(std::fs::read(path).unwrap());
    d.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn two_runs_into_one_folder_keep_their_sets_apart_and_a_run_made_again_replaces_its_set() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let a = summary(&["run", "--targets", "2", "--out", out]);
    let b = summary(&["run", "--targets", "3", "--out", out, "--no-record"]);
    let (ida, idb) = (a["run_id"].as_str().unwrap(), b["run_id"].as_str().unwrap());
    assert_ne!(ida, idb, "other flags, another run");
    assert_eq!(ida.len(), 12);
    let set = |id: &str, suffixes: &[&str]| -> BTreeSet<String> {
        suffixes
            .iter()
            .map(|s| format!("scenario-seed20231118-{id}{s}"))
            .collect()
    };
    let mut expected = set(ida, &[".csv", ".rrd", ".manifest.json"]);
    expected.extend(set(idb, &[".csv", ".manifest.json"]));
    assert_eq!(names(dir.path()), expected);

    // Each manifest lists its own files, by size and digest, and no other.
    for (s, id, listed) in [(&a, ida, 2), (&b, idb, 1)] {
        let m = manifest(s["manifest"].as_str().unwrap());
        assert_eq!(m["run_id"], id);
        assert_eq!(m["program"], "needle-twin 0.2.0");
        assert_eq!(m["seed"], 20231118);
        let files = m["files"].as_array().unwrap();
        assert_eq!(files.len(), listed);
        for f in files {
            let name = f["name"].as_str().unwrap();
            assert!(name.contains(id), "{name} of run {id}");
            let path = dir.path().join(name);
            assert_eq!(f["bytes"], std::fs::metadata(&path).unwrap().len());
            assert_eq!(f["sha256"].as_str().unwrap(), sha256(&path), "{name}");
        }
        // The CSV names its run on its first line.
        let csv = std::fs::read_to_string(s["results_csv"].as_str().unwrap()).unwrap();
        assert!(
            csv.starts_with(&format!("# needle-twin run {id} ")),
            "{}",
            &csv[..80]
        );
        let scenario = needle_twin_root_file("assets/scenario.toml");
        assert_eq!(m["scenario"]["sha256"].as_str().unwrap(), sha256(&scenario));
    }
    // The recording names its run too.
    let inspected: serde_json::Value = serde_json::from_slice(
        &run_ok(&["inspect", a["recording"].as_str().unwrap(), "--json"]).stdout,
    )
    .unwrap();
    assert_eq!(inspected["run_id"], ida);
    assert_eq!(inspected["set"]["matches"], true);
    // And its tables, in their metadata.
    let tables = tempfile::tempdir().unwrap();
    let exported: serde_json::Value = serde_json::from_slice(
        &run_ok(&[
            "inspect",
            a["recording"].as_str().unwrap(),
            "--export",
            tables.path().to_str().unwrap(),
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    for table in exported["exported"].as_array().unwrap() {
        let file = std::fs::File::open(table.as_str().unwrap()).unwrap();
        let reader = parquet::file::reader::SerializedFileReader::new(file).unwrap();
        use parquet::file::reader::FileReader as _;
        let run = reader
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .and_then(|kv| kv.iter().find(|k| k.key == "needle-twin.run"))
            .and_then(|k| k.value.clone());
        assert_eq!(run.as_deref(), Some(ida), "{table}");
    }

    // The first run made again without a recording: the same id, and its
    // set replaced as a set, its old recording gone.
    let again = summary(&["run", "--targets", "2", "--out", out, "--no-record"]);
    assert_eq!(again["run_id"], ida);
    let mut expected = set(ida, &[".csv", ".manifest.json"]);
    expected.extend(set(idb, &[".csv", ".manifest.json"]));
    assert_eq!(
        names(dir.path()),
        expected,
        "no recording of another run beside the CSV"
    );
}

fn needle_twin_root_file(rel: &str) -> std::path::PathBuf {
    crate::common::root().join(rel)
}

#[test]
fn inspect_finds_a_csv_and_a_recording_of_different_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let a = summary(&["run", "--targets", "2", "--out", out]);
    let b = summary(&["run", "--targets", "3", "--out", out]);
    let csv = |s: &serde_json::Value| s["results_csv"].as_str().unwrap().to_string();
    let rrd = |s: &serde_json::Value| s["recording"].as_str().unwrap().to_string();
    // Matching sets inspect clean.
    for f in [csv(&a), rrd(&a), csv(&b)] {
        let v: serde_json::Value =
            serde_json::from_slice(&run_ok(&["inspect", &f, "--json"]).stdout).unwrap();
        assert_eq!(v["set"]["matches"], true, "{f}");
    }
    // Run a's CSV put where run b's was.
    std::fs::copy(csv(&a), csv(&b)).unwrap();
    let o = run(&["inspect", &csv(&b), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["run_id"], a["run_id"], "the CSV says which run it is");
    assert_eq!(
        v["set"]["run_id"], b["run_id"],
        "the manifest beside it is b's"
    );
    assert_eq!(v["set"]["matches"], false);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("does not match its manifest"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // And b's recording, beside the wrong CSV, says so by name.
    let o = run(&["inspect", &rrd(&b)]);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    let csv_name = Path::new(&csv(&b))
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_string();
    assert!(text.contains(&format!("{csv_name}: differs")), "{text}");
    assert!(
        text.contains(&format!(
            "{}: matches",
            Path::new(&rrd(&b)).file_name().unwrap().to_string_lossy()
        )),
        "{text}"
    );
}

/// A results CSV edited in place, one digit changed and its size kept, is
/// caught by its digest: a check of sizes alone passes this.
#[test]
fn inspect_catches_a_csv_edited_in_place_with_its_size_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let a = summary(&["run", "--targets", "2", "--no-record", "--out", out]);
    let csv = a["results_csv"].as_str().unwrap().to_string();
    run_ok(&["inspect", &csv]);
    let text = std::fs::read_to_string(&csv).unwrap();
    // The last digit of the data, changed to another digit.
    let at = text.rfind(|c: char| c.is_ascii_digit()).unwrap();
    let digit = text.as_bytes()[at];
    let other = if digit == b'1' { '2' } else { '1' };
    let edited = format!("{}{other}{}", &text[..at], &text[at + 1..]);
    assert_eq!(edited.len(), text.len());
    assert_ne!(edited, text);
    std::fs::write(&csv, &edited).unwrap();
    let o = run(&["inspect", &csv]);
    assert_eq!(o.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let name = Path::new(&csv)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .to_string();
    assert!(stdout.contains(&format!("{name}: differs")), "{stdout}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains(&csv) && stderr.contains("does not match its manifest"),
        "{stderr}"
    );
}

/// `run --no-record` made again over a recorded set says that it removed
/// the recording, in the text and in `--json`.
#[test]
fn a_run_made_again_without_its_recording_says_it_removed_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let a = summary(&["run", "--targets", "1", "--out", out]);
    let rrd = a["recording"].as_str().unwrap().to_string();
    assert!(Path::new(&rrd).exists());
    assert!(
        a.get("removed").is_none(),
        "nothing to remove the first time: {a}"
    );
    let o = run_ok(&["run", "--targets", "1", "--no-record", "--out", out]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!(
            "removed: {rrd} (the same run made before wrote it; this one did not)"
        )),
        "{text}"
    );
    assert!(!Path::new(&rrd).exists());
    let b = summary(&["run", "--targets", "1", "--out", out]);
    assert!(b.get("removed").is_none(), "{b}");
    let c = summary(&["run", "--targets", "1", "--no-record", "--out", out]);
    assert_eq!(c["removed"], serde_json::json!([rrd]));
}
