//! The registration from calibration scans of the markers (`[markers]
//! source = "image"`): the markers rendered where the robot truly is, found
//! in the image, and the registration's error against what the measured
//! localisation error predicts.

use crate::common;

use common::{model, scenario};
use needle_twin::campaign;
use rayon::prelude::*;

fn image_scenario() -> needle_twin::scenario::Scenario {
    scenario()
        .with_field("markers.source", toml::Value::String("image".into()))
        .unwrap()
}

#[test]
fn the_registrations_error_over_200_scans_is_what_the_measured_fle_predicts() {
    // 200 realisations of the three calibration scans (1 mm voxels, SNR
    // 20): the RMS of the registration's error at the gland's centre
    // against Fitzpatrick, West and Maurer's TRE for the FLE measured in
    // the same scans (pooled), within 0.8 to 1.25. 200 draws of a 3-dof
    // error pin the RMS to about 3 %; the band is the issue's. (1.046
    // here: 0.061 mm against 0.058 mm, FLE 0.049 mm.)
    let (m, s) = (model(), image_scenario());
    let truth = s.mri_from_robot_true();
    let centre = s.gland().centre;
    let runs: Vec<(f64, f64)> = (0..200u64)
        .into_par_iter()
        .map(|seed| {
            let c = campaign::calibrate(&m, &s, seed).unwrap();
            let off = (c.estimate.apply(&centre) - truth.apply(&centre)).norm_squared();
            (off, c.measured_fle.unwrap().powi(2))
        })
        .collect();
    let n = runs.len() as f64;
    let tre = (runs.iter().map(|r| r.0).sum::<f64>() / n).sqrt();
    let fle2 = runs.iter().map(|r| r.1).sum::<f64>() / n;
    let predicted = campaign::predicted_tre(&m, &s, fle2).unwrap();
    let ratio = tre / predicted;
    assert!(
        (0.8..=1.25).contains(&ratio),
        "TRE {:.4} mm over predicted {:.4} mm (FLE {:.4} mm): {ratio:.3}",
        tre * 1e3,
        predicted * 1e3,
        fle2.sqrt() * 1e3
    );
}

#[test]
fn write_volume_writes_the_scans_and_names_each_marker_found_within_a_fifth_of_a_millimetre() {
    // The default [imaging] (1 mm voxels, SNR 20): three scans, twelve
    // markers, each found within 0.2 mm of where the robot truly puts it
    // (the true registration applied to the URDF's markers here, at the
    // course notes' three poses).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scans");
    let report = common::json(&["calibrate", "--write-volume", out.to_str().unwrap()]);
    let (m, s) = (model(), scenario());
    let truth = s.mri_from_robot_true();
    let poses = needle_twin::calibration::s5_poses(&m, 0.010);
    let markers = report["markers"].as_array().unwrap();
    assert_eq!(markers.len(), 12);
    for row in markers {
        let (k, marker) = (
            row["scan"].as_u64().unwrap(),
            row["marker"].as_u64().unwrap(),
        );
        let p =
            needle_twin::kinematics::marker_positions(&m, &poses[k as usize])[marker as usize - 1];
        let want = common::mm3(&truth.apply(&p));
        let found: Vec<f64> = (0..3)
            .map(|a| row["found_mm"][a].as_f64().unwrap())
            .collect();
        let off = (0..3)
            .map(|a| (found[a] - want[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(off < 0.2, "scan {k} marker {marker}: {off} mm");
    }
    // The files, read back: 96 x 96 x 96 voxels of 1 mm, centred on the
    // markers' centroid at the first pose, with the markers' signal.
    for k in 0..3 {
        let v = needle_twin::volume::read(&out.join(format!("scan_{k}.nrrd"))).unwrap();
        assert_eq!(v.size(), [96, 96, 96]);
        let home: Vec<[f64; 3]> = needle_twin::kinematics::marker_positions(&m, &poses[0])
            .iter()
            .map(|p| common::mm3(&truth.apply(p)))
            .collect();
        let centre: Vec<f64> = (0..3)
            .map(|a| home.iter().map(|p| p[a]).sum::<f64>() / 4.0)
            .collect();
        let mid = v.ras(nalgebra::Vector3::new(47.5, 47.5, 47.5));
        assert!(
            (0..3).all(|a| (mid[a] - centre[a]).abs() < 1e-9),
            "{mid:?} vs {centre:?}"
        );
        let peak = v.voxels().iter().copied().fold(0.0f32, f32::max);
        assert!((200.0..400.0).contains(&peak), "{peak}");
    }
    // As NIfTI: the same voxels, the same place to NIfTI's 32-bit floats.
    let nifti = dir.path().join("nifti");
    common::json(&[
        "calibrate",
        "--write-volume",
        nifti.to_str().unwrap(),
        "--volume-format",
        "nifti",
    ]);
    for k in 0..3 {
        let a = needle_twin::volume::read(&out.join(format!("scan_{k}.nrrd"))).unwrap();
        let b = needle_twin::volume::read(&nifti.join(format!("scan_{k}.nii.gz"))).unwrap();
        assert_eq!(a.voxels(), b.voxels());
        let off = (a.ras_from_ijk() - b.ras_from_ijk()).abs().max();
        assert!(off < 1e-4, "scan {k}: {off} mm");
    }
}

#[test]
fn a_marker_outside_the_field_of_view_is_named_and_nothing_is_written() {
    // The markers at the first pose lie at z = -71.3, -94.5, -113.8 and
    // -65.5 mm (RAS; the write-volume test's report), about x = 2, y =
    // -50.6. Slices from z = -105 to -55 leave marker 3 out; 20 mm of
    // slices about the centroid (-86 mm) leave two out and cut a third,
    // too few to name.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("narrow.toml");
    let out = dir.path().join("scans");
    let write = |imaging: &str| {
        common::write_scenario(
            &path,
            &[(
                "[calibration]",
                &format!("[imaging]\n{imaging}\n\n[calibration]"),
            )],
        );
        [
            "calibrate",
            "--scenario",
            path.to_str().unwrap(),
            "--write-volume",
            out.to_str().unwrap(),
        ]
        .map(String::from)
    };
    let args = write("fov_mm = [96.0, 96.0, 20.0]");
    common::assert_fails(
        &args.each_ref().map(String::as_str),
        2,
        &[
            "narrow.toml",
            "calibration scan 0: 0 marker-sized",
            "1 at its edge",
            "does not hold the markers",
        ],
    );
    assert!(!out.exists());
    write("fov_mm = [96.0, 96.0, 50.0]\ncentre_mm = [2.0, -50.6, -80.0]");
    let err = common::assert_fails(
        &[
            "calibrate",
            "--scenario",
            path.to_str().unwrap(),
            "--write-volume",
            out.to_str().unwrap(),
        ],
        2,
        &[
            "narrow.toml",
            "calibration scan 0: marker 3 lies outside the field of view",
        ],
    );
    assert!(!out.exists(), "{err}");
    // The campaign from such scans is refused the same way, its outputs unwritten.
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("[markers]\n", "[markers]\nsource = \"image\"\n");
    std::fs::write(&path, text).unwrap();
    let results = dir.path().join("results");
    common::assert_fails(
        &[
            "run",
            "--scenario",
            path.to_str().unwrap(),
            "--out",
            results.to_str().unwrap(),
            "--no-record",
        ],
        2,
        &["outside the field of view"],
    );
    assert!(!results.exists());
}

#[test]
fn bad_imaging_settings_are_refused_naming_the_field_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    for (section, needles) in [
        (
            "directions = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.6, 0.8]]",
            &["imaging.directions", "line 50", "not orthonormal"][..],
        ),
        (
            "fov_mm = [96.0, 96.0, 400.0]\nslice_mm = 0.5",
            &["imaging.fov_mm", "more than the [512, 512, 200]"][..],
        ),
        (
            "background = 300.0",
            &["imaging.background", "not below imaging.signal"][..],
        ),
        ("snr = 0.5", &["imaging.snr"][..]),
    ] {
        common::write_scenario(
            &path,
            &[(
                "[calibration]",
                &format!("[imaging]\n{section}\n\n[calibration]"),
            )],
        );
        common::assert_fails(
            &[
                "calibrate",
                "--scenario",
                path.to_str().unwrap(),
                "--write-volume",
                "x",
            ],
            2,
            needles,
        );
    }
}

#[test]
fn a_campaign_registered_from_scans_names_the_measured_fle() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("image.toml");
    common::write_rigid_scenario(&path, &[("[markers]\n", "[markers]\nsource = \"image\"\n")]);
    let out = dir.path().join("out");
    let s = common::json(&[
        "run",
        "--scenario",
        path.to_str().unwrap(),
        "--targets",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    let fle = s["measured_fle_mm"].as_f64().unwrap();
    // 1 mm voxels at SNR 20: a few hundredths of a millimetre (the
    // detection test bounds it at 0.2), far below the 1 mm point noise.
    assert!(fle > 0.005 && fle < 0.2, "{fle}");
    let tre = s["predicted_tre_mm"].as_f64().unwrap();
    assert!(tre > 0.0 && tre < 0.3, "{tre}");
    // The recording holds the twelve markers found and where each truly
    // was; the RMS of their distances is the FLE the summary names (to the
    // recording's f32 positions).
    let rec = needle_twin::record::read(&common::only_file(&out, ".rrd")).unwrap();
    let (seen, truth) = (
        rec.points("world/markers/observed"),
        rec.points("world/markers/true"),
    );
    assert_eq!((seen.len(), truth.len()), (1, 1));
    let (seen, truth) = (&seen[0].1, &truth[0].1);
    assert_eq!((seen.len(), truth.len()), (12, 12));
    let rms = (seen
        .iter()
        .zip(truth)
        .map(|(a, b)| {
            (0..3)
                .map(|k| (a[k] - b[k]) as f64)
                .map(|d| d * d)
                .sum::<f64>()
        })
        .sum::<f64>()
        / 12.0)
        .sqrt();
    assert!((rms - fle).abs() < 1e-3, "{rms} vs {fle}");
    // calibrate's Monte Carlo study on such a scenario says it draws the
    // point noise and where the scans' study is.
    let study = common::json(&[
        "calibrate",
        "--scenario",
        path.to_str().unwrap(),
        "--trials",
        "10",
    ]);
    let note = study["scans_note"].as_str().unwrap();
    assert!(
        note.contains("--write-volume") && note.contains("sweep"),
        "{note}"
    );
}

#[test]
fn a_design_whose_scans_hide_a_marker_is_a_point_without_registration_not_a_failed_study() {
    // SNR 2: the markers' signal is twice the noise's SD, under the blob's
    // 6 SD floor, so no scan shows them; SNR 20 registers. The study runs
    // both and says why the first has no registration.
    let dir = tempfile::tempdir().unwrap();
    common::write_rigid_scenario(dir.path().join("scenario.toml"), &[]);
    let study = dir.path().join("snr.toml");
    std::fs::write(
        &study,
        "scenario = \"scenario.toml\"\ndesign = \"grid\"\ntargets = 3\ntrials = 1\nseed = 1\n\n\
         [set]\n\"targets.notes_cases\" = false\n\"markers.source\" = \"image\"\n\n\
         [axes]\n\"imaging.snr\" = [2.0, 20.0]\n",
    )
    .unwrap();
    let report = common::json(&["sweep", study.to_str().unwrap()]);
    let rows = report["summary"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let (low, high) = (&rows[0][3], &rows[1][3]);
    let why = low["registration_failed"].as_str().unwrap();
    assert!(why.starts_with("calibration scan 0:"), "{why}");
    assert_eq!(low["reached"], 0);
    assert!(low["predicted_tre_mm"].is_null());
    assert!(high["registration_failed"].is_null(), "{high}");
    assert_eq!(high["reached"], 3);
    assert!(high["measured_fle_mm"].as_f64().unwrap() < 0.2, "{high}");
}

#[test]
fn a_z_frame_calibration_is_recorded_slice_by_slice() {
    // A z003 scan at a known pose (the real scan's geometry), registered
    // with --record: every rod cross-section the fit used lies within
    // 0.3 mm of its rod where the pose truly puts it, each of the 20
    // slices has its line in `events`, and each used slice its residual.
    use needle_twin::zframe::Z003;
    let dir = tempfile::tempdir().unwrap();
    let pose = nalgebra::Isometry3::new(
        nalgebra::Vector3::new(-6.5, 67.5, -98.5),
        nalgebra::Vector3::new(0.0, 0.0, 0.05),
    );
    let scan = dir.path().join("scan.nrrd");
    common::write_z003_scan(&scan, &pose);
    let rrd = dir.path().join("zframe.rrd");
    let report = common::json(&[
        "calibrate",
        "--image",
        scan.to_str().unwrap(),
        "--record",
        rrd.to_str().unwrap(),
    ]);
    assert_eq!(report["recording"], rrd.display().to_string());
    let used = report["slices_used"].as_array().unwrap().len();
    assert!(used >= 5, "{report}");
    let rec = needle_twin::record::read(&rrd).unwrap();
    let points = &rec.points("world/scan/rods_found")[0].1;
    assert_eq!(points.len(), 9 * used);
    let rods: Vec<[nalgebra::Point3<f64>; 2]> = Z003
        .rods
        .iter()
        .map(|[a, b]| {
            [
                pose * nalgebra::Point3::from(*a),
                pose * nalgebra::Point3::from(*b),
            ]
        })
        .collect();
    for q in points {
        let q = nalgebra::Point3::new(q[0] as f64, q[1] as f64, q[2] as f64);
        let off = rods
            .iter()
            .map(|[a, b]| {
                let ab = b - a;
                let t = ((q - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                (q - (a + ab * t)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(off < 0.3, "{q:?}: {off} mm from the nearest rod");
    }
    let events = rec.text_log_on(needle_twin::record::EVENTS, "slice");
    assert_eq!(events.len(), 20, "{events:?}");
    assert_eq!(
        events.iter().filter(|(_, t)| t.contains(": used,")).count(),
        used
    );
    assert_eq!(rec.scalars("plots/zframe/residual_mm").len(), used);
}
