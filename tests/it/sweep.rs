//! `sweep` and `merge` (issue 20): the study's tables against the main job,
//! shards run as separate processes and merged into the unsharded file bit
//! for bit, shards killed part-way resumed from their journals (issue 33),
//! and bad study files refused by axis and line.

use crate::common;

use common::{assert_fails, run_ok};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::SystemTime;

/// A study of `points` noise values over a copy of the default scenario
/// without the notes' cases, 3 targets a point, in `dir`.
fn write_study(dir: &Path, axes: &str) -> String {
    common::write_scenario(
        dir.join("base.toml"),
        &[("notes_cases = true", "notes_cases = false")],
    );
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        format!("scenario = \"base.toml\"\ntargets = 3\nseed = 7\n\n[axes]\n{axes}\n"),
    )
    .unwrap();
    study.display().to_string()
}

/// Two marker noises by two curvatures: a study of four points.
const FOUR_POINTS: &str = "\"markers.noise_mm\" = [0.5, 2.0]\n\"tissue.bending.random_curvature_per_m\" = { from = 0.0, to = 2.0, steps = 2 }";

/// The study's tables and plot in `merged` equal those in `whole` byte for
/// byte (each a real file, over a kilobyte); `what` names the merged side.
#[track_caller]
fn assert_same_tables(whole: &Path, merged: &Path, what: &str) {
    for table in ["study.targets.parquet", "study.points.parquet", "study.png"] {
        let a = std::fs::read(whole.join(table)).unwrap();
        let b = std::fs::read(merged.join(table)).unwrap();
        assert!(a.len() > 1000, "{table}: {} bytes", a.len());
        assert!(a == b, "{table}: {what} differ from the unsharded study");
    }
}

/// The points a `sweep --json` report lists, in its order.
fn summary_points(report: &serde_json::Value) -> Vec<u64> {
    report["summary"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[0].as_u64().unwrap())
        .collect()
}

fn csv_rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = crate::common::csv_reader(path);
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
    let reference = csv_rows(&crate::common::only_file(&main, ".csv"));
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
    // The picture: one column for the one axis, the error panel above its
    // parts' and the reached fraction's; the mean lines drawn in red over
    // its three values, the error's p95 in orange, the dots in blue.
    let png = image::open(out.join("study.png")).unwrap().to_rgb8();
    let (w, h) = needle_twin::app::PLOT_PANEL;
    assert_eq!(png.dimensions(), (w, 3 * h));
    let count = |c: [u8; 3]| png.pixels().filter(|p| p.0 == c).count();
    for (name, colour) in [("red", [214, 39, 40]), ("orange", [255, 127, 14])] {
        assert!(count(colour) > 200, "{name} line pixels: {}", count(colour));
    }
    // Red in the bottom panel too: the reached fraction's line; and the
    // registration part's green in the middle one.
    let red_rows_below = png
        .enumerate_pixels()
        .filter(|(_, y, p)| *y >= 2 * h && p.0 == [214, 39, 40])
        .count();
    let green_middle = png
        .enumerate_pixels()
        .filter(|(_, y, p)| (h..2 * h).contains(y) && p.0 == [44, 160, 44])
        .count();
    assert!(green_middle > 100, "green in the middle: {green_middle}");
    assert!(red_rows_below > 100, "red below: {red_rows_below}");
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
    let study = write_study(dir.path(), FOUR_POINTS);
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
    assert_same_tables(&whole, &merged, "the merged shards");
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
    let points = summary_points(&v);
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

/// The robot as a design axis (issue 30): a study over the needle angle
/// reaches, at each angle, the fraction of the gland `reach` finds on the
/// same overridden robot. With exact markers (noise 0) the study plans in
/// the true frame, as `reach` does; its 200 targets are a binomial sample
/// of reach's fraction p, so they agree within 4 sqrt(p (1 - p) / 200)
/// (and reach's own 200,000 samples, 0.005). At 35 degrees about a fifth of
/// the gland is out of reach: a study or a `reach` that ignored the
/// override would report all of it.
#[test]
fn a_study_over_the_needle_angle_reaches_what_reach_finds_on_each_robot() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::rigid_scenario_text(&[("notes_cases = true", "notes_cases = false")]);
    std::fs::write(dir.path().join("base.toml"), &base).unwrap();
    let study = dir.path().join("angle.toml");
    std::fs::write(
        &study,
        "scenario = \"base.toml\"\ntargets = 200\nseed = 11\n\n[set]\n\"markers.noise_mm\" = 0.0\n\n\
         [axes]\n\"robot.needle_angle_deg\" = [35.0, 40.0, 55.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    run_ok(&[
        "sweep",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--csv",
    ]);
    let points = csv_rows(&out.join("angle.points.csv"));
    assert_eq!(points.len(), 3);
    let mut fractions = Vec::new();
    for p in &points {
        let angle = &p["robot.needle_angle_deg"];
        let targets: f64 = p["targets"].parse().unwrap();
        let inserted: f64 = p["inserted"].parse().unwrap();
        let scenario = dir.path().join(format!("a{angle}.toml"));
        std::fs::write(
            &scenario,
            format!("{base}\n[robot]\nneedle_angle_deg = {angle}\n"),
        )
        .unwrap();
        let v: serde_json::Value = serde_json::from_slice(
            &run_ok(&[
                "--scenario",
                scenario.to_str().unwrap(),
                "reach",
                "--samples",
                "200000",
                "--json",
            ])
            .stdout,
        )
        .unwrap();
        let reach = v["fraction"]["value"].as_f64().unwrap();
        let study = inserted / targets;
        let tol = 4.0 * (reach * (1.0 - reach) / targets).sqrt() + 0.005;
        assert!(
            (study - reach).abs() <= tol,
            "{angle} deg: the study inserted {study} of its targets, reach finds {reach} (tolerance {tol})"
        );
        fractions.push(reach);
    }
    // The override bites: the narrower needle angle loses part of the gland.
    assert!(fractions[0] < 0.9 && fractions[2] > 0.99, "{fractions:?}");
}

/// A run of an overridden robot writes that robot beside its results, and
/// the file makes the run again: the same scenario without `[robot]` but
/// with `--urdf` set to it gives the same CSV byte for byte.
#[test]
fn a_run_writes_its_overridden_robot_and_that_urdf_makes_the_run_again() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::rigid_scenario_text(&[]);
    let with = dir.path().join("with.toml");
    std::fs::write(
        &with,
        format!("{base}\n[robot]\nneedle_angle_deg = 40.0\nend_effector_radius_mm = 14.0\n"),
    )
    .unwrap();
    let out = dir.path().join("a");
    let v: serde_json::Value = serde_json::from_slice(
        &run_ok(&[
            "--scenario",
            with.to_str().unwrap(),
            "run",
            "--targets",
            "3",
            "--no-record",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    let urdf = v["robot_urdf"]
        .as_str()
        .expect("the overridden robot's URDF")
        .to_string();
    let check = String::from_utf8(run_ok(&["check", &urdf]).stdout).unwrap();
    assert!(
        check.contains("needle angle 40.000 deg")
            && check.contains("end effector diameter 28.000 mm"),
        "{check}"
    );
    // The same run from the written URDF, the scenario without [robot]: the
    // files are named by the scenario, so it gets one of the same stem.
    let again_dir = dir.path().join("b");
    std::fs::create_dir(&again_dir).unwrap();
    let plain = again_dir.join("with.toml");
    std::fs::write(&plain, &base).unwrap();
    let out_b = dir.path().join("b-out");
    run_ok(&[
        "--scenario",
        plain.to_str().unwrap(),
        "--urdf",
        &urdf,
        "run",
        "--targets",
        "3",
        "--no-record",
        "--out",
        out_b.to_str().unwrap(),
    ]);
    // The rows, after the line naming the run (the two scenarios' texts
    // differ, and so their run ids).
    let rows = |dir: &std::path::Path| {
        let text = std::fs::read_to_string(crate::common::only_file(dir, ".csv")).unwrap();
        text.split_once('\n').unwrap().1.to_string()
    };
    assert!(
        rows(&out) == rows(&out_b),
        "the run from the written URDF differs"
    );
    let urdfs = std::fs::read_dir(&out_b)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "urdf")
        })
        .count();
    assert_eq!(urdfs, 0, "no overrides, no URDF written");
}

/// The points done in a journal folder (their point table in place), each
/// with the identity of its file: inode and modification time, which a
/// point computed again would change.
fn journal_points(journal: &Path) -> BTreeMap<usize, (u64, SystemTime)> {
    use std::os::unix::fs::MetadataExt;
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(journal).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(p) = name
            .strip_prefix("point-")
            .and_then(|n| n.strip_suffix(".points.parquet"))
        else {
            continue;
        };
        let meta = e.metadata().unwrap();
        out.insert(p.parse().unwrap(), (meta.ino(), meta.modified().unwrap()));
    }
    out
}

/// Files a killed run left half-written in `journal`.
fn partials(journal: &Path) -> Vec<String> {
    std::fs::read_dir(journal)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".partial"))
        .collect()
}

/// `needle-twin args` started in the background.
fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_needle-twin"))
        .args(args)
        .current_dir(common::root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Waits (up to 120 s) until `ready` holds, while `child` runs.
fn wait_until(child: &mut Child, what: &str, ready: impl Fn() -> bool) {
    let start = std::time::Instant::now();
    while !ready() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before {what}"
        );
        assert!(start.elapsed().as_secs() < 120, "waited 120 s for {what}");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

/// SIGTERM to `child`, as Slurm and Kubernetes send it first; its exit code.
fn terminate(mut child: Child) -> Option<i32> {
    let sent = Command::new("sh")
        .args(["-c", &format!("kill -TERM {}", child.id())])
        .status()
        .unwrap();
    assert!(sent.success());
    child.wait().unwrap().code()
}

#[test]
fn a_shard_killed_or_terminated_part_way_resumes_where_it_stopped_and_merges_to_the_unsharded_tables()
 {
    let dir = tempfile::tempdir().unwrap();
    // 16 points of 8 targets: shard 1/2 runs the even ones, shard 2/2 the
    // odd ones. A point (8 insertions, about 0.1 s here) is long against
    // the 2 ms the test polls at, so a signal sent once a point is seen
    // lands with most of the shard's 8 points still to run.
    let study = write_study(
        dir.path(),
        "\"markers.noise_mm\" = [0.5, 1.0, 1.5, 2.0]\n\"tissue.bending.random_curvature_per_m\" = { from = 0.0, to = 2.0, steps = 4 }",
    );
    let text = std::fs::read_to_string(&study).unwrap();
    std::fs::write(&study, text.replace("targets = 3", "targets = 8")).unwrap();
    let evens: Vec<usize> = (0..16).step_by(2).collect();
    let whole = dir.path().join("whole");
    run_ok(&["sweep", &study, "--out", whole.to_str().unwrap()]);
    let parts = dir.path().join("parts");
    let out = parts.to_str().unwrap();
    let shard = |i: usize| format!("{out}/study.shard-{i}-of-2.targets.parquet");
    let journal = parts.join("study.shard-1-of-2.journal");
    let args = ["sweep", &study, "--shard", "1/2", "--out", out];

    // SIGKILL as soon as the first point is done: nothing is cleaned up.
    let mut child = spawn(&args);
    wait_until(&mut child, "its first point", || {
        !journal_points(&journal).is_empty()
    });
    child.kill().unwrap();
    child.wait().unwrap();
    let killed = journal_points(&journal);
    assert!(
        (1..evens.len() - 1).contains(&killed.len()),
        "points done at the kill: {killed:?}"
    );
    assert!(
        !Path::new(&shard(1)).exists(),
        "a killed shard wrote its tables"
    );

    // Shard 2/2 stopped by SIGTERM once its first point is in, then run
    // to its end with another robot description (the same URDF with a
    // comment more): the journal's points were not computed with it, so
    // they are computed again, every one.
    let other = parts.join("study.shard-2-of-2.journal");
    let mut child = spawn(&["sweep", &study, "--shard", "2/2", "--out", out]);
    wait_until(&mut child, "its first point", || {
        !journal_points(&other).is_empty()
    });
    assert_eq!(terminate(child), Some(130), "SIGTERM's exit code");
    assert!(partials(&other).is_empty(), "{:?}", partials(&other));
    assert!(!journal_points(&other).is_empty());
    let urdf = dir.path().join("robot.urdf");
    std::fs::write(&urdf, common::urdf_text() + "<!-- another file -->\n").unwrap();
    let urdf = urdf.to_str().unwrap();
    let again = &[
        "--urdf", urdf, "sweep", &study, "--shard", "2/2", "--out", out, "--json",
    ];
    let done = run_ok(again);
    let v: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    assert_eq!(v["resumed"].as_u64(), Some(0));
    assert_eq!(v["computed"].as_u64(), Some(8));
    let said = String::from_utf8_lossy(&done.stderr);
    assert!(
        said.contains("another study, program build or robot"),
        "{said}"
    );

    // The merge refuses the stopped shard 1/2 and names its missing points.
    let missing: Vec<String> = evens
        .iter()
        .filter(|p| !killed.contains_key(p))
        .map(|p| p.to_string())
        .collect();
    let lacks = format!("lacks point(s) {}", missing.join(", "));
    assert_fails(&["merge", &shard(2)], 2, &["missing shard 1/2", &lacks]);
    assert_fails(&["merge", &shard(1), &shard(2)], 2, &[&shard(1), &lacks]);

    // SIGTERM once one more point is done: the points the killed run left
    // are not computed again (the same files), no half-written file stays.
    let mut child = spawn(&args);
    wait_until(&mut child, "one more point", || {
        journal_points(&journal).len() > killed.len()
    });
    assert_eq!(terminate(child), Some(130), "SIGTERM's exit code");
    let termed = journal_points(&journal);
    for (p, file) in &killed {
        assert_eq!(termed.get(p), Some(file), "point {p} was computed again");
    }
    assert!(partials(&journal).is_empty(), "{:?}", partials(&journal));
    assert!(
        termed.len() < evens.len(),
        "the terminated run finished: {termed:?}"
    );

    // The last run computes only the points still missing, counted.
    let v: serde_json::Value =
        serde_json::from_slice(&run_ok(&[&args[..], &["--json"]].concat()).stdout).unwrap();
    assert_eq!(v["resumed"].as_u64(), Some(termed.len() as u64));
    assert_eq!(
        v["computed"].as_u64(),
        Some((evens.len() - termed.len()) as u64)
    );
    let points = summary_points(&v);
    let all: Vec<u64> = evens.iter().map(|&p| p as u64).collect();
    assert_eq!(points, all, "the report lists every point of the shard");
    assert!(!journal.exists(), "a finished shard's journal is removed");

    // Shard 2/2 was computed from another robot description: it does not
    // belong with shard 1/2, though its study is the same, until it is run
    // again from the robot the study names.
    assert_fails(
        &[
            "merge",
            &shard(1),
            &shard(2),
            "--out",
            dir.path().join("mixed").to_str().unwrap(),
        ],
        2,
        &[&shard(2), "another robot description", "needle-twin.build"],
    );
    assert!(!dir.path().join("mixed").exists(), "a refused merge wrote");
    run_ok(&["sweep", &study, "--shard", "2/2", "--out", out]);

    // Merged, the stopped shards are the unsharded study, byte for byte.
    let merged = dir.path().join("merged");
    run_ok(&[
        "merge",
        &shard(1),
        &shard(2),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_same_tables(&whole, &merged, "the resumed shards");
}

#[test]
fn a_study_gives_the_same_tables_on_any_thread_count() {
    // Its points run side by side as well as each point's targets: one
    // thread runs them one after the other, three interleave them.
    let dir = tempfile::tempdir().unwrap();
    let study = write_study(dir.path(), FOUR_POINTS);
    let go = |threads: &str, sub: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_needle-twin"))
            .args([
                "sweep",
                &study,
                "--out",
                dir.path().join(sub).to_str().unwrap(),
            ])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir.path().join(sub)
    };
    let one = go("1", "one");
    let three = go("3", "three");
    assert_same_tables(&one, &three, "three threads' tables");
}
