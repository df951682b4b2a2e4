//! The library's doors that the Python package (`python/`) stands on: the
//! batched `fk` and `ik`, a scenario changed field by field, the main job
//! without its files and a recording's time series. Each answers what the
//! one-target command or the file-writing job answers for the same input.

use crate::common::{self, assert_close, run_ok};
use needle_twin::app::{self, FkRequest, IkRequest, Inputs, RunRequest};
use needle_twin::collision::Constraint;
use needle_twin::report::TargetRow;
use needle_twin::scenario::{GivenFrame, Scenario, ScenarioError};

fn inputs() -> Inputs {
    Inputs {
        scenario: Some(common::root().join("assets/scenario.toml")),
        ..Default::default()
    }
}

/// Targets about the default gland (robot frame; its centre is near
/// (32, 0, 31) mm) that show every verdict: inside, at its edge, behind
/// the end effector, beyond the translation's travel and out of reach.
const ROBOT_TARGETS: [[f64; 3]; 7] = [
    [32.0, 0.0, 31.0],
    [40.0, 10.0, 25.0],
    [20.0, -12.0, 40.0],
    [10.0, 0.0, 5.0],
    [0.0, 0.0, 0.0],
    [80.0, 30.0, -10.0],
    [35.0, 3.0, 120.0],
];

#[test]
fn ik_batch_answers_each_target_as_ik_answers_it_alone() {
    let mri = [[2.0, 19.9, -31.0], [0.0, 0.0, -60.0], [-15.0, 25.0, -45.0]];
    for (frame, targets) in [
        (GivenFrame::Robot, &ROBOT_TARGETS[..]),
        (GivenFrame::Mri, &mri[..]),
    ] {
        let batch = app::ik_batch(&inputs(), targets, frame, None).unwrap();
        let mut verdicts = [false; 2];
        for (i, t) in targets.iter().enumerate() {
            let one = app::ik(
                &inputs(),
                &IkRequest {
                    x: t[0],
                    y: t[1],
                    z: t[2],
                    frame,
                    registration: None,
                },
            )
            .unwrap();
            let what = format!("{frame:?} target {t:?}");
            assert_eq!(batch.target_robot_mm[i], one.target_robot_mm, "{what}");
            assert_eq!(
                batch.joints[i],
                [one.translation_mm, one.rotation_deg, one.insertion_mm],
                "{what}"
            );
            assert_eq!(batch.reachable[i], one.reachable, "{what}");
            assert_eq!(batch.in_gland[i], one.in_gland, "{what}");
            // The bits name the same constraints as the report's reasons.
            let bits: Vec<Constraint> = Constraint::ALL
                .into_iter()
                .enumerate()
                .filter(|(k, _)| batch.reasons[i] & (1 << k) != 0)
                .map(|(_, c)| c)
                .collect();
            let mut named: Vec<Constraint> = one.reasons.iter().map(|r| r.constraint).collect();
            named.dedup();
            assert_eq!(bits, named, "{what}");
            verdicts[usize::from(one.reachable)] = true;
        }
        if frame == GivenFrame::Robot {
            assert_eq!(verdicts, [true, true], "the targets show both verdicts");
        }
    }
}

#[test]
fn fk_batch_puts_the_tip_where_fk_does_to_rounding_and_where_the_45_degree_needle_points() {
    let q = [
        [0.0, 0.0, 50.0],
        [10.0, 30.0, 45.0],
        [-5.5, -120.0, 80.25],
        [200.0, 0.0, 10.0],
    ];
    let batch = app::fk_batch(&inputs(), &q).unwrap();
    for (i, &[t, r, d]) in q.iter().enumerate() {
        let one = app::fk(
            &inputs(),
            &FkRequest {
                translation_mm: t,
                rotation_deg: r,
                insertion_mm: d,
            },
        )
        .unwrap();
        // The batch is the closed form `ik` inverts; `fk`'s report walks the
        // URDF's frame graph. They agree to rounding.
        common::assert_point_mm(&format!("q {:?}", q[i]), batch.tip_mm[i], one.tip_mm, 1e-12);
        assert_eq!(batch.within_limits[i], one.within_limits, "q {:?}", q[i]);
    }
    // By hand: 50 mm along a needle at 45 degrees in the x-z plane.
    let s = 50.0 / 2f64.sqrt();
    common::assert_point_mm("tip at 50 mm", batch.tip_mm[0], [s, 0.0, s], 1e-9);
    assert!(
        !batch.within_limits[3],
        "200 mm of translation is beyond the URDF's travel"
    );
}

#[test]
fn a_batch_refuses_a_non_finite_value_by_row_and_column_and_a_registration_for_robot_targets() {
    let e = app::ik_batch(
        &inputs(),
        &[[0.0; 3], [1.0, f64::NAN, 0.0]],
        GivenFrame::Robot,
        None,
    )
    .unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert_eq!(
        e.to_string(),
        "argument points: row 1, column 1: NaN is not a finite number"
    );
    let e = app::fk_batch(&inputs(), &[[f64::INFINITY, 0.0, 0.0]]).unwrap_err();
    assert!(e.to_string().contains("argument q: row 0, column 0"), "{e}");
    let reg = common::root().join("assets/observations.csv");
    let e = app::ik_batch(&inputs(), &[[0.0; 3]], GivenFrame::Robot, Some(&reg)).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("argument registration: maps MRI targets"),
        "{e}"
    );
}

#[test]
fn a_scenario_field_set_by_name_is_checked_as_the_file_checks_it() {
    let base = Scenario::from_file(common::root().join("assets/scenario.toml")).unwrap();
    let set = base
        .with_field("markers.noise_mm", toml::Value::Float(2.0))
        .unwrap();
    assert_eq!(set.markers.noise_mm, 2.0);
    assert_eq!(base.markers.noise_mm, 1.0, "the base is left as it was");
    assert_eq!(
        set.path, base.path,
        "relative paths still resolve from the file's folder"
    );
    // An integer where the field is a float, as a notebook writes `2`.
    let int = base
        .with_field("markers.noise_mm", toml::Value::Integer(2))
        .unwrap();
    assert_eq!(int.markers.noise_mm, 2.0);
    // Out of its range: the field named, with no line (it is not in the file).
    match base.with_field("markers.noise_mm", toml::Value::Float(-2.0)) {
        Err(ScenarioError::Invalid(needle_twin::problem::Located {
            field,
            line,
            problem,
            ..
        })) => {
            assert_eq!(field.as_deref(), Some("markers.noise_mm"));
            assert_eq!(line, None);
            assert!(problem.starts_with("must be from 0 to 100 mm"), "{problem}");
        }
        other => panic!("expected the field refused, got {other:?}"),
    }
    // A field the scenario does not have, and a value where a section is.
    let e = base
        .with_field("markers.no_such_field", toml::Value::Float(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("markers.no_such_field") && e.contains("no_such_field"),
        "{e}"
    );
    let e = base
        .with_field("seed.x", toml::Value::Integer(1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("'seed' is a value, not a section"), "{e}");
}

#[test]
fn the_main_job_without_files_gives_the_rows_run_writes() {
    let dir = tempfile::tempdir().unwrap();
    let req = RunRequest {
        targets: Some(3),
        seed: Some(7),
        ..Default::default()
    };
    let bar = indicatif::ProgressBar::hidden();
    let (summary, rows) = app::results(&inputs(), &req, &bar).unwrap();
    assert!(summary.results_csv.is_none() && summary.recording.is_none());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    let written = app::run(
        &inputs(),
        &RunRequest {
            out: Some(dir.path().to_path_buf()),
            no_record: true,
            ..req
        },
        &bar,
    )
    .unwrap();
    let csv = written.results_csv.clone().unwrap();
    let read: Vec<TargetRow> = crate::common::csv_reader(&csv)
        .deserialize()
        .map(Result::unwrap)
        .collect();
    assert_eq!(rows, read, "the rows equal the CSV's, every number exactly");
    assert_eq!(summary.inserted, written.inserted);
    assert_eq!(summary.error_mm, written.error_mm);
    assert!(
        summary.inserted >= 3,
        "the three random targets are inserted"
    );
}

#[test]
fn a_recordings_series_are_the_viewers_plots_in_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("s.rrd");
    let scenario = dir.path().join("s.toml");
    common::write_scenario(&scenario, &[]);
    run_ok(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "simulate",
        "--target",
        "32,0,31",
        "--record",
        rrd.to_str().unwrap(),
    ]);
    let r = needle_twin::record::read(&rrd).unwrap();
    let series = r.series();
    let of = |entity: &str, kind: &str| {
        series
            .iter()
            .find(|s| s.entity == entity && s.kind == kind)
            .unwrap_or_else(|| panic!("no {kind} series at {entity}"))
    };
    let tissue = of(needle_twin::record::PLOT_TISSUE, "scalars");
    let tip = of(needle_twin::record::TIP, "points");
    // One row per logged step in each, both series of the plot in each row.
    assert_eq!(tissue.time_s.len(), tip.time_s.len());
    assert!(tissue.values.iter().all(|v| v.len() == 2));
    assert!(tissue.time_s.windows(2).all(|w| w[0] <= w[1]));
    // The rows are the recording's own: the same as its per-entity reader's.
    let direct = r.scalar_series(needle_twin::record::PLOT_TISSUE, 0);
    assert_eq!(direct.len(), tissue.values.len());
    for ((t, v), (dt, dv)) in tissue.time_s.iter().zip(&tissue.values).zip(&direct) {
        assert_eq!((t, v[0]), (dt, *dv));
    }
    let peak = tissue.values.iter().map(|v| v[0]).fold(0.0, f64::max);
    assert!(peak > 0.1, "the needle meets tissue: peak force {peak} N");
    let events = of(needle_twin::record::EVENTS, "text");
    assert!(
        events.text.iter().any(|e| e.contains("puncture")),
        "{:?}",
        events.text
    );
    assert_close("first logged step", tissue.time_s[0].unwrap(), 0.0, 0.011);
}
