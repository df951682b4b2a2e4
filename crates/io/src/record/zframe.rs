//! Recording a Z-frame calibration (`calibrate --image --record`): the
//! frame where the scan puts it with its rods (`world/zframe`), each used
//! slice's rod cross-sections (`world/scan/rods_found`, "slice 7 rod 2"),
//! and on the `slice` timeline each slice's residual
//! (`plots/zframe/residual_mm`) and, in `events`, whether it was used
//! and, if not, why.

use super::{PROVENANCE, Recorder, WORLD};
use crate::zframe::{ZFrame, ZFrameFit};

/// The frame `frame` fitted as `fit`, and `provenance` (the command and
/// the scan).
pub fn zframe(rec: &mut Recorder, frame: &ZFrame, fit: &ZFrameFit, provenance: &str) {
    rec.document(PROVENANCE, provenance, "text/plain");
    rec.log_static(WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
    let (t, q) = (
        fit.ras_from_frame.translation.vector,
        fit.ras_from_frame.rotation,
    );
    rec.log_static(
        "world/zframe",
        &rerun::Transform3D::from_translation_rotation(
            [t.x as f32, t.y as f32, t.z as f32],
            rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
        ),
    );
    rec.log_static("world/zframe", &rerun::TransformAxes3D::new(20.0));
    let f32s = |p: &[f64; 3]| [p[0] as f32, p[1] as f32, p[2] as f32];
    rec.log_static(
        "world/zframe/rods",
        &rerun::LineStrips3D::new(frame.rods.iter().map(|[a, b]| [f32s(a), f32s(b)]))
            .with_colors([[120, 180, 255, 255]]),
    );
    let (points, labels): (Vec<[f32; 3]>, Vec<String>) = fit
        .used
        .iter()
        .flat_map(|s| {
            s.points_ras_mm
                .iter()
                .enumerate()
                .map(move |(r, p)| (f32s(p), format!("slice {} rod {r}", s.slice)))
        })
        .unzip();
    rec.log_static(
        "world/scan/rods_found",
        &rerun::Points3D::new(points)
            .with_radii([0.6])
            .with_colors([[255, 160, 0, 255]])
            .with_labels(labels)
            .with_show_labels(false),
    );
    let mut slices: Vec<(usize, String, Option<f64>)> = fit
        .used
        .iter()
        .map(|s| {
            let text = format!(
                "slice {}: used, residual {:.3} mm, frame z {:.2} mm",
                s.slice, s.residual_mm, s.frame_z_mm
            );
            (s.slice, text, Some(s.residual_mm))
        })
        .chain(
            fit.refused
                .iter()
                .map(|(k, p)| (*k, format!("slice {k}: not used: {}", p.describe()), None)),
        )
        .collect();
    slices.sort_by_key(|s| s.0);
    for (k, text, residual) in slices {
        rec.set_sequence("slice", k as i64);
        let level = if residual.is_some() { "INFO" } else { "WARN" };
        rec.log(
            super::EVENTS,
            &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::from(level)),
        );
        if let Some(r) = residual {
            rec.log("plots/zframe/residual_mm", &rerun::Scalars::single(r));
        }
    }
}
