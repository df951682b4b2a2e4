//! The main job (issue 7): a small campaign end to end. Each target's total
//! error is the distance between its tip and its target; the registration,
//! control and deflection vectors add up to it exactly; the CSV, the JSON
//! summary and the recording agree; bad input exits 2 and writes nothing.

mod common;

use common::{root, run};
use needle_twin::record::read::read;
use needle_twin::record::sim::target_and_landing;
use serde_json::Value;
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

fn rows(csv: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(csv).unwrap();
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
    let out = run(&[
        "run",
        "--targets",
        "4",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    let csv = Path::new(summary["results_csv"].as_str().unwrap()).to_path_buf();
    let rows = rows(&csv);
    // The notes' four cases and the gland centre, then 4 random targets.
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
        // Total error = distance between tip and target (MRI frame).
        let d = ["x", "y", "z"]
            .iter()
            .map(|a| {
                (num(r, &format!("tip_mri_{a}_mm")) - num(r, &format!("target_mri_{a}_mm"))).powi(2)
            })
            .sum::<f64>()
            .sqrt();
        assert!((d - num(r, "error_total_mm")).abs() < 1e-9, "{label}: {d}");
        // The parts add up to the total, as vectors.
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
    // Unreachable targets say why, naming the target when it is outside the gland.
    let t4 = rows.iter().find(|r| r["label"] == "t4").unwrap();
    assert_eq!(t4["reachable"], "false");
    assert!(t4["reasons"].contains("t4") && t4["reasons"].contains("outside the gland"));
    assert!(t4["reasons"].contains("translation"), "{}", t4["reasons"]);

    // The summary's statistics come from the same rows.
    let errs: Vec<f64> = reached.iter().map(|r| num(r, "error_total_mm")).collect();
    let max = errs.iter().copied().fold(0.0, f64::max);
    assert!((summary["error_mm"]["max"].as_f64().unwrap() - max).abs() < 1e-12);
    let within2 = errs.iter().filter(|e| **e <= 2.0).count() as f64 / errs.len() as f64;
    assert!((summary["within_2_mm"].as_f64().unwrap() - within2).abs() < 1e-12);

    // The recording shows each target where the MRI has it (true robot frame)
    // and the tip where it landed: their distance is the total error.
    let rec = read(Path::new(summary["recording"].as_str().unwrap())).unwrap();
    for r in &reached {
        let i: usize = r["index"].parse::<usize>().unwrap() - 1;
        let (t, l) = target_and_landing(&rec, i);
        let (t, l) = (t.unwrap(), l.unwrap());
        let d = (0..3)
            .map(|k| f64::from(l[k] - t[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            (d - num(r, "error_total_mm")).abs() < 1e-4,
            "{}: {d}",
            r["label"]
        );
    }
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
        std::fs::read_to_string(dir.path().join(sub).join("scenario-seed20231118.csv")).unwrap()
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
            err.contains("line") || i == 2,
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
    let out = run(&[
        "run",
        "--scenario",
        file.to_str().unwrap(),
        "--out",
        outdir.to_str().unwrap(),
        "--no-record",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["targets"], 1);
    assert_eq!(v["reachable"], 0);
    let why = v["unreachable"][0][1].as_str().unwrap();
    assert!(
        why.contains("t1") && why.contains("outside the gland"),
        "{why}"
    );
}
