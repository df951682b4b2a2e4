//! A robot's design parameters set over its URDF (the scenario's `[robot]`):
//! the needle angle, the end effector's radius and length, the joints'
//! ranges and efforts, the markers' positions. The overrides edit the parsed
//! URDF, which is written back to URDF text and validated as any URDF is, so
//! an overridden robot is one the twin could have read from a file; its text
//! is what `run` writes beside its results.

use super::{ModelError, RobotModel};
use serde::Deserialize;

/// `[robot]`: what to change in the URDF (none: the URDF as written).
/// Lengths in mm, angles in degrees, as every scenario field.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Design {
    /// The needle's angle to the end-effector axis (the insertion joint's
    /// pitch), deg.
    pub needle_angle_deg: Option<f64>,
    /// The end effector's radius, mm (its collision and visual cylinder;
    /// the markers on it move with its surface).
    pub end_effector_radius_mm: Option<f64>,
    /// The end effector's length, mm (its far end, where the needle's
    /// pivot side is, stays put; it grows away from the gland's side).
    pub end_effector_length_mm: Option<f64>,
    /// The translation's range `[lower, upper]`, mm.
    pub translation_mm: Option<[f64; 2]>,
    /// The rotation's range `[lower, upper]`, deg.
    pub rotation_deg: Option<[f64; 2]>,
    /// The insertion's range `[lower, upper]`, mm (the stroke).
    pub insertion_mm: Option<[f64; 2]>,
    /// The translation's largest force, N.
    pub translation_effort_n: Option<f64>,
    /// The rotation's largest torque, N m.
    pub rotation_effort_nm: Option<f64>,
    /// The insertion's largest force, N.
    pub insertion_effort_n: Option<f64>,
    /// Marker 1's position in its link's frame, mm.
    pub marker_1_mm: Option<[f64; 3]>,
    /// Marker 2's position, mm.
    pub marker_2_mm: Option<[f64; 3]>,
    /// Marker 3's position, mm.
    pub marker_3_mm: Option<[f64; 3]>,
    /// Marker 4's position, mm.
    pub marker_4_mm: Option<[f64; 3]>,
}

impl Design {
    /// Whether nothing is overridden.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// Every number given, by its scenario field, for the range table.
    pub fn numbers(&self) -> Vec<(&'static str, &'static crate::limits::Range, Vec<f64>)> {
        let one = |v: Option<f64>| v.into_iter().collect::<Vec<_>>();
        let many = |v: Option<&[f64]>| v.map(<[f64]>::to_vec).unwrap_or_default();
        vec![
            (
                "robot.needle_angle_deg",
                &crate::limits::ROBOT_NEEDLE_ANGLE_DEG,
                one(self.needle_angle_deg),
            ),
            (
                "robot.end_effector_radius_mm",
                &crate::limits::ROBOT_END_EFFECTOR_RADIUS_MM,
                one(self.end_effector_radius_mm),
            ),
            (
                "robot.end_effector_length_mm",
                &crate::limits::ROBOT_END_EFFECTOR_LENGTH_MM,
                one(self.end_effector_length_mm),
            ),
            (
                "robot.translation_mm",
                &crate::limits::ROBOT_TRANSLATION_MM,
                many(self.translation_mm.as_ref().map(|a| &a[..])),
            ),
            (
                "robot.rotation_deg",
                &crate::limits::ROBOT_ROTATION_DEG,
                many(self.rotation_deg.as_ref().map(|a| &a[..])),
            ),
            (
                "robot.insertion_mm",
                &crate::limits::ROBOT_INSERTION_MM,
                many(self.insertion_mm.as_ref().map(|a| &a[..])),
            ),
            (
                "robot.translation_effort_n",
                &crate::limits::ROBOT_TRANSLATION_EFFORT_N,
                one(self.translation_effort_n),
            ),
            (
                "robot.rotation_effort_nm",
                &crate::limits::ROBOT_ROTATION_EFFORT_NM,
                one(self.rotation_effort_nm),
            ),
            (
                "robot.insertion_effort_n",
                &crate::limits::ROBOT_INSERTION_EFFORT_N,
                one(self.insertion_effort_n),
            ),
            (
                "robot.marker_1_mm",
                &crate::limits::ROBOT_MARKER_MM,
                many(self.marker_1_mm.as_ref().map(|a| &a[..])),
            ),
            (
                "robot.marker_2_mm",
                &crate::limits::ROBOT_MARKER_MM,
                many(self.marker_2_mm.as_ref().map(|a| &a[..])),
            ),
            (
                "robot.marker_3_mm",
                &crate::limits::ROBOT_MARKER_MM,
                many(self.marker_3_mm.as_ref().map(|a| &a[..])),
            ),
            (
                "robot.marker_4_mm",
                &crate::limits::ROBOT_MARKER_MM,
                many(self.marker_4_mm.as_ref().map(|a| &a[..])),
            ),
        ]
    }

    /// Ranges given upside down, by field: the URDF validation would name
    /// the joint, not the field the user wrote.
    pub fn check_ranges(&self) -> Result<(), (&'static str, String)> {
        for (field, range) in [
            ("robot.translation_mm", self.translation_mm),
            ("robot.rotation_deg", self.rotation_deg),
            ("robot.insertion_mm", self.insertion_mm),
        ] {
            if let Some([lo, hi]) = range
                && lo >= hi
            {
                return Err((field, format!("lower {lo} is not below upper {hi}")));
            }
        }
        Ok(())
    }

    fn markers(&self) -> [Option<[f64; 3]>; 4] {
        [
            self.marker_1_mm,
            self.marker_2_mm,
            self.marker_3_mm,
            self.marker_4_mm,
        ]
    }
}

/// Why a design cannot be applied to a URDF (before its validation).
fn unfit(source: &str, problem: String) -> ModelError {
    ModelError::Invalid {
        file: format!("{source} with the scenario's [robot]"),
        problems: vec![problem],
    }
}

impl RobotModel {
    /// This robot with `design` applied: the URDF edited, written back as
    /// text and validated as a URDF file is. An empty design is this robot.
    pub fn with_design(&self, design: &Design) -> Result<RobotModel, ModelError> {
        if design.is_empty() {
            return Ok(self.clone());
        }
        let mut urdf = self.urdf.clone();
        let source = &self.source;
        set_joints(&mut urdf, design);
        if let Some(deg) = design.needle_angle_deg {
            set_needle_angle(&mut urdf, deg.to_radians()).map_err(|p| unfit(source, p))?;
        }
        let old_radius = self.end_effector.radius;
        if design.end_effector_radius_mm.is_some() || design.end_effector_length_mm.is_some() {
            let radius = design
                .end_effector_radius_mm
                .map_or(old_radius, |r| r / 1e3);
            let length = design
                .end_effector_length_mm
                .map_or(self.end_effector.length, |l| l / 1e3);
            set_end_effector(&mut urdf, self.end_effector, radius, length);
            move_markers_with_surface(&mut urdf, radius / old_radius);
        }
        for (k, mm) in design.markers().iter().enumerate() {
            if let Some(p) = mm {
                let joint = marker_joint(&mut urdf, k + 1).ok_or_else(|| {
                    unfit(source, format!("the URDF has no joint to marker_{}", k + 1))
                })?;
                joint.origin.xyz = urdf_rs::Vec3([p[0] / 1e3, p[1] / 1e3, p[2] / 1e3]);
            }
        }
        let text = urdf_rs::write_to_string(&urdf).map_err(|e| ModelError::Parse {
            file: source.clone(),
            message: format!("cannot write the overridden URDF: {e}"),
        })?;
        let text = format!(
            "<?xml version=\"1.0\"?>\n<!-- {source} with the scenario's [robot] overrides, written by needle-twin -->\n{}\n",
            text.trim_start_matches("<?xml version=\"1.0\"?>").trim()
        );
        RobotModel::from_urdf_str(&text, &format!("{source} with the scenario's [robot]"))
    }
}

/// The actuated joints' ranges and efforts.
fn set_joints(urdf: &mut urdf_rs::Robot, d: &Design) {
    let mm = |v: [f64; 2]| [v[0] / 1e3, v[1] / 1e3];
    let deg = |v: [f64; 2]| [v[0].to_radians(), v[1].to_radians()];
    for (name, range, effort) in [
        (
            "translation",
            d.translation_mm.map(mm),
            d.translation_effort_n,
        ),
        ("rotation", d.rotation_deg.map(deg), d.rotation_effort_nm),
        ("insertion", d.insertion_mm.map(mm), d.insertion_effort_n),
    ] {
        if let Some(j) = urdf.joints.iter_mut().find(|j| j.name == name) {
            if let Some([lo, hi]) = range {
                j.limit.lower = lo;
                j.limit.upper = hi;
            }
            if let Some(e) = effort {
                j.limit.effort = e;
            }
        }
    }
}

/// The insertion joint's pitch: the needle's angle to the end-effector axis.
fn set_needle_angle(urdf: &mut urdf_rs::Robot, angle: f64) -> Result<(), String> {
    let j = urdf
        .joints
        .iter_mut()
        .find(|j| j.name == "insertion")
        .ok_or("the URDF has no joint 'insertion'")?;
    let [roll, _, yaw] = j.origin.rpy.0;
    if roll != 0.0 || yaw != 0.0 {
        return Err(format!(
            "joint 'insertion' has rpy ({roll}, _, {yaw}): the needle angle is its pitch when roll and yaw are 0; set the angle in the URDF itself"
        ));
    }
    j.origin.rpy = urdf_rs::Vec3([0.0, angle, 0.0]);
    Ok(())
}

/// The end effector's cylinders (collision and visual) at `radius` and
/// `length`, the end at +z where they are now.
fn set_end_effector(urdf: &mut urdf_rs::Robot, now: super::ZCylinder, radius: f64, length: f64) {
    let Some(link) = urdf.links.iter_mut().find(|l| l.name == "end_effector") else {
        return;
    };
    let centre_z = now.z_max() - 0.5 * length;
    let resize = |geometry: &mut urdf_rs::Geometry, origin: &mut urdf_rs::Pose| {
        if let urdf_rs::Geometry::Cylinder {
            radius: r,
            length: l,
        } = geometry
        {
            *r = radius;
            *l = length;
            origin.xyz = urdf_rs::Vec3([origin.xyz[0], origin.xyz[1], centre_z]);
        }
    };
    for c in &mut link.collision {
        resize(&mut c.geometry, &mut c.origin);
    }
    for v in &mut link.visual {
        resize(&mut v.geometry, &mut v.origin);
    }
}

/// The markers fixed to the end effector moved radially by `scale`, so that
/// they stay on its surface when its radius changes.
fn move_markers_with_surface(urdf: &mut urdf_rs::Robot, scale: f64) {
    for j in urdf
        .joints
        .iter_mut()
        .filter(|j| j.parent.link == "end_effector" && j.child.link.starts_with("marker_"))
    {
        let [x, y, z] = j.origin.xyz.0;
        j.origin.xyz = urdf_rs::Vec3([x * scale, y * scale, z]);
    }
}

/// The fixed joint that places marker `k`.
fn marker_joint(urdf: &mut urdf_rs::Robot, k: usize) -> Option<&mut urdf_rs::Joint> {
    let name = format!("marker_{k}");
    urdf.joints.iter_mut().find(|j| j.child.link == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> RobotModel {
        crate::model::shipped()
    }

    /// Written back with nothing changed but a value equal to the URDF's,
    /// the robot is the same robot: the writer loses nothing the model reads.
    #[test]
    fn a_design_equal_to_the_urdf_gives_the_same_robot() {
        let m = model();
        let d = Design {
            needle_angle_deg: Some(45.0),
            ..Design::default()
        };
        let o = m.with_design(&d).unwrap();
        assert!((o.needle_angle - m.needle_angle).abs() < 1e-15);
        assert_eq!(o.end_effector, m.end_effector);
        assert_eq!(o.markers, m.markers);
        for (a, b) in [
            (&o.translation, &m.translation),
            (&o.rotation, &m.rotation),
            (&o.insertion, &m.insertion),
        ] {
            assert_eq!(a.limits, b.limits);
            assert!((a.origin.translation.vector - b.origin.translation.vector).norm() < 1e-15);
            assert!(a.origin.rotation.angle_to(&b.origin.rotation) < 1e-12);
        }
        assert_eq!(o.pivot_z, m.pivot_z);
        assert!(o.source.contains("[robot]"));
    }

    /// Each override lands where the model reads it, by hand: 40 degrees,
    /// a 25 mm wide end effector keeping its +z end (25 mm above the pivot),
    /// a 100 mm stroke, the markers on the surface moved out to 12.5 mm.
    #[test]
    fn each_override_lands_where_the_model_reads_it() {
        let m = model();
        let d = Design {
            needle_angle_deg: Some(40.0),
            end_effector_radius_mm: Some(12.5),
            end_effector_length_mm: Some(120.0),
            insertion_mm: Some([0.0, 100.0]),
            rotation_effort_nm: Some(3.0),
            marker_4_mm: Some([0.0, 0.0, 1.0]),
            ..Design::default()
        };
        let o = m.with_design(&d).unwrap();
        assert!((o.needle_angle - 40f64.to_radians()).abs() < 1e-12);
        assert!((o.needle_direction.x - 40f64.to_radians().sin()).abs() < 1e-12);
        assert!((o.end_effector.radius - 0.0125).abs() < 1e-15);
        assert!((o.end_effector.length - 0.12).abs() < 1e-15);
        assert!((o.end_effector.z_max() - m.end_effector.z_max()).abs() < 1e-15);
        assert!((o.insertion.limits.upper - 0.1).abs() < 1e-15);
        assert!((o.rotation.limits.effort - 3.0).abs() < 1e-15);
        // marker_1 at (-15, 0, -10) mm on the surface: now (-12.5, 0, -10).
        let m1 = o.markers[0].position;
        assert!((m1.x + 0.0125).abs() < 1e-15 && m1.y.abs() < 1e-15 && (m1.z + 0.01).abs() < 1e-15);
        assert!((o.markers[3].position.z - 0.001).abs() < 1e-15);
    }

    /// A design the validation refuses is refused as a URDF would be:
    /// marker 1 moved onto marker 2 (at (0, 15, -30) mm on the end effector).
    #[test]
    fn an_override_the_urdf_validation_refuses_is_refused() {
        let d = Design {
            marker_1_mm: Some([0.0, 15.0, -30.0]),
            ..Design::default()
        };
        let e = model().with_design(&d).unwrap_err().to_string();
        assert!(e.contains("[robot]") && e.contains("coincide"), "{e}");
    }
}
