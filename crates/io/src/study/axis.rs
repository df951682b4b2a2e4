//! One axis of a study: its values as written (a list, or a range of
//! evenly spaced steps), their common type, and the check that applies each
//! value to the base scenario before any point runs.

use super::file::{scenario_of, value_text};
use crate::scenario::Scenario;
use crate::scenario::set_field;
use serde::Deserialize;

/// An axis as written: a list of values, or a range.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
enum AxisSpec {
    List(Vec<toml::Value>),
    Range { from: f64, to: f64, steps: usize },
}

/// One axis, checked: its scenario field and its values.
#[derive(Clone, Debug)]
pub(crate) struct Axis {
    /// The dotted scenario field, also its table column's name.
    pub(crate) field: String,
    /// Its values (a range's steps, evenly spaced).
    pub(crate) values: Vec<toml::Value>,
    /// A range: random designs draw from [from, to].
    pub(crate) range: Option<(f64, f64)>,
    /// Its column's type: every value a number (f64), a bool or a string.
    pub(crate) kind: ColumnKind,
}

/// The type every value of an axis shares, and so its table column's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ColumnKind {
    /// Integers and floats, stored as f64.
    Number,
    /// `true` and `false`.
    Bool,
    /// Strings.
    Text,
}

/// An axis' values and, for a range, its ends.
type Values = (Vec<toml::Value>, Option<(f64, f64)>);

impl AxisSpec {
    /// The values it lists or the range's steps, and the range.
    fn values(self) -> Result<Values, String> {
        match self {
            AxisSpec::List(v) => Ok((v, None)),
            AxisSpec::Range { from, to, steps } => {
                if !(from.is_finite() && to.is_finite()) || steps == 0 {
                    return Err(format!(
                        "a range needs finite ends and steps >= 1, got {from} to {to} in {steps}"
                    ));
                }
                let v = (0..steps)
                    .map(|i| {
                        let f = if steps == 1 {
                            0.0
                        } else {
                            i as f64 / (steps - 1) as f64
                        };
                        toml::Value::Float(from + (to - from) * f)
                    })
                    .collect();
                Ok((v, Some((from, to))))
            }
        }
    }
}

impl ColumnKind {
    /// The kind all of `values` share, or none when they mix kinds.
    fn of(values: &[toml::Value]) -> Option<Self> {
        if values.iter().all(|v| v.is_integer() || v.is_float()) {
            Some(ColumnKind::Number)
        } else if values.iter().all(toml::Value::is_bool) {
            Some(ColumnKind::Bool)
        } else if values.iter().all(toml::Value::is_str) {
            Some(ColumnKind::Text)
        } else {
            None
        }
    }
}

impl Axis {
    /// Axis `name` as written, checked by applying each of its values to
    /// `base_table` (the base scenario with the study's `[set]`).
    pub(crate) fn read(
        name: &str,
        spec: &toml::Value,
        base_table: &toml::Table,
        base: &Scenario,
    ) -> Result<Self, String> {
        let spec: AxisSpec = spec.clone().try_into().map_err(|_| {
            "must be a list of values or { from = A, to = B, steps = N }".to_string()
        })?;
        let (values, range) = spec.values()?;
        if values.is_empty() {
            return Err("has no values".into());
        }
        let kind = ColumnKind::of(&values).ok_or("mixes values of different types")?;
        for v in &values {
            let mut t = base_table.clone();
            set_field(&mut t, name, v.clone())?;
            scenario_of(&t, base).map_err(|e| {
                format!(
                    "= {}: {}",
                    value_text(v),
                    e.trim_start_matches(&format!("{}: ", base.path.display()))
                )
            })?;
        }
        Ok(Axis {
            field: name.to_string(),
            values,
            range,
            kind,
        })
    }
}
