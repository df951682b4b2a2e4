//! `inspect`: what a recording holds.

use crate::record::{EntityRows, Recording};
use crate::record::{PROVENANCE, target_and_landing};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One timeline's extent.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TimelineUser {
    /// The timeline.
    pub name: String,
    /// First value (seconds for `sim_time`, the number otherwise).
    pub min: f64,
    /// Last value.
    pub max: f64,
}

/// One target's landing.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TargetLanding {
    /// 1-based label (`t1`...).
    pub target: usize,
    /// The target, robot frame, mm.
    pub target_mm: [f64; 3],
    /// Where the simulated tip landed, mm (none when it did not run).
    pub landed_mm: Option<[f64; 3]>,
    /// Distance between them, mm.
    pub error_mm: Option<f64>,
}

/// The summary of a recording.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct InspectReport {
    /// The file.
    pub file: String,
    /// Its size, bytes.
    pub bytes: u64,
    /// The recording id.
    pub recording_id: Option<String>,
    /// The program that wrote it.
    pub program: Option<String>,
    /// The command line that produced it.
    pub command_line: Option<Vec<String>>,
    /// Chunks decoded.
    pub chunks: usize,
    /// Rows per entity.
    pub entities: BTreeMap<String, EntityRows>,
    /// Timelines and their ranges.
    pub timelines: Vec<TimelineUser>,
    /// The final tip error per target.
    pub targets: Vec<TargetLanding>,
    /// A `serve` recording's messages in and out, with their wall time, s.
    pub messages: Vec<(Option<f64>, String)>,
    /// The Parquet tables `--export` wrote (docs/recordings.md).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub exported: Vec<String>,
}

impl InspectReport {
    /// Summarises `recording` (`bytes` long).
    pub fn new(recording: &Recording, bytes: u64) -> Self {
        // Any command's provenance has these two fields.
        let provenance: Option<serde_json::Value> = recording
            .document(PROVENANCE)
            .and_then(|t| serde_json::from_str(&t).ok());
        let program = provenance
            .as_ref()
            .and_then(|p| p["program"].as_str().map(str::to_string));
        let command_line = provenance.as_ref().and_then(|p| {
            p["command_line"].as_array().map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(str::to_string))
                    .collect()
            })
        });
        let entities = recording.entities();
        let timelines = recording
            .timelines()
            .into_iter()
            .map(|(name, (lo, hi))| {
                let scale = if name.ends_with("_time") { 1e-9 } else { 1.0 };
                TimelineUser {
                    min: lo as f64 * scale,
                    max: hi as f64 * scale,
                    name,
                }
            })
            .collect();
        let count = entities
            .keys()
            .filter(|e| {
                e.rsplit('/').next().is_some_and(|l| {
                    l.len() > 1 && l.starts_with('t') && l[1..].chars().all(|c| c.is_ascii_digit())
                }) && e.contains("/targets/")
            })
            .count();
        let f = |p: [f32; 3]| p.map(f64::from);
        let targets = (0..count)
            .filter_map(|i| {
                let (target, landed) = target_and_landing(recording, i);
                let target = f(target?);
                let landed = landed.map(f);
                Some(TargetLanding {
                    target: i + 1,
                    target_mm: target,
                    error_mm: landed.map(|l| {
                        ((l[0] - target[0]).powi(2)
                            + (l[1] - target[1]).powi(2)
                            + (l[2] - target[2]).powi(2))
                        .sqrt()
                    }),
                    landed_mm: landed,
                })
            })
            .collect();
        Self {
            file: recording.file.clone(),
            bytes,
            recording_id: recording.recording_id.clone(),
            program,
            command_line,
            chunks: recording.chunks.len(),
            entities,
            timelines,
            targets,
            messages: recording.text_log_on(crate::record::session::MESSAGES, "wall_time"),
            exported: Vec::new(),
        }
    }

    /// Terminal summary.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} bytes, {} chunks, recording id {}",
            self.file,
            self.bytes,
            self.chunks,
            self.recording_id.as_deref().unwrap_or("-")
        );
        if let (Some(p), Some(c)) = (&self.program, &self.command_line) {
            let _ = writeln!(s, "written by {p}: {}", c.join(" "));
        }
        let _ = writeln!(s, "timelines:");
        for t in &self.timelines {
            let unit = if t.name.ends_with("_time") { " s" } else { "" };
            let _ = writeln!(s, "  {:<10} {:.3} .. {:.3}{unit}", t.name, t.min, t.max);
        }
        let _ = writeln!(
            s,
            "{:<72} {:>6} {:>8}",
            format!("entities ({}), rows:", self.entities.len()),
            "static",
            "temporal"
        );
        for (e, r) in &self.entities {
            let _ = writeln!(s, "  {e:<70} {:>6} {:>8}", r.static_rows, r.temporal_rows);
        }
        if !self.targets.is_empty() {
            let _ = writeln!(
                s,
                "final tip error per target (target to landed tip, robot frame):"
            );
            for t in &self.targets {
                let _ = writeln!(
                    s,
                    "  t{:<4} ({:.3}, {:.3}, {:.3}) mm  {}",
                    t.target,
                    t.target_mm[0],
                    t.target_mm[1],
                    t.target_mm[2],
                    t.error_mm
                        .map(|e| format!("{e:.5} mm"))
                        .unwrap_or_else(|| "not run".into())
                );
            }
        }
        if !self.messages.is_empty() {
            let _ = writeln!(s, "session messages (wall time):");
            for (t, text) in &self.messages {
                let _ = writeln!(s, "  {:9.3} s  {text}", t.unwrap_or(0.0));
            }
        }
        for f in &self.exported {
            let _ = writeln!(s, "table: {f}");
        }
        s
    }
}

/// How a replay compared with its recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The recording.
    pub file: String,
    /// The program that recorded it.
    pub recorded_by: String,
    /// The program replaying it.
    pub replayed_by: String,
    /// Plan entries.
    pub targets: usize,
    /// Entries that are the same: a tip bit for bit the same, or no tip in
    /// either run (a rejected target).
    pub identical: usize,
    /// Entries with a tip in both runs.
    pub tips_both: usize,
    /// Of those, the tips bit for bit the same.
    pub tips_identical: usize,
    /// Largest tip difference, mm (0 when identical).
    pub max_difference_mm: f64,
    /// Entries measured in one run but not the other.
    pub mismatched: usize,
    /// Whether the physics reproduced the recording exactly.
    pub reproduced: bool,
}

impl ReplayReport {
    /// One paragraph.
    pub fn render(&self) -> String {
        format!(
            "{}: recorded by {}, replayed by {}\n{} of {} measured tips reproduced bit for bit ({} of {} targets gave no tip in either run); largest tip difference {:.9} mm; {} measured in one run only\n{}\n",
            self.file,
            self.recorded_by,
            self.replayed_by,
            self.tips_identical,
            self.tips_both,
            self.identical - self.tips_identical,
            self.targets,
            self.max_difference_mm,
            self.mismatched,
            if self.reproduced {
                "reproduced: yes"
            } else {
                "reproduced: NO"
            }
        )
    }
}
