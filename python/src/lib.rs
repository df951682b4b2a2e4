//! `needle_twin._native`: the extension module under the Python package.
//!
//! It holds no model of its own. A command is asked by its name and its
//! keyword arguments, named as the command's request types name them and
//! parsed by the same `clap` definitions (so the same defaults and the
//! same messages) and answers with the JSON the
//! command line prints with `--json`; the batched `fk` and `ik` take and
//! give raw little arrays of `f64` that numpy reads without a copy. Long
//! calls run with the GIL released and return at Ctrl-C.

use clap::{Parser, Subcommand};
use needle_twin::app::{self, AppError, Command, ExitClass, Inputs, RunRequest, Status};
use needle_twin::scenario::GivenFrame;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

create_exception!(
    needle_twin,
    InputError,
    PyValueError,
    "Bad input (the command line's exit code 2): the message names the file, field, line or argument."
);
create_exception!(
    needle_twin,
    TwinError,
    PyRuntimeError,
    "The program or its environment failed (the command line's exit code 1), e.g. an output that cannot be written."
);

/// The commands a notebook reaches: every command of the command line, by
/// its name and with its arguments, and the main job without its files.
#[derive(Parser, Debug)]
#[command(name = "needle-twin", no_binary_name = true)]
struct Call {
    #[command(subcommand)]
    command: Native,
}

#[derive(Subcommand, Debug)]
enum Native {
    /// The main job without its files: the summary and the results rows.
    Results(RunRequest),
    /// A command of the command line.
    #[command(flatten)]
    Command(Command),
}

/// An error of the library as the Python exception of its class.
fn raise(e: AppError) -> PyErr {
    match e.class() {
        ExitClass::BadInput => InputError::new_err(e.to_string()),
        ExitClass::Fault => TwinError::new_err(e.to_string()),
    }
}

/// A value as the command line prints it with `--json`.
fn json<T: serde::Serialize>(v: &T) -> Result<String, AppError> {
    serde_json::to_string_pretty(v).map_err(|e| AppError::Internal(e.to_string()))
}

/// `command`, answered as JSON text: the JSON the command line prints,
/// with `exit_code` 1 when its exit code would be 1 (an answer that is also
/// a failure: a published figure missed, a set of files that does not match
/// its manifest).
fn answer(inputs: &Inputs, command: Native) -> Result<String, AppError> {
    match command {
        Native::Results(req) => {
            let bar = indicatif::ProgressBar::hidden();
            let (summary, rows) = app::results(inputs, &req, &bar)?;
            // A struct, not a json! map, so that the rows keep the CSV's column order.
            #[derive(serde::Serialize)]
            struct Answer<'a> {
                summary: &'a needle_twin::report::CampaignSummary,
                rows: &'a [needle_twin::report::TargetRow],
            }
            json(&Answer {
                summary: &summary,
                rows: &rows,
            })
        }
        Native::Command(command) => {
            let outcome = app::execute(inputs, command, &|_| indicatif::ProgressBar::hidden())?;
            let answer = outcome.json()?;
            if outcome.status == Status::Done {
                return Ok(answer);
            }
            let mut v: serde_json::Value =
                serde_json::from_str(&answer).map_err(|e| AppError::Internal(e.to_string()))?;
            if v.get("exit_code").is_none() {
                v["exit_code"] = serde_json::json!(outcome.exit_code());
            }
            json(&v)
        }
    }
}

/// Runs `work` on a thread of its own with the GIL released, checking for
/// Ctrl-C (a `KeyboardInterrupt`) every tenth of a second. An interrupted
/// call returns at once; its work ends in the background, unseen.
fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    // Borrowed across the GIL's release, so behind a lock (a receiver is not Sync).
    let rx = std::sync::Mutex::new(rx);
    std::thread::Builder::new()
        .name("needle-twin".into())
        .spawn(move || {
            let _ = tx.send(work());
        })
        .map_err(|e| TwinError::new_err(format!("cannot start a thread: {e}")))?;
    loop {
        let waited = py.detach(|| match rx.lock() {
            Ok(rx) => rx.recv_timeout(Duration::from_millis(100)),
            Err(_) => Err(mpsc::RecvTimeoutError::Disconnected),
        });
        match waited {
            Ok(v) => return Ok(v),
            Err(mpsc::RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(TwinError::new_err(
                    "the computation stopped without an answer (a panic of the library)",
                ));
            }
        }
    }
}

/// The command `name` asked with `kwargs`, a JSON object whose keys are its
/// arguments' names as the request types spell them (`record_hz`,
/// `no_record`, the positional `x`): each becomes the command line's own
/// words, from the `Command`'s own definitions, and is parsed as the
/// command line parses it, so that every default and every message is the
/// command line's. `null` and `false` leave an argument out (its default),
/// `true` sets a flag, a list repeats an argument that takes many.
fn request(name: &str, kwargs: &str) -> PyResult<Native> {
    let mut cli = <Call as clap::CommandFactory>::command();
    // Built, so that the positional arguments have their places.
    cli.build();
    let Some(sub) = cli.find_subcommand(name) else {
        return Err(InputError::new_err(format!("'{name}' is not a command")));
    };
    let kwargs: serde_json::Map<String, serde_json::Value> = serde_json::from_str(kwargs)
        .map_err(|e| InputError::new_err(format!("the arguments of {name}: {e}")))?;
    let mut words = vec![name.to_string()];
    let mut positional: Vec<(usize, String)> = Vec::new();
    for (key, value) in &kwargs {
        let Some(arg) = sub.get_arguments().find(|a| a.get_id() == key.as_str()) else {
            let known: Vec<&str> = sub
                .get_arguments()
                .map(|a| a.get_id().as_str())
                .filter(|id| *id != "help")
                .collect();
            return Err(InputError::new_err(format!(
                "argument {key}: not an argument of {name} (it takes {})",
                known.join(", ")
            )));
        };
        let values = match value {
            serde_json::Value::Null | serde_json::Value::Bool(false) => continue,
            serde_json::Value::Array(items) => items.iter().map(word).collect::<PyResult<_>>()?,
            one => vec![word(one)?],
        };
        match (arg.get_long(), arg.get_index()) {
            (Some(long), _) => {
                for v in values {
                    words.push(format!("--{long}"));
                    if value != &serde_json::Value::Bool(true) {
                        words.push(v);
                    }
                }
            }
            (None, Some(index)) => positional.extend(values.into_iter().map(|v| (index, v))),
            (None, None) => {
                return Err(TwinError::new_err(format!(
                    "argument {key} of {name} has neither a flag nor a place"
                )));
            }
        }
    }
    positional.sort_by_key(|(index, _)| *index);
    if !positional.is_empty() {
        words.push("--".into());
        words.extend(positional.into_iter().map(|(_, v)| v));
    }
    parse(words)
}

/// One argument's value as the command line's word: a number exactly (the
/// shortest text that reads back as the same `f64`), a string as it is.
fn word(v: &serde_json::Value) -> PyResult<String> {
    match v {
        serde_json::Value::String(s) => Ok(s.clone()),
        serde_json::Value::Number(n) => Ok(match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(f)) => format!("{f:?}"),
            (None, None) => n.to_string(),
        }),
        serde_json::Value::Bool(b) => Ok(b.to_string()),
        other => Err(InputError::new_err(format!(
            "{other} is not a value of a command's argument"
        ))),
    }
}

/// `args` parsed as the command line parses them; a bad one raises the
/// command line's message.
fn parse(args: Vec<String>) -> PyResult<Native> {
    Call::try_parse_from(args).map(|c| c.command).map_err(|e| {
        let rendered = e.render().to_string();
        InputError::new_err(rendered.trim().trim_start_matches("error: ").to_string())
    })
}

/// Rows of three `f64` read in place from their native-endian bytes (a
/// copy only if the bytes are not aligned for `f64`).
fn triples<'a>(arg: &str, bytes: &'a [u8]) -> PyResult<std::borrow::Cow<'a, [[f64; 3]]>> {
    if !bytes.len().is_multiple_of(24) {
        return Err(InputError::new_err(format!(
            "argument {arg}: {} bytes are not rows of three float64",
            bytes.len()
        )));
    }
    Ok(match bytemuck::try_cast_slice(bytes) {
        Ok(rows) => std::borrow::Cow::Borrowed(rows),
        Err(_) => std::borrow::Cow::Owned(bytemuck::pod_collect_to_vec(bytes)),
    })
}

fn triples_bytes<'py>(py: Python<'py>, rows: &[[f64; 3]]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, bytemuck::cast_slice(rows))
}

fn flags_bytes<'py>(py: Python<'py>, v: &[bool]) -> Bound<'py, PyBytes> {
    // A bool is one byte, 0 or 1: numpy reads it as its bool dtype.
    PyBytes::new(py, bytemuck::cast_slice(v))
}

/// A scenario and the URDF it names, read and checked: the inputs every
/// command of a `Scenario` or a `Robot` runs on.
#[pyclass(frozen, module = "needle_twin._native")]
struct Twin {
    inputs: Inputs,
}

#[pymethods]
impl Twin {
    /// Reads and checks the scenario (default: `assets/scenario.toml` of
    /// the working folder, else the built-in one) and the URDF (default:
    /// the scenario's).
    #[staticmethod]
    #[pyo3(signature = (scenario=None, urdf=None))]
    fn load(scenario: Option<PathBuf>, urdf: Option<PathBuf>) -> PyResult<Self> {
        let mut inputs = Inputs {
            scenario,
            urdf,
            loaded: None,
        };
        let s = inputs.scenario().map_err(raise)?;
        inputs.model_for(&s).map_err(raise)?;
        inputs.loaded = Some(s);
        Ok(Self { inputs })
    }

    /// A copy with the dotted `field` set to the JSON `value`, checked as
    /// the scenario file is.
    fn with_field(&self, field: &str, value: &str) -> PyResult<Self> {
        let v: toml::Value = serde_json::from_str(value).map_err(|e| {
            InputError::new_err(format!(
                "field '{field}': {value} is not a scenario value: {e}"
            ))
        })?;
        let s = self
            .scenario()
            .with_field(field, v)
            .map_err(|e| raise(e.into()))?;
        let mut inputs = self.inputs.clone();
        inputs.loaded = Some(s);
        Ok(Self { inputs })
    }

    /// The scenario's path.
    #[getter]
    fn path(&self) -> String {
        self.scenario().path.display().to_string()
    }

    /// The scenario as TOML, with every field set so far.
    #[getter]
    fn text(&self) -> String {
        self.scenario().text.clone()
    }

    /// Runs the command `name` with the JSON object `kwargs` of its
    /// arguments ([`request`]) on this scenario; its `--json` answer.
    fn command(&self, py: Python<'_>, name: &str, kwargs: &str) -> PyResult<String> {
        let command = request(name, kwargs)?;
        let inputs = self.inputs.clone();
        interruptible(py, move || answer(&inputs, command))?.map_err(raise)
    }

    /// `fk` of rows `[translation mm, rotation deg, insertion mm]` (float64
    /// bytes): the tips (rows of three float64, robot frame, mm) and whether
    /// each is within the limits (bytes of 0 or 1).
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: &[u8],
    ) -> PyResult<(Bound<'py, PyBytes>, Bound<'py, PyBytes>)> {
        let q = triples("q", q)?;
        // Released, not on a thread of its own: a batch of 10^6 takes
        // milliseconds, and the borrowed input need not be copied.
        let b = py
            .detach(|| app::fk_batch(&self.inputs, &q))
            .map_err(raise)?;
        Ok((
            triples_bytes(py, &b.tip_mm),
            flags_bytes(py, &b.within_limits),
        ))
    }

    /// `ik` of rows of points (float64 bytes, mm, in `frame`: "robot" or
    /// "mri"): targets in the robot frame, joints, in-gland, reachable (0/1
    /// bytes) and the reasons' bits (one byte per target).
    #[pyo3(signature = (points, frame, registration=None))]
    #[allow(clippy::type_complexity)]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        points: &[u8],
        frame: &str,
        registration: Option<PathBuf>,
    ) -> PyResult<(
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
    )> {
        let frame = match frame.to_ascii_lowercase().as_str() {
            "robot" => GivenFrame::Robot,
            "mri" | "ras" => GivenFrame::Mri,
            other => {
                return Err(InputError::new_err(format!(
                    "argument frame: '{other}' is not a frame: robot, or mri (ras)"
                )));
            }
        };
        let p = triples("points", points)?;
        let b = py
            .detach(|| app::ik_batch(&self.inputs, &p, frame, registration.as_deref()))
            .map_err(raise)?;
        Ok((
            triples_bytes(py, &b.target_robot_mm),
            triples_bytes(py, &b.joints),
            flags_bytes(py, &b.in_gland),
            flags_bytes(py, &b.reachable),
            PyBytes::new(py, &b.reasons),
        ))
    }
}

impl Twin {
    fn scenario(&self) -> &needle_twin::scenario::Scenario {
        self.inputs
            .loaded
            .as_ref()
            .expect("a Twin is made with its scenario loaded")
    }
}

/// A command that needs no scenario (`sweep`, `inspect`), with the JSON
/// object `kwargs` of its arguments ([`request`]); its `--json` answer.
#[pyfunction]
fn command(py: Python<'_>, name: &str, kwargs: &str) -> PyResult<String> {
    let command = request(name, kwargs)?;
    interruptible(py, move || answer(&Inputs::default(), command))?.map_err(raise)
}

/// The recording's time series: for each entity, its rows as
/// `(time or None, values)`, by kind (scalars, translations, points, text).
#[pyfunction]
fn recording(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    interruptible(py, move || recording_json(&path))?.map_err(raise)
}

fn recording_json(path: &std::path::Path) -> Result<String, AppError> {
    let r = needle_twin::record::read(path)?;
    json(&r.series())
}

/// The names of the constraints, in the bit order of `ik`'s reasons.
#[pyfunction]
fn reason_names() -> Vec<&'static str> {
    app::IkBatch::reason_names()
}

/// The program's version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Twin>()?;
    m.add_function(wrap_pyfunction!(command, m)?)?;
    m.add_function(wrap_pyfunction!(recording, m)?)?;
    m.add_function(wrap_pyfunction!(reason_names, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("TwinError", m.py().get_type::<TwinError>())?;
    Ok(())
}
