//! Marker observations as a CSV file, one row per marker per pose:
//! `pose,translation_mm,rotation_deg,insertion_mm,marker,x_mm,y_mm,z_mm`
//! (pose an integer label, the joint values of that pose, the marker 1..4 and
//! where the scanner saw it, MRI frame, mm); or one row per pose,
//! `pose,translation_mm,rotation_deg,insertion_mm,markups`, naming a 3D
//! Slicer point list (`.mrk.json` or `.fcsv`, beside the CSV or at a path
//! from it) whose points are the markers seen at that pose, labelled by
//! their number (`1`, `M1`, `marker 1`, ...) and in the file's own
//! coordinate system (LPS turned into the MRI frame's RAS).

use crate::calibration::Observation;
use crate::geometry::{mm, point_m};
use crate::kinematics::JointValues;
use crate::model::MARKER_COUNT;
use std::path::Path;

/// Why an observations file cannot be used: the file, and the row's line
/// (the header is line 1) when one row is bad.
pub type ObservationsError = crate::problem::Located;

#[derive(serde::Serialize)]
struct Row {
    pose: usize,
    translation_mm: f64,
    rotation_deg: f64,
    insertion_mm: f64,
    marker: u8,
    x_mm: f64,
    y_mm: f64,
    z_mm: f64,
}

/// The one table's `limits::counts::OBSERVATIONS`, under this module's name for it.
pub use crate::limits::counts::OBSERVATIONS as MAX_OBSERVATIONS;

/// The columns of an observations file.
pub const OBSERVATION_COLUMNS: [&str; 8] = [
    "pose",
    "translation_mm",
    "rotation_deg",
    "insertion_mm",
    "marker",
    "x_mm",
    "y_mm",
    "z_mm",
];

/// The column of a per-pose observations file naming its point list.
pub const MARKUPS_COLUMN: &str = "markups";

/// Reads and checks an observations file, a row per marker or a row per
/// pose with its point list (at most [`MAX_OBSERVATIONS`] observations;
/// comments, blank lines and any column order as [`crate::csv_input`]
/// allows).
pub fn read_observations(path: &Path) -> Result<Vec<Observation>, ObservationsError> {
    let file = path.display().to_string();
    let mut input = crate::csv_input::Input::open(
        path,
        "observations",
        &OBSERVATION_COLUMNS[..4],
        &[&OBSERVATION_COLUMNS[4..], &[MARKUPS_COLUMN]].concat(),
    )
    .map_err(|problem| ObservationsError::new(file.clone(), problem))?;
    match header_form(&input) {
        Ok(Form::PerMarker) => read_marker_rows(&file, &mut input),
        Ok(Form::PerPose) => read_pose_rows(path, &file, &mut input),
        Err(problem) => Err(ObservationsError::new(file, problem)),
    }
}

/// The two forms of an observations file.
enum Form {
    /// A row per marker seen: `marker,x_mm,y_mm,z_mm`.
    PerMarker,
    /// A row per pose naming its point list: `markups`.
    PerPose,
}

/// Which form the header says, or why it says neither.
fn header_form(input: &crate::csv_input::Input) -> Result<Form, String> {
    let per_marker: Vec<&str> = OBSERVATION_COLUMNS[4..]
        .iter()
        .copied()
        .filter(|c| input.has(c))
        .collect();
    match (per_marker.len(), input.has(MARKUPS_COLUMN)) {
        (4, false) => Ok(Form::PerMarker),
        (0, true) => Ok(Form::PerPose),
        (0, false) => Err(format!(
            "the header has neither {} (a row per marker seen) nor {MARKUPS_COLUMN} (a row per pose naming a Slicer point list of its markers)",
            OBSERVATION_COLUMNS[4..].join(",")
        )),
        (_, true) => Err(format!(
            "the header has both {MARKUPS_COLUMN} and {}: a file gives its markers as rows or as point lists, not both",
            per_marker.join(",")
        )),
        (_, false) => Err(format!(
            "column {} is missing: the header is {}",
            OBSERVATION_COLUMNS[4..]
                .iter()
                .find(|c| !per_marker.contains(c))
                .copied()
                .unwrap_or_default(),
            OBSERVATION_COLUMNS.join(",")
        )),
    }
}

/// The observations of a file with a row per marker seen.
fn read_marker_rows(
    file: &str,
    input: &mut crate::csv_input::Input,
) -> Result<Vec<Observation>, ObservationsError> {
    let file = file.to_string();
    let row_err = |line: u64, problem: String| {
        ObservationsError::new(&file, problem).at_line(Some(line as usize))
    };
    // csv_input's problems already say their line.
    let said = |problem: String| ObservationsError::new(file.clone(), problem);
    let mut out: Vec<Observation> = Vec::new();
    let mut poses: std::collections::HashMap<u64, (JointValues, u64)> =
        std::collections::HashMap::new();
    let mut seen: std::collections::HashMap<(u64, u8), u64> = std::collections::HashMap::new();
    while let Some(r) = input.next_row().map_err(said)? {
        let line = r.line;
        if out.len() == MAX_OBSERVATIONS {
            return Err(row_err(
                line,
                format!(
                    "more than {MAX_OBSERVATIONS} observations; at most {MAX_OBSERVATIONS} are read (a calibration session has tens)"
                ),
            ));
        }
        let pose = r.whole("pose").map_err(said)?;
        let marker = r.whole("marker").map_err(said)?;
        if !(1..=MARKER_COUNT as u64).contains(&marker) {
            return Err(said(r.problem(
                "marker",
                format!("{marker} is not a marker 1..{MARKER_COUNT}"),
            )));
        }
        let marker = marker as u8;
        let mut v = [0.0; 6];
        for (k, name) in OBSERVATION_COLUMNS[1..4]
            .iter()
            .chain(&OBSERVATION_COLUMNS[5..])
            .enumerate()
        {
            v[k] = r.number(name).map_err(said)?;
        }
        let joints = JointValues::from_user(v[0], v[1], v[2]);
        // Looked up, not scanned: a million rows read in linear time.
        if let Some((first, first_line)) = poses.get(&pose)
            && *first != joints
        {
            return Err(row_err(
                line,
                format!(
                    "pose {pose}: joint values differ from the pose's first row (line {first_line})"
                ),
            ));
        }
        poses.entry(pose).or_insert((joints, line));
        if let Some(first) = seen.insert((pose, marker), line) {
            return Err(row_err(
                line,
                format!("pose {pose}: marker {marker} appears twice (first on line {first})"),
            ));
        }
        out.push(Observation {
            pose: pose as usize,
            joints,
            marker,
            mri: point_m([v[3], v[4], v[5]]),
        });
    }
    if out.is_empty() {
        return Err(ObservationsError::new(file, "no observations"));
    }
    Ok(out)
}

/// The observations of a per-pose file: each row a pose, its joint values
/// and the point list of the markers seen there.
fn read_pose_rows(
    path: &Path,
    file: &str,
    input: &mut crate::csv_input::Input,
) -> Result<Vec<Observation>, ObservationsError> {
    let said = |problem: String| ObservationsError::new(file.to_string(), problem);
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut out: Vec<Observation> = Vec::new();
    let mut poses: std::collections::HashMap<u64, u64> = std::collections::HashMap::new();
    while let Some(r) = input.next_row().map_err(said)? {
        let pose = r.whole("pose").map_err(said)?;
        if let Some(first) = poses.insert(pose, r.line) {
            return Err(said(r.problem(
                "pose",
                format!("pose {pose} appears twice (first on line {first}): a row per pose"),
            )));
        }
        let mut v = [0.0; 3];
        for (k, name) in OBSERVATION_COLUMNS[1..4].iter().enumerate() {
            v[k] = r.number(name).map_err(said)?;
        }
        let joints = JointValues::from_user(v[0], v[1], v[2]);
        let named = r.text(MARKUPS_COLUMN).unwrap_or("");
        if named.is_empty() {
            return Err(said(r.problem(
                MARKUPS_COLUMN,
                "is empty: name the pose's point list".into(),
            )));
        }
        let markups = folder.join(named);
        let in_list = |problem: String| {
            said(r.problem(MARKUPS_COLUMN, format!("{}: {problem}", markups.display())))
        };
        let points = crate::slicer::read_points(&markups).map_err(in_list)?;
        if points.is_empty() {
            return Err(in_list(
                "no points: a pose's list holds the markers seen".into(),
            ));
        }
        let mut seen: [Option<usize>; MARKER_COUNT] = [None; MARKER_COUNT];
        for p in points {
            let marker = marker_number(&p.label).ok_or_else(|| {
                in_list(format!(
                    "point {} is labelled '{}', not a marker 1..{MARKER_COUNT} ('1', 'M1', 'marker 1')",
                    p.at, p.label
                ))
            })?;
            if let Some(first) = seen[marker as usize - 1].replace(p.at) {
                return Err(in_list(format!(
                    "marker {marker} appears twice (points {first} and {})",
                    p.at
                )));
            }
            if out.len() == MAX_OBSERVATIONS {
                return Err(in_list(format!(
                    "more than {MAX_OBSERVATIONS} observations; at most {MAX_OBSERVATIONS} are read (a calibration session has tens)"
                )));
            }
            out.push(Observation {
                pose: pose as usize,
                joints,
                marker,
                mri: point_m(p.ras_mm),
            });
        }
    }
    if out.is_empty() {
        return Err(said("no poses".into()));
    }
    Ok(out)
}

/// The marker a point list's label names: its number, perhaps after `M`
/// or `marker` and a space, `_` or `-`, in any case.
fn marker_number(label: &str) -> Option<u8> {
    let l = label.trim().to_ascii_lowercase();
    let rest = l
        .strip_prefix("marker")
        .or_else(|| l.strip_prefix('m'))
        .unwrap_or(&l);
    let n: u8 = rest.trim_start_matches([' ', '_', '-']).parse().ok()?;
    (1..=MARKER_COUNT as u8).contains(&n).then_some(n)
}

/// Writes observations in the same format, completely or not at all.
pub fn write_observations(
    path: &Path,
    observations: &[Observation],
) -> Result<(), crate::files::WriteError> {
    crate::files::write_csv(
        path,
        observations.iter().map(|o| Row {
            pose: o.pose,
            translation_mm: mm(o.joints.translation),
            rotation_deg: o.joints.rotation.to_degrees(),
            insertion_mm: mm(o.joints.insertion),
            marker: o.marker,
            x_mm: mm(o.mri.x),
            y_mm: mm(o.mri.y),
            z_mm: mm(o.mri.z),
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::marker_number;

    #[test]
    fn a_label_names_its_marker_by_number_in_the_usual_spellings() {
        for (label, n) in [
            ("1", 1),
            ("M2", 2),
            ("m3", 3),
            ("marker 4", 4),
            ("Marker_1", 1),
            (" MARKER-2 ", 2),
        ] {
            assert_eq!(marker_number(label), Some(n), "{label}");
        }
        for label in ["", "M", "5", "M0", "target 1", "1.5", "marker"] {
            assert_eq!(marker_number(label), None, "{label}");
        }
    }
}
