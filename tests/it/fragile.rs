//! Verdicts with their margins: how far each reachability verdict is from
//! flipping, and the count of those closer to their limit than the
//! registration's predicted TRE at the gland.
use crate::common::json;

use crate::common::{self, run_ok};

/// The default scenario with the robot-frame gland centre at x = `x` mm.
fn gland_at(dir: &std::path::Path, x: &str) -> String {
    let path = dir.join(format!("gland-{x}.toml"));
    common::write_scenario(
        &path,
        &[(
            "centre_mm = [50.0, 0.0, 64.142]",
            &format!("centre_mm = [{x}, 0.0, 64.142]"),
        )],
    );
    path.display().to_string()
}

#[test]
fn a_target_0_01_mm_from_the_clearance_limit_has_that_margin() {
    // The end effector (radius 15 mm) passes the gland's equator on its way
    // to a target 25 mm above the gland's centre: the least clearance is
    // radial, x - 30 - 15 mm, against the 5 mm gap, so x = 50.01 leaves
    // 0.01 mm and x = 49.99 breaks it by 0.01 mm. Every other constraint
    // has millimetres to spare.
    let dir = tempfile::tempdir().unwrap();
    for (x, margin, reachable) in [("50.01", 0.01, true), ("49.99", -0.01, false)] {
        let v = json(&[
            "--scenario",
            &gland_at(dir.path(), x),
            "ik",
            "50",
            "0",
            "89.142",
        ]);
        assert_eq!(v["reachable"], reachable, "{v}");
        assert_eq!(v["margin_of"], "clearance");
        let got = v["margin_mm"].as_f64().unwrap();
        assert!(
            (got - margin).abs() < 1e-9,
            "x = {x}: margin {got} mm, expected {margin}"
        );
        // Within the registration's uncertainty, so fragile, and said so.
        assert_eq!(v["fragile"], true);
        let text = String::from_utf8(
            run_ok(&[
                "--scenario",
                &gland_at(dir.path(), x),
                "ik",
                "50",
                "0",
                "89.142",
            ])
            .stdout,
        )
        .unwrap();
        assert!(
            text.contains("by 0.010 mm (clearance)") && text.contains("FRAGILE"),
            "{text}"
        );
    }
}

#[test]
fn the_summary_counts_the_rows_whose_margin_is_within_the_predicted_tre() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    // The example registration: 0.055 mm off, FRE 0.258 mm over 12
    // observations, and 14 targets refused by the clearance by hairs.
    let reg = dir.path().join("reg.json");
    run_ok(&[
        "calibrate",
        "--observations",
        "assets/observations.csv",
        "--write-registration",
        reg.to_str().unwrap(),
    ]);
    for extra in [vec![], vec!["--registration", reg.to_str().unwrap()]] {
        let s = json(&[&["run", "--no-record", "--out", out][..], &extra].concat());
        let tre = s["predicted_tre_mm"].as_f64().unwrap();
        let mut csv = common::csv_reader(s["results_csv"].as_str().unwrap());
        let headers = csv.headers().unwrap().clone();
        let col = |name: &str| headers.iter().position(|h| h == name).unwrap();
        let (mut refused, mut reachable) = (0, 0);
        for rec in csv.records() {
            let rec = rec.unwrap();
            let margin: f64 = rec[col("margin_mm")].parse().unwrap();
            let ok = &rec[col("reachable")] == "true";
            assert_eq!(
                margin >= 0.0,
                ok,
                "{:?}: a verdict's margin has its sign",
                &rec[col("label")]
            );
            // A clearance refusal's margin is the clearance less the gap,
            // as its reason prints them (3 decimals).
            let reasons = &rec[col("reasons")];
            if &rec[col("margin_of")] == "clearance" && !ok {
                let within: f64 = reasons
                    .split("comes within ")
                    .nth(1)
                    .and_then(|r| r.split(' ').next())
                    .unwrap()
                    .parse()
                    .unwrap();
                assert!(
                    (margin - (within - 5.0)).abs() < 6e-4,
                    "{reasons}: {margin}"
                );
            }
            if margin.abs() < tre {
                if ok { reachable += 1 } else { refused += 1 }
            }
        }
        assert_eq!(s["fragile"]["refused"], refused, "{extra:?}");
        assert_eq!(s["fragile"]["reachable"], reachable, "{extra:?}");
        if !extra.is_empty() {
            // The case the README tells: the better registration refuses 14
            // targets by less than its own 0.335 mm predicted TRE.
            assert_eq!(refused, 14);
            assert!((tre - 0.335).abs() < 5e-4, "{tre}");
        }
    }
}
