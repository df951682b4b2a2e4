//! The measured-tips file (`validate --measured FILE.csv`): a user's own
//! needle tips from confirmation scans, one row per target: its label and
//! the tip seen, MRI frame, mm, and optionally the needle's direction
//! there. Read with every problem located (file, line, column).

use crate::problem::Located;
use nalgebra::{Point3, Vector3};
use std::path::Path;

/// The columns of a measured-tips CSV: the target's label and the tip seen
/// in the confirmation image, MRI frame, mm; optionally the needle's
/// direction there (any length; the twin's needle direction when absent).
pub const REQUIRED: [&str; 4] = ["label", "tip_x_mm", "tip_y_mm", "tip_z_mm"];
/// The optional columns: the needle's direction at the tip.
pub const OPTIONAL: [&str; 3] = ["dir_x", "dir_y", "dir_z"];

/// One measured tip.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredTip {
    /// Its line in the file.
    pub line: u64,
    /// The target's label.
    pub label: String,
    /// The tip, MRI frame, metres.
    pub tip: Point3<f64>,
    /// The needle's direction there (unit), when given.
    pub direction: Option<Vector3<f64>>,
}

/// The measured file, checked: labels unique, a direction all three
/// components or none, and not zero.
pub fn read(path: &Path) -> Result<Vec<MeasuredTip>, Located> {
    let fail = |p: String| Located::new(path.display(), p);
    let mut input =
        crate::csv_input::Input::open(path, "measured tips", &REQUIRED, &OPTIONAL).map_err(fail)?;
    let mut out: Vec<MeasuredTip> = Vec::new();
    while let Some(row) = input.next_row().map_err(fail)? {
        let label = row.text("label").unwrap_or("").to_string();
        if label.is_empty() {
            return Err(fail(row.problem("label", "is empty".into())));
        }
        if let Some(first) = out.iter().find(|m| m.label == label) {
            return Err(fail(row.problem(
                "label",
                format!("'{label}' is already measured on line {}", first.line),
            )));
        }
        let mm = |c: &str| row.number(c).map_err(fail);
        let tip = Point3::new(mm("tip_x_mm")?, mm("tip_y_mm")?, mm("tip_z_mm")?) / 1e3;
        let given = OPTIONAL.iter().filter(|c| row.text(c).is_some()).count();
        let direction = match given {
            0 => None,
            3 => {
                let d = Vector3::new(mm("dir_x")?, mm("dir_y")?, mm("dir_z")?);
                if d.norm() < 1e-12 {
                    return Err(fail(row.problem("dir_x", "the direction is zero".into())));
                }
                Some(d.normalize())
            }
            _ => {
                return Err(fail(format!(
                    "line {}: give all of dir_x, dir_y, dir_z or none",
                    row.line
                )));
            }
        };
        out.push(MeasuredTip {
            line: row.line,
            label,
            tip,
            direction,
        });
    }
    if out.is_empty() {
        return Err(fail("no measured tips".into()));
    }
    Ok(out)
}
