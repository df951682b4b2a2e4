//! Closed-form kinematics (docs/model.md S6, S7): the course notes' four cases and
//! round trips over random configurations and gland targets. The second route
//! through the raw URDF joint transforms is a unit test in `crates/domain/src/kinematics.rs`.

use crate::common;

use common::{assert_close, assert_point_mm, mm3, model};
use nalgebra::Point3;
use needle_twin::frames::Frame;
use needle_twin::geometry::{Gland, Sampling, sample_in_gland};
use needle_twin::kinematics::{JointValues, Kinematics, LimitSide, fk_frames};
use needle_twin::model::JointId;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// Hand-computed: 45 mm * sin 45 deg = 31.8198 mm, and the same for cos.
const S45_45: f64 = 31.819_805_153_394_64;

#[test]
fn case_1_depth_45_without_translation_or_rotation_puts_the_tip_at_31_82_0_31_82() {
    let k = Kinematics::new(&model());
    let tip = k.fk(&JointValues::from_user(0.0, 0.0, 45.0));
    assert_point_mm("case 1 tip", mm3(&tip), [S45_45, 0.0, S45_45], 1e-3);
    assert_point_mm(
        "case 1 tip vs notes",
        mm3(&tip),
        [31.820, 0.0, 31.820],
        1e-3,
    );
}

#[test]
fn case_2_rotation_30_deg_depth_45_puts_the_tip_at_27_557_15_910_31_820() {
    let k = Kinematics::new(&model());
    let tip = k.fk(&JointValues::from_user(0.0, 30.0, 45.0));
    // 31.8198 cos 30 = 27.5568, 31.8198 sin 30 = 15.9099
    assert_point_mm("case 2 tip", mm3(&tip), [27.557, 15.910, 31.820], 1e-3);
}

#[test]
fn case_3_tip_at_27_557_15_910_41_820_needs_depth_45_translation_10_rotation_30() {
    let k = Kinematics::new(&model());
    let target = Point3::new(27.557_56e-3, 15.909_90e-3, 41.819_81e-3);
    let sol = k.ik(&target);
    assert_close(
        "case 3 insertion mm",
        sol.joints.insertion * 1e3,
        45.0,
        1e-3,
    );
    assert_close(
        "case 3 translation mm",
        sol.joints.translation * 1e3,
        10.0,
        1e-3,
    );
    assert_close(
        "case 3 rotation deg",
        sol.joints.rotation.to_degrees(),
        30.0,
        1e-3,
    );
    assert!(sol.limits.ok(), "case 3 is within the limits");
}

#[test]
fn case_4_point_30_m20_m50_round_trips_and_is_reported_outside_the_translation_limit() {
    let k = Kinematics::new(&model());
    let target = Point3::new(30e-3, -20e-3, -50e-3);
    let sol = k.ik(&target);
    // By hand: theta = atan2(-20, 30) = -33.690 deg; rho = sqrt(1300) = 36.056 mm;
    // d = rho / sin 45 = 50.990 mm; t = -50 - rho = -86.056 mm.
    assert_close(
        "case 4 rotation deg",
        sol.joints.rotation.to_degrees(),
        -33.690_068,
        1e-3,
    );
    assert_close(
        "case 4 insertion mm",
        sol.joints.insertion * 1e3,
        50.990_195,
        1e-3,
    );
    assert_close(
        "case 4 translation mm",
        sol.joints.translation * 1e3,
        -86.055_513,
        1e-3,
    );
    let back = k.fk(&sol.joints);
    assert_point_mm("case 4 FK(IK(p))", mm3(&back), [30.0, -20.0, -50.0], 1e-9);

    let v: Vec<_> = sol.limits.violations().collect();
    assert_eq!(v.len(), 1, "only the translation is out of range: {v:?}");
    assert_eq!(v[0].joint, JointId::Translation);
    assert_eq!(v[0].side, LimitSide::Lower);
    // The shipped lower limit is -35 mm, so the excess is 86.056 - 35 = 51.056 mm.
    assert_close("case 4 excess mm", v[0].excess() * 1e3, 51.055_513, 1e-3);
    let text = v[0].to_string();
    assert!(
        text.contains("translation") && text.contains("lower"),
        "{text}"
    );
}

#[test]
fn ik_of_fk_returns_the_joint_values_over_10000_random_configurations() {
    let m = model();
    let k = Kinematics::new(&m);
    let mut rng = StdRng::seed_from_u64(2);
    for i in 0..10_000 {
        let q = JointValues {
            translation: rng.random_range(-0.2..0.2),
            // atan2 returns (-pi, pi]; stay clear of the seam.
            rotation: rng.random_range(-3.1..3.1),
            // the tip must be off the axis for the rotation to be defined
            insertion: rng.random_range(1e-3..0.3),
        };
        let back = k.ik_joints(&k.fk(&q));
        assert_close(
            &format!("#{i} translation mm"),
            back.translation * 1e3,
            q.translation * 1e3,
            1e-9,
        );
        assert_close(
            &format!("#{i} insertion mm"),
            back.insertion * 1e3,
            q.insertion * 1e3,
            1e-9,
        );
        assert_close(
            &format!("#{i} rotation deg"),
            back.rotation.to_degrees(),
            q.rotation.to_degrees(),
            1e-9,
        );
    }
}

#[test]
fn fk_of_ik_returns_the_target_over_10000_gland_targets_sampled_as_in_s7() {
    let k = Kinematics::new(&model());
    // S7: the worst-case centre C = (50, 0, 20 cos 45 + 50) mm, radius 30 mm.
    let gland = Gland {
        centre: Point3::new(
            50e-3,
            0.0,
            (20.0 * std::f64::consts::FRAC_1_SQRT_2 + 50.0) * 1e-3,
        ),
        radius: 30e-3,
    };
    let mut rng = StdRng::seed_from_u64(7);
    for i in 0..10_000 {
        let sampling = if i % 2 == 0 {
            Sampling::Volume
        } else {
            Sampling::UniformLength
        };
        let p = sample_in_gland(&gland, sampling, &mut rng);
        assert!(gland.contains(&p), "sample {i} lies in the gland");
        let back = k.fk(&k.ik_joints(&p));
        assert_point_mm(&format!("target #{i}"), mm3(&back), mm3(&p), 1e-9);
    }
}

#[test]
fn marker_4_sits_on_the_pivot_when_the_needle_is_retracted() {
    // The course notes' calibration step 2 depends on it: retracted, M4 = O.
    let m = model();
    let g = fk_frames(&m, &JointValues::from_user(0.0, 17.0, 0.0));
    let m4 = g.get(Frame::Robot, Frame::MarkerPoint(4)).unwrap().origin();
    assert_point_mm("marker_4 retracted", mm3(&m4), [0.0, 0.0, 0.0], 1e-12);
}

#[test]
fn a_needle_angle_other_than_45_degrees_is_read_from_the_urdf_and_used() {
    // 30 degrees: pitch 0.5235987755982988 rad. FK of depth 40 mm by hand:
    // x = 40 sin 30 = 20 mm, z = 40 cos 30 = 34.641 mm.
    let text = common::urdf_text().replace(
        r#"rpy="0 0.7853981633974483 0""#,
        r#"rpy="0 0.5235987755982988 0""#,
    );
    let m = needle_twin::model::RobotModel::from_urdf_str(&text, "thirty.urdf").unwrap();
    assert_close("needle angle deg", m.needle_angle.to_degrees(), 30.0, 1e-12);
    let k = Kinematics::new(&m);
    let tip = k.fk(&JointValues::from_user(0.0, 0.0, 40.0));
    assert_point_mm(
        "30-degree tip",
        mm3(&tip),
        [20.0, 0.0, 34.641_016_151],
        1e-9,
    );
    let sol = k.ik(&tip);
    assert_close(
        "30-degree insertion mm",
        sol.joints.insertion * 1e3,
        40.0,
        1e-9,
    );
    assert_close(
        "30-degree translation mm",
        sol.joints.translation * 1e3,
        0.0,
        1e-9,
    );
}
