//! The published series file (`assets/validation/published.toml`): each
//! experiment of the literature the twin is held against, the scenario
//! that reproduces its conditions, its set (`calibration`, the data free
//! parameters are fitted to, or `validation`, never fitted to) and its
//! published metrics; read and checked, every problem naming the file and
//! the experiment.

use crate::problem::Located;
use crate::report::{METRICS, Published, Statistic, TargetRow, ValidationRow};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

/// The two sets an experiment belongs to.
pub const SETS: [&str; 2] = ["calibration", "validation"];

/// The file.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataFile {
    /// Its experiments, in the file's order.
    pub experiment: Vec<Experiment>,
}

/// One published experiment.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Its id (`xu2010`).
    pub id: String,
    /// `calibration` or `validation`.
    pub set: String,
    /// Where it was published.
    #[allow(dead_code)]
    citation: String,
    /// Its tissue, needle and conditions.
    #[allow(dead_code)]
    conditions: String,
    /// The scenario of its conditions, relative to the file.
    pub scenario: PathBuf,
    /// Its insertions: the twin's random gland targets.
    pub insertions: usize,
    /// Whether the published numbers were checked against the paper.
    pub confirmed: bool,
    #[serde(default)]
    #[allow(dead_code)]
    note: Option<String>,
    /// Its published metrics.
    pub metric: Vec<MetricSpec>,
}

/// One published metric of an experiment.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricSpec {
    /// Its name, one of the results' metrics ([`METRICS`]).
    pub metric: String,
    /// The statistic published (a mean or a median).
    pub statistic: Statistic,
    /// Its value, mm.
    pub published: f64,
    /// Its SD, when published.
    #[serde(default)]
    pub sd: Option<f64>,
    /// Its interquartile range, when published.
    #[serde(default)]
    pub iqr: Option<[f64; 2]>,
    /// The insertions it is over.
    pub n: usize,
}

/// The data file at `path` (on disk or built in), checked: every metric
/// known, every set named, spreads where their statistic has them.
pub fn read(path: &Path) -> Result<DataFile, Located> {
    let text = crate::builtin::read_to_string(path)
        .map_err(|e| Located::new(path.display(), format!("cannot read: {e}")))?;
    let data: DataFile =
        toml::from_str(&text).map_err(|e| Located::new(path.display(), e.to_string()))?;
    for e in &data.experiment {
        check(e).map_err(|what| {
            Located::new(path.display(), format!("experiment '{}': {what}", e.id))
        })?;
    }
    Ok(data)
}

/// What is wrong with `e`, if anything.
fn check(e: &Experiment) -> Result<(), String> {
    if !SETS.contains(&e.set.as_str()) {
        return Err(format!("set '{}': give calibration or validation", e.set));
    }
    let most = crate::limits::counts::TARGETS;
    if e.insertions == 0 || e.insertions > most {
        return Err(format!("insertions {}: from 1 to {most}", e.insertions));
    }
    for m in &e.metric {
        if !METRICS.iter().any(|(name, _)| *name == m.metric) {
            let known: Vec<&str> = METRICS.iter().map(|(n, _)| *n).collect();
            return Err(format!(
                "metric '{}': one of {}",
                m.metric,
                known.join(", ")
            ));
        }
        let finite = m.published.is_finite()
            && m.sd.is_none_or(|s| s.is_finite() && s >= 0.0)
            && m.iqr
                .is_none_or(|[a, b]| a.is_finite() && b.is_finite() && a <= b);
        if !finite || m.n == 0 {
            return Err(format!(
                "metric '{}': published, sd, iqr and n must be finite, n at least 1",
                m.metric
            ));
        }
    }
    Ok(())
}

impl Experiment {
    /// Its scenario (relative to the data file `file`), with only its
    /// random gland targets: `insertions` of them.
    pub fn scenario(&self, file: &Path) -> Result<Scenario, crate::scenario::ScenarioError> {
        let path = file.parent().unwrap_or(Path::new(".")).join(&self.scenario);
        let mut scenario = Scenario::from_file(&path)?;
        scenario.targets.notes_cases = false;
        scenario.targets.csv_mri = None;
        scenario.targets.random = self.insertions;
        Ok(scenario)
    }

    /// The row of metric `m` with the twin's `rows` beside the published
    /// number.
    pub fn row(&self, m: &MetricSpec, twin: &[TargetRow]) -> ValidationRow {
        // `read` refused a metric the rows have not.
        let get = crate::report::metric(&m.metric).unwrap_or(|_| None);
        let values: Vec<f64> = twin.iter().filter_map(get).collect();
        ValidationRow::new(
            (&self.id, &self.set, &m.metric),
            Published {
                statistic: m.statistic,
                value: m.published,
                sd: m.sd,
                iqr: m.iqr,
                n: m.n,
            },
            self.confirmed,
            &values,
        )
    }
}
