//! Least-squares rigid registration of robot-frame marker positions to their
//! MRI observations (Arun, Huang and Blostein 1987; Umeyama 1991): centroids,
//! the SVD of the cross-covariance, and the reflection guard.

use super::{CalibrationError, Observation};
use crate::frames::{Frame, Transform};
use crate::kinematics::marker_positions;
use crate::model::{MarkerParent, RobotModel};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Two points closer than this are the same point, metres.
const SAME_POINT: f64 = 1e-9;
/// Points within this RMS distance of one line are collinear, metres (1 um).
const COLLINEAR_SPREAD: f64 = 1e-6;

/// One observation's fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Residual {
    /// 0-based pose.
    pub pose: usize,
    /// Marker, 1-based.
    pub marker: u8,
    /// Observed minus fitted position, MRI frame, metres.
    pub vector: Vector3<f64>,
}

/// A least-squares calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct Registration {
    /// The robot in the scanner.
    pub mri_from_robot: Transform,
    /// Fiducial registration error: RMS of the residuals, metres.
    pub fre: f64,
    /// Per observation.
    pub residuals: Vec<Residual>,
    /// The needle angle the registered observations show, radians (none when
    /// no needle marker was seen at two insertions of one guide pose).
    pub needle_angle: Option<f64>,
}

fn check_points(what: &'static str, points: &[Point3<f64>]) -> Result<(), CalibrationError> {
    if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(CalibrationError::NonFinite { what, index });
    }
    // Up to three distinct points, without allocating.
    let mut distinct: [Option<&Point3<f64>>; 3] = [None; 3];
    let mut found = 0;
    for p in points {
        if found == 3 {
            break;
        }
        if distinct[..found]
            .iter()
            .flatten()
            .all(|d| (*d - p).norm() > SAME_POINT)
        {
            distinct[found] = Some(p);
            found += 1;
        }
    }
    if found < 3 {
        return Err(CalibrationError::TooFewPoints { got: found });
    }
    let n = points.len() as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let cov = points.iter().fold(Matrix3::zeros(), |a, p| {
        let d = p.coords - c;
        a + d * d.transpose()
    }) / n;
    let e = cov.symmetric_eigenvalues();
    let mut ev = [e[0], e[1], e[2]];
    ev.sort_by(f64::total_cmp);
    // RMS distance from the best line: the two smaller principal variances.
    let spread = (ev[0].max(0.0) + ev[1].max(0.0)).sqrt();
    if spread < COLLINEAR_SPREAD {
        return Err(CalibrationError::Collinear {
            what,
            spread_mm: spread * 1e3,
        });
    }
    Ok(())
}

/// The rigid `mri_from_robot` that maps `robot[i]` nearest to `mri[i]` in the
/// least-squares sense. Refuses non-finite, too few, or collinear points.
pub fn register(
    robot: &[Point3<f64>],
    mri: &[Point3<f64>],
) -> Result<Isometry3<f64>, CalibrationError> {
    if robot.len() != mri.len() {
        return Err(CalibrationError::CountMismatch {
            robot: robot.len(),
            mri: mri.len(),
        });
    }
    check_points("robot-frame", robot)?;
    check_points("MRI", mri)?;
    let n = robot.len() as f64;
    let cr = robot.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let cm = mri.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let h = robot.iter().zip(mri).fold(Matrix3::zeros(), |a, (r, m)| {
        a + (r.coords - cr) * (m.coords - cm).transpose()
    });
    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(CalibrationError::Collinear {
            what: "robot-frame",
            spread_mm: 0.0,
        });
    };
    let v = v_t.transpose();
    // The reflection guard: a mirror image fits a planar set as well as a rotation.
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = cm - rotation * cr;
    Ok(Isometry3::from_parts(Translation3::from(t), rotation))
}

/// Registers every observation against the model's marker positions at its
/// pose, and reads the needle angle off the needle markers.
pub fn least_squares(
    model: &RobotModel,
    observations: &[Observation],
) -> Result<Registration, CalibrationError> {
    let robot = robot_points(model, observations);
    let mri: Vec<Point3<f64>> = observations.iter().map(|o| o.mri).collect();
    let iso = register(&robot, &mri)?;
    let residuals: Vec<Residual> = observations
        .iter()
        .zip(&robot)
        .map(|(o, r)| Residual {
            pose: o.pose,
            marker: o.marker,
            vector: o.mri - iso.transform_point(r),
        })
        .collect();
    let fre = (residuals
        .iter()
        .map(|r| r.vector.norm_squared())
        .sum::<f64>()
        / residuals.len() as f64)
        .sqrt();
    let mri_from_robot = Transform::new(Frame::Mri, Frame::Robot, iso);
    Ok(Registration {
        needle_angle: needle_angle(model, observations, &mri_from_robot),
        mri_from_robot,
        fre,
        residuals,
    })
}

/// Observations that do not fit the rest: found by refitting without the
/// worst residual while it exceeds `threshold` (metres), at most `max`
/// times and while at least half the observations remain. Least squares
/// spreads one misplaced marker over all the residuals; a refit without it
/// shows it alone.
#[derive(Clone, Debug, PartialEq)]
pub struct Outliers {
    /// Each outlier's index in the observations and its residual against
    /// the fit without every outlier, worst first.
    pub found: Vec<(usize, Residual)>,
    /// The fit without them (none when no outlier was found).
    pub without: Option<Registration>,
}

/// Finds the [`Outliers`] of `observations` beyond `threshold`.
pub fn outliers(
    model: &RobotModel,
    observations: &[Observation],
    threshold: f64,
    max: usize,
) -> Result<Outliers, CalibrationError> {
    let mut kept: Vec<usize> = (0..observations.len()).collect();
    let mut removed: Vec<usize> = Vec::new();
    let mut fit = least_squares(model, observations)?;
    while removed.len() < max && 2 * (kept.len() - 1) >= observations.len() {
        let Some((k, worst)) = fit
            .residuals
            .iter()
            .enumerate()
            .map(|(k, r)| (k, r.vector.norm()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            break;
        };
        if worst <= threshold {
            break;
        }
        removed.push(kept.remove(k));
        let rest: Vec<Observation> = kept.iter().map(|&i| observations[i]).collect();
        match least_squares(model, &rest) {
            Ok(f) => fit = f,
            // Too few or collinear without it: stop with what was found.
            Err(_) => {
                kept.insert(k, removed.pop().unwrap_or(k));
                break;
            }
        }
    }
    if removed.is_empty() {
        return Ok(Outliers {
            found: Vec::new(),
            without: None,
        });
    }
    let gone: Vec<Observation> = removed.iter().map(|&i| observations[i]).collect();
    let iso = fit.mri_from_robot.iso;
    let mut found: Vec<(usize, Residual)> = removed
        .iter()
        .zip(robot_points(model, &gone))
        .map(|(&i, r)| {
            let o = &observations[i];
            (
                i,
                Residual {
                    pose: o.pose,
                    marker: o.marker,
                    vector: o.mri - iso.transform_point(&r),
                },
            )
        })
        .collect();
    found.sort_by(|a, b| b.1.vector.norm().total_cmp(&a.1.vector.norm()));
    Ok(Outliers {
        found,
        without: Some(fit),
    })
}

/// The model's position of each observed marker at the observation's pose, robot frame.
pub fn robot_points(model: &RobotModel, observations: &[Observation]) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(observations.len());
    let mut cache: Option<(usize, [Point3<f64>; 4])> = None;
    for o in observations {
        let markers = match cache {
            Some((pose, m)) if pose == o.pose => m,
            _ => {
                let m = marker_positions(model, &o.joints);
                cache = Some((o.pose, m));
                m
            }
        };
        let k = model
            .markers
            .iter()
            .position(|mk| mk.index == o.marker)
            .unwrap_or(0);
        out.push(markers[k]);
    }
    out
}

/// The angle from the robot axis of the displacement of a needle marker
/// between two insertions of one guide pose, in the registered robot frame.
fn needle_angle(
    model: &RobotModel,
    observations: &[Observation],
    mri_from_robot: &Transform,
) -> Option<f64> {
    let on_needle = |o: &&Observation| {
        model
            .markers
            .iter()
            .any(|mk| mk.index == o.marker && mk.parent == MarkerParent::Needle)
    };
    let needle: Vec<&Observation> = observations.iter().filter(on_needle).collect();
    let robot_from_mri = mri_from_robot.inverse();
    for (i, a) in needle.iter().enumerate() {
        for b in &needle[i + 1..] {
            let same_guide = a.marker == b.marker
                && a.joints.translation == b.joints.translation
                && a.joints.rotation == b.joints.rotation;
            if same_guide && a.joints.insertion != b.joints.insertion {
                let v = robot_from_mri.apply_vector(&(b.mri - a.mri));
                let v = if b.joints.insertion < a.joints.insertion {
                    -v
                } else {
                    v
                };
                return Some(v.x.hypot(v.y).atan2(v.z));
            }
        }
    }
    None
}
