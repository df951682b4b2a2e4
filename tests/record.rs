//! Rerun recordings (issue 6): a small run is recorded, read back with
//! Rerun's decoder and checked against what `simulate --json` said; two runs
//! give the same content; a failed or killed run leaves no file under the
//! final name; `replay` reproduces a recording; `inspect` refuses non-recordings.

mod common;

use common::{root, run};
use needle_twin::record::read::read;
use needle_twin::record::scene::target_path;
use needle_twin::record::sim::{EVENTS, PLOT_TIP_ERROR, TIP};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// `simulate` of two gland targets and one refused target, recorded at `file`.
fn record_small(file: &Path) -> Value {
    let out = run(&[
        "simulate",
        "--target",
        "50,0,64.142",
        "--target",
        "40,-10,70",
        "--target",
        "7.0711,0,7.0711",
        "--record",
        file.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_recording_holds_the_targets_the_moving_links_the_tip_trail_and_the_plots() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    let report = record_small(&file);
    assert_eq!(report["recording"], file.display().to_string());
    let rec = read(&file).unwrap();
    let entities = rec.entities();

    // Targets, with labels, as static points where the report put them.
    for i in 0..3 {
        let pts = rec.points(&target_path(i));
        assert_eq!(pts.len(), 1, "target {i}");
        let want = &report["results"][i]["target_mm"];
        for k in 0..3 {
            let got = f64::from(pts[0].1[0][k]);
            assert!(
                (got - want[k].as_f64().unwrap()).abs() < 1e-4,
                "target {i} axis {k}"
            );
        }
    }

    // One transform per moving link per logged step: the tip is logged once
    // per logged step too, so every link has as many rows as the tip.
    let tip_rows = entities[TIP].temporal_rows;
    let simulated = report["summary"]["simulated_s"].as_f64().unwrap();
    // 100 Hz over the simulated time, plus the first pose.
    assert!(
        (tip_rows as f64 - (simulated * 100.0 + 1.0)).abs() <= 2.0,
        "{tip_rows} rows for {simulated} s"
    );
    for link in ["carriage", "end_effector", "needle"] {
        let path = entities
            .keys()
            .find(|e| e.ends_with(&format!("/{link}")))
            .unwrap_or_else(|| panic!("no entity for link {link}"));
        assert!(
            path.starts_with("world/robot/base_link/"),
            "{path} mirrors the URDF tree"
        );
        assert_eq!(rec.translations(path).len(), tip_rows, "{link}");
    }

    // The trail ends where simulate --json says the tip ended.
    for i in 0..2 {
        let strips = rec.strips(&format!("{}/trail", target_path(i)));
        let last = *strips[0].1[0].last().unwrap();
        let tip = &report["results"][i]["tip_mm"];
        for k in 0..3 {
            let d = (f64::from(last[k]) - tip[k].as_f64().unwrap()).abs();
            assert!(
                d < 1e-4,
                "target {i} axis {k}: trail ends {d} mm from the tip"
            );
        }
        assert!(strips[0].1[0].len() > 100, "a trail, not a point");
    }
    assert!(
        rec.strips(&format!("{}/trail", target_path(2))).is_empty(),
        "refused: no trail"
    );

    // Scalar series on sim_time: joints and the tracking error.
    let error = rec.scalars(PLOT_TIP_ERROR);
    assert_eq!(error.len(), tip_rows, "one tracking error per logged step");
    assert!(error.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
    let inserted = rec.scalars("plots/joints/achieved/insertion_mm");
    let max = inserted.iter().map(|(_, v)| *v).fold(0.0, f64::max);
    let want = report["results"][0]["commanded"]["insertion_mm"]
        .as_f64()
        .unwrap();
    assert!(
        (max - want).abs() < 0.01,
        "insertion reaches {max} mm, commanded {want} mm"
    );

    // Events: the refusal, the needle entering and leaving, the outcomes.
    let log: Vec<String> = rec.text_log(EVENTS).into_iter().map(|(_, t)| t).collect();
    assert!(
        log.iter().any(|l| l.contains("rejected before any motion")),
        "{log:?}"
    );
    assert_eq!(
        log.iter()
            .filter(|l| l.contains("needle enters the gland"))
            .count(),
        2
    );
    assert_eq!(log.iter().filter(|l| l.contains("settled")).count(), 2);

    // Timelines.
    let timelines = rec.timelines();
    assert_eq!(timelines["target"], (1, 3));
    let (lo, hi) = timelines["sim_time"];
    assert!(lo >= 0 && (hi as f64 * 1e-9 - simulated).abs() < 0.01);
}

#[test]
fn two_runs_with_the_same_inputs_record_the_same_content_and_replay_reproduces_it() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.rrd"), dir.path().join("b.rrd"));
    record_small(&a);
    record_small(&b);
    let (ra, rb) = (read(&a).unwrap(), read(&b).unwrap());
    assert_eq!(ra.recording_id, rb.recording_id);
    let (ca, cb) = (ra.canonical_content(), rb.canonical_content());
    assert!(ca.len() > 1000);
    // The command line names the file; everything else must match.
    let strip = |c: Vec<String>| -> Vec<String> {
        c.into_iter()
            .filter(|l| !l.starts_with("run/provenance"))
            .collect()
    };
    assert_eq!(strip(ca), strip(cb));

    let out = run(&["replay", a.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["reproduced"], Value::Bool(true));
    assert_eq!(v["identical"], 3);
}

#[test]
fn a_failed_or_killed_run_leaves_no_recording_under_the_final_name() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.rrd");
    // A time step the physics refuses: the run fails after the file was opened.
    let out = run(&[
        "simulate",
        "--random",
        "1",
        "--dt-ms",
        "500",
        "--record",
        file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "left behind: {left:?}");

    let killed = dir.path().join("killed.rrd");
    let mut child = Command::new(env!("CARGO_BIN_EXE_needle-twin"))
        .args([
            "simulate",
            "--random",
            "40",
            "--record",
            killed.to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!killed.exists(), "a killed run left {}", killed.display());
}

#[test]
fn inspect_summarises_a_recording_and_refuses_other_files() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    let report = record_small(&file);
    let out = run(&["inspect", file.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let targets = v["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 3);
    for i in 0..2 {
        let want = report["results"][i]["tip_deviation_mm"].as_f64().unwrap();
        let got = targets[i]["error_mm"].as_f64().unwrap();
        // The recording holds f32 millimetres: 64 mm rounds to 4e-6 mm.
        assert!((got - want).abs() < 1e-4, "target {i}: {got} vs {want}");
    }
    assert!(targets[2]["error_mm"].is_null());
    assert!(
        v["entities"]["world/robot/gland"]["static_rows"]
            .as_u64()
            .unwrap()
            >= 1
    );

    // Not a recording, and a truncated one.
    let text = dir.path().join("not.rrd");
    std::fs::write(&text, "hello").unwrap();
    let out = run(&["inspect", text.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a complete Rerun recording"));
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.path().join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = run(&["inspect", cut.to_str().unwrap()]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains(cut.to_str().unwrap()));
}

#[test]
fn a_calibration_recording_holds_both_frames_the_markers_and_the_tre() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cal.rrd");
    let out = run(&[
        "calibrate",
        "--trials",
        "200",
        "--record",
        file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = read(&file).unwrap();
    let e = rec.entities();
    for entity in [
        "world/robot_true",
        "world/robot_estimated/stepwise",
        "world/robot_estimated/least_squares",
        "world/markers/observed",
        "world/markers/residuals",
        "world/robot_true/tre/least_squares",
    ] {
        assert!(e.contains_key(entity), "missing {entity}: {:?}", e.keys());
    }
    assert_eq!(rec.points("world/markers/observed")[0].1.len(), 12);
    assert_eq!(e["plots/tre_centre_mm/least_squares"].temporal_rows, 200);
    let out = run(&["replay", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("calibrate"));
}
