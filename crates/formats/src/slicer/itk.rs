//! ITK text transform files (`.tfm`), as 3D Slicer saves and loads a
//! linear transform: the node's transform from its parent, in LPS.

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
            return Err(
                "line 1: not an ITK transform file ('#Insight Transform File V1.0')".into(),
            );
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
}
