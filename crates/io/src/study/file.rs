//! The study file: its schema, its checks (each problem named by its field,
//! or by its axis and line) and the scenario of each point, the base
//! scenario with the study's `[set]` and the point's axis values written
//! into it.

use super::Axis;
use super::StudyError;
use super::design::{self, DesignKind, MAX_POINTS, Point};
use crate::scenario::{Scenario, set_field};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The study file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    /// The base scenario, relative to the study file.
    scenario: PathBuf,
    #[serde(default)]
    design: DesignKind,
    /// Points of a random design.
    points: Option<usize>,
    /// Seed of a random design and of the trials (default: the scenario's).
    seed: Option<u64>,
    /// Random gland targets per point (default: the scenario's).
    targets: Option<usize>,
    /// Runs per point, with seeds seed, seed + 1, ...
    #[serde(default = "one")]
    trials: usize,
    /// Scenario fields fixed for every point (dotted names to values).
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
    /// Scenario field (dotted, e.g. "markers.noise_mm") to its values.
    axes: BTreeMap<String, toml::Value>,
}

fn one() -> usize {
    1
}

/// A study, read and checked.
#[derive(Clone, Debug)]
pub struct Study {
    path: PathBuf,
    text: String,
    base: Scenario,
    base_table: toml::Table,
    axes: Vec<Axis>,
    points: Vec<Point>,
    seed: u64,
    targets: Option<usize>,
    trials: usize,
}

/// A value as a user reads it: a string without its quotes.
pub(crate) fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The scenario `table` says, read as if from the base scenario's file.
pub(crate) fn scenario_of(table: &toml::Table, base: &Scenario) -> Result<Scenario, String> {
    let text = toml::to_string(table).map_err(|e| e.to_string())?;
    let mut s = Scenario::from_toml_str(&text, &base.path.display().to_string())
        .map_err(|e| e.to_string())?;
    s.path = base.path.clone();
    Ok(s)
}

/// The study file at `path`: its text and fields.
fn parse(path: &Path, file: &str) -> Result<(String, StudyFile), StudyError> {
    let text = crate::builtin::read_to_string(path)
        .map_err(|e| StudyError::input(file, format!("cannot be read: {e}")))?;
    let study: StudyFile = toml::from_str(&text).map_err(|e| match text.parse::<toml::Table>() {
        Ok(t) if t.contains_key("gland") || t.contains_key("registration") => StudyError::input(
            file,
            "a scenario (it has [gland]), not a study file: give it to a command with --scenario, or name it in a study file's `scenario = \"...\"` (docs/studies.md)",
        ),
        _ => StudyError::input(file, e.to_string().trim_end()),
    })?;
    Ok((text, study))
}

/// The base scenario the study names (relative to its folder), and its
/// table with the study's `[set]` written in, checked.
fn base_of(
    path: &Path,
    study: &StudyFile,
    file: &str,
) -> Result<(Scenario, toml::Table), StudyError> {
    let folder = path.parent().unwrap_or(Path::new("."));
    let base = Scenario::from_file(folder.join(&study.scenario))?;
    let mut table: toml::Table = toml::from_str(&base.text)
        .map_err(|e| StudyError::input(base.path.display(), e.to_string().trim_end()))?;
    for (name, v) in &study.set {
        set_field(&mut table, name, v.clone())
            .map_err(|e| StudyError::input(file, format!("[set] '{name}': {e}")))?;
    }
    scenario_of(&table, &base).map_err(|e| StudyError::input(file, format!("[set]: {e}")))?;
    Ok((base, table))
}

/// The study's counts within their limits: an axis at least, a trial at
/// least, no more targets a point than `run` takes.
fn check_counts(study: &StudyFile, file: &str) -> Result<(), StudyError> {
    if study.axes.is_empty() {
        return Err(StudyError::input(
            file,
            "[axes]: no axis; a study needs at least one",
        ));
    }
    if study.trials == 0 {
        return Err(StudyError::input(
            file,
            "field 'trials': must be at least 1",
        ));
    }
    let most = crate::campaign::MAX_TARGETS;
    if let Some(n) = study.targets.filter(|n| *n > most) {
        return Err(StudyError::input(
            file,
            format!("field 'targets': at most {most}, got {n}"),
        ));
    }
    Ok(())
}

impl Study {
    /// Reads and checks a study: every axis applied to the base scenario
    /// once with each of its values, so that a bad field or value fails
    /// here, naming the axis and its line, before any point runs.
    pub fn read(path: &Path) -> Result<Self, StudyError> {
        let file = path.display().to_string();
        let (text, study) = parse(path, &file)?;
        let (base, base_table) = base_of(path, &study, &file)?;
        check_counts(&study, &file)?;
        let mut axes = Vec::new();
        for (name, spec) in &study.axes {
            let axis = Axis::read(name, spec, &base_table, &base).map_err(|problem| {
                let at = crate::scenario::key_line(&text, &["axes", name])
                    .map(|l| format!("line {l}: "))
                    .unwrap_or_default();
                StudyError::input(&file, format!("{at}axis '{name}': {problem}"))
            })?;
            axes.push(axis);
        }
        let seed = study.seed.unwrap_or(base.seed);
        let points = design::points(study.design, study.points, &axes, seed)
            .map_err(|p| StudyError::input(&file, p))?;
        if points.len().saturating_mul(study.trials) > MAX_POINTS {
            return Err(StudyError::input(
                &file,
                format!(
                    "{} points x {} trials: at most {MAX_POINTS} runs in one study",
                    points.len(),
                    study.trials
                ),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            text,
            base,
            base_table,
            axes,
            points,
            seed,
            targets: study.targets,
            trials: study.trials,
        })
    }

    /// The points of its design.
    pub fn point_count(&self) -> usize {
        self.points.len()
    }

    /// Runs per point.
    pub fn trials(&self) -> usize {
        self.trials
    }

    /// The seed of trial 0 (trial `t` runs with seed + t).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Random gland targets per point (none: the scenario's).
    pub fn targets(&self) -> Option<usize> {
        self.targets
    }

    /// The checked axes, in the order of their table columns.
    pub(crate) fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// The axes' scenario fields, in the order of their table columns.
    pub fn axis_names(&self) -> Vec<String> {
        self.axes.iter().map(|a| a.field.clone()).collect()
    }

    /// Point `i`'s values, one per axis.
    pub(crate) fn point(&self, i: usize) -> &[toml::Value] {
        &self.points[i]
    }

    /// Point `i` as text: `field=value` for each axis.
    pub fn point_text(&self, i: usize) -> Vec<String> {
        self.axes
            .iter()
            .zip(&self.points[i])
            .map(|(a, v)| format!("{}={}", a.field, value_text(v)))
            .collect()
    }

    /// The scenario of point `i`.
    pub fn scenario(&self, i: usize) -> Result<Scenario, StudyError> {
        let mut t = self.base_table.clone();
        for (a, v) in self.axes.iter().zip(&self.points[i]) {
            set_field(&mut t, &a.field, v.clone())
                .map_err(|e| StudyError::input(self.path.display(), e))?;
        }
        scenario_of(&t, &self.base).map_err(|e| StudyError::input(self.path.display(), e))
    }

    /// What identifies the study in its tables: its text, the base
    /// scenario's and the `program`, as JSON (not their paths, so that
    /// shards started with different spellings of one path still merge).
    pub fn provenance(&self, program: &str) -> String {
        serde_json::json!({
            "program": program,
            "study": self.text,
            "scenario": self.base.text,
            "points": self.points.len(),
            "trials": self.trials,
            "seed": self.seed,
        })
        .to_string()
    }

    /// The number of points of the study a [`Study::provenance`]
    /// identifies, or none if it is not one.
    pub fn point_count_of(provenance: &str) -> Option<usize> {
        let json: serde_json::Value = serde_json::from_str(provenance).ok()?;
        usize::try_from(json.get("points")?.as_u64()?).ok()
    }

    /// The axis names of the study a [`Study::provenance`] identifies, in
    /// the order of their table columns, or none if it is not one.
    pub fn axis_names_of(provenance: &str) -> Option<Vec<String>> {
        let json: serde_json::Value = serde_json::from_str(provenance).ok()?;
        let study: StudyFile = toml::from_str(json.get("study")?.as_str()?).ok()?;
        Some(study.axes.into_keys().collect())
    }
}
