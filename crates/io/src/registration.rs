//! Registration files: a calibration's estimate of `mri_from_robot` written
//! by `calibrate --observations FILE --write-registration OUT` and taken by
//! `ik`, `simulate`, `run` and `serve` as `--registration OUT`, the robot's
//! belief of where it sits in the scanner (the scenario's
//! `mri_from_robot_true` stays the truth it is judged against).
//!
//! The file is JSON: `mri_from_robot_mm` (4x4 by rows, translation in mm)
//! is the only field a reader needs; the rest says where it came from. A
//! `.tfm` is an ITK transform file instead, as 3D Slicer saves a linear
//! transform (from its parent, LPS: see [`crate::slicer::read_itk_transform`]).

use crate::files::WriteError;
use crate::frames::{Frame, Transform};
use crate::problem::Located;
use crate::report::{ObservationsReport, ResidualUser};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The value of a registration file's `format`.
pub const FORMAT: &str = "needle-twin registration";

/// A registration file as written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RegistrationFile {
    /// [`FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// The estimate, 4x4 by rows, translation in mm.
    pub mri_from_robot_mm: Vec<Vec<f64>>,
    /// How it was estimated (`least-squares`).
    pub method: String,
    /// The observations it was estimated from.
    pub source: Option<String>,
    /// Observations used.
    pub observations: Option<usize>,
    /// Distinct poses.
    pub poses: Option<usize>,
    /// RMS residual, mm.
    pub fre_mm: Option<f64>,
    /// The needle angle the observations show, degrees.
    pub needle_angle_deg: Option<f64>,
    /// Per observation.
    #[serde(default)]
    pub residuals: Vec<ResidualUser>,
    /// Why it fails its own check, when it was written anyway (`--force`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed_check: Option<String>,
}

/// A registration as the robot believes it, read from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct Belief {
    /// The estimate of `mri_from_robot`.
    pub mri_from_robot: Transform,
    /// The file.
    pub file: String,
    /// Its method, as the file states it (none, or one the twin does not
    /// know: given).
    pub method: crate::calibration::Method,
    /// Its FRE, mm.
    pub fre_mm: Option<f64>,
    /// The observations its FRE is over, when it says.
    pub observations: Option<usize>,
}

impl Belief {
    /// Its predicted TRE at the gland's centre, metres
    /// (`campaign::predicted_tre`), with the FLE its FRE implies,
    /// `<FRE^2> = (1 - 2/N) <FLE^2>`; none without an FRE and its count.
    pub fn predicted_tre(
        &self,
        model: &crate::model::RobotModel,
        scenario: &crate::scenario::Scenario,
    ) -> Option<f64> {
        match (self.fre_mm, self.observations) {
            (Some(fre), Some(n)) if n > 2 => {
                let fle2 = (fre / 1e3).powi(2) / (1.0 - 2.0 / n as f64);
                crate::campaign::predicted_tre(model, scenario, fle2)
            }
            _ => None,
        }
    }
}

/// Whether `path` names an ITK transform file (`.tfm`), as 3D Slicer saves
/// and loads a linear transform.
fn is_itk(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("tfm"))
}

/// Writes the registration of `report` (from `method`) to `path`: the
/// twin's JSON, or for a `.tfm` the ITK transform file 3D Slicer loads as
/// the node that places the robot in the scanner (the matrix alone).
pub fn write(
    path: &Path,
    report: &ObservationsReport,
    method: crate::calibration::Method,
) -> Result<(), WriteError> {
    if is_itk(path) {
        let text = crate::slicer::itk_transform(&report.mri_from_robot_mm);
        crate::files::write_text(path, &text)?;
        return Ok(());
    }
    write_file(
        path,
        &RegistrationFile {
            format: FORMAT.into(),
            version: 1,
            mri_from_robot_mm: report
                .mri_from_robot_mm
                .iter()
                .map(|r| r.to_vec())
                .collect(),
            method: method.name().into(),
            source: Some(report.file.clone()),
            observations: Some(report.observations),
            poses: Some(report.poses),
            fre_mm: Some(report.fre_mm),
            needle_angle_deg: report.needle_angle_deg,
            residuals: report.residuals.clone(),
            failed_check: report.failed_check.clone(),
        },
    )
}

/// Writes the registration a Z-frame scan gives, `mri_from_robot` (the
/// frame's pose in the scan composed with its mount on the robot), from
/// `scan`, with the RMS residual of the rod cross-sections fitted as its FRE
/// (over points that are not independent fiducials, so no TRE is predicted
/// from it): the twin's JSON, or a `.tfm`.
pub fn write_zframe(
    path: &Path,
    mri_from_robot: &Transform,
    scan: &str,
    rms_mm: f64,
) -> Result<(), WriteError> {
    let m = mri_from_robot.to_matrix_mm();
    if is_itk(path) {
        return crate::files::write_text(path, &crate::slicer::itk_transform(&m));
    }
    write_file(
        path,
        &RegistrationFile {
            format: FORMAT.into(),
            version: 1,
            mri_from_robot_mm: m.iter().map(|r| r.to_vec()).collect(),
            method: "z-frame".into(),
            source: Some(scan.to_string()),
            // Not a count of independent fiducials (a rod's point is fitted
            // across the slice, not along its rod): no TRE is predicted from
            // this FRE as from markers'.
            observations: None,
            poses: None,
            fre_mm: Some(rms_mm),
            needle_angle_deg: None,
            residuals: Vec::new(),
            failed_check: None,
        },
    )
}

/// `file` as the twin's JSON, its matrix one row per line.
fn write_file(path: &Path, file: &RegistrationFile) -> Result<(), WriteError> {
    // A fault of the program, not of the input (a plain struct of numbers
    // and strings serialises): the write's own class.
    let fail = |e: serde_json::Error| WriteError::Io {
        file: path.display().to_string(),
        cause: std::io::Error::other(format!("the registration cannot be serialised: {e}")),
    };
    // The matrix one row per line, as it reads on paper.
    let placeholder = "__mri_from_robot_mm__";
    let mut v = serde_json::to_value(file).map_err(fail)?;
    v["mri_from_robot_mm"] = serde_json::json!(placeholder);
    let mut rows = Vec::new();
    for r in &file.mri_from_robot_mm {
        rows.push(format!("    {}", serde_json::to_string(r).map_err(fail)?));
    }
    let text = serde_json::to_string_pretty(&v).map_err(fail)?.replace(
        &format!("\"{placeholder}\""),
        &format!("[\n{}\n  ]", rows.join(",\n")),
    );
    crate::files::write_text(path, &(text + "\n"))?;
    Ok(())
}

/// Reads and checks a registration file: JSON with `mri_from_robot_mm` a
/// rigid 4x4 (see [`Transform::from_matrix_mm`]); a `format`, if there, must
/// be [`FORMAT`].
pub fn read(path: &Path) -> Result<Belief, Located> {
    #[derive(Deserialize)]
    struct Loose {
        format: Option<String>,
        mri_from_robot_mm: Option<Vec<Vec<f64>>>,
        method: Option<String>,
        fre_mm: Option<f64>,
        observations: Option<usize>,
    }
    let file = path.display().to_string();
    let bad = |problem: String| Located::new(&file, problem);
    if path.is_dir() {
        return Err(bad("is a folder, not a registration file".into()));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if matches!(ext.as_deref(), Some("h5" | "hdf5" | "mat")) {
        return Err(bad(
            "HDF5/MAT transforms are not read: in Slicer, save the transform as .tfm (or give the .json `calibrate --write-registration` writes)"
                .into(),
        ));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read the registration: {e}")))?;
    if is_itk(path) {
        // Made elsewhere (Slicer, a Z-frame registration): method given.
        let m = crate::slicer::read_itk_transform(&text).map_err(&bad)?;
        let mri_from_robot = Transform::from_matrix_mm(Frame::Mri, Frame::Robot, &m)
            .map_err(|e| bad(format!("the ITK transform: {e}")))?;
        return Ok(Belief {
            mri_from_robot,
            file,
            method: crate::calibration::Method::of_file(None),
            fre_mm: None,
            observations: None,
        });
    }
    let loose: Loose = serde_json::from_str(&text).map_err(|e| {
        bad(format!(
            "not a registration file (JSON written by calibrate --write-registration): {e}"
        ))
    })?;
    if let Some(f) = loose.format.as_deref()
        && f != FORMAT
    {
        return Err(bad(format!("format is '{f}', expected '{FORMAT}'")));
    }
    let rows = loose
        .mri_from_robot_mm
        .ok_or_else(|| bad("field mri_from_robot_mm is missing".into()))?;
    let m = crate::scenario::four_by_four(&rows)
        .map_err(|e| bad(format!("field mri_from_robot_mm: {e}")))?;
    let mri_from_robot = Transform::from_matrix_mm(Frame::Mri, Frame::Robot, &m)
        .map_err(|e| bad(format!("field mri_from_robot_mm: {e}")))?;
    Ok(Belief {
        mri_from_robot,
        file,
        method: crate::calibration::Method::of_file(loose.method.as_deref()),
        fre_mm: loose.fre_mm.filter(|v| v.is_finite()),
        observations: loose.observations,
    })
}
