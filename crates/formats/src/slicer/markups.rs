//! Point lists: `.mrk.json` and `.fcsv` read in RAS, `.mrk.json` written in LPS.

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
            format!("line {line}: a point before any '# CoordinateSystem = ' line (a Slicer 3 file has none): the twin does not guess LPS or RAS; add the line '# CoordinateSystem = RAS' above the points if the file is Slicer 3's or was written in RAS (Slicer itself reads such files as RAS), or '# CoordinateSystem = LPS' if it was written in LPS")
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

#[cfg(test)]
mod tests {
    use super::*;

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
