//! The regression corpus of issue 16 (`tests/corpus/issue16.toml`): every
//! malformed input, hostile argument, damaged recording and failing output
//! the hostile-input study found, each run through the binary in a folder
//! of its own, with its exit code, its message, the files it must not leave
//! and a time bound. The file's header says what a case holds.

use crate::common;

use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Deserialize)]
struct Corpus {
    case: Vec<Case>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    name: String,
    args: Vec<String>,
    exit: i32,
    #[serde(default)]
    stderr: Vec<String>,
    #[serde(default)]
    stderr_not: Vec<String>,
    #[serde(default)]
    absent: Vec<String>,
    #[serde(default)]
    scenario: Vec<(String, String)>,
    #[serde(default)]
    urdf: Vec<(String, String)>,
    #[serde(default)]
    files: Vec<(String, String)>,
    #[serde(default)]
    mkdir: Vec<String>,
    generate: Option<String>,
    #[serde(default = "pipe")]
    stdout: String,
    #[serde(default)]
    json: bool,
    timeout_s: Option<u64>,
}

fn pipe() -> String {
    "pipe".into()
}

fn edited(text: String, edits: &[(String, String)], dir: &Path, what: &str) -> String {
    let mut text = text;
    for (from, to) in edits {
        let next = text.replace(from, &to.replace("{dir}", &dir.display().to_string()));
        assert_ne!(next, text, "{what}: the edit {from:?} changed nothing");
        text = next;
    }
    text
}

/// A URDF of `n` links, each the child of the one before.
fn deep_urdf(n: usize) -> String {
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"deep\">\n<link name=\"l0\"/>\n");
    for i in 1..n {
        s.push_str(&format!(
            "<link name=\"l{i}\"/><joint name=\"j{i}\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"l{i}\"/></joint>\n",
            i - 1
        ));
    }
    s.push_str("</robot>\n");
    s
}

/// The shipped URDF with a chain of `n` fixed links hanging from the needle.
fn chained_urdf(n: usize) -> String {
    let urdf = common::urdf_text();
    let (head, tail) = urdf.rsplit_once("</robot>").unwrap();
    let mut s = head.to_string();
    for i in 0..n {
        let parent = if i == 0 {
            "needle".to_string()
        } else {
            format!("c{}", i - 1)
        };
        s.push_str(&format!(
            "<link name=\"c{i}\"/><joint name=\"cj{i}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"c{i}\"/></joint>\n"
        ));
    }
    s + "</robot>" + tail
}

/// A document whose elements nest `n` deep.
fn nested_xml(n: usize) -> String {
    format!(
        "<robot name=\"n\">{}{}</robot>",
        "<a>".repeat(n),
        "</a>".repeat(n)
    )
}

/// The shipped URDF with links of padding until it holds `bytes` bytes.
fn big_urdf(bytes: usize) -> String {
    let urdf = common::urdf_text();
    let (head, tail) = urdf.rsplit_once("</robot>").unwrap();
    let mut s = head.to_string();
    let mut i = 0;
    while s.len() < bytes {
        s.push_str(&format!("  <link name=\"pad_{i}\"/>\n"));
        i += 1;
    }
    s + "</robot>" + tail
}

/// The shipped observations repeated to `rows` rows, each copy a new pose.
fn observations(rows: usize) -> String {
    let text = std::fs::read_to_string(common::root().join("assets/observations.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let body: Vec<(usize, &str)> = lines
        .map(|l| {
            let (pose, rest) = l.split_once(',').unwrap();
            (pose.parse().unwrap(), rest)
        })
        .collect();
    let poses = body.iter().map(|(p, _)| p + 1).max().unwrap();
    let mut s = format!("{header}\n");
    for k in 0..rows {
        let (pose, rest) = body[k % body.len()];
        s.push_str(&format!("{},{rest}\n", pose + poses * (k / body.len())));
    }
    s
}

/// `n` targets in the MRI frame, all inside the default scenario's gland
/// (around its centre, (3.57, 19.85, -33.41) mm in the MRI frame).
fn targets(n: usize) -> String {
    let mut s = String::from("x_mm,y_mm,z_mm\n");
    for k in 0..n {
        let d = (k % 21) as f64 - 10.0;
        s.push_str(&format!(
            "{:.3},{:.3},{:.3}\n",
            3.57 + d,
            19.85 - d * 0.5,
            -33.41 + d * 0.3
        ));
    }
    s
}

/// A small recording made by the binary, then damaged as `how` says.
fn recording(dir: &Path, how: &str) -> Vec<u8> {
    let source = dir.join("source.rrd");
    common::run_ok(&[
        "simulate",
        "--random",
        "1",
        "--record",
        source.to_str().unwrap(),
    ]);
    let mut bytes = std::fs::read(&source).unwrap();
    std::fs::remove_file(&source).unwrap();
    let words: Vec<&str> = how.split(' ').collect();
    match words.as_slice() {
        ["cut", n] => bytes.truncate(bytes.len() - n.parse::<usize>().unwrap()),
        ["flip-mid"] => {
            let mid = bytes.len() / 2;
            bytes[mid] ^= 0x04;
        }
        _ => panic!("unknown recording damage {how:?}"),
    }
    bytes
}

fn generate(dir: &Path, what: &str) {
    let (kind, arg) = what.split_once(' ').unwrap_or((what, ""));
    let (name, bytes) = match kind {
        "deep-urdf" => (
            "generated.urdf",
            deep_urdf(arg.parse().unwrap()).into_bytes(),
        ),
        "big-urdf" => (
            "generated.urdf",
            big_urdf(arg.parse().unwrap()).into_bytes(),
        ),
        "chained-urdf" => (
            "generated.urdf",
            chained_urdf(arg.parse().unwrap()).into_bytes(),
        ),
        "nested-xml" => (
            "generated.urdf",
            nested_xml(arg.parse().unwrap()).into_bytes(),
        ),
        "observations" => (
            "generated.csv",
            observations(arg.parse().unwrap()).into_bytes(),
        ),
        "recording" => ("generated.rrd", recording(dir, arg)),
        "targets" => ("generated.csv", targets(arg.parse().unwrap()).into_bytes()),
        _ => panic!("unknown generator {what:?}"),
    };
    std::fs::write(dir.join(name), bytes).unwrap();
}

/// Every file below `dir`.
fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                todo.push(p.clone());
            }
            out.push(p);
        }
    }
    out
}

/// Reads `pipe` to its end on a thread of its own.
fn drain(mut pipe: impl std::io::Read + Send + 'static) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut v = Vec::new();
        pipe.read_to_end(&mut v).ok();
        v
    })
}

/// Runs one case; returns what went wrong, if anything.
fn run_case(case: &Case) -> Result<(), String> {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fill = |s: &str| {
        s.replace("{dir}", &d.display().to_string())
            .replace("{scenario}", &d.join("scenario.toml").display().to_string())
            .replace("{urdf}", &d.join("robot.urdf").display().to_string())
    };
    for m in &case.mkdir {
        std::fs::create_dir_all(fill(m)).unwrap();
    }
    for (name, text) in &case.files {
        std::fs::write(d.join(name), fill(text)).unwrap();
    }
    if let Some(g) = &case.generate {
        generate(d, g);
    }
    // {scenario} uses the edited or the generated URDF, if there is one.
    let urdf = if case.urdf.is_empty() {
        Some(d.join("generated.urdf"))
            .filter(|p| p.exists())
            .unwrap_or_else(common::urdf_path)
    } else {
        let text = edited(common::urdf_text(), &case.urdf, d, &case.name);
        std::fs::write(d.join("robot.urdf"), text).unwrap();
        d.join("robot.urdf")
    };
    let scenario = common::scenario_text(&[]).replace(
        &format!("{:?}", common::urdf_path().display().to_string()),
        &format!("{:?}", urdf.display().to_string()),
    );
    std::fs::write(
        d.join("scenario.toml"),
        edited(scenario, &case.scenario, d, &case.name),
    )
    .unwrap();

    let mut cmd = Command::new(env!("CARGO_BIN_EXE_needle-twin"));
    cmd.args(case.args.iter().map(|a| fill(a)))
        .current_dir(common::root())
        .stderr(Stdio::piped());
    match case.stdout.as_str() {
        "pipe" => cmd.stdout(Stdio::piped()),
        "dev-full" => cmd.stdout(
            std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap(),
        ),
        "closed" => cmd.stdout(Stdio::piped()),
        other => return Err(format!("unknown stdout {other:?}")),
    };
    let mut child = cmd.spawn().unwrap();
    if case.stdout == "closed" {
        drop(child.stdout.take());
    }
    // Drain the pipes on threads so that a chatty child cannot block.
    let stdout = child.stdout.take().map(drain);
    let stderr = drain(child.stderr.take().unwrap());
    let limit = Duration::from_secs(case.timeout_s.unwrap_or(60));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            child.kill().ok();
            child.wait().ok();
            return Err(format!("still running after {limit:?}: a hang"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let err = String::from_utf8_lossy(&stderr.join().unwrap()).into_owned();
    let out = stdout.map(|t| t.join().unwrap()).unwrap_or_default();
    let mut wrong = Vec::new();
    if status.code() != Some(case.exit) {
        wrong.push(format!("exit {:?}, expected {}", status.code(), case.exit));
    }
    if err.contains("panicked") {
        wrong.push("panicked".into());
    }
    for s in &case.stderr {
        if !err.contains(&fill(s)) {
            wrong.push(format!("stderr lacks {s:?}"));
        }
    }
    for s in &case.stderr_not {
        if err.contains(s.as_str()) {
            wrong.push(format!("stderr holds {s:?}"));
        }
    }
    if case.json {
        match serde_json::from_slice::<serde_json::Value>(&out) {
            Ok(v) if v["exit_code"] == case.exit && v["error"].is_string() => {}
            _ => wrong.push(format!(
                "stdout is not one JSON error object: {:?}",
                String::from_utf8_lossy(&out)
            )),
        }
    }
    for a in &case.absent {
        if Path::new(&fill(a)).exists() {
            wrong.push(format!("{a} exists"));
        }
    }
    if let Some(p) = files_below(d)
        .into_iter()
        .find(|p| p.to_string_lossy().ends_with(".partial"))
    {
        wrong.push(format!("{} left behind", p.display()));
    }
    if wrong.is_empty() {
        Ok(())
    } else {
        Err(format!("{}\n  stderr: {}", wrong.join("; "), err.trim()))
    }
}

#[test]
fn every_case_of_the_hostile_input_corpus_ends_as_it_must() {
    let path = common::root().join("tests/corpus/issue16.toml");
    let corpus: Corpus = toml::from_str(&std::fs::read_to_string(&path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.message()));
    assert!(corpus.case.len() >= 39, "{} cases", corpus.case.len());
    // Cases run four at a time: most wait on a child process.
    let failures: Vec<String> = std::thread::scope(|s| {
        let chunks: Vec<&[Case]> = corpus.case.chunks(corpus.case.len().div_ceil(4)).collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .filter_map(|c| run_case(c).err().map(|e| format!("{}: {e}", c.name)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        corpus.case.len(),
        failures.join("\n")
    );
}
