//! Rerun recordings (issue 6): a small run is recorded, read back with
//! Rerun's decoder and checked against what `simulate --json` said; two runs
//! give the same content; a failed or killed run leaves no file under the
//! final name; `replay` reproduces a recording; `inspect` refuses non-recordings.

use crate::common;

use common::{root, run};
use needle_twin::record::read;
use needle_twin::record::target_path;
use needle_twin::record::{EVENTS, PLOT_TIP_ERROR, TIP};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// `simulate` of two gland targets and one refused target in the rigid
/// world (what a recording holds without tissue), recorded at `file`.
fn record_small(file: &Path) -> Value {
    let scenario = common::rigid_scenario(file.parent().unwrap());
    let out = common::run_ok(&[
        "simulate",
        "--scenario",
        &scenario,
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
    let inserted = rec.scalar_series("plots/joints/achieved", 2);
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

    let out = common::run_ok(&["replay", a.to_str().unwrap(), "--json"]);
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
    // 40 targets recorded: several seconds of writing.
    let spawn_recording = || {
        Command::new(env!("CARGO_BIN_EXE_needle-twin"))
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
            .unwrap()
    };
    let wait_for = |partials: &dyn Fn() -> Vec<std::path::PathBuf>| {
        let start = std::time::Instant::now();
        while partials().is_empty() && start.elapsed() < std::time::Duration::from_secs(20) {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    };
    let mut child = spawn_recording();
    // Kill it while it writes: once its partial file (`killed.rrd.<pid>-<n>.partial`)
    // is there, and before it can finish (40 targets take several seconds).
    let partials = || -> Vec<std::path::PathBuf> {
        std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let n = p.file_name().unwrap().to_string_lossy().to_string();
                n.starts_with("killed.rrd.") && n.ends_with(".partial")
            })
            .collect()
    };
    wait_for(&partials);
    assert_eq!(partials().len(), 1, "the run writes to one partial file");
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run was still going when killed"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!killed.exists(), "a killed run left {}", killed.display());
    for p in partials() {
        std::fs::remove_file(p).unwrap();
    }

    // SIGTERM (and Ctrl-C): the run removes its partial file and exits 130.
    let mut child = spawn_recording();
    wait_for(&partials);
    assert_eq!(partials().len(), 1);
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    assert!(partials().is_empty(), "left {:?}", partials());
    assert!(!killed.exists());
}

#[test]
fn inspect_summarises_a_recording_and_refuses_other_files() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    let report = record_small(&file);
    let out = common::run_ok(&["inspect", file.to_str().unwrap(), "--json"]);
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

/// A recording cut by any number of bytes, or with any one bit flipped, is
/// refused by the reader, by `inspect` and by `replay`: Rerun's decoder
/// alone let a cut of 1 to 30 bytes and about half of all single bit flips
/// through (issue 16).
#[test]
fn a_recording_cut_or_altered_anywhere_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    record_small(&file);
    let bytes = std::fs::read(&file).unwrap();
    let n = bytes.len();
    let whole = read(&file).unwrap();
    // The digest is a property, not content: no entity of the scene.
    assert!(
        whole.entities().keys().all(|e| !e.starts_with("__")),
        "{:?}",
        whole.entities().keys().collect::<Vec<_>>()
    );
    let damaged = dir.path().join("damaged.rrd");
    let refused = |b: &[u8], what: &str| {
        std::fs::write(&damaged, b).unwrap();
        let err = match read(&damaged) {
            Ok(_) => panic!("{what}: read as a whole recording"),
            Err(e) => e.to_string(),
        };
        assert!(err.contains("damaged.rrd"), "{what}: {err}");
        err
    };
    // Every cut from 1 to 40 bytes (the stream footer is 32), then deeper.
    for cut in (1..=40).chain([100, 1000, n / 2, n - 1]) {
        refused(&bytes[..n - cut], &format!("cut by {cut}"));
    }
    // One bit flipped at 64 places spread over the file, the last byte too:
    // the content's CRC, the digest's text or Rerun's footer checksum sees it.
    for k in 0..=64 {
        let pos = (k * (n - 1)) / 64;
        let mut b = bytes.clone();
        b[pos] ^= 1 << (k % 8);
        refused(&b, &format!("bit {} of byte {pos} of {n}", k % 8));
    }
    let mut b = bytes.clone();
    b[n / 2] ^= 0x10;
    let err = refused(&b, "mid-file flip");
    assert!(err.contains("altered"), "{err}");
    for cmd in ["inspect", "replay"] {
        let out = run(&[cmd, damaged.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{cmd}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("damaged recording"), "{cmd}: {err}");
    }
    // Put back, the same bytes read again.
    std::fs::write(&damaged, &bytes).unwrap();
    assert_eq!(
        read(&damaged).unwrap().canonical_content(),
        whole.canonical_content()
    );
}

#[test]
fn a_calibration_recording_holds_both_frames_the_markers_and_the_tre() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cal.rrd");
    common::run_ok(&[
        "calibrate",
        "--trials",
        "200",
        "--record",
        file.to_str().unwrap(),
    ]);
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

    // The values read back: the per-trial TRE and FRE series give the RMS
    // that `calibrate --json` reports for the same study.
    let out = run(&["calibrate", "--trials", "200", "--json"]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rms = |xs: Vec<(Option<f64>, f64)>| {
        (xs.iter().map(|(_, x)| x * x).sum::<f64>() / xs.len() as f64).sqrt()
    };
    let ls = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == "least-squares")
        .unwrap();
    let recorded = rms(rec.scalars("plots/tre_centre_mm/least_squares"));
    let reported = ls["tre_centre_rms_mm"].as_f64().unwrap();
    assert!(
        (recorded - reported).abs() < 1e-9 * reported,
        "TRE {recorded} vs {reported}"
    );
    let recorded = rms(rec.scalars("plots/fre_mm"));
    let reported = v["fre_rms_mm"].as_f64().unwrap();
    assert!(
        (recorded - reported).abs() < 1e-9 * reported,
        "FRE {recorded} vs {reported}"
    );

    // The estimated frame is trial 0's least-squares estimate, made here again
    // from that trial's observations.
    use needle_twin::calibration::Noise;
    use needle_twin::calibration::least_squares;
    use needle_twin::calibration::study::{StudyConfig, trial_observations};
    let s =
        needle_twin::scenario::Scenario::from_file(root().join("assets/scenario.toml")).unwrap();
    let m = common::model();
    let config = StudyConfig {
        trials: 200,
        seed: s.seed,
        noise: Noise::Fixed { radius: 1e-3 },
        noisy: [true; 4],
        step: 0.010,
        methods: Vec::new(),
        targets: Vec::new(),
    };
    let obs = trial_observations(&m, &s.mri_from_robot_true(), &config, 0);
    let est = least_squares(&m, &obs).unwrap().mri_from_robot.iso;
    let entity = "world/robot_estimated/least_squares";
    let t = rec.translations(entity)[0].1;
    let want = est.translation.vector * 1e3;
    common::assert_point_mm(
        "estimated origin",
        t.map(f64::from),
        [want.x, want.y, want.z],
        1e-4,
    );
    assert!(
        (want - nalgebra::Vector3::new(2.0, -45.0, -80.0)).norm() > 0.01,
        "an estimate, not the truth"
    );
    let q = rec.rotations(entity)[0].1;
    let w = est.rotation;
    assert_rotation("estimated rotation", q, [w.i, w.j, w.k, w.w], 1e-6);
    let out = run(&["replay", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("calibrate"));
}

/// Writes a copy of `from` holding only what `replay` reads, its provenance
/// and its results, each passed through `edit` first.
fn tampered_copy(
    from: &Path,
    to: &Path,
    edit_provenance: impl Fn(&mut Value),
    edit_results: impl Fn(&mut Value),
) {
    use needle_twin::record::Recorder;
    use needle_twin::record::{PROVENANCE, RESULTS};
    let rec = read(from).unwrap();
    let mut provenance: Value = serde_json::from_str(&rec.document(PROVENANCE).unwrap()).unwrap();
    let mut results: Value = serde_json::from_str(&rec.document(RESULTS).unwrap()).unwrap();
    edit_provenance(&mut provenance);
    edit_results(&mut results);
    let mut out = Recorder::create(to, rec.recording_id.as_deref().unwrap()).unwrap();
    out.document(PROVENANCE, &provenance.to_string(), "text/plain");
    out.document(RESULTS, &results.to_string(), "text/plain");
    out.finish().unwrap();
}

#[test]
fn replay_says_no_when_the_recorded_tips_or_the_recorded_physics_do_not_match() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    record_small(&file);
    let replay = |f: &Path| {
        let out = run(&["replay", f.to_str().unwrap(), "--json"]);
        let v: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
        (
            out.status.code(),
            v,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // The untouched copy reproduces: the copy itself changes nothing.
    let same = dir.path().join("same.rrd");
    tampered_copy(&file, &same, |_| {}, |_| {});
    let (code, v, err) = replay(&same);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["identical"], 3);
    // Two tips measured and reproduced; the refused target has none in
    // either run, and the text counts it apart ("3 of 3 reproduced" read as
    // if three had run).
    assert_eq!(
        (v["tips_both"].as_u64(), v["tips_identical"].as_u64()),
        (Some(2), Some(2))
    );
    let text = run(&["replay", same.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains(
            "2 of 2 measured tips reproduced bit for bit (1 of 3 targets gave no tip in either run)"
        ),
        "{text}"
    );

    // One recorded tip moved by 1 nm: that target no longer matches.
    let moved = dir.path().join("moved.rrd");
    tampered_copy(
        &file,
        &moved,
        |_| {},
        |r| {
            let x = r["tips_m"][1][0].as_f64().unwrap();
            r["tips_m"][1][0] = serde_json::json!(x + 1e-9);
        },
    );
    let (code, v, err) = replay(&moved);
    assert_eq!(code, Some(1), "{v}");
    assert!(err.contains("did not reproduce"), "{err}");
    assert_eq!(v["reproduced"], Value::Bool(false));
    assert_eq!(v["identical"], 2);
    let d = v["max_difference_mm"].as_f64().unwrap();
    assert!((d - 1e-6).abs() < 1e-9, "largest difference {d} mm");

    // The recorded physics changed. Half the time step: the same targets
    // settle, their joints on the same f32 values or a rounding off them
    // (here one tip bit for bit, the other 5e-24 mm off: the f32 noise of
    // a zero rotation), and the replay, which asks for every bit, says no
    // all the same. A motor 100 times softer sags by
    // g / k, about 1 mm, past the 0.1 mm the integral action may correct:
    // it holds still with the integral at its limit, and the tips land
    // about g / k - 0.1 mm (0.88 mm) off the recorded ones, below the whole
    // g / k = 0.98 mm (0.90 mm measured at 2 ms and one solver iteration:
    // the softer rotation settles within its band 0.03 deg further off).
    // The controller without integral action sags by g / k (8.5 um) and
    // never meets the 0.1 um settling band: the replay uses the recorded
    // controller, so no tip either.
    for (name, edit, moved, mismatched, identical) in [
        ("half-dt", ("sim", "dt_s", 0.5), 1, 0, 2),
        ("softer", ("sim", "stiffness", 0.01), 2, 0, 1),
        ("no-integral", ("control", "integral_gain", 0.0), 0, 2, 1),
    ] {
        let f = dir.path().join(format!("{name}.rrd"));
        tampered_copy(
            &file,
            &f,
            |p| {
                let x = p[edit.0][edit.1].as_f64().unwrap();
                p[edit.0][edit.1] = serde_json::json!(x * edit.2);
            },
            |_| {},
        );
        let (code, v, _) = replay(&f);
        assert_eq!(code, Some(1), "{name}: {v}");
        assert_eq!(v["reproduced"], Value::Bool(false), "{name}");
        // The refused target still matches (no tip either way), and so
        // may a tip whose joints settled on the same f32 values.
        assert_eq!(v["identical"], identical, "{name}: {v}");
        assert_eq!(v["mismatched"], mismatched, "{name}: {v}");
        let both = v["tips_both"].as_u64().unwrap();
        assert_eq!(
            both - v["tips_identical"].as_u64().unwrap(),
            moved,
            "{name}: {v}"
        );
        let d = v["max_difference_mm"].as_f64().unwrap();
        assert_eq!(d > 0.0, moved > 0, "{name}: {v}");
        if name == "softer" {
            assert!((0.5..0.98).contains(&d), "{name}: {d} mm");
        }
    }

    // A tip recorded where none was measured is a mismatch, not a match.
    let extra = dir.path().join("extra.rrd");
    tampered_copy(
        &file,
        &extra,
        |_| {},
        |r| {
            r["tips_m"][2] = serde_json::json!([0.0, 0.0, 0.0]);
        },
    );
    let (code, v, _) = replay(&extra);
    assert_eq!(code, Some(1), "{v}");
    assert_eq!(v["mismatched"], 1);
}

/// Asserts two unit quaternions `[x, y, z, w]` are the same rotation (either sign).
#[track_caller]
fn assert_rotation(what: &str, got: [f32; 4], want: [f64; 4], tol: f64) {
    let d = |s: f64| {
        (0..4)
            .map(|k| (f64::from(got[k]) - s * want[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let err = d(1.0).min(d(-1.0));
    assert!(err <= tol, "{what}: got {got:?}, expected {want:?}");
}

#[test]
fn the_recorded_links_sit_where_the_joints_put_them_and_the_robot_where_the_registration_does() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.rrd");
    record_small(&file);
    let rec = read(&file).unwrap();
    let (s45, c45) = (45f64.to_radians().sin(), 45f64.to_radians().cos());

    // The robot in the scanner: t = (2, -45, -80) mm, R = Rz(90) Ry(15), whose
    // quaternion is qz(90) qy(15) = (-s45 s7.5, c45 s7.5, s45 c7.5, c45 c7.5).
    let (s7, c7) = (7.5f64.to_radians().sin(), 7.5f64.to_radians().cos());
    let robot = "world/robot";
    let t = rec.translations(robot);
    assert_eq!(t.len(), 1, "one static placement");
    assert_eq!(t[0].0, None, "static");
    for (k, want) in [2.0, -45.0, -80.0].into_iter().enumerate() {
        common::assert_close(
            &format!("robot origin {k} mm"),
            f64::from(t[0].1[k]),
            want,
            1e-5,
        );
    }
    assert_rotation(
        "robot in the scanner",
        rec.rotations(robot)[0].1,
        [-s45 * s7, c45 * s7, s45 * c7, c45 * c7],
        1e-6,
    );

    // Each link relative to its parent, at the step where each target's
    // insertion peaks (the settled pose), by hand from the URDF: carriage
    // (0, 0, translation); end effector turned by the rotation about z; the
    // needle's frame at its tip, `insertion` along its 45-degree axis.
    let link = |name: &str| {
        rec.entities()
            .into_keys()
            .find(|e| e.ends_with(&format!("/{name}")))
            .unwrap()
    };
    let (carriage, ee, needle) = (link("carriage"), link("end_effector"), link("needle"));
    let insertion = rec.scalar_series("plots/joints/achieved", 2);
    // (target, translation mm, rotation deg, insertion mm): the gland centre
    // (50, 0, 64.142) and (40, -10, 70), IK by hand: rho = |(x, y)|,
    // d = rho / sin 45, translation z - rho, rotation atan2(y, x).
    let rho2 = 40f64.hypot(10.0);
    let cases = [
        (0, 64.142 - 50.0, 0.0, 50.0 / s45),
        (
            1,
            70.0 - rho2,
            (-10f64).atan2(40.0).to_degrees(),
            rho2 / s45,
        ),
    ];
    // The two runs follow each other: split the series where the first
    // withdrawal ends (insertion back under 1 mm after a deep one).
    let split = insertion
        .iter()
        .position({
            let mut deep = false;
            move |(_, v)| {
                deep |= *v > 10.0;
                deep && *v < 1.0
            }
        })
        .unwrap();
    for (i, t_mm, r_deg, d_mm) in cases {
        let window = if i == 0 {
            &insertion[..split]
        } else {
            &insertion[split..]
        };
        let (at, peak) = window
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        common::assert_close(&format!("target {i} peak insertion mm"), peak, d_mm, 1e-3);
        let at_step = |rows: Vec<(Option<f64>, [f32; 3])>| {
            rows.into_iter().find(|(t, _)| *t == at).unwrap().1
        };
        let c = at_step(rec.translations(&carriage));
        common::assert_point_mm(
            &format!("target {i} carriage"),
            c.map(f64::from),
            [0.0, 0.0, t_mm],
            1e-3,
        );
        let n = at_step(rec.translations(&needle));
        common::assert_point_mm(
            &format!("target {i} needle tip in the end effector"),
            n.map(f64::from),
            [d_mm * s45, 0.0, d_mm * c45],
            1e-3,
        );
        let half = r_deg.to_radians() / 2.0;
        let q_ee = rec
            .rotations(&ee)
            .into_iter()
            .find(|(t, _)| *t == at)
            .unwrap()
            .1;
        assert_rotation(
            &format!("target {i} end effector"),
            q_ee,
            [0.0, 0.0, half.sin(), half.cos()],
            1e-5,
        );
        let q_needle = rec
            .rotations(&needle)
            .into_iter()
            .find(|(t, _)| *t == at)
            .unwrap()
            .1;
        let p = 22.5f64.to_radians();
        assert_rotation(
            &format!("target {i} needle"),
            q_needle,
            [0.0, p.sin(), 0.0, p.cos()],
            1e-5,
        );
    }
}

#[test]
fn a_recording_path_that_is_not_utf8_is_recorded_not_a_panic() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let file = dir
        .path()
        .join(std::ffi::OsStr::from_bytes(b"latin-\xe9.rrd"));
    let out = Command::new(env!("CARGO_BIN_EXE_needle-twin"))
        .args(["simulate", "--target", "50,0,64.142", "--record"])
        .arg(&file)
        .current_dir(root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(file.exists());
}

/// The rows of a Parquet table, as Arrow.
fn parquet_rows(path: &Path) -> (arrow_array::RecordBatch, Option<String>) {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let b = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).unwrap()).unwrap();
    let id = b
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .and_then(|kv| kv.iter().find(|k| k.key == "needle-twin.recording"))
        .and_then(|k| k.value.clone());
    let batches: Vec<_> = b.build().unwrap().map(|r| r.unwrap()).collect();
    (
        arrow_select::concat::concat_batches(&batches[0].schema(), &batches).unwrap(),
        id,
    )
}

/// `inspect --export DIR` (issue 30): the series as three Parquet tables
/// that agree with what the run reported: target 1's landing row is where
/// simulate said its tip landed (to the f32 of the recording, 1e-4 mm), the event table holds the events inspect counts,
/// every table names the recording's id; a folder that cannot be made
/// leaves no table and exits 2.
#[test]
fn inspect_exports_the_series_as_parquet_tables_that_agree_with_the_run() {
    use arrow_array::{Array, Float64Array, StringArray};
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("small.rrd");
    let sim = record_small(&rrd);
    let out = dir.path().join("tables");
    let v: Value = serde_json::from_slice(
        &common::run_ok(&[
            "inspect",
            rrd.to_str().unwrap(),
            "--export",
            out.to_str().unwrap(),
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    assert_eq!(v["exported"].as_array().unwrap().len(), 3);
    let id = v["recording_id"].as_str().unwrap().to_string();
    let (motion, mid) = parquet_rows(&out.join("small.motion.parquet"));
    assert_eq!(mid.as_deref(), Some(id.as_str()));
    let col = |b: &arrow_array::RecordBatch, n: &str| b.column_by_name(n).unwrap().clone();
    let entity = col(&motion, "entity");
    let entity = entity.as_any().downcast_ref::<StringArray>().unwrap();
    let (x, y, z) = (col(&motion, "x"), col(&motion, "y"), col(&motion, "z"));
    let f = |c: &arrow_array::ArrayRef| c.as_any().downcast_ref::<Float64Array>().unwrap().clone();
    let (x, y, z) = (f(&x), f(&y), f(&z));
    // Target 1's landing point (robot frame, under world/robot) is where
    // simulate said its tip landed.
    let landed_entity = format!("{}/landed", target_path(0));
    let row = (0..motion.num_rows())
        .find(|&i| entity.value(i) == landed_entity)
        .expect("target 1's landing in the motion table");
    let tip = sim["results"][0]["tip_mm"].as_array().unwrap();
    for (k, c) in [&x, &y, &z].iter().enumerate() {
        let want = tip[k].as_f64().unwrap();
        assert!(
            (c.value(row) - want).abs() < 1e-4,
            "tip {k}: {} vs {want}",
            c.value(row)
        );
    }
    assert!(
        (0..motion.num_rows()).any(|i| entity.value(i) == TIP),
        "the tip's trail"
    );
    let (events, eid) = parquet_rows(&out.join("small.events.parquet"));
    assert_eq!(eid.as_deref(), Some(id.as_str()));
    let logged = v["entities"][EVENTS]["temporal_rows"].as_u64().unwrap();
    let ev_entity = col(&events, "entity");
    let ev_entity = ev_entity.as_any().downcast_ref::<StringArray>().unwrap();
    let n = (0..events.num_rows())
        .filter(|&i| ev_entity.value(i) == EVENTS)
        .count();
    assert_eq!(n as u64, logged);
    let (scalars, _) = parquet_rows(&out.join("small.scalars.parquet"));
    assert!(scalars.num_rows() > 100 && col(&scalars, "value").null_count() == 0);
    // A folder under a file cannot be made: exit 2, nothing written.
    let blocked = dir.path().join("file");
    std::fs::write(&blocked, "x").unwrap();
    let bad = blocked.join("sub");
    common::assert_fails(
        &[
            "inspect",
            rrd.to_str().unwrap(),
            "--export",
            bad.to_str().unwrap(),
        ],
        2,
        &["export folder"],
    );
}
