//! The URDF as the one source of truth: what the model reads from it, and
//! how a broken file is refused with the joint or link named.

use crate::common;

use common::{assert_close, model, urdf_text};
use needle_twin::model::{JointId, MarkerParent, ModelError, RobotModel};

fn problems_of(text: &str) -> String {
    match RobotModel::from_urdf_str(text, "broken.urdf") {
        Ok(_) => panic!("a broken URDF was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_shipped_urdf_gives_a_45_degree_needle_a_30_mm_end_effector_and_an_18_gauge_needle() {
    let m = model();
    assert_close("needle angle deg", m.needle_angle.to_degrees(), 45.0, 1e-12);
    assert_close(
        "end-effector diameter mm",
        2e3 * m.end_effector.radius,
        30.0,
        1e-12,
    );
    assert_close("needle diameter mm", 2e3 * m.needle.radius, 1.27, 1e-12);
    assert_close("pivot z mm", m.pivot_z * 1e3, 0.0, 1e-12);
    // 15 mm / sin 45 deg = 21.2132 mm
    assert_close(
        "needle exit depth mm",
        m.needle_exit_depth() * 1e3,
        21.213_203_435_6,
        1e-9,
    );
    assert_eq!(m.markers[3].parent, MarkerParent::Needle);
    for k in 0..3 {
        assert_eq!(m.markers[k].parent, MarkerParent::EndEffector);
    }
}

#[test]
fn joint_limits_carry_effort_and_velocity() {
    let m = model();
    for id in JointId::ALL {
        let l = m.joint(id).limits;
        assert!(
            l.lower < l.upper && l.effort > 0.0 && l.velocity > 0.0,
            "{id}: {l:?}"
        );
    }
    assert_close(
        "insertion upper mm",
        m.insertion.limits.upper * 1e3,
        120.0,
        1e-12,
    );
}

#[test]
fn a_missing_joint_is_named() {
    let text = urdf_text().replace(r#"<joint name="rotation""#, r#"<joint name="spin""#);
    let msg = problems_of(&text);
    assert!(msg.contains("joint 'rotation' is missing"), "{msg}");
    assert!(msg.starts_with("broken.urdf"), "{msg}");
}

#[test]
fn lower_above_upper_is_named() {
    let text = urdf_text().replace(
        r#"<limit lower="0" upper="0.12""#,
        r#"<limit lower="0.2" upper="0.12""#,
    );
    let msg = problems_of(&text);
    assert!(
        msg.contains("joint 'insertion'") && msg.contains("lower 0.2 must be below upper 0.12"),
        "{msg}"
    );
}

#[test]
fn nan_in_a_joint_origin_is_named() {
    let text = urdf_text().replace(
        r#"<origin xyz="0 0 0" rpy="0 0.7853981633974483 0"/>"#,
        r#"<origin xyz="0 NaN 0" rpy="0 0.7853981633974483 0"/>"#,
    );
    let msg = problems_of(&text);
    assert!(
        msg.contains("joint 'insertion'") && msg.contains("not a finite number"),
        "{msg}"
    );
}

#[test]
fn an_xml_error_is_a_parse_error() {
    let text = urdf_text().replace("</robot>", "");
    match RobotModel::from_urdf_str(&text, "cut.urdf") {
        Err(ModelError::Parse { file, .. }) => assert_eq!(file, "cut.urdf"),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn a_needle_axis_out_of_the_x_z_plane_is_refused() {
    // roll 0.3 rad tips the needle out of the x-z plane of the end effector
    let text = urdf_text().replace(
        r#"rpy="0 0.7853981633974483 0""#,
        r#"rpy="0.3 0.7853981633974483 0""#,
    );
    let msg = problems_of(&text);
    assert!(msg.contains("not in the end effector's x-z plane"), "{msg}");
}

#[test]
fn a_missing_limit_is_named() {
    let text = urdf_text().replace(
        r#"<limit lower="-0.035" upper="0.065" effort="50" velocity="0.02"/>"#,
        "",
    );
    let msg = problems_of(&text);
    assert!(msg.contains("joint 'translation' has no <limit>"), "{msg}");
}

#[test]
fn a_wrong_joint_type_is_named() {
    let text = urdf_text().replace(
        r#"<joint name="rotation" type="revolute">"#,
        r#"<joint name="rotation" type="prismatic">"#,
    );
    let msg = problems_of(&text);
    assert!(msg.contains("joint 'rotation' must be revolute"), "{msg}");
}

#[test]
fn a_moving_link_without_mass_is_named() {
    let text = urdf_text().replace(r#"<mass value="0.3"/>"#, r#"<mass value="0"/>"#);
    let msg = problems_of(&text);
    assert!(
        msg.contains("link 'carriage'") && msg.contains("positive <mass>"),
        "{msg}"
    );
}

#[test]
fn collinear_markers_are_refused() {
    // Put marker_1..3 on one line along z of the end effector.
    let text = urdf_text()
        .replace(
            r#"<origin xyz="-0.015 0 -0.01" rpy="0 0 0"/>"#,
            r#"<origin xyz="0 0 -0.01" rpy="0 0 0"/>"#,
        )
        .replace(
            r#"<origin xyz="0 0.015 -0.03" rpy="0 0 0"/>"#,
            r#"<origin xyz="0 0 -0.03" rpy="0 0 0"/>"#,
        )
        .replace(
            r#"<origin xyz="0 -0.015 -0.05" rpy="0 0 0"/>"#,
            r#"<origin xyz="0 0 -0.05" rpy="0 0 0"/>"#,
        );
    let msg = problems_of(&text);
    assert!(msg.contains("non-collinear"), "{msg}");
}

#[test]
fn a_missing_frame_is_named() {
    let text = urdf_text().replace(r#"<link name="needle_tip"/>"#, "");
    let msg = problems_of(&text);
    assert!(msg.contains("link 'needle_tip' is missing"), "{msg}");
}

#[test]
fn a_urdf_nested_too_deep_or_too_large_is_refused_before_it_is_parsed() {
    let dir = tempfile::tempdir().unwrap();
    // 30,000 nested elements overflowed the XML parser's stack (an abort, no message).
    let deep = dir.path().join("deep.urdf");
    let n = 30_000;
    std::fs::write(
        &deep,
        format!(
            "<robot name=\"d\">{}{}</robot>",
            "<link name=\"a\">".repeat(n),
            "</link>".repeat(n)
        ),
    )
    .unwrap();
    common::assert_fails(
        &["check", deep.to_str().unwrap()],
        2,
        &["deep.urdf", "line 1", "nest more than 64 deep"],
    );
    // 65 levels are refused, the shipped URDF's depth passes (asserted by every other test).
    let just = dir.path().join("just.urdf");
    std::fs::write(
        &just,
        format!(
            "<robot name=\"d\">{}{}</robot>",
            "<a>".repeat(64),
            "</a>".repeat(64)
        ),
    )
    .unwrap();
    common::assert_fails(
        &["check", just.to_str().unwrap()],
        2,
        &["nest more than 64 deep"],
    );
    // 3.2 MB of links (a 50 MB one took 2.7 GB): refused by its size, unread.
    let big = dir.path().join("big.urdf");
    std::fs::write(
        &big,
        format!(
            "<robot name=\"b\">{}</robot>",
            "<link name=\"x\"/>".repeat(200_000)
        ),
    )
    .unwrap();
    common::assert_fails(
        &["check", big.to_str().unwrap()],
        2,
        &["big.urdf", "at most 1048576"],
    );
}
