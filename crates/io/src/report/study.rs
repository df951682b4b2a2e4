//! What `sweep` and `merge` report: the summary row of each point and
//! trial, and the text of both commands.

use super::{Stats, TargetRow};
use serde::{Deserialize, Serialize};

/// Summary of one point and trial.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PointRow {
    /// Targets in the point's plan.
    pub targets: u64,
    /// Targets inserted (in the gland and reachable).
    pub inserted: u64,
    /// Targets whose tip was measured.
    pub reached: u64,
    /// Mean |tip - target| over the reached, mm.
    pub error_total_mean_mm: Option<f64>,
    /// Its 95th percentile, mm.
    pub error_total_p95_mm: Option<f64>,
    /// Its largest, mm.
    pub error_total_max_mm: Option<f64>,
    /// Mean registration part, mm.
    pub error_registration_mean_mm: Option<f64>,
    /// Mean control part, mm.
    pub error_control_mean_mm: Option<f64>,
    /// Mean deflection part, mm.
    pub error_deflection_mean_mm: Option<f64>,
    /// Mean gland-motion part, mm.
    pub error_gland_motion_mean_mm: Option<f64>,
    /// The registration's predicted TRE at the gland's centre, mm.
    pub predicted_tre_mm: Option<f64>,
    /// The markers' localisation error measured in the calibration scans
    /// (RMS), mm: with `markers.source = "image"`.
    pub measured_fle_mm: Option<f64>,
    /// Targets whose verdict lies within the predicted TRE of its limit
    /// (refused and reachable: the summary's fragile verdicts).
    pub fragile: u64,
    /// Why the point's calibration gave no registration, so that none of
    /// its targets ran (its scans showed too few markers, say): a design's
    /// outcome, not an error of the study.
    pub registration_failed: Option<String>,
    /// Seconds simulated.
    pub simulated_s: f64,
}

impl PointRow {
    /// The summary of a point's target `rows`, `simulated_s` seconds of
    /// physics, calibrated as `calibration`: the counts, the error
    /// statistics over the reached, the registration's predicted TRE (and
    /// the FLE it came from, when measured) and the verdicts it makes fragile.
    pub fn of(
        rows: &[TargetRow],
        simulated_s: f64,
        calibration: &crate::campaign::Calibration,
    ) -> Self {
        let reached: Vec<&TargetRow> = rows.iter().filter(|r| r.error_total_mm.is_some()).collect();
        let stats = |f: fn(&TargetRow) -> Option<f64>| {
            Stats::of(&reached.iter().filter_map(|r| f(r)).collect::<Vec<f64>>())
        };
        let mean = |f| stats(f).map(|s| s.mean);
        let total = stats(|r| r.error_total_mm);
        PointRow {
            targets: rows.len() as u64,
            inserted: rows.iter().filter(|r| r.inserted).count() as u64,
            reached: reached.len() as u64,
            error_total_mean_mm: total.map(|s| s.mean),
            error_total_p95_mm: total.map(|s| s.p95),
            error_total_max_mm: total.map(|s| s.max),
            error_registration_mean_mm: mean(|r| r.error_registration_mm),
            error_control_mean_mm: mean(|r| r.error_control_mm),
            error_deflection_mean_mm: mean(|r| r.error_deflection_mm),
            error_gland_motion_mean_mm: mean(|r| r.error_gland_motion_mm),
            predicted_tre_mm: calibration.predicted_tre.map(|t| t * 1e3),
            measured_fle_mm: calibration.measured_fle.map(|f| f * 1e3),
            fragile: {
                let f =
                    super::campaign::Fragile::of(rows, calibration.predicted_tre.map(|t| t * 1e3));
                (f.refused + f.reachable) as u64
            },
            registration_failed: None,
            simulated_s,
        }
    }

    /// A point of `targets` targets whose calibration failed for `why`:
    /// nothing ran.
    pub fn unregistered(targets: u64, why: String) -> Self {
        PointRow {
            targets,
            inserted: 0,
            reached: 0,
            error_total_mean_mm: None,
            error_total_p95_mm: None,
            error_total_max_mm: None,
            error_registration_mean_mm: None,
            error_control_mean_mm: None,
            error_deflection_mean_mm: None,
            error_gland_motion_mean_mm: None,
            predicted_tre_mm: None,
            measured_fle_mm: None,
            fragile: 0,
            registration_failed: Some(why),
            simulated_s: 0.0,
        }
    }
}

/// What `sweep` did.
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    /// The study file.
    pub study: String,
    /// The shard run, `I/N` (none: all points).
    pub shard: Option<String>,
    /// Points in the study.
    pub points: usize,
    /// Points this run computed.
    pub computed: usize,
    /// Points an earlier, stopped run had finished, taken from the journal.
    pub resumed: usize,
    /// Trials per point.
    pub trials: usize,
    /// The tables written.
    pub files: Vec<String>,
    /// Per point and trial of the study (or shard): its axis values (as text) and summary.
    pub summary: Vec<(u64, u64, Vec<String>, PointRow)>,
    /// Wall seconds.
    pub wall_s: f64,
}

impl SweepReport {
    /// The text report.
    pub fn render(&self) -> String {
        let mut out = format!(
            "needle-twin sweep: {} ({} points x {} trial{}{})\n",
            self.study,
            self.points,
            self.trials,
            if self.trials == 1 { "" } else { "s" },
            self.shard
                .as_ref()
                .map(|s| format!(", shard {s}: {} points", self.computed + self.resumed))
                .unwrap_or_default()
        );
        if self.resumed > 0 {
            let points = |n: usize| format!("{n} point{}", if n == 1 { "" } else { "s" });
            out.push_str(&format!(
                "resumed: {} from the journal of a stopped run, {} computed now\n",
                points(self.resumed),
                points(self.computed)
            ));
        }
        out.push_str("point trial  axes                                   reached  mean_mm   p95_mm   max_mm   tre_mm\n");
        for (p, t, axes, r) in &self.summary {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
            out.push_str(&format!(
                "{p:>5} {t:>5}  {:<38} {:>7}  {:>7}  {:>7}  {:>7}  {:>7}{}\n",
                axes.join(" "),
                r.reached,
                f(r.error_total_mean_mm),
                f(r.error_total_p95_mm),
                f(r.error_total_max_mm),
                f(r.predicted_tre_mm),
                r.registration_failed
                    .as_ref()
                    .map(|why| format!("  no registration: {why}"))
                    .unwrap_or_default()
            ));
        }
        for f in &self.files {
            let kind = if f.ends_with(".png") { "plot" } else { "table" };
            out.push_str(&format!("{kind}: {f}\n"));
        }
        out.push_str(&format!("{:.1} s wall\n", self.wall_s));
        out
    }
}

/// What `merge` did.
#[derive(Clone, Debug, Serialize)]
pub struct MergeReport {
    /// Shards joined.
    pub shards: usize,
    /// Rows of the merged target table.
    pub rows: usize,
    /// The tables written.
    pub files: Vec<String>,
}

impl MergeReport {
    /// The text report.
    pub fn render(&self) -> String {
        let mut out = format!("merged {} shards: {} target rows\n", self.shards, self.rows);
        for f in &self.files {
            out.push_str(&format!("table: {f}\n"));
        }
        out
    }
}
