//! 3D Slicer's point lists: markups JSON (`.mrk.json`, schema v1) and the
//! older fiducial CSV (`.fcsv`), read and written.
//!
//! A file says its coordinate system: `LPS` (Slicer's default on disk since
//! 4.11), `RAS`, or, in an old `.fcsv`, `0` (RAS) or `1` (LPS). The twin's
//! MRI frame is RAS, so LPS points are turned by `(x, y, z) -> (-x, -y, z)`
//! on the way in and out; a file without a coordinate system is refused
//! rather than guessed. Positions are millimetres (`coordinateUnits`, when
//! given, must say `mm`). Only point lists (`Fiducial`, Slicer's "point
//! list") carry targets; the other markups types are refused by name.
//!
//! Sources: Slicer's markups schema
//! (`Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json`)
//! and its developer guide's "Markups json file format" and "fcsv" pages.

use serde::Deserialize;
use std::path::Path;

/// One point of a point list: its label and where it is, RAS, mm.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkupPoint {
    /// The control point's label (its name in Slicer), empty if it has none.
    pub label: String,
    /// RAS, mm.
    pub ras_mm: [f64; 3],
    /// Where it came from in the file: the control point's index (JSON) or
    /// the file's line (fcsv), 1-based, for messages.
    pub at: usize,
}

/// The coordinate system a file states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coordinates {
    /// Right, anterior, superior: the twin's MRI frame.
    Ras,
    /// Left, posterior, superior: DICOM's and ITK's, Slicer's default on disk.
    Lps,
}

impl Coordinates {
    /// A file's word for it, in any case.
    pub fn parse(word: &str) -> Option<Self> {
        match word.trim().to_ascii_uppercase().as_str() {
            "RAS" | "0" => Some(Self::Ras),
            "LPS" | "1" => Some(Self::Lps),
            _ => None,
        }
    }

    /// `p` in this system turned into RAS (and back: the map is its own inverse).
    pub fn to_ras(self, p: [f64; 3]) -> [f64; 3] {
        match self {
            Self::Ras => p,
            Self::Lps => [-p[0], -p[1], p[2]],
        }
    }
}

/// Whether `path` names a Slicer point list by its extension.
pub fn is_markups(path: &Path) -> bool {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    name.ends_with(".mrk.json") || name.ends_with(".json") || name.ends_with(".fcsv")
}

/// The points of a `.mrk.json` or `.fcsv` file, RAS, mm. The error is the
/// problem alone; the caller names the file.
pub fn read_points(path: &Path) -> Result<Vec<MarkupPoint>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot be read: {e}"))?;
    let fcsv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("fcsv"));
    if fcsv {
        fcsv_points(&text)
    } else {
        json_points(&text)
    }
}

#[derive(Deserialize)]
struct File {
    markups: Vec<Markup>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Markup {
    #[serde(rename = "type")]
    kind: String,
    coordinate_system: Option<String>,
    coordinate_units: Option<String>,
    #[serde(default)]
    control_points: Vec<ControlPoint>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct ControlPoint {
    #[serde(default)]
    label: String,
    position: Option<Vec<f64>>,
    position_status: Option<String>,
}

/// A markups JSON file's point lists, every defined control point.
fn json_points(text: &str) -> Result<Vec<MarkupPoint>, String> {
    let file: File = serde_json::from_str(text)
        .map_err(|e| format!("not a Slicer markups file (.mrk.json): {e}"))?;
    if file.markups.is_empty() {
        return Err("'markups' is empty: no point list".into());
    }
    let mut out = Vec::new();
    for (m, markup) in file.markups.iter().enumerate() {
        let name = format!("markups[{m}]");
        if !markup.kind.eq_ignore_ascii_case("fiducial") {
            return Err(format!(
                "{name}: type '{}' is not a point list (Fiducial): targets are points",
                markup.kind
            ));
        }
        let system = markup.coordinate_system.as_deref().ok_or_else(|| {
            format!("{name}: no 'coordinateSystem' (LPS or RAS): the twin does not guess")
        })?;
        let system = Coordinates::parse(system)
            .ok_or_else(|| format!("{name}: 'coordinateSystem' '{system}' is not LPS or RAS"))?;
        if let Some(u) = markup.coordinate_units.as_deref().filter(|u| *u != "mm") {
            return Err(format!(
                "{name}: 'coordinateUnits' '{u}': positions must be in mm"
            ));
        }
        for (i, cp) in markup.control_points.iter().enumerate() {
            let at = format!("{name}.controlPoints[{i}] ('{}')", cp.label);
            if cp
                .position_status
                .as_deref()
                .is_some_and(|s| s != "defined")
            {
                continue; // a point still to be placed has no position
            }
            let p = match cp.position.as_deref() {
                Some([x, y, z]) if [x, y, z].iter().all(|v| v.is_finite()) => [*x, *y, *z],
                Some(p) => return Err(format!("{at}: position {p:?} is not three finite numbers")),
                None => return Err(format!("{at}: no position")),
            };
            out.push(MarkupPoint {
                label: cp.label.clone(),
                ras_mm: system.to_ras(p),
                at: i + 1,
            });
        }
    }
    Ok(out)
}

/// An `.fcsv` file's points: `# CoordinateSystem = LPS` (or 0/1) in its
/// header, then `id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,...` rows.
fn fcsv_points(text: &str) -> Result<Vec<MarkupPoint>, String> {
    let mut system = None;
    let mut columns: Vec<String> = Vec::new();
    let mut out = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let l = raw.trim();
        if let Some(comment) = l.strip_prefix('#') {
            let (key, value) = comment.split_once('=').unwrap_or((comment, ""));
            match key.trim().to_ascii_lowercase().as_str() {
                "coordinatesystem" => {
                    system = Some(Coordinates::parse(value).ok_or_else(|| {
                        format!(
                            "line {line}: CoordinateSystem '{}' is not LPS, RAS, 0 or 1",
                            value.trim()
                        )
                    })?)
                }
                "columns" => columns = value.split(',').map(|c| c.trim().to_string()).collect(),
                _ => {}
            }
            continue;
        }
        if l.is_empty() {
            continue;
        }
        let system = system.ok_or_else(|| {
            format!("line {line}: a point before any '# CoordinateSystem = ' line: the twin does not guess LPS or RAS")
        })?;
        let cells: Vec<&str> = l.split(',').map(str::trim).collect();
        let col =
            |name: &str, default: usize| columns.iter().position(|c| c == name).unwrap_or(default);
        let number = |name: &str, default: usize| -> Result<f64, String> {
            let cell = cells.get(col(name, default)).copied().unwrap_or("");
            cell.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    format!("line {line}: column '{name}' = '{cell}' is not a finite number")
                })
        };
        let p = [number("x", 1)?, number("y", 2)?, number("z", 3)?];
        out.push(MarkupPoint {
            label: cells
                .get(col("label", 11))
                .copied()
                .unwrap_or("")
                .to_string(),
            ras_mm: system.to_ras(p),
            at: line,
        });
    }
    Ok(out)
}

/// A markups JSON point list of `points` (label, RAS mm) as Slicer reads
/// it, written in LPS as Slicer writes its own.
pub fn markups_json(points: &[(String, [f64; 3])]) -> String {
    let control: Vec<serde_json::Value> = points
        .iter()
        .enumerate()
        .map(|(i, (label, ras))| {
            serde_json::json!({
                "id": (i + 1).to_string(),
                "label": label,
                "position": Coordinates::Lps.to_ras(*ras),
                "positionStatus": "defined",
            })
        })
        .collect();
    let doc = serde_json::json!({
        "@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
        "markups": [{
            "type": "Fiducial",
            "coordinateSystem": "LPS",
            "coordinateUnits": "mm",
            "controlPoints": control,
        }]
    });
    serde_json::to_string_pretty(&doc).expect("a JSON value serialises") + "\n"
}

/// `F`, the change between RAS and LPS (a half turn about the superior axis).
const F: [f64; 3] = [-1.0, -1.0, 1.0];

/// `F m F`: a 4x4 (rotation and translation, mm) from RAS to LPS or back.
fn flip(m: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut out = *m;
    for (i, row) in out.iter_mut().enumerate().take(3) {
        for (j, v) in row.iter_mut().enumerate().take(3) {
            *v *= F[i] * F[j];
        }
        row[3] *= F[i];
    }
    out
}

/// The inverse of a rigid 4x4 (rotation transposed, translation turned back).
fn rigid_inverse(m: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut out = [
        [0.0, 0.0, 0.0, 0.0],
        [0.0; 4],
        [0.0; 4],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = m[j][i];
        }
        out[i][3] = -(0..3).map(|k| m[k][i] * m[k][3]).sum::<f64>();
    }
    out
}

/// The ITK transform types a registration may be, each 9 matrix entries
/// (by rows) and 3 of translation, with a centre as its fixed parameters.
const ITK_LINEAR: [&str; 6] = [
    "AffineTransform_double_3_3",
    "AffineTransform_float_3_3",
    "MatrixOffsetTransformBase_double_3_3",
    "MatrixOffsetTransformBase_float_3_3",
    "Rigid3DTransform_double_3_3",
    "Rigid3DTransform_float_3_3",
];

/// The transform of an ITK text transform file (`.tfm`, "#Insight Transform
/// File V1.0"), as 3D Slicer writes a linear transform node: the node's
/// transform *from* its parent, in LPS. Given the node that places the
/// robot in the scanner (its transform to the parent, the MRI frame, is
/// `mri_from_robot`), the file holds `F inverse(mri_from_robot) F`; this
/// returns `mri_from_robot` (RAS, mm), rigid or not (the caller checks).
/// The error is the problem alone, naming the line.
pub fn read_itk_transform(text: &str) -> Result<[[f64; 4]; 4], String> {
    let mut lines = text.lines().enumerate().map(|(n, l)| (n + 1, l.trim()));
    match lines.next() {
        Some((_, l)) if l.starts_with("#Insight Transform File") => {}
        _ => {
            return Err("line 1: not an ITK transform file ('#Insight Transform File V1.0')".into());
        }
    }
    let mut found: Vec<(usize, String, Vec<f64>, Vec<f64>)> = Vec::new();
    for (line, l) in lines {
        let numbers = |v: &str| -> Result<Vec<f64>, String> {
            v.split_whitespace()
                .map(|x| {
                    x.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| format!("line {line}: '{x}' is not a finite number"))
                })
                .collect()
        };
        if let Some(kind) = l.strip_prefix("Transform:") {
            found.push((line, kind.trim().to_string(), Vec::new(), Vec::new()));
        } else if let Some(v) = l.strip_prefix("Parameters:") {
            let last = found
                .last_mut()
                .ok_or(format!("line {line}: Parameters before any Transform"))?;
            last.2 = numbers(v)?;
        } else if let Some(v) = l.strip_prefix("FixedParameters:") {
            let last = found
                .last_mut()
                .ok_or(format!("line {line}: FixedParameters before any Transform"))?;
            last.3 = numbers(v)?;
        }
    }
    // A composite of one transform is that transform.
    found.retain(|(_, kind, ..)| !kind.starts_with("CompositeTransform"));
    let [(line, kind, params, fixed)] = &found[..] else {
        return Err(format!(
            "{} transforms in the file: a registration is one linear transform",
            found.len()
        ));
    };
    if !ITK_LINEAR.contains(&kind.as_str()) {
        return Err(format!(
            "line {line}: transform '{kind}' is not a linear one the twin reads ({})",
            ITK_LINEAR.join(", ")
        ));
    }
    if params.len() != 12 {
        return Err(format!(
            "line {line}: {kind} needs 12 parameters (9 matrix, 3 translation), got {}",
            params.len()
        ));
    }
    let centre = match fixed.len() {
        0 => [0.0; 3],
        3 => [fixed[0], fixed[1], fixed[2]],
        n => {
            return Err(format!(
                "line {line}: {n} fixed parameters, expected the 3 of a centre"
            ));
        }
    };
    // y = A (x - c) + t + c: the offset is t + c - A c.
    let mut from_parent_lps = [[0.0; 4], [0.0; 4], [0.0; 4], [0.0, 0.0, 0.0, 1.0]];
    for i in 0..3 {
        for j in 0..3 {
            from_parent_lps[i][j] = params[3 * i + j];
        }
        let ac: f64 = (0..3).map(|j| params[3 * i + j] * centre[j]).sum();
        from_parent_lps[i][3] = params[9 + i] + centre[i] - ac;
    }
    Ok(rigid_inverse(&flip(&from_parent_lps)))
}

/// `mri_from_robot` (RAS, mm, rigid) as the ITK text transform file 3D
/// Slicer loads as the node that places the robot in the scanner (the
/// inverse of [`read_itk_transform`]).
pub fn itk_transform(mri_from_robot_mm: &[[f64; 4]; 4]) -> String {
    let m = flip(&rigid_inverse(mri_from_robot_mm));
    // Shortest round-trip digits, and no "-0" for a zero turned by F.
    let text = |v: f64| format!("{}", v + 0.0);
    let mut params: Vec<String> = Vec::with_capacity(12);
    for row in &m[..3] {
        params.extend(row[..3].iter().map(|v| text(*v)));
    }
    params.extend(m[..3].iter().map(|row| text(row[3])));
    format!(
        "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\nParameters: {}\nFixedParameters: 0 0 0\n",
        params.join(" ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file by hand: the robot node 10, 20, 30 mm from the scanner's
    /// origin (RAS) and turned 90 degrees about S (R towards A). Its
    /// transform from the parent is the inverse, -90 degrees and the
    /// translation turned back, and in LPS the first two rows and columns
    /// change sign: Parameters 0 1 0 -1 0 0 0 0 1 and translation
    /// Rz(-90) (-10, -20, -30) = (-20, 10, -30) RAS = (20, -10, -30) LPS.
    const TFM: &str = "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\n\
                       Parameters: 0 1 0 -1 0 0 0 0 1 20 -10 -30\nFixedParameters: 0 0 0\n";
    const MRI_FROM_ROBOT: [[f64; 4]; 4] = [
        [0.0, -1.0, 0.0, 10.0],
        [1.0, 0.0, 0.0, 20.0],
        [0.0, 0.0, 1.0, 30.0],
        [0.0, 0.0, 0.0, 1.0],
    ];

    #[test]
    fn an_itk_file_by_hand_gives_the_nodes_transform_to_its_parent_in_ras() {
        assert_eq!(read_itk_transform(TFM).unwrap(), MRI_FROM_ROBOT);
        // The same transform about a centre: t' = t + A c - c keeps y.
        let c = [5.0, -7.0, 2.0];
        // A c for A = [[0,1,0],[-1,0,0],[0,0,1]]: (-7, -5, 2).
        let t = [
            20.0 + (-7.0) - c[0],
            -10.0 + (-5.0) - c[1],
            -30.0 + 2.0 - c[2],
        ];
        let centred = format!(
            "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\n\
             Parameters: 0 1 0 -1 0 0 0 0 1 {} {} {}\nFixedParameters: {} {} {}\n",
            t[0], t[1], t[2], c[0], c[1], c[2]
        );
        assert_eq!(read_itk_transform(&centred).unwrap(), MRI_FROM_ROBOT);
    }

    #[test]
    fn a_written_itk_file_reads_back_and_others_are_refused_by_line() {
        assert_eq!(
            read_itk_transform(&itk_transform(&MRI_FROM_ROBOT)).unwrap(),
            MRI_FROM_ROBOT
        );
        assert_eq!(itk_transform(&MRI_FROM_ROBOT), TFM);
        let bspline = "#Insight Transform File V1.0\n#Transform 0\nTransform: BSplineTransform_double_3_3\nParameters: 1\n";
        assert!(
            read_itk_transform(bspline)
                .unwrap_err()
                .starts_with("line 3: transform 'BSplineTransform_double_3_3'")
        );
        let short = "#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\nParameters: 1 0 0\n";
        assert!(
            read_itk_transform(short)
                .unwrap_err()
                .contains("needs 12 parameters")
        );
        let nan = "#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\nParameters: 1 0 nan\n";
        assert_eq!(
            read_itk_transform(nan).unwrap_err(),
            "line 3: 'nan' is not a finite number"
        );
        assert!(
            read_itk_transform("{}")
                .unwrap_err()
                .starts_with("line 1: not an ITK")
        );
    }

    #[test]
    fn an_lps_point_list_is_read_in_ras_by_hand() {
        let text = r#"{"@schema": "x", "markups": [{"type": "Fiducial", "coordinateSystem": "LPS",
            "controlPoints": [{"label": "F-1", "position": [-53.5, -73.25, 4.0]},
                              {"label": "later", "positionStatus": "preview"},
                              {"label": "F-2", "position": [1.0, 2.0, 3.0], "positionStatus": "defined"}]}]}"#;
        let p = json_points(text).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(
            (p[0].label.as_str(), p[0].ras_mm),
            ("F-1", [53.5, 73.25, 4.0])
        );
        assert_eq!(
            (p[1].label.as_str(), p[1].ras_mm, p[1].at),
            ("F-2", [-1.0, -2.0, 3.0], 3)
        );
    }

    #[test]
    fn a_ras_list_is_kept_and_a_list_without_a_system_or_of_lines_is_refused() {
        let ras = r#"{"markups": [{"type": "Fiducial", "coordinateSystem": "ras", "controlPoints": [{"label": "a", "position": [1, 2, 3]}]}]}"#;
        assert_eq!(json_points(ras).unwrap()[0].ras_mm, [1.0, 2.0, 3.0]);
        let none = r#"{"markups": [{"type": "Fiducial", "controlPoints": []}]}"#;
        assert!(
            json_points(none)
                .unwrap_err()
                .contains("no 'coordinateSystem'")
        );
        let line =
            r#"{"markups": [{"type": "Line", "coordinateSystem": "LPS", "controlPoints": []}]}"#;
        assert!(
            json_points(line)
                .unwrap_err()
                .contains("type 'Line' is not a point list")
        );
        let cm = r#"{"markups": [{"type": "Fiducial", "coordinateSystem": "LPS", "coordinateUnits": "cm", "controlPoints": []}]}"#;
        assert!(json_points(cm).unwrap_err().contains("must be in mm"));
    }

    #[test]
    fn an_fcsv_of_either_generation_is_read_in_ras() {
        let new = "# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n\
                   # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n\
                   vtkMRMLMarkupsFiducialNode_0,-10.5,20,-30,0,0,0,1,1,1,0,t1,,\n";
        let p = fcsv_points(new).unwrap();
        assert_eq!(
            (p[0].label.as_str(), p[0].ras_mm, p[0].at),
            ("t1", [10.5, -20.0, -30.0], 4)
        );
        let old = "# Markups fiducial file version = 4.6\n# CoordinateSystem = 0\n\
                   # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n\
                   vtkMRMLMarkupsFiducialNode_0,1,2,3,0,0,0,1,1,1,0,F-1,,\n";
        assert_eq!(fcsv_points(old).unwrap()[0].ras_mm, [1.0, 2.0, 3.0]);
        let unsaid = "id,1,2,3\n";
        assert!(fcsv_points(unsaid).unwrap_err().contains("does not guess"));
        let bad = "# CoordinateSystem = LPS\nid,1,x,3,0,0,0,1,1,1,0,a,,\n";
        assert_eq!(
            fcsv_points(bad).unwrap_err(),
            "line 2: column 'y' = 'x' is not a finite number"
        );
    }

    #[test]
    fn a_written_list_reads_back_as_it_was() {
        let points = vec![
            ("t1".to_string(), [1.25, -2.5, 30.0]),
            ("t2".to_string(), [0.0, 19.9, -31.0]),
        ];
        let back = json_points(&markups_json(&points)).unwrap();
        let again: Vec<(String, [f64; 3])> =
            back.into_iter().map(|p| (p.label, p.ras_mm)).collect();
        assert_eq!(again, points);
        // On disk it is LPS, as Slicer writes.
        assert!(markups_json(&points).contains("\"coordinateSystem\": \"LPS\""));
        assert!(markups_json(&points).contains("-1.25"));
    }
}
