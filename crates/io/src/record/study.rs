//! A study watched live (`sweep --connect`): each point and trial goes to
//! the viewer the moment it ends, as scalars on the `point` sequence (one
//! series per measure, so a trend shows as the study runs) and a line in a
//! text log naming the point's axis values. A study writes no recording
//! file: its tables are its results.

use super::{RecordError, Recorder, Viewer};

/// The entity of the per-point lines.
pub const POINTS: &str = "study/points";
/// The root of the per-point measures (`study/<measure>`).
pub const MEASURES: &str = "study";

/// A study streamed to a viewer.
pub struct LiveStudy {
    rec: Recorder,
}

impl LiveStudy {
    /// Opens the stream to `viewer`, its id made of the study's file and shard.
    pub fn open(viewer: &Viewer, study: &str) -> Result<Self, RecordError> {
        let id = super::recording_id("sweep-live", &[study.as_bytes()]);
        Ok(Self {
            rec: Recorder::open(None, &id, Some(viewer))?,
        })
    }

    /// Sends point `point`'s trial `trial`: its axis values (`field=value`)
    /// and its measures (name, value; none when no target was reached).
    pub fn point(
        &mut self,
        point: u64,
        trial: u64,
        axes: &[String],
        measures: &[(&str, Option<f64>)],
    ) {
        self.rec.set_sequence("point", point as i64);
        self.rec.set_sequence("trial", trial as i64);
        let mut line = format!("point {point} trial {trial}: {}", axes.join(", "));
        for (name, value) in measures {
            match value {
                Some(v) => {
                    self.rec
                        .log(&format!("{MEASURES}/{name}"), &rerun::Scalars::single(*v));
                    line.push_str(&format!("; {name} {v:.4}"));
                }
                None => line.push_str(&format!("; {name} none")),
            }
        }
        self.rec.log(POINTS, &rerun::TextLog::new(line));
        self.rec.flush();
    }

    /// Closes the stream (the viewer keeps what it received).
    pub fn close(self) -> Result<(), RecordError> {
        self.rec.finish().map(|_| ())
    }
}
