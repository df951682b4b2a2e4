//! Helpers shared by the integration tests: the shipped model and tolerances
//! that name what differs.
#![allow(dead_code)]

use nalgebra::Point3;
use needle_twin::model::RobotModel;
use std::path::PathBuf;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped URDF.
pub fn urdf_path() -> PathBuf {
    root().join("urdf/needle_guide.urdf")
}

/// The shipped URDF's text.
pub fn urdf_text() -> String {
    std::fs::read_to_string(urdf_path()).expect("shipped URDF readable")
}

/// The shipped model.
pub fn model() -> RobotModel {
    RobotModel::from_file(urdf_path()).expect("shipped URDF is valid")
}

/// Asserts `|a - b| <= tol`, naming the quantity.
#[track_caller]
pub fn assert_close(what: &str, a: f64, b: f64, tol: f64) {
    assert!(
        (a - b).abs() <= tol,
        "{what}: got {a}, expected {b}, differs by {:e} (tolerance {tol:e})",
        (a - b).abs()
    );
}

/// Asserts two points (given in mm) agree to `tol_mm`.
#[track_caller]
pub fn assert_point_mm(what: &str, got: [f64; 3], expected: [f64; 3], tol_mm: f64) {
    let d = ((got[0] - expected[0]).powi(2)
        + (got[1] - expected[1]).powi(2)
        + (got[2] - expected[2]).powi(2))
    .sqrt();
    assert!(
        d <= tol_mm,
        "{what}: got {got:?} mm, expected {expected:?} mm, {d:e} mm apart (tolerance {tol_mm:e} mm)"
    );
}

/// A point in metres as millimetres.
pub fn mm3(p: &Point3<f64>) -> [f64; 3] {
    [p.x * 1e3, p.y * 1e3, p.z * 1e3]
}

/// Runs the built `needle-twin` with `args` from the repository root.
pub fn run(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_needle-twin"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("binary runs")
}

/// The `--json` answer of a command that must succeed (`--json` put
/// first when `args` lack it, before any `--`).
pub fn json(args: &[&str]) -> serde_json::Value {
    let mut all = args.to_vec();
    if !all.contains(&"--json") {
        all.insert(0, "--json");
    }
    serde_json::from_slice(&run_ok(&all).stdout).expect("stdout is one JSON object")
}

/// The default scenario, as the repository holds it.
pub fn scenario() -> needle_twin::scenario::Scenario {
    needle_twin::scenario::Scenario::from_file(root().join("assets/scenario.toml")).unwrap()
}

/// The default scenario's collision scene: its gland and rectal wall gap
/// around the shipped robot.
pub fn default_scene() -> needle_twin::collision::Scene {
    let s = scenario();
    needle_twin::collision::Scene::new(&model(), s.gland(), s.rectal_wall_gap())
}

/// [`run`], which must succeed (its stderr shown if not).
#[track_caller]
pub fn run_ok(args: &[&str]) -> std::process::Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The default scenario with the URDF path made absolute, so that a copy in a
/// temporary folder loads, after `edits` (each `(from, to)` must change it).
pub fn scenario_text(edits: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string(root().join("assets/scenario.toml"))
        .unwrap()
        .replace(
            "urdf = \"../urdf/needle_guide.urdf\"",
            &format!(
                "urdf = {:?}",
                root().join("urdf/needle_guide.urdf").display().to_string()
            ),
        );
    for (from, to) in edits {
        let next = text.replace(from, to);
        assert_ne!(next, text, "the edit {from:?} changed nothing");
        text = next;
    }
    text
}

/// The default scenario after `edits` ([`scenario_text`]) written to `path`.
pub fn write_scenario(path: impl AsRef<std::path::Path>, edits: &[(&str, &str)]) {
    std::fs::write(path, scenario_text(edits)).unwrap();
}

/// The rigid world's scenario after `edits` ([`rigid_scenario_text`]) written to `path`.
pub fn write_rigid_scenario(path: impl AsRef<std::path::Path>, edits: &[(&str, &str)]) {
    std::fs::write(path, rigid_scenario_text(edits)).unwrap();
}

/// Runs `args`, asserts exit `code` with every one of `needles` on stderr and
/// no panic, and returns stderr.
#[track_caller]
pub fn assert_fails(args: &[&str], code: i32, needles: &[&str]) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?} should say {n:?}: {err}");
    }
    err
}

/// The edits that make the default scenario the rigid world of needle-twin
/// 0.1: no tissue, and the needle bent 0.25 deg at its pivot.
pub const RIGID: [(&str, &str); 2] = [
    ("model = \"clinical\"", "model = \"none\""),
    (
        "model = \"none\"\nangle_deg = 0.25",
        "model = \"fixed\"\nangle_deg = 0.25",
    ),
];

/// The rigid world's scenario (see [`RIGID`]) after `edits`.
pub fn rigid_scenario_text(edits: &[(&str, &str)]) -> String {
    let mut all: Vec<(&str, &str)> = RIGID.to_vec();
    all.extend_from_slice(edits);
    scenario_text(&all)
}

/// Writes the rigid world's scenario into `dir` and returns its path.
pub fn rigid_scenario(dir: &std::path::Path) -> String {
    let path = dir.join("rigid.toml");
    write_rigid_scenario(&path, &[]);
    path.display().to_string()
}

/// A CSV reader that skips `#` comment lines: a results CSV opens with one
/// naming its run.
pub fn csv_reader(path: impl AsRef<std::path::Path>) -> csv::Reader<std::fs::File> {
    csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(path)
        .unwrap()
}

/// The one file in `dir` whose name ends with `suffix` (a run's names carry
/// its run id).
pub fn only_file(dir: impl AsRef<std::path::Path>, suffix: &str) -> PathBuf {
    let found: Vec<PathBuf> = std::fs::read_dir(dir.as_ref())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(suffix))
        .collect();
    assert_eq!(
        found.len(),
        1,
        "one *{suffix} in {}: {found:?}",
        dir.as_ref().display()
    );
    found[0].clone()
}

/// A scan of the z003 frame at `ras_from_frame` (mm) written to `path` as
/// NRRD: the real calibration scan's geometry (256 x 256 x 20 voxels of
/// 0.703 x 0.703 x 2.4 mm) about the frame's centre (frame (0, -40, 0)),
/// rods 2.5 mm in radius, the T2 scan's signal and noise.
pub fn write_z003_scan(path: &std::path::Path, ras_from_frame: &nalgebra::Isometry3<f64>) {
    use needle_twin::imaging::{T2_CALIBRATION, axial, render};
    use needle_twin::volume::{Scalar, Space, Volume, nrrd};
    let c = ras_from_frame * nalgebra::Point3::new(0.0, -40.0, 0.0);
    let p = 0.703125;
    let grid = axial(
        p,
        2.4,
        [-(c.x + 127.5 * p), -(c.y + 127.5 * p), c.z - 9.5 * 2.4],
    );
    let shapes = needle_twin::zframe::Z003.shapes(ras_from_frame, 2.5);
    let voxels = render(&shapes, &grid, [256, 256, 20], &T2_CALIBRATION, 3);
    let volume = Volume::new(
        "scan",
        [256, 256, 20],
        grid,
        Space::Lps,
        Scalar::U16,
        voxels,
    )
    .unwrap();
    std::fs::write(path, nrrd::to_bytes(&volume)).unwrap();
}
