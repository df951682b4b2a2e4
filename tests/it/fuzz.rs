//! Property tests over every reader of outside input (issue 16): the URDF,
//! the scenario, the two CSV readers and the recording reader take mutated
//! copies of the shipped files in-process, and the binary takes random
//! command lines. Asserted: no panic; what is accepted is finite; a damaged
//! recording is always refused; the binary exits 0, 1 or 2 within its time
//! bound and, when it fails, leaves no file under a final name and no
//! partial file.
//!
//! The budget is fixed (a seed and a case count per property) so that CI
//! runs the same cases every time; `FUZZ_CASES=N` runs N cases of each
//! in-process property instead (and N/8 command lines), with a seed from
//! `FUZZ_SEED` if set.

use crate::common;

use needle_twin::kinematics::{JointValues, Kinematics};
use needle_twin::model::RobotModel;
use needle_twin::scenario::Scenario;
use needle_twin::sim::SimWorld;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::Path;
use std::sync::OnceLock;

fn runner(default_cases: u32) -> TestRunner {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default_cases);
    let seed = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x6e65_6564_6c65);
    TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 256,
        ..Config::default()
    })
}

/// Values that broke, or could break, a reader: out of range, not finite,
/// not numbers, too long.
const HOSTILE: &[&str] = &[
    "1e308",
    "-1e308",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "-0",
    "0",
    "1e-300",
    "-1",
    "",
    "18446744073709551615",
    "99999999999999999999999999999999999999",
    "0x10",
    "1,2",
    "\"x\"",
    "[1, 2, 3, 4]",
    "1e999",
];

/// Fragments that break structure: XML, TOML and CSV punctuation, a NUL,
/// a non-ASCII letter, elements.
const JUNK: &[&str] = &[
    "<",
    ">",
    "\"",
    "'",
    "=",
    "[",
    "]",
    "{",
    ",",
    "\n",
    "\0",
    "é",
    "<link name=\"x\"/>",
    "<robot>",
    "</robot>",
    "[gland]\n",
    "x = 1\n",
    ",,,,\n",
];

/// One edit of a text.
#[derive(Clone, Debug)]
enum Edit {
    /// Replace the number token nearest to the fraction with a hostile value.
    Number(f64, usize),
    /// Delete up to `len` bytes at the fraction.
    Delete(f64, usize),
    /// Insert a junk fragment at the fraction.
    Insert(f64, usize),
    /// Duplicate the line at the fraction.
    Duplicate(f64),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (0.0..1.0f64, 0..HOSTILE.len()).prop_map(|(f, k)| Edit::Number(f, k)),
        1 => (0.0..1.0f64, 1..40usize).prop_map(|(f, n)| Edit::Delete(f, n)),
        2 => (0.0..1.0f64, 0..JUNK.len()).prop_map(|(f, k)| Edit::Insert(f, k)),
        1 => (0.0..1.0f64).prop_map(Edit::Duplicate),
    ]
}

/// The byte at fraction `f` of `s`, moved back to a character boundary.
fn at(s: &str, f: f64) -> usize {
    let mut i = ((s.len() as f64) * f) as usize;
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Byte spans of the number-like tokens of `s`.
fn numbers(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        if starts && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let j = i
                + 1
                + b[i + 1..]
                    .iter()
                    .take_while(|c| c.is_ascii_digit() || b".eE-+".contains(c))
                    .count();
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut s = text.to_string();
    for e in edits {
        match *e {
            Edit::Number(f, k) => {
                let spans = numbers(&s);
                if !spans.is_empty() {
                    let (a, b) = spans[((spans.len() as f64) * f) as usize % spans.len()];
                    s.replace_range(a..b, HOSTILE[k]);
                }
            }
            Edit::Delete(f, n) => {
                let a = at(&s, f);
                let b = at(&s, ((a + n) as f64 / s.len().max(1) as f64).min(1.0)).max(a);
                s.replace_range(a..b, "");
            }
            Edit::Insert(f, k) => {
                let a = at(&s, f);
                s.insert_str(a, JUNK[k]);
            }
            Edit::Duplicate(f) => {
                let a = at(&s, f);
                let start = s[..a].rfind('\n').map_or(0, |i| i + 1);
                let end = s[a..].find('\n').map_or(s.len(), |i| a + i + 1);
                let line = s[start..end].to_string();
                s.insert_str(start, &line);
            }
        }
    }
    s
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..4)
}

/// Whether 20 steps of a world built from `model` and `config` (if the
/// physics takes them) keep the tip finite.
fn steps_finitely(model: &RobotModel, config: needle_twin::sim::SimConfig) -> bool {
    let Ok(mut world) = SimWorld::new(model, config) else {
        return true;
    };
    for _ in 0..20 {
        world.step();
    }
    world.tip().coords.iter().all(|v| v.is_finite())
}

#[test]
fn a_mutated_urdf_is_refused_or_gives_a_finite_model() {
    let urdf = common::urdf_text();
    runner(384)
        .run(&edits(), |e| {
            let text = apply(&urdf, &e);
            if let Ok(model) = RobotModel::from_urdf_str(&text, "fuzz.urdf") {
                let home = JointValues::home(&model);
                let tip = Kinematics::new(&model).fk(&home);
                prop_assert!(home.is_finite() && tip.coords.iter().all(|v| v.is_finite()));
                prop_assert!(model.needle_exit_depth().is_finite());
                let config = Scenario::from_toml_str(&common::scenario_text(&[]), "s.toml")
                    .unwrap()
                    .sim_config();
                prop_assert!(steps_finitely(&model, config));
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn a_mutated_scenario_is_refused_or_gives_finite_settings() {
    let text = common::scenario_text(&[]);
    let model = common::model();
    runner(384)
        .run(&edits(), |e| {
            let s = apply(&text, &e);
            if let Ok(scenario) = Scenario::from_toml_str(&s, "fuzz.toml") {
                let g = scenario.gland();
                prop_assert!(g.centre.coords.iter().all(|v| v.is_finite()) && g.radius.is_finite());
                prop_assert!(scenario.gravity_robot().iter().all(|v| v.is_finite()));
                let config = scenario.sim_config();
                prop_assert!(config.dt().is_finite() && config.dt() > 0.0);
                let t = scenario.mri_from_robot_true();
                prop_assert!(t.iso.translation.vector.iter().all(|v| v.is_finite()));
                let _ = scenario.tissue();
                // What the scenario sets, the physics takes (gravity 1e308 panicked in Rapier).
                prop_assert!(steps_finitely(&model, config));
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn a_mutated_csv_is_refused_or_gives_finite_rows() {
    let dir = tempfile::tempdir().unwrap();
    let observations =
        std::fs::read_to_string(common::root().join("assets/observations.csv")).unwrap();
    let targets = "x_mm,y_mm,z_mm\n50,0,64.142\n40,-10,70\n 45 , 5 , 60 \n";
    let obs_path = dir.path().join("obs.csv");
    let tgt_path = dir.path().join("targets.csv");
    runner(384)
        .run(&(edits(), edits()), |(a, b)| {
            std::fs::write(&obs_path, apply(&observations, &a)).unwrap();
            if let Ok(rows) = needle_twin::observations::read_observations(&obs_path) {
                prop_assert!(
                    rows.iter()
                        .all(|o| o.mri.coords.iter().all(|v| v.is_finite()))
                );
            }
            std::fs::write(&tgt_path, apply(targets, &b)).unwrap();
            if let Ok(points) = needle_twin::campaign::read_targets_csv(&tgt_path) {
                prop_assert!(
                    points
                        .iter()
                        .all(|p| p.point.coords.iter().all(|v| v.is_finite()))
                );
            }
            Ok(())
        })
        .unwrap();
}

/// A small recording, made once by the binary.
fn small_recording() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("small.rrd");
        let scenario = common::rigid_scenario(dir.path());
        common::run_ok(&[
            "simulate",
            "--scenario",
            &scenario,
            "--target",
            "50,0,64.142",
            "--record",
            file.to_str().unwrap(),
        ]);
        std::fs::read(&file).unwrap()
    })
}

/// Damage to a file: bits flipped, a span overwritten, bytes inserted, a cut.
#[derive(Clone, Debug)]
enum Damage {
    Flip(f64, u8),
    Overwrite(f64, Vec<u8>),
    Insert(f64, Vec<u8>),
    Cut(f64),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (0.0..1.0f64, 0..8u8).prop_map(|(f, b)| Damage::Flip(f, b)),
        (0.0..1.0f64, prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(f, v)| Damage::Overwrite(f, v)),
        (0.0..1.0f64, prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(f, v)| Damage::Insert(f, v)),
        (0.0..1.0f64).prop_map(Damage::Cut),
    ]
}

fn damaged(bytes: &[u8], d: &Damage) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let i = |f: f64, n: usize| ((n as f64) * f) as usize % n.max(1);
    match d {
        Damage::Flip(f, bit) => {
            let k = i(*f, b.len());
            b[k] ^= 1 << bit;
        }
        Damage::Overwrite(f, v) => {
            let k = i(*f, b.len());
            for (j, x) in v.iter().enumerate() {
                if let Some(y) = b.get_mut(k + j) {
                    *y = *x;
                }
            }
        }
        Damage::Insert(f, v) => {
            let k = i(*f, b.len());
            b.splice(k..k, v.iter().copied());
        }
        Damage::Cut(f) => b.truncate(i(*f, b.len())),
    }
    b
}

#[test]
fn a_damaged_recording_is_always_refused() {
    let bytes = small_recording();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.rrd");
    runner(192)
        .run(&prop::collection::vec(damage(), 1..3), |ds| {
            let mut b = bytes.to_vec();
            for d in &ds {
                b = damaged(&b, d);
            }
            prop_assume!(b != bytes);
            std::fs::write(&path, &b).unwrap();
            prop_assert!(
                needle_twin::record::read(&path).is_err(),
                "accepted after {ds:?}"
            );
            Ok(())
        })
        .unwrap();
}

/// Words of a command line: the subcommands, their flags, and values good
/// and bad. Counts stay small, so that an accepted command line ends soon.
const SUBCOMMANDS: &[&str] = &[
    "fk",
    "ik",
    "rom",
    "reach",
    "calibrate",
    "simulate",
    "check",
    "inspect",
    "replay",
    "run",
];
const FLAGS: &[&str] = &[
    "--json",
    "--scenario",
    "--urdf",
    "--target",
    "--targets",
    "--random",
    "--seed",
    "--trials",
    "--samples",
    "--dt-ms",
    "--stiffness",
    "--record",
    "--record-hz",
    "--out",
    "--no-record",
    "--noisy-markers",
    "--noise-mm",
    "--step-mm",
    "--gland-targets",
    "--observations",
    "--translation-mm",
    "--rotation-deg",
    "--insertion-mm",
    "--frame",
];
const VALUES: &[&str] = &[
    "0",
    "1",
    "2",
    "-1",
    "1e-300",
    "1e308",
    "nan",
    "x",
    "",
    "18446744073709551615",
    "50,0,64.142",
    "1,,2",
    "{dir}/out",
    "{dir}/x.rrd",
    "{dir}",
    "{scenario}",
    "assets/observations.csv",
    "urdf/needle_guide.urdf",
    "/dev/null",
    "mri",
];

fn word() -> impl Strategy<Value = String> {
    prop_oneof![
        2 => prop::sample::select(FLAGS).prop_map(str::to_string),
        3 => prop::sample::select(VALUES).prop_map(str::to_string),
    ]
}

/// Runs one command line; `Err` says what it did wrong.
fn run_line(dir: &Path, scenario: &str, line: &[String]) -> Result<(), String> {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let fill = |s: &String| {
        s.replace("{dir}", &dir.display().to_string())
            .replace("{scenario}", scenario)
    };
    let args: Vec<String> = line.iter().map(fill).collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_needle-twin"))
        .args(&args)
        .current_dir(common::root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stderr.take().unwrap();
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut pipe, &mut s).ok();
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            child.kill().ok();
            child.wait().ok();
            return Err(format!("{args:?}: still running after 60 s"));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let err = err.join().unwrap();
    let code = status.code();
    if !matches!(code, Some(0..=2)) || err.contains("panicked") {
        return Err(format!("{args:?}: exit {code:?}: {err}"));
    }
    let mut left = Vec::new();
    for p in [dir.join("out"), dir.join("x.rrd")] {
        if code != Some(0) && p.is_file() {
            left.push(p.display().to_string());
        }
    }
    if let Ok(entries) = std::fs::read_dir(dir.join("out")) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with(".partial") || (code != Some(0) && !name.is_empty()) {
                left.push(name);
            }
        }
    }
    if let Some(p) = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .find(|e| e.file_name().to_string_lossy().ends_with(".partial"))
    {
        left.push(p.path().display().to_string());
    }
    // Start each command line from a clean folder.
    std::fs::remove_dir_all(dir.join("out")).ok();
    std::fs::remove_file(dir.join("x.rrd")).ok();
    if left.is_empty() {
        Ok(())
    } else {
        Err(format!("{args:?}: exit {code:?} left {left:?}"))
    }
}

#[test]
fn random_command_lines_exit_0_1_or_2_and_leave_no_torn_output() {
    let dir = tempfile::tempdir().unwrap();
    // A small world: the rigid scenario with two random targets and no notes' cases.
    let scenario = dir.path().join("small.toml");
    common::write_rigid_scenario(
        &scenario,
        &[
            ("notes_cases = true", "notes_cases = false"),
            ("random = 100", "random = 2"),
        ],
    );
    let scenario = scenario.display().to_string();
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse::<u32>().ok())
        .map_or(48, |n| (n / 8).max(1));
    let mut r = runner(cases);
    let line = (
        prop::sample::select(SUBCOMMANDS),
        prop::collection::vec(word(), 0..6),
    );
    r.run(&line, |(sub, words)| {
        let mut line = vec![sub.to_string()];
        line.extend(words);
        run_line(dir.path(), &scenario, &line).map_err(TestCaseError::fail)?;
        Ok(())
    })
    .unwrap();
}
