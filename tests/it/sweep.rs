//! `sweep` and `merge` (issue 20): the study's tables against the main job,
//! shards run as separate processes and merged into the unsharded file bit
//! for bit, and bad study files refused by axis and line.

use crate::common;

use common::{assert_fails, run_ok, scenario_text};
use std::path::Path;

/// A study of `points` noise values over a copy of the default scenario
/// without the notes' cases, 3 targets a point, in `dir`.
fn write_study(dir: &Path, axes: &str) -> String {
    std::fs::write(
        dir.join("base.toml"),
        scenario_text(&[("notes_cases = true", "notes_cases = false")]),
    )
    .unwrap();
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        format!("scenario = \"base.toml\"\ntargets = 3\nseed = 7\n\n[axes]\n{axes}\n"),
    )
    .unwrap();
    study.display().to_string()
}

fn csv_rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.deserialize().map(|x| x.unwrap()).collect()
}

#[test]
fn a_point_of_the_study_is_the_main_job_with_that_value_and_the_registration_error_grows_with_the_noise()
 {
    let dir = tempfile::tempdir().unwrap();
    let study = write_study(dir.path(), "\"markers.noise_mm\" = [0.5, 1.0, 2.0]");
    let out = dir.path().join("out");
    run_ok(&["sweep", &study, "--out", out.to_str().unwrap(), "--csv"]);
    let targets = csv_rows(&out.join("study.targets.csv"));
    let points = csv_rows(&out.join("study.points.csv"));
    assert_eq!(points.len(), 3);
    assert_eq!(targets.len(), 9);
    // Point 1 is noise 1.0 mm, the base scenario's own value: its rows are
    // the main job's on the base scenario with the same targets and seed.
    let main = dir.path().join("main");
    run_ok(&[
        "--scenario",
        dir.path().join("base.toml").to_str().unwrap(),
        "run",
        "--targets",
        "3",
        "--seed",
        "7",
        "--no-record",
        "--out",
        main.to_str().unwrap(),
    ]);
    let reference = csv_rows(&main.join("base-seed7.csv"));
    let ours: Vec<_> = targets.iter().filter(|r| r["point"] == "1").collect();
    assert_eq!(ours.len(), reference.len());
    for (a, b) in ours.iter().zip(&reference) {
        assert_eq!(a["markers.noise_mm"], "1.0");
        for (k, v) in b.iter() {
            assert_eq!(&a[k], v, "column {k} of target {}", b["index"]);
        }
    }
    // The fixed noise model displaces each marker by exactly noise_mm in a
    // seeded direction: the least-squares registration error is linear in
    // it to first order, so doubling the noise doubles the mean
    // registration error; the second order is of relative size noise /
    // marker spread, at most 2 / 30 here (1.98 measured: 5 % allowed). An
    // axis that did not reach the scenario would give 1.
    // The picture: one panel for the one axis, the mean line drawn in red
    // over its three values, the dots in blue.
    let png = image::open(out.join("study.png")).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), needle_twin::app::PLOT_PANEL);
    let count = |c: [u8; 3]| png.pixels().filter(|p| p.0 == c).count();
    assert!(
        count([214, 39, 40]) > 200,
        "red line pixels: {}",
        count([214, 39, 40])
    );
    let white = count([255, 255, 255]);
    assert!(white > png.pixels().len() / 2 && white < png.pixels().len() - 2000);
    let reg: Vec<f64> = points
        .iter()
        .map(|r| r["error_registration_mean_mm"].parse().unwrap())
        .collect();
    for w in reg.windows(2) {
        assert!(
            (w[1] / w[0] - 2.0).abs() < 0.1,
            "registration error {} -> {} mm",
            w[0],
            w[1]
        );
    }
}

#[test]
fn three_shards_run_apart_and_merged_are_the_unsharded_table_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let study = write_study(
        dir.path(),
        "\"markers.noise_mm\" = [0.5, 2.0]\n\"tissue.bending.random_curvature_per_m\" = { from = 0.0, to = 2.0, steps = 2 }",
    );
    let whole = dir.path().join("whole");
    run_ok(&["sweep", &study, "--out", whole.to_str().unwrap()]);
    let parts = dir.path().join("parts");
    // Separate processes, in reverse order.
    for i in [3, 1, 2] {
        run_ok(&[
            "sweep",
            &study,
            "--shard",
            &format!("{i}/3"),
            "--out",
            parts.to_str().unwrap(),
        ]);
    }
    let shard = |i: usize| {
        parts
            .join(format!("study.shard-{i}-of-3.targets.parquet"))
            .display()
            .to_string()
    };
    // Two shards are not the study.
    assert_fails(&["merge", &shard(1), &shard(3)], 2, &["missing shard 2/3"]);
    let merged = dir.path().join("merged");
    run_ok(&[
        "merge",
        &shard(2),
        &shard(3),
        &shard(1),
        "--out",
        merged.to_str().unwrap(),
    ]);
    for table in ["study.targets.parquet", "study.points.parquet", "study.png"] {
        let a = std::fs::read(whole.join(table)).unwrap();
        let b = std::fs::read(merged.join(table)).unwrap();
        assert!(a.len() > 1000, "{table}: {} bytes", a.len());
        assert!(
            a == b,
            "{table}: the merged shards differ from the unsharded table"
        );
    }
    // A shard holds its slice: points 0 and 3 of 4 in shard 1 of 3.
    let out = run_ok(&[
        "sweep",
        &study,
        "--shard",
        "1/3",
        "--out",
        dir.path().join("one").to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points: Vec<u64> = v["summary"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[0].as_u64().unwrap())
        .collect();
    assert_eq!(points, [0, 3]);
    assert_eq!(v["points"], 4);
}

#[test]
fn bad_study_files_exit_2_naming_the_axis_and_its_line_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for (axes, needles) in [
        (
            "\"markers.noise_mmm\" = [1.0]",
            vec!["line 6", "axis 'markers.noise_mmm'", "noise_mmm"],
        ),
        (
            "\"markers.noise_mm\" = [0.5]\n\"physics.dt_ms\" = []",
            vec!["line 7", "axis 'physics.dt_ms'", "has no values"],
        ),
        (
            "\"markers.noise_mm\" = [\"one\"]",
            vec!["line 6", "axis 'markers.noise_mm'", "= one"],
        ),
        (
            "\"markers.noise_mm\" = [1.0, -1.0]",
            vec!["line 6", "axis 'markers.noise_mm'", "= -1"],
        ),
        (
            "\"markers.noise_mm\" = { from = 0.0, to = 1.0 }",
            vec!["line 6", "axis 'markers.noise_mm'", "a list of values or"],
        ),
    ] {
        let study = write_study(dir.path(), axes);
        let out = dir.path().join("out");
        assert_fails(
            &["sweep", &study, "--out", out.to_str().unwrap()],
            2,
            &needles,
        );
        assert!(!out.exists(), "{axes}: something was written");
    }
    let study = write_study(dir.path(), "\"markers.noise_mm\" = [1.0]");
    assert_fails(&["sweep", &study, "--shard", "4/3"], 2, &["--shard", "I/N"]);
    assert_fails(
        &["--scenario", "assets/rigid.toml", "sweep", &study],
        2,
        &["--scenario", "names its base scenario"],
    );
    // Counts past their limits, before anything runs.
    let text = std::fs::read_to_string(&study).unwrap();
    std::fs::write(
        &study,
        text.replace("targets = 3", "targets = 18446744073709551615"),
    )
    .unwrap();
    assert_fails(&["sweep", &study], 2, &["field 'targets': at most"]);
    std::fs::write(
        &study,
        text.replace("targets = 3", "targets = 3\ntrials = 2000000"),
    )
    .unwrap();
    assert_fails(
        &["sweep", &study],
        2,
        &["2000000 trials: at most 1000000 runs"],
    );
}
