//! A recording's time series as columns: every temporal row of the kinds
//! the viewer plots or moves (scalars, transforms, points, text logs), by
//! entity, with its `sim_time`. What the Python package's `Recording` gives
//! as Arrow tables, so a notebook can plot force against depth without the
//! viewer.

use super::Recording;
use serde::Serialize;

/// One entity's rows of one kind.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Series {
    /// The entity path (`plots/tissue`, `world/robot/tip`, `events`).
    pub entity: String,
    /// `scalars`, `translation` (mm), `rotation` (quaternion x, y, z, w),
    /// `points` (the row's first point, mm) or `text`.
    pub kind: &'static str,
    /// Each row's `sim_time`, s (none for a static row).
    pub time_s: Vec<Option<f64>>,
    /// Each row's numbers (a scalars row has one per series).
    pub values: Vec<Vec<f64>>,
    /// Each row's text, for `text`.
    pub text: Vec<String>,
}

impl Recording {
    /// Every entity's temporal rows of each kind, entity by entity in path
    /// order; static rows (the URDF's geometry, documents) are left out.
    pub fn series(&self) -> Vec<Series> {
        let mut out = Vec::new();
        for (entity, rows) in self.entities() {
            if rows.temporal_rows == 0 {
                continue;
            }
            out.extend(self.series_of(&entity));
        }
        out
    }

    fn series_of(&self, entity: &str) -> Vec<Series> {
        let of = |kind, rows: Vec<(Option<f64>, Vec<f64>)>| Series {
            entity: entity.to_string(),
            kind,
            time_s: rows.iter().map(|r| r.0).collect(),
            values: rows.into_iter().map(|r| r.1).collect(),
            text: Vec::new(),
        };
        let first_points = self
            .points(entity)
            .into_iter()
            .filter_map(|(t, v)| v.first().map(|p| (t, *p)))
            .collect();
        let mut out = vec![
            of("scalars", self.scalar_rows(entity)),
            of("translation", widened(self.translations(entity))),
            of("rotation", widened(self.rotations(entity))),
            of("points", widened(first_points)),
        ];
        let log: Vec<_> = self
            .text_log(entity)
            .into_iter()
            .filter(|r| r.0.is_some())
            .collect();
        out.push(Series {
            entity: entity.to_string(),
            kind: "text",
            time_s: log.iter().map(|r| r.0).collect(),
            values: Vec::new(),
            text: log.into_iter().map(|r| r.1).collect(),
        });
        out.retain(|s| !s.time_s.is_empty());
        out
    }

    /// Every temporal `Scalars` row at `entity`, all its series.
    fn scalar_rows(&self, entity: &str) -> Vec<(Option<f64>, Vec<f64>)> {
        let mut rows: Vec<(Option<f64>, Vec<f64>)> = Vec::new();
        for k in 0.. {
            let s = self.scalar_series(entity, k);
            if s.is_empty() {
                break;
            }
            if k == 0 {
                rows = s.into_iter().map(|(t, v)| (t, vec![v])).collect();
            } else if s.len() == rows.len() {
                for (r, (_, v)) in rows.iter_mut().zip(s) {
                    r.1.push(v);
                }
            } else {
                break;
            }
        }
        rows.retain(|r| r.0.is_some());
        rows
    }
}

/// The temporal rows of `rows` (static ones left out), their f32 numbers
/// widened to f64.
fn widened<const N: usize>(rows: Vec<(Option<f64>, [f32; N])>) -> Vec<(Option<f64>, Vec<f64>)> {
    rows.into_iter()
        .filter(|r| r.0.is_some())
        .map(|(t, v)| (t, v.iter().map(|&x| f64::from(x)).collect()))
        .collect()
}
