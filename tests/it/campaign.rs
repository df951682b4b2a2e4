//! The main job (issue 7): a small campaign end to end. Each target's total
//! error is the distance between its tip and its target; the registration,
//! control and deflection vectors add up to it exactly; the CSV, the JSON
//! summary and the recording agree; bad input exits 2 and writes nothing.

use crate::common;

use common::{assert_close, assert_point_mm, model, root, run, run_ok, scenario_text};
use nalgebra::Point3;
use needle_twin::calibration::{least_squares, stepwise};
use needle_twin::campaign;
use needle_twin::frames::Transform;
use needle_twin::record::read;
use needle_twin::record::target_and_landing;
use needle_twin::scenario::Scenario;
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn rows(csv: &Path) -> Vec<HashMap<String, String>> {
    let mut r = crate::common::csv_reader(csv);
    r.deserialize().map(|x| x.unwrap()).collect()
}

fn num(row: &HashMap<String, String>, k: &str) -> f64 {
    row[k]
        .parse()
        .unwrap_or_else(|_| panic!("{k} = '{}'", row[k]))
}

#[test]
fn a_small_campaign_adds_up_and_its_outputs_agree() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::run_ok(&[
        "run",
        "--targets",
        "4",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    let csv = Path::new(summary["results_csv"].as_str().unwrap()).to_path_buf();
    let rows = rows(&csv);
    // The course notes' four cases and the gland centre, then 4 random targets.
    assert_eq!(rows.len(), 9);
    assert_eq!(summary["targets"], 9);
    let reached: Vec<_> = rows
        .iter()
        .filter(|r| !r["error_total_mm"].is_empty())
        .collect();
    assert_eq!(summary["reached"], reached.len());
    assert!(
        reached.len() >= 5,
        "the centre and the random targets are reached"
    );
    for r in &reached {
        let label = &r["label"];
        // Total error = distance between the tip and the target where the
        // gland has carried it (MRI frame).
        let d = ["x", "y", "z"]
            .iter()
            .map(|a| {
                (num(r, &format!("tip_mri_{a}_mm")) - num(r, &format!("target_now_mri_{a}_mm")))
                    .powi(2)
            })
            .sum::<f64>()
            .sqrt();
        assert!((d - num(r, "error_total_mm")).abs() < 1e-9, "{label}: {d}");
        for a in ["x", "y", "z"] {
            // The four parts add up to the total, as vectors.
            let sum = num(r, &format!("error_registration_{a}_mm"))
                + num(r, &format!("error_control_{a}_mm"))
                + num(r, &format!("error_deflection_{a}_mm"))
                + num(r, &format!("error_gland_motion_{a}_mm"));
            assert!(
                (sum - num(r, &format!("error_total_{a}_mm"))).abs() < 1e-9,
                "{label} {a}"
            );
            // The gland motion part is where the target was minus where it is.
            let moved =
                num(r, &format!("target_mri_{a}_mm")) - num(r, &format!("target_now_mri_{a}_mm"));
            assert!(
                (moved - num(r, &format!("error_gland_motion_{a}_mm"))).abs() < 1e-9,
                "{label} {a}"
            );
        }
        // The tissue moved the gland and bent the needle: every part is there.
        assert!(num(r, "error_gland_motion_mm") > 0.05, "{label}");
        assert!(num(r, "error_deflection_mm") > 0.01, "{label}");
        assert!(num(r, "peak_force_n") > 0.5, "{label}");
    }
    // Unreachable targets say why, once (the label is its own column).
    let t4 = rows.iter().find(|r| r["label"] == "t4").unwrap();
    assert_eq!(t4["reachable"], "false");
    assert_eq!(t4["inserted"], "false");
    assert!(
        !t4["reasons"].contains("t4") && t4["reasons"].contains(" mm outside the gland"),
        "{}",
        t4["reasons"]
    );
    assert!(t4["reasons"].contains("translation"), "{}", t4["reasons"]);

    // The summary's statistics come from the same rows.
    let errs: Vec<f64> = reached.iter().map(|r| num(r, "error_total_mm")).collect();
    let max = errs.iter().copied().fold(0.0, f64::max);
    assert!((summary["error_mm"]["max"].as_f64().unwrap() - max).abs() < 1e-12);
    let within2 = errs.iter().filter(|e| **e <= 2.0).count() as f64 / errs.len() as f64;
    assert!((summary["fraction_within_2_mm"].as_f64().unwrap() - within2).abs() < 1e-12);

    // The recording shows each target where the MRI saw it (true robot
    // frame), fixed in the gland, whose transform is its displacement at the
    // measurement; the tip where it landed is the total error away from it.
    let rec = read(Path::new(summary["recording"].as_str().unwrap())).unwrap();
    let moves = rec.translations("world/robot/gland");
    let turns = rec.rotations("world/robot/gland");
    assert_eq!(moves.len(), turns.len());
    for r in &reached {
        let i: usize = r["index"].parse::<usize>().unwrap() - 1;
        let (t, l) = target_and_landing(&rec, i);
        let (t, l) = (t.unwrap(), l.unwrap());
        // The gland's pose at the measurement: the one that moves its centre
        // by the CSV's displacement (the gland holds still while it settles).
        let shift = num(r, "gland_displacement_mm");
        let centre = nalgebra::Vector3::new(50.0, 0.0, 64.142);
        let pose = |k: usize| {
            let q = turns[k].1.map(f64::from);
            let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q[3], q[0], q[1], q[2],
            ));
            (rot, nalgebra::Vector3::from(moves[k].1.map(f64::from)))
        };
        let k = (0..moves.len())
            .rposition(|k| {
                let (rot, t) = pose(k);
                ((rot * centre + t - centre).norm() - shift).abs() < 1e-4
            })
            .unwrap_or_else(|| panic!("{}: no gland pose {shift} mm", r["label"]));
        let (rot, _) = pose(k);
        let carried = rot * nalgebra::Vector3::new(t[0], t[1], t[2]).map(f64::from)
            + nalgebra::Vector3::from(moves[k].1.map(f64::from));
        let d = (nalgebra::Vector3::from(l.map(f64::from)) - carried).norm();
        assert!(
            (d - num(r, "error_total_mm")).abs() < 1e-3,
            "{}: {d} against {}",
            r["label"],
            num(r, "error_total_mm")
        );
    }
    let force = rec.scalar_series("plots/tissue", 0);
    assert!(!force.is_empty(), "the needle force is plotted");
    let scalars = rec.scalars("plots/error/total_mm");
    assert_eq!(scalars.len(), reached.len());

    // The recording replays: each target in its own world, bit for bit.
    let out = run(&["replay", summary["recording"].as_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn in_the_rigid_world_the_deflection_part_is_the_chord_of_the_bend() {
    let dir = tempfile::tempdir().unwrap();
    let (_, rows) = run_scenario(
        dir.path(),
        "rigid",
        &common::rigid_scenario_text(&[]),
        &["--targets", "4"],
    );
    let reached: Vec<_> = rows
        .iter()
        .filter(|r| !r["error_total_mm"].is_empty())
        .collect();
    assert!(reached.len() >= 5);
    for r in reached {
        let label = &r["label"];
        // No tissue: the target stays put and the three old parts add up.
        assert_eq!(num(r, "error_gland_motion_mm"), 0.0, "{label}");
        for a in ["x", "y", "z"] {
            let sum = num(r, &format!("error_registration_{a}_mm"))
                + num(r, &format!("error_control_{a}_mm"))
                + num(r, &format!("error_deflection_{a}_mm"));
            assert!(
                (sum - num(r, &format!("error_total_{a}_mm"))).abs() < 1e-9,
                "{label} {a}"
            );
        }
        // The deflection part is the chord of the bend at the needle's reach.
        let reach = num(r, "insertion_mm");
        let chord = 2.0 * reach * (num(r, "deflection_deg").to_radians() / 2.0).sin();
        assert!(
            (num(r, "error_deflection_mm") - chord).abs() < 1e-6,
            "{label}"
        );
    }
}

#[test]
fn the_campaign_gives_the_same_numbers_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let go = |threads: &str, sub: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_needle-twin"))
            .args([
                "run",
                "--targets",
                "3",
                "--no-record",
                "--out",
                dir.path().join(sub).to_str().unwrap(),
            ])
            .env("RAYON_NUM_THREADS", threads)
            .current_dir(root())
            .output()
            .unwrap();
        assert!(out.status.success());
        std::fs::read_to_string(crate::common::only_file(dir.path().join(sub), ".csv")).unwrap()
    };
    assert_eq!(go("1", "a"), go("2", "b"));
}

#[test]
fn bad_input_exits_2_naming_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let outdir = dir.path().join("out");
    let scenario = std::fs::read_to_string(root().join("assets/scenario.toml")).unwrap();
    let absolute_urdf = root().join("urdf/needle_guide.urdf");
    let base = scenario.replace(
        "urdf = \"../urdf/needle_guide.urdf\"",
        &format!("urdf = {:?}", absolute_urdf.display().to_string()),
    );
    let cases = [
        (
            base.replace("stiffness_per_s2 = 1e6", "stiffness_per_s2 = -1"),
            "physics.stiffness_per_s2",
        ),
        (
            base.replace("radius_mm = 30.0", "radius_mm = \"thirty\""),
            "radius_mm",
        ),
        // f32 physics: 1e308 would overflow inside Rapier and panic.
        (
            base.replace(
                "gravity_mri_m_per_s2 = [0.0, -9.81, 0.0]",
                "gravity_mri_m_per_s2 = [0, 1e308, 0]",
            ),
            "physics.gravity_mri_m_per_s2",
        ),
        // Serde would keep the first three numbers and drop the rest.
        (
            base.replace(
                "centre_mm = [50.0, 0.0, 64.142]",
                "centre_mm = [50.0, 0.0, 64.142, 999]",
            ),
            "exactly 3 numbers",
        ),
        // Noise larger than the robot: it used to report collinear points.
        (
            base.replace("noise_mm = 1.0", "noise_mm = 1e308"),
            "markers.noise_mm",
        ),
        // A step of 1e-300 ms would never finish.
        (
            base.replace("dt_ms = 2.0", "dt_ms = 1e-300"),
            "physics.dt_ms",
        ),
        (
            base.replace("solver_iterations = 1", "solver_iterations = 0"),
            "physics.solver_iterations",
        ),
        (
            base.replace(
                &format!("{:?}", absolute_urdf.display().to_string()),
                "\"missing.urdf\"",
            ),
            "missing.urdf",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        assert_ne!(text, &base, "case {i} changed the scenario");
        let file = dir.path().join(format!("s{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = run(&[
            "run",
            "--scenario",
            file.to_str().unwrap(),
            "--out",
            outdir.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "case {i}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "case {i}: {err}");
        assert!(
            err.contains("line") || text.contains("missing.urdf"),
            "case {i} names the line: {err}"
        );
        assert!(!outdir.exists(), "case {i} wrote output");
    }

    // A CSV target outside the gland is an answer, not an error.
    let targets = dir.path().join("targets.csv");
    std::fs::write(&targets, "x_mm,y_mm,z_mm\n0,0,0\n").unwrap();
    let text = base
        .replace("notes_cases = true", "notes_cases = false")
        .replace("random = 100", "random = 0")
        .replace(
            "[physics]",
            &format!("csv_mri = {:?}\n\n[physics]", targets.display().to_string()),
        );
    let file = dir.path().join("csv.toml");
    std::fs::write(&file, text).unwrap();
    let out = common::run_ok(&[
        "run",
        "--scenario",
        file.to_str().unwrap(),
        "--out",
        outdir.to_str().unwrap(),
        "--no-record",
        "--json",
    ]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["targets"], 1);
    assert_eq!(v["in_gland"], 0);
    assert_eq!(v["inserted"], 0);
    // The MRI origin is |(2, 19.8975, -30.9845)| - 30 = 6.8775 mm outside the
    // gland: its centre (50, 0, 64.142) mm carried by Rz(90) Ry(15) and
    // (2, -45, -80) mm, by hand. The label is not repeated in the reason.
    assert_eq!(v["not_inserted"][0][0], "t1");
    let why = v["not_inserted"][0][1].as_str().unwrap();
    let (mm, rest) = why.split_once(' ').unwrap();
    assert_close("distance outside", mm.parse().unwrap(), 6.8775, 6e-4);
    assert_eq!(rest, "mm outside the gland", "{why}");
}

/// Runs the main job on `text` (no recording), returning its JSON summary and CSV rows.
fn run_scenario(
    dir: &Path,
    name: &str,
    text: &str,
    extra: &[&str],
) -> (Value, Vec<HashMap<String, String>>) {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out_dir = dir.join(name);
    let mut args = vec![
        "run",
        "--scenario",
        file.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--no-record",
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    let csv = Path::new(summary["results_csv"].as_str().unwrap()).to_path_buf();
    (summary, rows(&csv))
}

fn mm_triple(row: &HashMap<String, String>, prefix: &str) -> [f64; 3] {
    ["x", "y", "z"].map(|a| num(row, &format!("{prefix}_{a}_mm")))
}

/// Checks every reached row of a run against `estimate`: the robot believed
/// the target at `estimate^-1 p`, and a perfect robot there lands at
/// `T_true estimate^-1 p`, so the registration part is that minus `p`.
fn assert_rows_used_the_estimate(
    rows: &[HashMap<String, String>],
    truth: &Transform,
    estimate: &Transform,
) -> f64 {
    let mut sum = 0.0;
    let mut n = 0;
    for r in rows {
        let label = &r["label"];
        let p = Point3::from(mm_triple(r, "target_mri")) / 1e3;
        let believed = estimate.inverse().apply(&p);
        assert_point_mm(
            &format!("{label} believed robot point"),
            mm_triple(r, "believed_robot"),
            common::mm3(&believed),
            1e-9,
        );
        if r["error_total_mm"].is_empty() {
            continue;
        }
        let reg = (truth.apply(&believed) - p) * 1e3;
        assert_point_mm(
            &format!("{label} registration part"),
            mm_triple(r, "error_registration"),
            [reg.x, reg.y, reg.z],
            1e-9,
        );
        sum += reg.norm();
        n += 1;
    }
    sum / n as f64
}

#[test]
fn the_main_job_aims_with_the_estimated_registration_and_measures_with_the_true_one() {
    let dir = tempfile::tempdir().unwrap();
    // With tissue off, today's default results are those of needle-twin
    // 0.1: the rigid world, the needle bent 0.25 deg at its pivot.
    let text = common::rigid_scenario_text(&[]);
    let (summary, rows) = run_scenario(dir.path(), "default", &text, &[]);
    // The estimate made here from the same observations, by the least-squares
    // registration directly (tests/it/calibration.rs checks it against theory).
    let s = Scenario::from_toml_str(&text, "rigid.toml").unwrap();
    let m = model();
    let cal = campaign::calibrate(&m, &s, s.seed).unwrap();
    let direct = least_squares(&m, &cal.observations).unwrap();
    assert_eq!(direct.mri_from_robot.iso, cal.estimate.iso);
    let truth = s.mri_from_robot_true();
    let mean = assert_rows_used_the_estimate(&rows, &truth, &direct.mri_from_robot);
    // The truth in place of the estimate would make every registration part
    // zero; 1 mm marker noise on 12 fiducials predicts an RMS TRE of 1.18 mm
    // at the gland centre (eq. 46, tests/it/calibration.rs).
    assert!(mean > 0.5, "registration error mean {mean} mm");
    // The README's headline figures for the default run.
    assert_eq!(summary["targets"], 105);
    assert_eq!(summary["reached"], 101);
    let parts = summary["parts"].as_array().unwrap();
    let part =
        |name: &str| -> &Value { &parts.iter().find(|p| p["part"] == name).unwrap()["stats"] };
    assert_close(
        "registration mean mm (README 0.949)",
        part("registration")["mean"].as_f64().unwrap(),
        mean,
        1e-9,
    );
    assert_close("registration mean mm, README", mean, 0.949, 5e-4);
    assert_close(
        "error mean mm (README 0.955)",
        summary["error_mm"]["mean"].as_f64().unwrap(),
        0.955,
        5e-4,
    );
    assert!(part("control")["max"].as_f64().unwrap() < 1e-4);
    assert_eq!(summary["largest_error_source"], "registration");
    assert_eq!(summary["fraction_within_2_mm"], 1.0);
    // The reported registration errors are those of this estimate.
    let origin_mm = (cal.estimate.origin() - truth.origin()).norm() * 1e3;
    assert_close(
        "origin error mm",
        summary["registration_origin_error_mm"].as_f64().unwrap(),
        origin_mm,
        1e-9,
    );
    let angle_deg = (cal.estimate.iso.rotation.inverse() * truth.iso.rotation)
        .angle()
        .to_degrees();
    assert_close(
        "rotation error deg",
        summary["registration_rotation_error_deg"].as_f64().unwrap(),
        angle_deg,
        1e-9,
    );
}

#[test]
fn the_stepwise_method_in_the_main_job_aims_with_the_stepwise_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let text = scenario_text(&[("method = \"least-squares\"", "method = \"stepwise\"")]);
    let (summary, rows) = run_scenario(dir.path(), "stepwise", &text, &["--targets", "20"]);
    assert!(
        summary["calibration_method"]
            .as_str()
            .unwrap()
            .to_lowercase()
            .contains("stepwise"),
        "{}",
        summary["calibration_method"]
    );
    let s = Scenario::from_toml_str(&text, "stepwise.toml").unwrap();
    let m = model();
    let cal = campaign::calibrate(&m, &s, s.seed).unwrap();
    let step = s.markers.step_mm / 1e3;
    let sw = stepwise(&m, &cal.observations, step)
        .unwrap()
        .mri_from_robot;
    let ls = least_squares(&m, &cal.observations).unwrap().mri_from_robot;
    let truth = s.mri_from_robot_true();
    let sw_mean = assert_rows_used_the_estimate(&rows, &truth, &sw);
    // The two estimates differ by millimetres at the gland, so the check
    // above tells them apart (stepwise is about 5 times less accurate over
    // the gland at this noise: the README's calibrate section).
    let centre = truth.apply(&s.gland().centre);
    let apart = (sw.inverse().apply(&centre) - ls.inverse().apply(&centre)).norm() * 1e3;
    assert!(apart > 0.5, "stepwise and least squares {apart} mm apart");
    assert!(
        sw_mean > 0.5,
        "stepwise registration error mean {sw_mean} mm"
    );
}

#[test]
fn a_gland_given_in_mri_coordinates_gives_the_same_campaign_as_in_robot_coordinates() {
    // The default gland centre (50, 0, 64.142) mm in the robot frame, carried
    // to MRI by hand through R = Rz(90) Ry(15) and t = (2, -45, -80) mm:
    // Ry(15): (50 cos 15 + 64.142 sin 15, 0, -50 sin 15 + 64.142 cos 15)
    //       = (64.8975, 0, 49.0155); Rz(90): (0, 64.8975, 49.0155); + t.
    let dir = tempfile::tempdir().unwrap();
    let robot = scenario_text(&[]);
    let mri = scenario_text(&[
        (
            "centre_mm = [50.0, 0.0, 64.142]",
            "centre_mm = [2.0, 19.8974625054193, -30.98453790529262]",
        ),
        ("frame = \"robot\"", "frame = \"mri\""),
    ]);
    let s = Scenario::from_toml_str(&mri, "mri.toml").unwrap();
    assert_point_mm(
        "gland centre, robot frame",
        common::mm3(&s.gland().centre),
        [50.0, 0.0, 64.142],
        1e-9,
    );
    let (_, a) = run_scenario(dir.path(), "robot", &robot, &["--targets", "4"]);
    let (_, b) = run_scenario(dir.path(), "mri", &mri, &["--targets", "4"]);
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(&b) {
        for (k, va) in ra {
            let vb = &rb[k];
            match (va.parse::<f64>(), vb.parse::<f64>()) {
                (Ok(x), Ok(y)) => assert!(
                    (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                    "{} {k}: {x} vs {y}",
                    ra["label"]
                ),
                _ => assert_eq!(va, vb, "{} {k}", ra["label"]),
            }
        }
    }
}

#[test]
fn a_run_leaves_all_its_outputs_or_none_and_two_runs_to_one_path_do_not_mix() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // The run's names, from a run without a recording; then a folder under
    // its recording's name.
    let args = ["run", "--targets", "1", "--out", out.to_str().unwrap()];
    let first = run_ok(&[&args[..], &["--no-record", "--json"]].concat());
    let summary: serde_json::Value = serde_json::from_slice(&first.stdout).unwrap();
    let csv = PathBuf::from(summary["results_csv"].as_str().unwrap());
    let rrd = csv.with_extension("rrd");
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::create_dir_all(&rrd).unwrap();
    // The recording's name is a folder: the run fails and its CSV, complete,
    // is not left behind either.
    let o = run(&args);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    let rrd_name = rrd.file_name().unwrap().to_string_lossy().to_string();
    assert!(err.contains(&rrd_name), "{err}");
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(left, [rrd_name], "only the folder stays");
    std::fs::remove_dir(&rrd).unwrap();
    // Two runs at once to one path: each writes its own partial files, and
    // what ends under the final names is one complete run's.
    let go = || {
        Command::new(env!("CARGO_BIN_EXE_needle-twin"))
            .args(args)
            .arg("--json")
            .current_dir(root())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let (a, b) = (go(), go());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success());
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert!(!names.iter().any(|n| n.ends_with(".partial")), "{names:?}");
    let rec = read(&rrd).unwrap();
    assert!(!rec.entities().is_empty());
    let rows = rows(&csv);
    assert_eq!(rows.len(), 6);
}

#[test]
fn too_many_targets_to_record_names_the_flag_the_user_gave() {
    // 600 random targets and the notes' five: more than one recording holds.
    let err = common::assert_fails(
        &["run", "--targets", "600"],
        2,
        &["argument --targets", "605 targets"],
    );
    assert!(!err.contains("argument --no-record"), "{err}");
}

/// The main job records each target while the later ones are still in the
/// physics (`Job::run_in_order`): it is handed the outcomes `Job::run` gives
/// (a parallel map), each once and in target order, on a pool of one
/// thread (which must run the targets while it waits for them) and of three.
#[test]
fn outcomes_handed_on_as_they_run_are_a_runs_in_target_order_on_any_thread_count() {
    let s = Scenario::from_file(root().join("assets/scenario.toml")).unwrap();
    let m = model();
    // Four random targets and the course notes' cases, some of which the
    // robot cannot reach: those end at once, ahead of the targets before them.
    let targets = campaign::targets(&m, &s, Some(4), s.seed).unwrap();
    assert!(targets.len() >= 6, "{} targets", targets.len());
    let calibration = campaign::calibrate(&m, &s, s.seed).unwrap();
    let job = campaign::Job {
        model: &m,
        scenario: &s,
        calibration: &calibration,
        config: s.sim_config(),
        control: s.control_config(),
        seed: s.seed,
    };
    let sampler = needle_twin::sim::Sampler::new(&m, 50);
    let reference = job.run(&targets, Some(&sampler), &|| {}).unwrap();
    assert!(
        reference.iter().any(|o| o.run.is_none()),
        "every target ran"
    );
    let key = |o: &campaign::TargetOutcome| {
        let tip = o
            .tip_robot
            .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]);
        (o.spec.label.clone(), tip, o.samples.len())
    };
    let expected: Vec<_> = reference.iter().map(key).collect();
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let planned = job.plan(&targets);
        let mut handed = Vec::new();
        let outcomes = pool
            .install(|| {
                job.run_in_order(&planned, Some(&sampler), &|| {}, &mut |o| {
                    handed.push(key(o))
                })
            })
            .unwrap();
        assert_eq!(handed, expected, "{threads} threads: handed on");
        let returned: Vec<_> = outcomes.iter().map(key).collect();
        assert_eq!(returned, expected, "{threads} threads: returned");
    }
}

/// The main job writes its recording while its targets are in the physics,
/// into the output folder, which it may have to make: stopped then
/// (SIGTERM, as Ctrl-C), it exits 130 and leaves neither its partial file
/// nor any folder it made.
#[test]
fn a_run_stopped_while_it_records_leaves_no_folder_it_made() {
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("fresh");
    let out = fresh.join("runs");
    let mut child = Command::new(env!("CARGO_BIN_EXE_needle-twin"))
        .args(["run", "--targets", "100", "--out", out.to_str().unwrap()])
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let recording = || {
        std::fs::read_dir(&out).is_ok_and(|d| {
            d.flatten()
                .any(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        })
    };
    let start = std::time::Instant::now();
    while !recording() && start.elapsed() < std::time::Duration::from_secs(20) {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(recording(), "no partial recording in {}", out.display());
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run had ended when its recording appeared"
    );
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    assert_eq!(child.wait().unwrap().code(), Some(130));
    assert!(!fresh.exists(), "left {}", fresh.display());
}
