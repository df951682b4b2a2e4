//! The collision checks of one configuration, in user units.

use crate::collision::Assessment;
use crate::geometry::{mm, point_mm};
use serde::Serialize;

/// Needle, end effector and gland at one setpoint, mm, robot frame.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CollisionUser {
    /// Whether the tip is inside the gland.
    pub tip_in_gland: bool,
    /// Where the needle axis enters the gland.
    pub gland_entry_mm: Option<[f64; 3]>,
    /// Where it leaves the gland again, when the tip is beyond it.
    pub gland_exit_mm: Option<[f64; 3]>,
    /// Needle length inside the gland.
    pub needle_in_gland_mm: f64,
    /// Signed distance from the needle surface to the gland (negative: inside).
    pub needle_to_gland_mm: f64,
    /// Where the needle axis leaves the end effector.
    pub end_effector_exit_mm: [f64; 3],
    /// Needle outside the end effector, wall to tip.
    pub exposed_needle_mm: f64,
    /// Whether the tip is still inside the end effector.
    pub tip_in_end_effector: bool,
    /// End effector to gland at the setpoint (negative: overlapping).
    pub clearance_mm: f64,
    /// The least clearance along the motion to the setpoint.
    pub least_clearance_mm: f64,
    /// The translation at which it occurs.
    pub least_clearance_at_translation_mm: f64,
    /// The gap the clearance must keep.
    pub rectal_wall_gap_mm: f64,
}

impl From<&Assessment> for CollisionUser {
    fn from(a: &Assessment) -> Self {
        let c = &a.collisions;
        Self {
            tip_in_gland: c.needle_gland.tip_inside,
            gland_entry_mm: c.needle_gland.entry.as_ref().map(point_mm),
            gland_exit_mm: c.needle_gland.exit.as_ref().map(point_mm),
            needle_in_gland_mm: mm(c.needle_gland.length_inside),
            needle_to_gland_mm: mm(c.needle_gland.surface_distance),
            end_effector_exit_mm: point_mm(&c.needle_end_effector.wall_exit),
            exposed_needle_mm: mm(c.needle_end_effector.exposed_length),
            tip_in_end_effector: c.needle_end_effector.tip_inside,
            clearance_mm: mm(c.clearance),
            least_clearance_mm: mm(a.swept.min),
            least_clearance_at_translation_mm: mm(a.swept.at_translation),
            rectal_wall_gap_mm: mm(a.gap),
        }
    }
}

impl CollisionUser {
    /// Terminal lines, indented.
    pub fn render(&self) -> String {
        let p = |v: Option<[f64; 3]>| {
            v.map(|p| format!("({:.3}, {:.3}, {:.3}) mm", p[0], p[1], p[2]))
                .unwrap_or_else(|| "-".into())
        };
        let e = self.end_effector_exit_mm;
        format!(
            "  tip in gland: {}; needle enters at {}, leaves at {}; {:.3} mm of needle inside\n  \
             needle leaves the end effector at ({:.3}, {:.3}, {:.3}) mm; {:.3} mm exposed{}\n  \
             clearance to the gland {:.3} mm at the setpoint, least {:.3} mm on the way (at translation {:.3} mm); gap {:.3} mm\n",
            if self.tip_in_gland { "yes" } else { "no" },
            p(self.gland_entry_mm),
            p(self.gland_exit_mm),
            self.needle_in_gland_mm,
            e[0],
            e[1],
            e[2],
            self.exposed_needle_mm,
            if self.tip_in_end_effector {
                " (tip still inside)"
            } else {
                ""
            },
            self.clearance_mm,
            self.least_clearance_mm,
            self.least_clearance_at_translation_mm,
            self.rectal_wall_gap_mm
        )
    }
}
