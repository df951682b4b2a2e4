//! Marker observations as a CSV file, one row per marker per pose:
//! `pose,translation_mm,rotation_deg,insertion_mm,marker,x_mm,y_mm,z_mm`
//! (pose an integer label, the joint values of that pose, the marker 1..4 and
//! where the scanner saw it, MRI frame, mm).

use super::Observation;
use crate::geometry::{mm, point_m};
use crate::kinematics::JointValues;
use crate::model::MARKER_COUNT;
use std::path::Path;

/// Why an observations file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ObservationsError {
    /// Unreadable, or not the expected CSV.
    #[error("{file}: {problem}")]
    File {
        /// The file.
        file: String,
        /// What is wrong.
        problem: String,
    },
    /// A row with a bad value.
    #[error("{file}: line {line}: {problem}")]
    Row {
        /// The file.
        file: String,
        /// 1-based line (the header is line 1).
        line: usize,
        /// What is wrong, naming the field.
        problem: String,
    },
}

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

/// The most rows an observations file may hold: four markers at each of a
/// few poses make tens; each row read is kept with its index entries:
/// 1,000,000 rows read in 1.3 s at a 163 MB peak (`/usr/bin/time -v`).
pub const MAX_OBSERVATIONS: usize = 1_000_000;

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

/// Reads and checks an observations file (at most [`MAX_OBSERVATIONS`]
/// rows; comments, blank lines and any column order as
/// [`crate::csv_input`] allows).
pub fn read_observations(path: &Path) -> Result<Vec<Observation>, ObservationsError> {
    let file = path.display().to_string();
    let mut input = crate::csv_input::Input::open(path, "observations", &OBSERVATION_COLUMNS, &[])
        .map_err(|problem| ObservationsError::File {
            file: file.clone(),
            problem,
        })?;
    let row_err = |line: u64, problem: String| ObservationsError::Row {
        file: file.clone(),
        line: line as usize,
        problem,
    };
    // csv_input's problems already say their line.
    let said = |problem: String| ObservationsError::File {
        file: file.clone(),
        problem,
    };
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
        return Err(ObservationsError::File {
            file,
            problem: "no observations".into(),
        });
    }
    Ok(out)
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
