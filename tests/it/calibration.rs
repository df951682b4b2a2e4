//! Calibration (docs/model.md S4, S5): the course notes' stepwise procedure and the
//! least-squares registration recover the ground truth from exact
//! observations, Monte Carlo confirms the Fitzpatrick-West-Maurer predictions,
//! degenerate input is refused with its reason, and the needle-deflection
//! figures of S4 come out of the code.

use crate::common;

use common::{assert_close, model, root};
use nalgebra::{Point3, Vector3};
use needle_twin::calibration::study::{self, Method, StudyConfig};
use needle_twin::calibration::{
    CalibrationError, Noise, least_squares, observe, register, rotation_error, s5_poses, stepwise,
    translation_error,
};
use needle_twin::calibration::{chord, deflected_tip, max_deflection};
use needle_twin::frames::Transform;
use needle_twin::scenario::Scenario;
use rand::SeedableRng;
use rand::rngs::StdRng;

fn truth() -> Transform {
    Scenario::from_file(root().join("assets/scenario.toml"))
        .unwrap()
        .mri_from_robot_true()
}

fn gland_centre() -> Point3<f64> {
    Scenario::from_file(root().join("assets/scenario.toml"))
        .unwrap()
        .gland()
        .centre
}

#[test]
fn without_noise_both_methods_recover_the_ground_truth_exactly() {
    let m = model();
    let truth = truth();
    let step = 0.010;
    let obs = observe(
        &m,
        &truth,
        &s5_poses(&m, step),
        Noise::None,
        [true; 4],
        &mut StdRng::seed_from_u64(1),
    );
    let s = stepwise(&m, &obs, step).unwrap();
    let ls = least_squares(&m, &obs).unwrap();
    for (what, e, angle) in [
        ("stepwise", s.mri_from_robot, s.needle_angle),
        ("least squares", ls.mri_from_robot, ls.needle_angle),
    ] {
        assert_close(
            &format!("{what} rotation error deg"),
            rotation_error(&e, &truth).to_degrees(),
            0.0,
            1e-9,
        );
        assert_close(
            &format!("{what} origin error mm"),
            translation_error(&e, &truth) * 1e3,
            0.0,
            1e-9,
        );
        assert_close(
            &format!("{what} needle angle deg"),
            angle.unwrap().to_degrees(),
            45.0,
            1e-9,
        );
    }
    assert!(ls.fre < 1e-12, "FRE {}", ls.fre);
}

fn study_config(trials: usize, noisy: [bool; 4]) -> StudyConfig {
    StudyConfig {
        trials,
        seed: 20231118,
        noise: Noise::Fixed { radius: 1e-3 },
        noisy,
        step: 0.010,
        methods: vec![Method::Stepwise, Method::LeastSquares],
        targets: vec![gland_centre()],
    }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n as f64).sqrt()
}

#[test]
fn with_the_notes_1_mm_noise_least_squares_tre_matches_fwm_eq_46_within_2_percent() {
    let m = model();
    let s = study::run(&m, &truth(), &study_config(10_000, [true; 4]), &|| {}).unwrap();
    let predicted = s.predicted.tre_rms[0];
    let (_, ls) = s
        .results
        .iter()
        .find(|(m, _)| *m == Method::LeastSquares)
        .unwrap();
    let measured = rms(ls.iter().map(|t| t.as_ref().unwrap().tre[0]));
    // Monte Carlo standard error of an RMS over 10,000 trials: TRE^2 spreads
    // like a chi-square of 3 degrees of freedom (relative variance 2/3), so
    // sqrt(2/3 / 10^4) / 2 = 0.41 %; 2 % is 5 of them. One fiducial too few
    // or too many in the count (N = 12) moves eq. 46 by 4 %.
    assert!(
        (measured / predicted - 1.0).abs() < 0.02,
        "TRE at the gland centre: Monte Carlo RMS {:.4} mm, eq. 46 {:.4} mm",
        measured * 1e3,
        predicted * 1e3
    );
    // Eq. 10 for the FRE, the same way. FRE^2 sums 3 (N - 2) = 30 degrees of
    // freedom: standard error sqrt(2/30 / 10^4) / 2 = 0.13 %. An off-by-one N
    // moves sqrt(1 - 2/N) by 0.9 %, so the tolerance is 0.5 %.
    let fre = rms(s.fre.iter().copied());
    assert!(
        (fre / s.predicted.fre_rms - 1.0).abs() < 0.005,
        "FRE: Monte Carlo RMS {:.4} mm, eq. 10 {:.4} mm",
        fre * 1e3,
        s.predicted.fre_rms * 1e3
    );
    // The stepwise procedure uses marker 4 alone for the origin and two
    // differences for the axes: it is worse.
    let (_, sw) = s
        .results
        .iter()
        .find(|(m, _)| *m == Method::Stepwise)
        .unwrap();
    let stepwise_tre = rms(sw.iter().flatten().map(|t| t.tre[0]));
    assert!(
        stepwise_tre > 2.0 * measured,
        "stepwise {stepwise_tre} vs LS {measured}"
    );
}

#[test]
fn the_study_does_not_depend_on_the_thread_count() {
    let m = model();
    let t = truth();
    let c = study_config(500, [true, true, true, false]);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| study::run(&m, &t, &c, &|| {}).unwrap())
    };
    let one = run(1);
    assert!(
        !one.predicted.applies,
        "M4 is noiseless, so FWM does not apply"
    );
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

#[test]
fn the_notes_needle_deflection_figures_come_out_of_the_code() {
    // S4: L = 113.137 mm, 1 mm tolerance: theta < 2 asin(1 / 226.274) = 0.5064 deg.
    let theta = max_deflection(1e-3, 0.113_137).unwrap();
    assert_close("max deflection deg", theta.to_degrees(), 0.5064, 5e-5);
    assert_close(
        "chord at that angle mm",
        chord(0.113_137, theta) * 1e3,
        1.0,
        1e-12,
    );
    // The deflected tip lies on the sphere of radius L about the base, the
    // chord away from the straight tip, in the requested direction.
    let base = Point3::new(0.0, 0.0, 0.014);
    let tip = Point3::new(0.05, 0.0, 0.064);
    let bent = deflected_tip(&base, &tip, theta, 0.0, &Vector3::z());
    assert_close(
        "length kept mm",
        (bent - base).norm() * 1e3,
        (tip - base).norm() * 1e3,
        1e-9,
    );
    assert_close(
        "tip moved mm",
        (bent - tip).norm() * 1e3,
        chord((tip - base).norm(), theta) * 1e3,
        1e-9,
    );
    assert!(
        bent.z > tip.z,
        "deflected towards +z (azimuth 0 from the reference)"
    );
    assert_eq!(max_deflection(1.0, 0.1), None);
}

#[test]
fn degenerate_marker_sets_are_refused_with_the_reason() {
    let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
    let line = [
        p(0.0, 0.0, 0.0),
        p(0.01, 0.0, 0.0),
        p(0.02, 0.0, 0.0),
        p(0.03, 0.0, 0.0),
    ];
    assert!(matches!(
        register(&line, &line),
        Err(CalibrationError::Collinear { .. })
    ));
    let same = [p(0.01, 0.0, 0.0); 4];
    assert_eq!(
        register(&same, &same),
        Err(CalibrationError::TooFewPoints { got: 1 })
    );
    let good = [p(0.0, 0.0, 0.0), p(0.01, 0.0, 0.0), p(0.0, 0.01, 0.0)];
    assert_eq!(
        register(&good, &good[..2]),
        Err(CalibrationError::CountMismatch { robot: 3, mri: 2 })
    );
    let mut nan = good;
    nan[1].y = f64::NAN;
    assert_eq!(
        register(&good, &nan),
        Err(CalibrationError::NonFinite {
            what: "MRI",
            index: 1
        })
    );
    // Three points suffice, and a planar set is not mirrored.
    let t = truth();
    let seen: Vec<Point3<f64>> = good.iter().map(|q| t.apply(q)).collect();
    let iso = register(&good, &seen).unwrap();
    assert!(iso.rotation.angle_to(&t.iso.rotation) < 1e-12);
}

/// A scan the command line is given: a volume of `size`, every voxel
/// `value`, in the fixture's axial geometry, written as NRRD.
fn volume_file(
    dir: &std::path::Path,
    name: &str,
    size: [usize; 3],
    value: f32,
) -> std::path::PathBuf {
    use needle_twin::volume::{Scalar, Space, Volume, nrrd};
    let mut m = nalgebra::Matrix4::identity();
    m[(0, 0)] = -0.703125;
    m[(1, 1)] = -0.703125;
    m[(2, 2)] = 2.4;
    let n = size.iter().product();
    let v = Volume::new("test", size, m, Space::Lps, Scalar::U16, vec![value; n]).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, nrrd::to_bytes(&v)).unwrap();
    path
}

#[test]
fn a_scan_that_cannot_register_is_refused_with_each_slices_reason_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    // An empty scan: every slice too weak, each named.
    let flat = volume_file(dir.path(), "flat.nrrd", [64, 64, 3], 10.0);
    let out = dir.path().join("out.json");
    let err = common::assert_fails(
        &["calibrate", "--image", flat.to_str().unwrap()],
        2,
        &[
            "flat.nrrd: no slice shows all the frame's rods",
            "slice 0: too weak",
            "slice 2: too weak",
        ],
    );
    assert!(!err.contains("slice 3"), "{err}");
    // Gzip data cut short: the field and its line.
    let bytes = std::fs::read(&flat).unwrap();
    let cut = dir.path().join("cut.nrrd");
    std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
    common::assert_fails(
        &["calibrate", "--image", cut.to_str().unwrap()],
        2,
        &["cut.nrrd: line 10: field 'encoding': gzip data that cannot be read to its end"],
    );
    // A frame the twin does not know; a study's flag beside a scan.
    common::assert_fails(
        &[
            "calibrate",
            "--image",
            flat.to_str().unwrap(),
            "--fiducials",
            "z009",
        ],
        2,
        &[
            "--fiducials",
            "'z009' is not a Z-frame the twin knows: z001, z002, z003, z004, z005",
        ],
    );
    common::assert_fails(
        &[
            "calibrate",
            "--image",
            flat.to_str().unwrap(),
            "--trials",
            "5",
        ],
        2,
        &["--trials"],
    );
    common::assert_fails(&["calibrate", "--fiducials", "z003"], 2, &["--image"]);
    assert!(!out.exists());
}

#[test]
fn a_z_frame_scan_registers_the_robot_through_the_frames_mount() {
    let dir = tempfile::tempdir().unwrap();
    let truth = common::scenario().mri_from_robot_true();
    // The frame in the scanner square to it, where the robot's origin is;
    // its mount on the robot is then the robot's rotation undone.
    let origin_mm = truth.origin().coords * 1e3;
    let ras_from_frame = nalgebra::Isometry3::translation(origin_mm.x, origin_mm.y, origin_mm.z);
    let mount = truth.iso.inverse()
        * nalgebra::Isometry3::translation(truth.origin().x, truth.origin().y, truth.origin().z);
    let m = mount.to_homogeneous();
    let rows: Vec<String> = (0..4)
        .map(|r| {
            let row: Vec<String> = (0..4)
                .map(|c| {
                    format!(
                        "{:?}",
                        if c == 3 && r < 3 {
                            m[(r, c)] * 1e3
                        } else {
                            m[(r, c)]
                        }
                    )
                })
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    let line = "mri_from_robot_true = { translation_mm = [2.0, -45.0, -80.0], rpy_deg = [0.0, 15.0, 90.0] }";
    let mounted = dir.path().join("mounted.toml");
    common::write_scenario(
        &mounted,
        &[(
            line,
            &format!(
                "{line}\nrobot_from_zframe = {{ matrix_mm = [{}] }}",
                rows.join(", ")
            ),
        )],
    );
    // A scan about the frame's centre (frame (0, -40, 0)), the real scan's geometry.
    let scan = dir.path().join("scan.nrrd");
    common::write_z003_scan(&scan, &ras_from_frame);
    let reg = dir.path().join("reg.json");
    let args = |scenario: &std::path::Path| {
        vec![
            "--scenario".to_string(),
            scenario.display().to_string(),
            "calibrate".into(),
            "--image".into(),
            scan.display().to_string(),
            "--write-registration".into(),
            reg.display().to_string(),
        ]
    };
    // Without the mount: refused, naming the field, nothing written.
    let plain = dir.path().join("plain.toml");
    common::write_scenario(&plain, &[]);
    let a = args(&plain);
    common::assert_fails(
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
        2,
        &["--write-registration", "[registration] robot_from_zframe"],
    );
    assert!(!reg.exists());
    // With it: the registration is the truth, to the frame's accuracy.
    let a = args(&mounted);
    common::run_ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&reg).unwrap()).unwrap();
    assert_eq!(written["method"], "z-frame");
    let got: Vec<Vec<f64>> = serde_json::from_value(written["mri_from_robot_mm"].clone()).unwrap();
    let want = truth.to_matrix_mm();
    let dt = (0..3)
        .map(|r| (got[r][3] - want[r][3]).powi(2))
        .sum::<f64>()
        .sqrt();
    let rg = nalgebra::Matrix3::from_fn(|r, c| got[r][c]);
    let rw = nalgebra::Matrix3::from_fn(|r, c| want[r][c]);
    let angle = ((rw.transpose() * rg).trace() - 1.0).clamp(-2.0, 2.0) / 2.0;
    let da = angle.clamp(-1.0, 1.0).acos().to_degrees();
    eprintln!("registration from the Z-frame scan: {dt:.4} mm, {da:.4} deg off the truth");
    assert!(dt < 0.3 && da < 0.3, "{dt} mm, {da} deg");
    // The robot's registration read back, as ik and run take it.
    let again = common::run_ok(&[
        "--json",
        "ik",
        "0",
        "0",
        "0",
        "--frame",
        "mri",
        "--registration",
        reg.to_str().unwrap(),
    ]);
    assert!(again.status.success());
}
