//! The designs: the points a study runs, each a value for every axis, from
//! its checked axes. A grid takes every combination, a random design draws
//! its points from a stream seeded by the study's seed.

use super::Axis;
use serde::Deserialize;

/// The one table's `limits::counts::STUDY_POINTS`, under this module's name for it.
pub use crate::limits::counts::STUDY_POINTS as MAX_POINTS;

/// One point of a design: a value for each axis, in the axes' order.
pub(crate) type Point = Vec<toml::Value>;

/// `design` kinds of the study file.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum DesignKind {
    /// Every combination of the axes' values, the last axis fastest.
    #[default]
    Grid,
    /// `points` draws, each axis uniform over its list or range.
    Random,
}

/// The points of a `kind` design over `axes` (`points`: the study file's
/// field of that name), or what is wrong with the study's fields.
pub(crate) fn points(
    kind: DesignKind,
    points: Option<usize>,
    axes: &[Axis],
    seed: u64,
) -> Result<Vec<Point>, String> {
    match kind {
        DesignKind::Grid => {
            if points.is_some() {
                return Err(
                    "field 'points': only a random design takes it (a grid has every combination)"
                        .into(),
                );
            }
            grid(axes)
        }
        DesignKind::Random => {
            let n = points
                .filter(|n| (1..=MAX_POINTS).contains(n))
                .ok_or_else(|| {
                    format!("field 'points': a random design needs 1 to {MAX_POINTS} points")
                })?;
            Ok(random(axes, n, seed))
        }
    }
}

/// Every combination of the axes' values, the last axis fastest: point `i`
/// is `i` written in the mixed radix of the axes' lengths.
fn grid(axes: &[Axis]) -> Result<Vec<Point>, String> {
    let n: usize = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .filter(|n| *n <= MAX_POINTS)
        .ok_or_else(|| format!("the grid has more than {MAX_POINTS} points"))?;
    Ok((0..n)
        .map(|mut i| {
            let mut p = vec![toml::Value::Boolean(false); axes.len()];
            for (k, a) in axes.iter().enumerate().rev() {
                p[k] = a.values[i % a.values.len()].clone();
                i /= a.values.len();
            }
            p
        })
        .collect())
}

/// `n` seeded draws: a range axis uniform over [from, to], a list axis one
/// of its values, each equally likely.
fn random(axes: &[Axis], n: usize, seed: u64) -> Vec<Point> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            axes.iter()
                .map(|a| match a.range {
                    Some((from, to)) => {
                        toml::Value::Float(from + (to - from) * rng.random::<f64>())
                    }
                    None => a.values[rng.random_range(0..a.values.len())].clone(),
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::ColumnKind;

    fn axis(field: &str, values: &[i64], range: Option<(f64, f64)>) -> Axis {
        Axis {
            field: field.into(),
            values: values.iter().map(|v| toml::Value::Integer(*v)).collect(),
            range,
            kind: ColumnKind::Number,
        }
    }

    #[test]
    fn a_grid_holds_every_combination_the_last_axis_fastest() {
        let axes = [axis("a", &[1, 2], None), axis("b", &[10, 20, 30], None)];
        let grid = points(DesignKind::Grid, None, &axes, 0).unwrap();
        let ints: Vec<Vec<i64>> = grid
            .iter()
            .map(|p| p.iter().map(|v| v.as_integer().unwrap()).collect())
            .collect();
        assert_eq!(ints, [[1, 10], [1, 20], [1, 30], [2, 10], [2, 20], [2, 30]]);
        assert!(points(DesignKind::Grid, Some(3), &axes, 0).is_err());
    }

    #[test]
    fn a_random_design_draws_its_points_from_its_seed_within_each_range() {
        let axes = [axis("a", &[1, 2], None), axis("b", &[0], Some((1.0, 2.0)))];
        let one = points(DesignKind::Random, Some(50), &axes, 7).unwrap();
        assert_eq!(one, points(DesignKind::Random, Some(50), &axes, 7).unwrap());
        assert_ne!(one, points(DesignKind::Random, Some(50), &axes, 8).unwrap());
        for p in &one {
            assert!([1, 2].contains(&p[0].as_integer().unwrap()));
            assert!((1.0..=2.0).contains(&p[1].as_float().unwrap()));
        }
        assert!(points(DesignKind::Random, None, &axes, 7).is_err());
        assert!(points(DesignKind::Random, Some(MAX_POINTS + 1), &axes, 7).is_err());
    }
}
