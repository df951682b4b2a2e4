//! Summary statistics of a sample: mean, 95th percentile, largest, RMS.

use serde::Serialize;

/// Mean, 95th percentile (nearest rank), maximum and RMS of a sample.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Stats {
    /// Arithmetic mean.
    pub mean: f64,
    /// 95th percentile, nearest rank.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
    /// Root mean square.
    pub rms: f64,
}

impl Stats {
    /// The statistics of `values`, none for an empty sample.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = ((0.95 * v.len() as f64).ceil() as usize).clamp(1, v.len());
        Some(Self {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p95: v[rank - 1],
            max: v[v.len() - 1],
            rms: (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt(),
        })
    }
}
