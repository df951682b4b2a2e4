//! Inputs that look like another unit. The twin reads lengths in
//! millimetres; a file written in metres (the SI habit of a robotics
//! pipeline) passes every range check and runs to the end with nonsense
//! (an FRE of 24 mm, every target refused). Each check here compares what
//! was given with what the robot's own geometry says it must be, and only
//! when the input fails that and the same numbers read in another unit
//! pass, names the unit they look like. The caller names the file or field.

use crate::calibration::{Observation, robot_points};
use crate::model::RobotModel;
use nalgebra::Point3;

/// The units a length in millimetres may have been written in by mistake,
/// each with its size in millimetres.
const SUSPECTS: [(&str, f64); 3] = [
    ("metres", 1000.0),
    ("centimetres", 10.0),
    ("micrometres", 1e-3),
];

/// The unit numbers look like when they came out `ratio` times the size
/// they must have (read as mm): metres give 1/1000. Within a factor of two
/// of a suspect's size, else none.
pub fn unit_for_ratio(ratio: f64) -> Option<&'static str> {
    SUSPECTS
        .iter()
        .find(|(_, size)| (ratio * size).is_finite() && (ratio * size).ln().abs() < 2f64.ln())
        .map(|(name, _)| *name)
}

/// The median, over every pair of markers seen at one pose, of the
/// distance between them as seen over the distance the robot's marker
/// geometry gives (`seen[k]` against `geometry[k]`, grouped by `pose[k]`).
/// A rigid transform keeps every such distance, so the median is 1 to the
/// noise; an outlier moves only the pairs it is in, and the median not.
fn distance_ratio(pose: &[usize], seen: &[Point3<f64>], geometry: &[Point3<f64>]) -> Option<f64> {
    // Grouped first: a file of a million rows has a few markers per pose.
    let mut by_pose: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (k, p) in pose.iter().enumerate() {
        by_pose.entry(*p).or_default().push(k);
    }
    let mut ratios = Vec::new();
    for rows in by_pose.values() {
        for (i, &a) in rows.iter().enumerate() {
            for &b in &rows[i + 1..] {
                let d = (geometry[a] - geometry[b]).norm();
                if d > 0.0 {
                    ratios.push((seen[a] - seen[b]).norm() / d);
                }
            }
        }
    }
    ratios.sort_by(f64::total_cmp);
    ratios.get(ratios.len() / 2).copied()
}

/// The distances between markers seen at one pose against those the
/// robot's marker geometry gives: within [0.8, 1.25] of them (median over
/// the pairs) for any noise below a tenth of the markers' spacing, tens of
/// mm; metres give 1/1000.
pub fn observations(model: &RobotModel, obs: &[Observation]) -> Result<(), String> {
    let pose: Vec<usize> = obs.iter().map(|o| o.pose).collect();
    let seen: Vec<Point3<f64>> = obs.iter().map(|o| o.mri).collect();
    let geometry = robot_points(model, obs);
    let Some(ratio) = distance_ratio(&pose, &seen, &geometry) else {
        return Ok(());
    };
    if (0.8..=1.25).contains(&ratio) {
        return Ok(());
    }
    let times = if ratio < 1.0 {
        format!("1/{:.0}", 1.0 / ratio)
    } else {
        format!("{ratio:.0} times")
    };
    let what = format!(
        "the markers seen at one pose lie {times} as far apart as the robot's marker geometry puts them (the median over the pairs)"
    );
    Err(match unit_for_ratio(ratio) {
        Some(unit) => format!(
            "{what}: these numbers look like {unit}; an observations file gives x_mm, y_mm, z_mm in millimetres"
        ),
        None => format!(
            "{what}: a rigid registration cannot map one onto the other (are these the robot's markers?)"
        ),
    })
}

/// How far the gland's surface stays from the end effector's axis beyond
/// the end effector's radius, mm: negative when the gland would enclose the
/// probe, which no patient allows.
fn gland_clearance_mm(model: &RobotModel, centre_robot: &Point3<f64>, radius: f64) -> f64 {
    (centre_robot.x.hypot(centre_robot.y) - radius - model.end_effector.radius) * 1e3
}

/// A gland that encloses the end effector (negative clearance) while its
/// centre, read in another unit, would clear it: `to_robot` carries a
/// point in the frame the centre was given in (metres) into the robot's.
pub fn gland(
    model: &RobotModel,
    given: [f64; 3],
    radius_mm: f64,
    to_robot: impl Fn(Point3<f64>) -> Point3<f64>,
) -> Result<(), String> {
    let at = |scale: f64| {
        let p = to_robot(Point3::new(given[0], given[1], given[2]) * (scale / 1e3));
        gland_clearance_mm(model, &p, radius_mm / 1e3)
    };
    let clearance = at(1.0);
    if clearance >= 0.0 {
        return Ok(());
    }
    for (unit, size) in SUSPECTS {
        if at(size) >= 0.0 {
            return Err(format!(
                "{given:?} puts the gland around the end effector (its surface {:.3} mm inside the probe's); read as {unit} it would clear it by {:.3} mm: these numbers look like {unit}, and centre_mm is in millimetres",
                -clearance,
                at(size)
            ));
        }
    }
    Ok(())
}

/// A target typed on the command line (`what`, as the user typed it) that
/// lies outside the gland in millimetres while, read in metres (a
/// robotics pipeline's SI habit), it would lie in it: `inside(scale)` says
/// whether the target read with lengths `scale` times larger lies in the
/// gland. Read in millimetres such a point is within a tenth of a
/// millimetre of the frame's origin (inside the end effector, for a robot
/// target), where no gland is. Only metres: centimetres are no unit anyone
/// types a target in, and a target 10 mm from the pivot read in
/// centimetres would land in the default gland.
pub fn point(what: &str, given: [f64; 3], inside: impl Fn(f64) -> bool) -> Result<(), String> {
    let (unit, size) = SUSPECTS[0];
    if inside(1.0) || !inside(size) {
        return Ok(());
    }
    Err(format!(
        "{what} = {given:?} lies outside the gland read in millimetres, and inside it read as {unit}: these numbers look like {unit}; targets are in millimetres"
    ))
}

/// Targets of which none lies in the gland while at least half would if
/// their numbers were read in another unit: `inside(p, scale)` says whether
/// target `p` read with lengths `scale` times larger lies in the gland.
pub fn targets(count: usize, inside: impl Fn(usize, f64) -> bool) -> Result<(), String> {
    if count == 0 || (0..count).any(|k| inside(k, 1.0)) {
        return Ok(());
    }
    for (unit, size) in SUSPECTS {
        let would = (0..count).filter(|&k| inside(k, size)).count();
        if 2 * would >= count {
            return Err(format!(
                "none of its {count} targets lies in the gland, and {would} would if the numbers were read as {unit}: they look like {unit}; a targets file is in millimetres"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ratio_names_the_unit_within_a_factor_of_two() {
        assert_eq!(unit_for_ratio(1e-3), Some("metres"));
        assert_eq!(unit_for_ratio(0.0015), Some("metres"));
        assert_eq!(unit_for_ratio(0.1), Some("centimetres"));
        assert_eq!(unit_for_ratio(1000.0), Some("micrometres"));
        assert_eq!(unit_for_ratio(1.0), None);
        assert_eq!(unit_for_ratio(0.01), None, "between cm and m: no guess");
        assert_eq!(unit_for_ratio(0.0), None);
    }

    #[test]
    fn a_distance_ratio_is_the_median_over_pairs_at_one_pose() {
        let p = |x: f64| Point3::new(x, 0.0, 0.0);
        // Pose 0: three markers seen at half their distances, but the third
        // far off: ratios 0.5 (a-b), 101/4 = 25.25 (a-c), 100/2 = 50 (b-c);
        // pose 1: one pair at 0.5. The (upper) median of
        // [0.5, 0.5, 25.25, 50] is 25.25.
        let geometry = [p(0.0), p(2.0), p(4.0), p(0.0), p(2.0)];
        let seen = [p(0.0), p(1.0), p(101.0), p(0.0), p(1.0)];
        let r = distance_ratio(&[0, 0, 0, 1, 1], &seen, &geometry).unwrap();
        assert!((r - 25.25).abs() < 1e-12, "{r}");
        // Pairs across poses are not compared.
        let r = distance_ratio(&[0, 1], &[p(0.0), p(9.0)], &[p(0.0), p(1.0)]);
        assert_eq!(r, None);
    }
}
