//! `calibrate`: the Monte Carlo comparison of the two methods beside FWM's
//! predictions, or one registration from an observations file.

use super::Stats;
use crate::calibration::Registration;
use crate::calibration::study::{Method, Study};
use crate::geometry::mm;
use serde::Serialize;
use std::fmt::Write as _;

/// FWM's predictions in mm.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PredictionUser {
    /// Fiducials (markers x poses).
    pub fiducials: usize,
    /// RMS fiducial localisation error.
    pub fle_rms_mm: f64,
    /// Eq. 10: RMS FRE.
    pub fre_rms_mm: f64,
    /// Eq. 46 at the gland centre: RMS TRE.
    pub tre_centre_rms_mm: f64,
    /// Eq. 46 over the gland targets: RMS TRE (none without gland targets).
    pub tre_targets_rms_mm: Option<f64>,
    /// Whether the formulas apply (every marker equally noisy).
    pub applies: bool,
}

/// Picks one distribution of a method's row.
type StatOf = fn(&MethodUser) -> Option<Stats>;

/// One method's error distributions.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MethodUser {
    /// The method.
    pub method: Method,
    /// Trials whose observations it refused.
    pub failures: usize,
    /// Rotation error, degrees.
    pub rotation_error_deg: Option<Stats>,
    /// Origin error, mm.
    pub translation_error_mm: Option<Stats>,
    /// Needle-angle error, degrees.
    pub needle_angle_error_deg: Option<Stats>,
    /// TRE at the gland centre, mm.
    pub tre_centre_mm: Option<Stats>,
    /// Its RMS, mm (what eq. 46 predicts).
    pub tre_centre_rms_mm: Option<f64>,
    /// TRE over the gland targets (all trials and targets), mm.
    pub tre_targets_mm: Option<Stats>,
    /// Its RMS, mm.
    pub tre_targets_rms_mm: Option<f64>,
}

/// The whole `calibrate` study.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CalibrateReport {
    /// Trials.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// `fixed` or `gaussian`.
    pub noise_model: String,
    /// Displacement (fixed) or RMS (gaussian), mm.
    pub noise_mm: f64,
    /// Markers that get noise.
    pub noisy_markers: Vec<u8>,
    /// The step of the pose sequence, mm.
    pub step_mm: f64,
    /// Gland targets for TRE (besides the centre).
    pub gland_targets: usize,
    /// Per method.
    pub methods: Vec<MethodUser>,
    /// Least-squares FRE, mm.
    pub fre_mm: Option<Stats>,
    /// Its RMS, mm (what eq. 10 predicts).
    pub fre_rms_mm: Option<f64>,
    /// FWM's predictions.
    pub predicted: PredictionUser,
    /// One sentence comparing the methods.
    pub verdict: String,
    /// Set when the scenario registers from scans (`markers.source =
    /// "image"`): this study still draws the point noise, and where the
    /// scans' own study is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scans_note: Option<String>,
    /// The recording written, when one was asked for.
    pub recording: Option<String>,
}

fn rms_of(v: &[f64]) -> Option<f64> {
    Stats::of(v).map(|s| s.rms)
}

fn opt4(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.4}")).unwrap_or_else(|| "-".into())
}

impl CalibrateReport {
    /// The report of `study`; its first target is the gland centre.
    pub fn new(
        study: &Study,
        seed: u64,
        noise_model: &str,
        noise_mm: f64,
        noisy_markers: Vec<u8>,
        step_mm: f64,
    ) -> Self {
        let trials = study.results.first().map_or(0, |(_, r)| r.len());
        let methods: Vec<MethodUser> = study
            .results
            .iter()
            .map(|(m, rows)| {
                let ok: Vec<_> = rows.iter().flatten().collect();
                let rot: Vec<f64> = ok.iter().map(|t| t.rotation.to_degrees()).collect();
                let tr: Vec<f64> = ok.iter().map(|t| mm(t.translation)).collect();
                let na: Vec<f64> = ok
                    .iter()
                    .filter_map(|t| t.needle_angle.map(f64::to_degrees))
                    .collect();
                let centre: Vec<f64> = ok.iter().map(|t| mm(t.tre[0])).collect();
                let targets: Vec<f64> = ok
                    .iter()
                    .flat_map(|t| t.tre[1..].iter().map(|x| mm(*x)))
                    .collect();
                MethodUser {
                    method: *m,
                    failures: rows.len() - ok.len(),
                    rotation_error_deg: Stats::of(&rot),
                    translation_error_mm: Stats::of(&tr),
                    needle_angle_error_deg: Stats::of(&na),
                    tre_centre_mm: Stats::of(&centre),
                    tre_centre_rms_mm: rms_of(&centre),
                    tre_targets_mm: Stats::of(&targets),
                    tre_targets_rms_mm: rms_of(&targets),
                }
            })
            .collect();
        let p = &study.predicted;
        let fre_mm: Vec<f64> = study.fre.iter().map(|f| mm(*f)).collect();
        let predicted = PredictionUser {
            fiducials: p.fiducials,
            fle_rms_mm: mm(p.fle_rms),
            fre_rms_mm: mm(p.fre_rms),
            tre_centre_rms_mm: mm(p.tre_rms[0]),
            tre_targets_rms_mm: rms_of(&p.tre_rms[1..].iter().map(|t| mm(*t)).collect::<Vec<_>>()),
            applies: p.applies,
        };
        let find = |m: Method| methods.iter().find(|x| x.method == m);
        let verdict = match (find(Method::Stepwise), find(Method::LeastSquares)) {
            (Some(s), Some(l)) => match (s.tre_targets_rms_mm, l.tre_targets_rms_mm) {
                // Without marker noise both recover the registration: no ratio to speak of.
                (Some(s), Some(l)) if s.max(l) < 5e-4 => format!(
                    "both methods recover the registration exactly without marker noise (RMS TRE {l:.3} and {s:.3} mm)"
                ),
                (Some(s), Some(l)) if l > 0.0 => format!(
                    "least squares is {:.1} times more accurate than the stepwise procedure over the gland (RMS TRE {l:.3} mm against {s:.3} mm)",
                    s / l
                ),
                _ => String::new(),
            },
            _ => String::new(),
        };
        Self {
            trials,
            seed,
            noise_model: noise_model.to_string(),
            noise_mm,
            noisy_markers,
            step_mm,
            gland_targets: p.tre_rms.len().saturating_sub(1),
            methods,
            fre_rms_mm: rms_of(&fre_mm),
            fre_mm: Stats::of(&fre_mm),
            predicted,
            verdict,
            scans_note: None,
            recording: None,
        }
    }

    /// The side-by-side table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let markers: Vec<String> = self.noisy_markers.iter().map(u8::to_string).collect();
        let _ = writeln!(
            s,
            "calibrate: {} trials, {} noise {:.3} mm on markers {}, step {:.3} mm, seed {}; {} fiducials; TRE at the gland centre and {} gland targets",
            self.trials,
            self.noise_model,
            self.noise_mm,
            markers.join(","),
            self.step_mm,
            self.seed,
            self.predicted.fiducials,
            self.gland_targets
        );
        self.render_table(&mut s);
        self.render_notes(&mut s);
        if let Some(note) = &self.scans_note {
            let _ = writeln!(s, "{note}");
        }
        s
    }

    /// The table proper: per method, each error's mean, p95 and max, and
    /// the RMS TREs.
    fn render_table(&self, s: &mut String) {
        let mut header = format!("{:<26}", "");
        let mut sub = format!("{:<26}", "");
        for m in &self.methods {
            let name = m.method.label();
            let _ = write!(header, " {name:^29}");
            let _ = write!(sub, " {:>9}{:>10}{:>10}", "mean", "p95", "max");
        }
        let _ = writeln!(s, "{header}");
        let _ = writeln!(s, "{sub}");
        let rows: [(&str, StatOf); 5] = [
            ("rotation error (deg)", |m| m.rotation_error_deg),
            ("origin error (mm)", |m| m.translation_error_mm),
            ("needle angle error (deg)", |m| m.needle_angle_error_deg),
            ("TRE gland centre (mm)", |m| m.tre_centre_mm),
            ("TRE gland targets (mm)", |m| m.tre_targets_mm),
        ];
        for (label, get) in rows {
            let _ = write!(s, "{label:<26}");
            for m in &self.methods {
                match get(m) {
                    Some(st) => {
                        let _ = write!(s, " {:>9.4}{:>10.4}{:>10.4}", st.mean, st.p95, st.max);
                    }
                    None => {
                        let _ = write!(s, " {:>29}", "-");
                    }
                }
            }
            let _ = writeln!(s);
        }
        let _ = write!(s, "{:<26}", "RMS TRE centre / gland");
        for m in &self.methods {
            let _ = write!(
                s,
                " {:>29}",
                format!(
                    "{} / {}",
                    opt4(m.tre_centre_rms_mm),
                    opt4(m.tre_targets_rms_mm)
                )
            );
        }
        let _ = writeln!(s);
    }

    /// The lines under the table: what FWM predicts, the FRE, the refused
    /// trials, the verdict and the recording.
    fn render_notes(&self, s: &mut String) {
        let p = &self.predicted;
        let _ = writeln!(
            s,
            "FWM eq. 46 predicts RMS TRE {:.4} mm at the centre, {} mm over the gland{}",
            p.tre_centre_rms_mm,
            opt4(p.tre_targets_rms_mm),
            if p.applies {
                ""
            } else {
                " (assumes every marker equally noisy: not so here)"
            }
        );
        if let (Some(f), Some(rms)) = (self.fre_mm, self.fre_rms_mm) {
            let _ = writeln!(
                s,
                "least-squares FRE: mean {:.4} mm, p95 {:.4} mm, max {:.4} mm, RMS {:.4} mm; eq. 10 predicts RMS {:.4} mm",
                f.mean, f.p95, f.max, rms, p.fre_rms_mm
            );
        }
        for m in &self.methods {
            if m.failures > 0 {
                let _ = writeln!(
                    s,
                    "{}: {} trials refused their data",
                    m.method.name(),
                    m.failures
                );
            }
        }
        if !self.verdict.is_empty() {
            let _ = writeln!(s, "{}", self.verdict);
        }
        if let Some(r) = &self.recording {
            let _ = writeln!(s, "recording: {r}");
        }
    }
}

/// One observation's residual, mm.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct ResidualUser {
    /// Pose label.
    pub pose: usize,
    /// Marker.
    pub marker: u8,
    /// Length of the residual.
    pub residual_mm: f64,
    /// Observed minus fitted, MRI frame.
    pub vector_mm: [f64; 3],
}

/// `calibrate --observations`: one least-squares registration.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ObservationsReport {
    /// The file.
    pub file: String,
    /// Rows used.
    pub observations: usize,
    /// Distinct poses.
    pub poses: usize,
    /// The estimated `mri_from_robot` as a 4x4 homogeneous matrix, rows, translation in mm.
    pub mri_from_robot_mm: [[f64; 4]; 4],
    /// RMS residual.
    pub fre_mm: f64,
    /// The needle angle the observations show, degrees.
    pub needle_angle_deg: Option<f64>,
    /// Per row.
    pub residuals: Vec<ResidualUser>,
    /// A residual beyond this is an outlier, mm.
    pub outlier_threshold_mm: f64,
    /// Where the threshold came from.
    pub outlier_threshold_from: String,
    /// The observations that do not fit the rest, each with its residual
    /// against the fit without them, largest first.
    pub outliers: Vec<ResidualUser>,
    /// The FRE without the outliers, mm (none without outliers).
    pub fre_without_outliers_mm: Option<f64>,
    /// Why the registration fails its own check (its FRE above the bound),
    /// when it does: written only with `--force`.
    pub failed_check: Option<String>,
    /// The registration file written, when one was asked for.
    pub registration_file: Option<String>,
    /// The recording written, when one was asked for.
    pub recording: Option<String>,
}

impl ObservationsReport {
    /// The report of `reg` computed from `file`.
    pub fn new(file: &str, reg: &Registration) -> Self {
        let m = reg.mri_from_robot.iso.to_homogeneous();
        let mut out = [[0.0; 4]; 4];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = if c == 3 && r < 3 {
                    mm(m[(r, c)])
                } else {
                    m[(r, c)]
                };
            }
        }
        let mut poses: Vec<usize> = reg.residuals.iter().map(|r| r.pose).collect();
        poses.sort_unstable();
        poses.dedup();
        Self {
            file: file.to_string(),
            observations: reg.residuals.len(),
            poses: poses.len(),
            mri_from_robot_mm: out,
            fre_mm: mm(reg.fre),
            needle_angle_deg: reg.needle_angle.map(f64::to_degrees),
            residuals: reg
                .residuals
                .iter()
                .map(|r| ResidualUser {
                    pose: r.pose,
                    marker: r.marker,
                    residual_mm: mm(r.vector.norm()),
                    vector_mm: [mm(r.vector.x), mm(r.vector.y), mm(r.vector.z)],
                })
                .collect(),
            outlier_threshold_mm: f64::INFINITY,
            outlier_threshold_from: String::new(),
            outliers: Vec::new(),
            fre_without_outliers_mm: None,
            failed_check: None,
            registration_file: None,
            recording: None,
        }
    }

    /// Sets the outliers `found` beyond `threshold_mm` (set by `from`).
    pub fn set_outliers(
        &mut self,
        found: &crate::calibration::Outliers,
        threshold_mm: f64,
        from: &str,
    ) {
        self.outlier_threshold_mm = threshold_mm;
        self.outlier_threshold_from = from.to_string();
        self.outliers = found
            .found
            .iter()
            .map(|(_, r)| ResidualUser {
                pose: r.pose,
                marker: r.marker,
                residual_mm: mm(r.vector.norm()),
                vector_mm: [mm(r.vector.x), mm(r.vector.y), mm(r.vector.z)],
            })
            .collect();
        self.fre_without_outliers_mm = found.without.as_ref().map(|f| mm(f.fre));
    }

    /// `; outliers: pose P marker M X mm, ...` or nothing.
    pub fn outlier_summary(&self) -> String {
        if self.outliers.is_empty() {
            return String::new();
        }
        let list: Vec<String> = self
            .outliers
            .iter()
            .map(|r| {
                format!(
                    "pose {} marker {} {:.3} mm",
                    r.pose, r.marker, r.residual_mm
                )
            })
            .collect();
        format!(
            "; {} beyond {:.3} mm: {}",
            super::plural(self.outliers.len(), "outlier"),
            self.outlier_threshold_mm,
            list.join(", ")
        )
    }

    /// The matrix, FRE and residuals.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} at {}, least-squares registration",
            self.file,
            super::plural(self.observations, "observation"),
            super::plural(self.poses, "pose")
        );
        let _ = writeln!(s, "mri_from_robot (translation in mm):");
        for row in &self.mri_from_robot_mm {
            let _ = writeln!(
                s,
                "  [{:>12.6} {:>12.6} {:>12.6} {:>12.4}]",
                row[0], row[1], row[2], row[3]
            );
        }
        let _ = writeln!(s, "FRE (RMS residual): {:.4} mm", self.fre_mm);
        if let Some(a) = self.needle_angle_deg {
            let _ = writeln!(s, "needle angle: {a:.4} deg");
        }
        let _ = writeln!(s, "residuals:  pose  marker  mm");
        for r in &self.residuals {
            let flag = if self
                .outliers
                .iter()
                .any(|o| (o.pose, o.marker) == (r.pose, r.marker))
            {
                "  outlier"
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "  {:>14} {:>7} {:>8.4}{flag}",
                r.pose, r.marker, r.residual_mm
            );
        }
        if self.outliers.is_empty() {
            let _ = writeln!(
                s,
                "no outliers: every residual within {:.3} mm ({})",
                self.outlier_threshold_mm, self.outlier_threshold_from
            );
        } else {
            let _ = writeln!(
                s,
                "warning: {} beyond {:.3} mm ({}) against a fit without {}: {}; without {} the FRE is {:.4} mm (the registration above still uses every observation)",
                super::plural(self.outliers.len(), "observation"),
                self.outlier_threshold_mm,
                self.outlier_threshold_from,
                if self.outliers.len() == 1 {
                    "it"
                } else {
                    "them"
                },
                self.outliers
                    .iter()
                    .map(|o| format!(
                        "pose {} marker {} off by {:.3} mm",
                        o.pose, o.marker, o.residual_mm
                    ))
                    .collect::<Vec<_>>()
                    .join(", "),
                if self.outliers.len() == 1 {
                    "it"
                } else {
                    "them"
                },
                self.fre_without_outliers_mm.unwrap_or(f64::NAN)
            );
        }
        if let Some(why) = &self.failed_check {
            let _ = writeln!(s, "FAILS ITS CHECK: {why}");
        }
        if let Some(r) = &self.registration_file {
            let forced = if self.failed_check.is_some() {
                ", written with --force despite the failed check"
            } else {
                ""
            };
            let _ = writeln!(s, "registration: {r} (use with --registration {r}){forced}");
        }
        if let Some(r) = &self.recording {
            let _ = writeln!(s, "recording: {r}");
        }
        s
    }
}
