//! Named rigid transforms (docs/model.md S1): `a_from_b` composes right to left,
//! inverts exactly, refuses frames that do not chain, and the course notes' chain
//! `p_rob = rob_from_mark * mark_from_mri * p_mri` holds.

use crate::common;

use common::{assert_point_mm, mm3};
use nalgebra::{Point3, UnitQuaternion, Vector3};
use needle_twin::frames::{Frame, FrameError, FrameGraph, Transform, robot_from_mri};

fn t(to: Frame, from: Frame, xyz: [f64; 3], rpy: [f64; 3]) -> Transform {
    Transform::from_parts(
        to,
        from,
        Vector3::from(xyz),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[test]
fn the_notes_chain_carries_an_mri_target_to_the_robot_through_the_marker_frame() {
    // marker_from_mri: a pure translation by (-10, 0, 0) mm; robot_from_marker: a
    // 90 deg yaw. The MRI point (10, 5, 0) mm is (0, 5, 0) in the marker frame and
    // (-5, 0, 0) in the robot frame (yaw 90: x' = -y, y' = x).
    let marker_from_mri = t(
        Frame::Marker,
        Frame::Mri,
        [-0.010, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    );
    let robot_from_marker = t(
        Frame::Robot,
        Frame::Marker,
        [0.0; 3],
        [0.0, 0.0, std::f64::consts::FRAC_PI_2],
    );
    let r_from_m = robot_from_mri(&robot_from_marker, &marker_from_mri).unwrap();
    assert_eq!((r_from_m.to, r_from_m.from), (Frame::Robot, Frame::Mri));
    let p = r_from_m.apply(&Point3::new(0.010, 0.005, 0.0));
    assert_point_mm("p_rob", mm3(&p), [-5.0, 0.0, 0.0], 1e-12);
}

#[test]
fn composing_frames_that_do_not_chain_is_an_error() {
    let a = t(Frame::Robot, Frame::Marker, [0.0; 3], [0.0; 3]);
    let b = t(Frame::Robot, Frame::Mri, [0.0; 3], [0.0; 3]);
    assert!(matches!(a.compose(&b), Err(FrameError::Mismatch { .. })));
}

#[test]
fn a_transform_times_its_inverse_is_the_identity() {
    let a = t(
        Frame::Mri,
        Frame::Robot,
        [0.002, -0.045, -0.08],
        [0.1, 0.2, 1.5],
    );
    let id = a.compose(&a.inverse()).unwrap();
    let p = Point3::new(0.03, -0.02, 0.05);
    assert_point_mm("a * a^-1 * p", mm3(&id.apply(&p)), mm3(&p), 1e-12);
}

#[test]
fn the_graph_composes_and_inverts_along_the_tree() {
    // mri -> robot -> end_effector, and mri -> marker; ask end_effector_from_marker.
    let mut g = FrameGraph::new(Frame::Mri);
    let mri_from_robot = t(Frame::Mri, Frame::Robot, [0.1, 0.0, 0.0], [0.0, 0.0, 0.3]);
    let robot_from_ee = t(
        Frame::Robot,
        Frame::EndEffector,
        [0.0, 0.0, 0.02],
        [0.0, 0.0, -0.1],
    );
    let mri_from_marker = t(Frame::Mri, Frame::Marker, [0.0, 0.05, 0.0], [0.2, 0.0, 0.0]);
    g.insert(mri_from_robot).unwrap();
    g.insert(robot_from_ee).unwrap();
    g.insert(mri_from_marker).unwrap();
    let got = g.get(Frame::EndEffector, Frame::Marker).unwrap();
    let expected = (mri_from_robot * robot_from_ee).inverse() * mri_from_marker;
    let p = Point3::new(0.01, 0.02, 0.03);
    assert_point_mm(
        "ee_from_marker * p",
        mm3(&got.apply(&p)),
        mm3(&expected.apply(&p)),
        1e-12,
    );
    assert!(matches!(
        g.get(Frame::Needle, Frame::Mri),
        Err(FrameError::Unknown(Frame::Needle))
    ));
    assert!(matches!(
        g.insert(mri_from_robot),
        Err(FrameError::Duplicate(Frame::Robot))
    ));
}

#[test]
fn a_composition_matches_its_hand_value_and_reads_right_to_left() {
    // a = robot_from_marker: yaw 90 deg, then shift (10, 0, 0) mm;
    // b = marker_from_mri: shift (0, 20, 0) mm. (a b) p applies b first:
    // p = (1, 0, 0) mm -> b: (1, 20, 0) -> Rz(90): (-20, 1, 0) -> + (10, 0, 0): (-10, 1, 0).
    // Applying a first would give (10, 21, 0); the identity, p itself.
    let a = t(
        Frame::Robot,
        Frame::Marker,
        [0.010, 0.0, 0.0],
        [0.0, 0.0, std::f64::consts::FRAC_PI_2],
    );
    let b = t(Frame::Marker, Frame::Mri, [0.0, 0.020, 0.0], [0.0; 3]);
    let ab = a.compose(&b).unwrap();
    assert_eq!((ab.to, ab.from), (Frame::Robot, Frame::Mri));
    let p = Point3::new(0.001, 0.0, 0.0);
    assert_point_mm("(a b) p", mm3(&ab.apply(&p)), [-10.0, 1.0, 0.0], 1e-12);
    // The composed translation is R_a t_b + t_a = (-20, 0, 0) + (10, 0, 0).
    assert_point_mm("(a b) origin", mm3(&ab.origin()), [-10.0, 0.0, 0.0], 1e-12);
    // And the composed rotation is a's yaw: x goes to y.
    let x = ab.apply_vector(&Vector3::x());
    assert_point_mm("(a b) x axis", [x.x, x.y, x.z], [0.0, 1.0, 0.0], 1e-12);
}
