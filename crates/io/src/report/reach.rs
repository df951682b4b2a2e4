//! `reach`: gland coverage, what stops the rest, and the ranges the gland needs.

use crate::collision::Constraint;
use crate::geometry::{Gland, Sampling, mm, point_mm};
use crate::model::JointId;
use crate::reach::{Fraction, Ranges, Tally};
use crate::rom::Interval;
use serde::Serialize;
use std::fmt::Write as _;

/// One joint's range in user units.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RangeUser {
    /// The joint.
    pub joint: JointId,
    /// `mm` or `deg`.
    pub unit: &'static str,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// `hi - lo`.
    pub span: f64,
}

fn ranges_user(r: &Ranges) -> Vec<RangeUser> {
    JointId::ALL
        .iter()
        .map(|&id| {
            let i: Interval = r.get(id);
            RangeUser {
                joint: id,
                unit: id.user_unit(),
                lo: id.to_user(i.lo),
                hi: id.to_user(i.hi),
                span: id.to_user(i.span()),
            }
        })
        .collect()
}

/// The samples one constraint stops.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ConstraintRow {
    /// The constraint.
    pub constraint: Constraint,
    /// Samples it stops (a sample can count under several constraints).
    pub stopped: usize,
    /// As a fraction of all samples, with its 95 % interval.
    pub fraction: Fraction,
    /// Samples it alone stops.
    pub only_this: usize,
}

/// The whole `reach` answer.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ReachReport {
    /// Samples drawn.
    pub samples: usize,
    /// Seed.
    pub seed: u64,
    /// `volume` or `uniform-length`.
    pub sampling: Sampling,
    /// Which limits: `urdf`, `derived` or `seed`.
    pub limits: String,
    /// Gland centre, robot frame, mm.
    pub gland_centre_mm: [f64; 3],
    /// Gland radius, mm.
    pub gland_radius_mm: f64,
    /// The rectal wall gap the clearance must keep, mm.
    pub rectal_wall_gap_mm: f64,
    /// The ranges of motion the samples were held to.
    pub ranges: Vec<RangeUser>,
    /// Samples nothing stops.
    pub reachable: usize,
    /// Reachable fraction of the gland (of its volume for volume sampling).
    pub fraction: Fraction,
    /// Per constraint.
    pub constraints: Vec<ConstraintRow>,
    /// The constraint that stops the most samples; none when all are reachable.
    pub worst: Option<Constraint>,
    /// The extent of each joint over the samples: the smallest ranges that reach them all.
    pub needed_sampled: Vec<RangeUser>,
    /// The same from the closed form (`rom`), for the whole gland.
    pub needed_closed_form: Vec<RangeUser>,
}

impl ReachReport {
    /// The report of one analysis.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gland: &Gland,
        gap: f64,
        seed: u64,
        sampling: Sampling,
        limits: &str,
        ranges: &Ranges,
        tally: &Tally,
        closed_form: &Ranges,
    ) -> Self {
        let constraints = Constraint::ALL
            .iter()
            .enumerate()
            .map(|(i, &c)| ConstraintRow {
                constraint: c,
                stopped: tally.stopped_by[i],
                fraction: Fraction::wilson(tally.stopped_by[i], tally.samples),
                only_this: tally.only[i],
            })
            .collect();
        Self {
            samples: tally.samples,
            seed,
            sampling,
            limits: limits.to_string(),
            gland_centre_mm: point_mm(&gland.centre),
            gland_radius_mm: mm(gland.radius),
            rectal_wall_gap_mm: mm(gap),
            ranges: ranges_user(ranges),
            reachable: tally.reachable,
            fraction: tally.fraction(),
            constraints,
            worst: tally.worst(),
            needed_sampled: ranges_user(&tally.needed),
            needed_closed_form: ranges_user(closed_form),
        }
    }

    /// The terminal report.
    pub fn render(&self) -> String {
        let mut s = String::new();
        self.render_ranges(&mut s);
        self.render_reachable(&mut s);
        self.render_needed(&mut s);
        s
    }

    /// The samples, the gland and the ranges of motion.
    fn render_ranges(&self, s: &mut String) {
        let sampling = match self.sampling {
            Sampling::Volume => "uniform in volume",
            Sampling::UniformLength => {
                "uniform in length (the course notes' sampling, not uniform in volume)"
            }
        };
        let c = self.gland_centre_mm;
        let _ = writeln!(
            s,
            "reach: {} gland samples, {sampling}, seed {}; gland centre ({:.3}, {:.3}, {:.3}) mm, radius {:.3} mm; rectal wall gap {:.3} mm",
            self.samples,
            self.seed,
            c[0],
            c[1],
            c[2],
            self.gland_radius_mm,
            self.rectal_wall_gap_mm
        );
        let _ = writeln!(s, "ranges of motion ({} limits):", self.limits);
        for r in &self.ranges {
            let _ = writeln!(
                s,
                "  {:<12} [{:>9.3}, {:>9.3}] {:<3}  span {:>8.3}",
                r.joint.name(),
                r.lo,
                r.hi,
                r.unit,
                r.span
            );
        }
    }

    /// The reachable fraction and what stops the rest.
    fn render_reachable(&self, s: &mut String) {
        let f = self.fraction;
        let _ = writeln!(
            s,
            "reachable: {} of {} = {:.4} % (95 % CI {:.4} .. {:.4} %)",
            self.reachable,
            self.samples,
            100.0 * f.value,
            100.0 * f.ci95_lo,
            100.0 * f.ci95_hi
        );
        let _ = writeln!(
            s,
            "  {:<28} {:>10} {:>10} {:>10}",
            "stopped by", "samples", "percent", "only this"
        );
        for r in &self.constraints {
            let _ = writeln!(
                s,
                "  {:<28} {:>10} {:>9.4}% {:>10}",
                r.constraint.name(),
                r.stopped,
                100.0 * r.fraction.value,
                r.only_this
            );
        }
        match self.worst {
            Some(w) => {
                let _ = writeln!(s, "loses the most volume: {w}");
            }
            None => {
                let _ = writeln!(s, "every sample is reachable");
            }
        }
    }

    /// The smallest ranges that reach the whole gland, sampled and closed form.
    fn render_needed(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "smallest ranges that reach the whole gland:   sampled                          closed form (rom)"
        );
        for (a, b) in self.needed_sampled.iter().zip(&self.needed_closed_form) {
            let _ = writeln!(
                s,
                "  {:<12} [{:>9.3}, {:>9.3}] span {:>8.3} {:<3}   [{:>9.3}, {:>9.3}] span {:>8.3} {}",
                a.joint.name(),
                a.lo,
                a.hi,
                a.span,
                a.unit,
                b.lo,
                b.hi,
                b.span,
                b.unit
            );
        }
    }
}
