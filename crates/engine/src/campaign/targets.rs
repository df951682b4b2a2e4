//! The main job's targets: the course notes' cases, the gland's centre,
//! targets drawn in the gland and the scenario's CSV of MRI targets, each
//! labelled.

use super::{CampaignError, TARGETS_STREAM};
use crate::frames::Transform;
use crate::geometry::{point_m, rng_stream, sample_in_gland};
use crate::kinematics::{JointValues, Kinematics};
use crate::model::RobotModel;
use crate::problem::Located;
use crate::scenario::{GivenFrame, Scenario};
use nalgebra::Point3;
use std::path::Path;

/// Where a target came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetSource {
    /// The course notes' kinematics case k (docs/model.md S6).
    NotesCase(u8),
    /// The course notes' gland centre (S7).
    GlandCentre,
    /// Drawn in the gland.
    Random,
    /// From the scenario's CSV.
    Csv,
}

/// One target of the campaign, in the MRI image.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetSpec {
    /// `t1`, `t2`, ...
    pub label: String,
    /// Where it came from.
    pub source: TargetSource,
    /// MRI frame, metres.
    pub mri: Point3<f64>,
}

/// The campaign's targets: the course notes' cases, `random` gland targets (the
/// scenario's count unless overridden) and the scenario's CSV of MRI targets.
pub fn targets(
    model: &RobotModel,
    scenario: &Scenario,
    random: Option<usize>,
    seed: u64,
) -> Result<Vec<TargetSpec>, CampaignError> {
    let truth = scenario.mri_from_robot_true();
    let n = random.unwrap_or(scenario.targets.random);
    let mut out: Vec<TargetSpec> = robot_targets(model, scenario, n, seed)
        .into_iter()
        .map(|(source, p)| TargetSpec {
            label: String::new(),
            source,
            mri: truth.apply(&p),
        })
        .collect();
    let csv_path = scenario
        .targets
        .csv_mri
        .as_ref()
        .map(|c| scenario.resolve(c));
    let mut csv_rows: Vec<(usize, u64)> = Vec::new();
    if let Some(path) = &csv_path {
        csv_rows = csv_targets(path, &truth, &scenario.gland(), &mut out)?;
    }
    if out.len() > MAX_TARGETS {
        return Err(CampaignError::Targets(Located::new(
            scenario.path.display(),
            format!(
                "{} targets from the notes' cases, targets.random and targets.csv_mri together; at most {MAX_TARGETS} are taken in one run",
                out.len()
            ),
        )));
    }
    label_targets(&mut out, &csv_rows, csv_path.as_deref())?;
    Ok(out)
}

/// The targets given in the robot frame: the course notes' cases and the
/// gland's centre (when the scenario asks for them), then `n` drawn in the
/// gland from the run's seed.
fn robot_targets(
    model: &RobotModel,
    scenario: &Scenario,
    n: usize,
    seed: u64,
) -> Vec<(TargetSource, Point3<f64>)> {
    let kin = Kinematics::new(model);
    let gland = scenario.gland();
    let mut robot_points: Vec<(TargetSource, Point3<f64>)> = Vec::new();
    if scenario.targets.notes_cases {
        let cases = [
            kin.fk(&JointValues::from_user(0.0, 0.0, 45.0)),
            kin.fk(&JointValues::from_user(0.0, 30.0, 45.0)),
            kin.fk(&JointValues::from_user(10.0, 30.0, 45.0)),
            point_m([30.0, -20.0, -50.0]),
        ];
        for (k, p) in cases.into_iter().enumerate() {
            robot_points.push((TargetSource::NotesCase(k as u8 + 1), p));
        }
        robot_points.push((TargetSource::GlandCentre, gland.centre));
    }
    let mut rng = rng_stream(seed, TARGETS_STREAM, 0);
    for _ in 0..n {
        robot_points.push((
            TargetSource::Random,
            sample_in_gland(&gland, scenario.targets.sampling, &mut rng),
        ));
    }
    robot_points
}

/// Appends the CSV's targets to `out`; returns each one's place in `out`
/// and its line in the file.
fn csv_targets(
    path: &Path,
    truth: &Transform,
    gland: &crate::geometry::Gland,
    out: &mut Vec<TargetSpec>,
) -> Result<Vec<(usize, u64)>, CampaignError> {
    let mut csv_rows = Vec::new();
    let rows = read_targets_csv(path)?;
    let csv_mri = DefaultFrame {
        frame: GivenFrame::Mri,
        said_by: "targets.csv_mri: rows without a frame column are MRI, RAS",
    };
    check_units(&rows, truth, gland)
        .and_then(|()| check_frames(&rows, csv_mri, truth, gland))
        .map_err(|problem| CampaignError::Targets(Located::new(path.display(), problem)))?;
    for t in rows {
        csv_rows.push((out.len(), t.line));
        out.push(TargetSpec {
            label: t.label.unwrap_or_default(),
            source: TargetSource::Csv,
            // Rows without a frame are MRI (the field's name says so); a
            // robot row is where the robot really is, as the notes' cases.
            mri: match t.frame.unwrap_or(GivenFrame::Mri) {
                GivenFrame::Mri => t.point,
                GivenFrame::Robot => truth.apply(&t.point),
            },
        });
    }
    Ok(csv_rows)
}

/// Refuses a targets file none of whose targets lies in the gland when
/// half of them would, read in another unit (`units::targets`): each row
/// scaled in its own frame.
pub fn check_units(
    rows: &[CsvTarget],
    truth: &Transform,
    gland: &crate::geometry::Gland,
) -> Result<(), String> {
    let to_robot = truth.inverse();
    crate::units::targets(rows.len(), |k, scale| {
        let t = &rows[k];
        let p = Point3::from(t.point.coords * scale);
        let robot = match t.frame.unwrap_or(GivenFrame::Mri) {
            GivenFrame::Mri => to_robot.apply(&p),
            GivenFrame::Robot => p,
        };
        (robot - gland.centre).norm() <= gland.radius
    })
}

/// How the rows of a targets file without a `frame` column are read, for
/// [`check_frames`]: their frame and what says so (a flag, a field).
#[derive(Clone, Copy, Debug)]
pub struct DefaultFrame {
    /// The frame.
    pub frame: GivenFrame,
    /// What says so, as a user would change it (`--frame robot, the default`).
    pub said_by: &'static str,
}

/// Another reading of a targets file than the one asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Reading {
    /// Each row in the other frame (robot for MRI, MRI for robot).
    OtherFrame,
    /// MRI rows mirrored through the scanner's z axis (LPS for RAS).
    Mirrored,
}

/// Refuses a targets file none of whose targets lies in the gland as read
/// (rows without a frame column in `default.frame`) while at least half
/// would in the other frame, or mirrored between LPS and RAS: the two
/// mistakes a file from a planning tool makes silently (robot rows given
/// as MRI, DICOM's LPS given as RAS), which otherwise end in every target
/// refused, or one inserted at the mirrored point. The message names the
/// frame it was read in, the frame it looks like and what says so.
pub fn check_frames(
    rows: &[CsvTarget],
    default: DefaultFrame,
    truth: &Transform,
    gland: &crate::geometry::Gland,
) -> Result<(), String> {
    let to_robot = truth.inverse();
    let inside = |reading: Option<Reading>| {
        rows.iter()
            .filter(|t| {
                let frame = t.frame.unwrap_or(default.frame);
                let (frame, p) = match reading {
                    None => (frame, t.point),
                    Some(Reading::OtherFrame) => (other(frame), t.point),
                    // Only MRI rows have an LPS/RAS to confuse.
                    Some(Reading::Mirrored) if frame == GivenFrame::Mri => {
                        (frame, Point3::new(-t.point.x, -t.point.y, t.point.z))
                    }
                    Some(Reading::Mirrored) => (frame, t.point),
                };
                let robot = match frame {
                    GivenFrame::Robot => p,
                    GivenFrame::Mri => to_robot.apply(&p),
                };
                gland.contains(&robot)
            })
            .count()
    };
    if rows.is_empty() || inside(None) > 0 {
        return Ok(());
    }
    let n = rows.len();
    let columns = rows.iter().filter(|t| t.frame.is_some()).count();
    let read_as = if columns == 0 {
        format!(
            "read in the {} frame ({})",
            name(default.frame),
            default.said_by
        )
    } else {
        "read in the frames its frame column names".to_string()
    };
    for reading in [Reading::OtherFrame, Reading::Mirrored] {
        let would = inside(Some(reading));
        if 2 * would < n {
            continue;
        }
        let looks = match (reading, columns) {
            (Reading::OtherFrame, 0) => format!(
                "{would} would in the {} frame: they look like {} coordinates; say so with a frame column, or give the frame of the rows without one ({})",
                name(other(default.frame)),
                name(other(default.frame)),
                default.said_by
            ),
            (Reading::OtherFrame, _) => {
                format!("{would} would with robot and mri swapped: its frame column looks swapped")
            }
            (Reading::Mirrored, _) => format!(
                "{would} would mirrored (x and y negated): they look like LPS coordinates (DICOM, ITK) read as RAS, or the reverse; give each row its frame column, lps or ras"
            ),
        };
        return Err(format!(
            "{read_as}, none of its {n} targets lies in the gland, and {looks}"
        ));
    }
    Ok(())
}

/// The frame a robot/MRI mix-up swaps `f` for.
fn other(f: GivenFrame) -> GivenFrame {
    match f {
        GivenFrame::Robot => GivenFrame::Mri,
        GivenFrame::Mri => GivenFrame::Robot,
    }
}

/// A frame's name in a message.
fn name(f: GivenFrame) -> &'static str {
    match f {
        GivenFrame::Robot => "robot",
        GivenFrame::Mri => "MRI",
    }
}

/// Unlabelled targets are t1, t2, ... by their place in the run; a CSV
/// label (at `csv_rows`: place, line) may not take the name of another
/// target.
fn label_targets(
    out: &mut [TargetSpec],
    csv_rows: &[(usize, u64)],
    csv_path: Option<&Path>,
) -> Result<(), CampaignError> {
    let generated: std::collections::HashSet<String> = out
        .iter()
        .enumerate()
        .filter(|(_, t)| t.label.is_empty())
        .map(|(i, _)| format!("t{}", i + 1))
        .collect();
    for (k, line) in csv_rows {
        if generated.contains(&out[*k].label) {
            return Err(CampaignError::Targets(Located::new(
                csv_path
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
                format!(
                    "line {line}, column label: '{}' is the name the run gives another target (unlabelled targets are t1, t2, ... in run order); choose another label",
                    out[*k].label
                ),
            )));
        }
    }
    for (i, t) in out.iter_mut().enumerate() {
        if t.label.is_empty() {
            t.label = format!("t{}", i + 1);
        }
    }
    Ok(())
}

/// The one table's `limits::counts::TARGETS`, under this module's name for it.
pub use crate::limits::counts::TARGETS as MAX_TARGETS;

/// One row of a targets CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvTarget {
    /// The physical line it was on.
    pub line: u64,
    /// Its `label` column, when the file has one.
    pub label: Option<String>,
    /// Its `frame` column, when the file has one; else the command's frame.
    pub frame: Option<GivenFrame>,
    /// The point, metres, in its frame.
    pub point: Point3<f64>,
}

/// A Slicer point list's points as MRI targets, each named by its label
/// (unlabelled ones by their place in the run); `at` is the control point's
/// index or the fcsv's line.
fn markups_targets(path: &Path) -> Result<Vec<CsvTarget>, String> {
    let points = crate::slicer::read_points(path)?;
    if points.len() > MAX_TARGETS {
        return Err(format!(
            "{} points; at most {MAX_TARGETS} are taken in one run (split the list)",
            points.len()
        ));
    }
    let mut labels: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut out = Vec::with_capacity(points.len());
    for p in points {
        let label = (!p.label.is_empty()).then(|| p.label.clone());
        if let Some(l) = &label
            && let Some(first) = labels.insert(l.clone(), p.at)
        {
            return Err(format!(
                "point {} is labelled '{l}', as point {first} is: labels name targets, so they must differ",
                p.at
            ));
        }
        out.push(CsvTarget {
            line: p.at as u64,
            label,
            frame: Some(GivenFrame::Mri),
            point: point_m(p.ras_mm),
        });
    }
    Ok(out)
}

/// The columns of a targets CSV: `x_mm,y_mm,z_mm` required, `label` and
/// `frame` (`robot` or `mri`) optional, in any order.
pub(crate) const TARGET_COLUMNS: [&str; 3] = ["x_mm", "y_mm", "z_mm"];

/// Reads a targets CSV (see [`crate::csv_input`] for what is allowed), or
/// a 3D Slicer point list (`.mrk.json`, `.fcsv`: MRI targets, LPS turned
/// into RAS, see [`crate::slicer`]): at most [`MAX_TARGETS`] rows, refused
/// past that before the rest is read; labels must be unique and not empty.
pub fn read_targets_csv(path: &Path) -> Result<Vec<CsvTarget>, CampaignError> {
    let file = path.display().to_string();
    let err = |problem: String| CampaignError::Targets(Located::new(&file, problem));
    if crate::slicer::is_markups(path) {
        return markups_targets(path).map_err(err);
    }
    let mut input =
        crate::csv_input::Input::open(path, "targets", &TARGET_COLUMNS, &["label", "frame"])
            .map_err(err)?;
    let mut out: Vec<CsvTarget> = Vec::new();
    let mut labels: std::collections::HashMap<String, u64> = std::collections::HashMap::new();
    while let Some(row) = input.next_row().map_err(err)? {
        if out.len() == MAX_TARGETS {
            return Err(err(format!(
                "line {}: more than {MAX_TARGETS} targets; at most {MAX_TARGETS} are taken in one run (split the file)",
                row.line
            )));
        }
        let [x, y, z] = [row.number("x_mm"), row.number("y_mm"), row.number("z_mm")];
        let point = point_m([x.map_err(err)?, y.map_err(err)?, z.map_err(err)?]);
        let label = match row.text("label") {
            None => None,
            Some("") => return Err(err(row.problem("label", "is empty".into()))),
            Some(l) => {
                if let Some(first) = labels.insert(l.to_string(), row.line) {
                    return Err(err(row.problem(
                        "label",
                        format!("'{l}' is already the label of line {first}"),
                    )));
                }
                Some(l.to_string())
            }
        };
        // Frame words in any case; `lps` is the scanner's frame as DICOM
        // and ITK write it, turned into the twin's RAS.
        let frame_word = row.text("frame").map(str::to_ascii_lowercase);
        let (frame, point) = match frame_word.as_deref() {
            None => (None, point),
            Some("robot") => (Some(GivenFrame::Robot), point),
            Some("mri" | "ras") => (Some(GivenFrame::Mri), point),
            Some("lps") => (
                Some(GivenFrame::Mri),
                Point3::new(-point.x, -point.y, point.z),
            ),
            Some(_) => {
                let f = row.text("frame").unwrap_or_default();
                return Err(err(row.problem(
                    "frame",
                    format!("'{f}' is not a frame: robot, mri (or ras), or lps"),
                )));
            }
        };
        out.push(CsvTarget {
            line: row.line,
            label,
            frame,
            point,
        });
    }
    Ok(out)
}
