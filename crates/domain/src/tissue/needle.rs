//! The axial force of the tissue on the needle, step by step.
//!
//! Along the needle's line, measured from the pivot (s = 0, inside the end
//! effector), the tissues occupy spans: the rectal wall from the end
//! effector's surface to the wall's thickness, the peri-prostatic tissue up
//! to the gland, the gland along its chord. For each layer the tip meets:
//! 1. before puncture its surface deforms: force `k delta`, `delta` the tip's
//!    travel past the surface; the layers behind are not reached yet;
//! 2. when `k delta` reaches the puncture force the surface gives way;
//! 3. then the tissue ahead of the tip pushes back elastically, up to the
//!    cutting force, at which the tip cuts on (elastic-perfectly-plastic:
//!    the tissue cannot flow over the tip without being cut, so it holds
//!    where the needle left it); backing off unloads it to 0;
//! 4. and along the shaft inside it, friction up to `(mu + b |v|) L` (a Dahl
//!    bristle: `F -> +-(mu + b |v|) L` exponentially with the slip over the
//!    presliding length), `v` the slip's speed and `b` the rate-dependent
//!    part of the modified Karnopp model (Okamura, Simone and O'Leary, IEEE
//!    TBME 2004): at a steady speed the friction is `(mu + b v) L`.
//!
//! Both 3 and 4 reach their full value after a slip of about the presliding
//! length `z0` ([`super::TissueModel::presliding`]): the tip's contact
//! stiffness is `F_cut / z0`.
//!
//! Forces are positive when they resist insertion (they push the needle
//! back, and the tissue forward along the needle).

use super::{LayerKind, TissueModel};

/// Where the tissues lie along the needle's line, m from the pivot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Path {
    /// Where the needle leaves the end effector and enters the rectal wall.
    pub ee_exit: f64,
    /// Where it leaves the wall for the peri-prostatic tissue.
    pub wall_exit: f64,
    /// Where its line enters and leaves the gland, if it meets it.
    pub gland: Option<(f64, f64)>,
}

impl Path {
    /// The span of `kind` along the line (the peri-prostatic tissue ends at
    /// the gland or goes on when the line misses it).
    pub fn span(&self, kind: LayerKind) -> Option<(f64, f64)> {
        match kind {
            LayerKind::RectalWall => Some((self.ee_exit, self.wall_exit)),
            LayerKind::Periprostatic => Some((
                self.wall_exit,
                self.gland
                    .map_or(f64::INFINITY, |(a, _)| a.max(self.wall_exit)),
            )),
            LayerKind::Gland => self.gland,
        }
    }
}

/// What the tissue does to the needle in one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Interaction {
    /// The whole axial force on the needle, N (positive: pushes it back).
    pub needle: f64,
    /// Each layer's part of it, in [`LayerKind::ALL`]'s order, N.
    pub layers: [f64; 3],
    /// The force the needle's tip puts on the gland (capsule deformation and
    /// cutting), N, along the needle, at the tip.
    pub gland_at_tip: f64,
    /// The friction the shaft puts on the gland, N, along the needle, at
    /// [`Interaction::gland_friction_at`].
    pub gland_friction: f64,
    /// Where along the line the friction acts: the middle of the shaft inside the gland, m.
    pub gland_friction_at: f64,
    /// The layers punctured in this step.
    pub punctured: Vec<LayerKind>,
    /// The layer the tip is in (past its surface), if any.
    pub tip_layer: Option<LayerKind>,
}

/// The state of one needle in the tissue: which surfaces it has punctured
/// and the friction each layer holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeedleTissue {
    punctured: [bool; 3],
    friction: [f64; 3],
    cutting: [f64; 3],
    last: Option<(f64, f64)>,
}

/// One Dahl friction step: `f` moves towards `+-fc` (the sign of the slip)
/// by the exact solution of `dF/dx = (fc - F sgn) / z0` over the slip.
pub fn dahl(f: f64, fc: f64, slip: f64, z0: f64) -> f64 {
    if fc <= 0.0 {
        return 0.0;
    }
    let f = if slip == 0.0 {
        f
    } else {
        let target = fc * slip.signum();
        target + (f - target) * (-slip.abs() / z0).exp()
    };
    f.clamp(-fc, fc)
}

impl NeedleTissue {
    /// Whether the surface of `kind` has been punctured (and not left since).
    pub fn punctured(&self, kind: LayerKind) -> bool {
        self.punctured[kind as usize]
    }

    /// Advances the state to the needle at `depth` (m from the pivot to the
    /// straight tip) with the gland moved `gland_shift` along the needle
    /// since rest (m), `dt` seconds after the previous call. Layer by layer
    /// from the skin: a surface not yet punctured presses back and stops
    /// the needle there; a punctured one rubs along the shaft and, where the
    /// tip is, cuts.
    pub fn step(
        &mut self,
        model: &TissueModel,
        path: &Path,
        depth: f64,
        gland_shift: f64,
        dt: f64,
    ) -> Interaction {
        let (dd, dg) = self.advance(depth, gland_shift);
        let mut out = Interaction::default();
        let mut blocked = false;
        for kind in LayerKind::ALL {
            let i = kind as usize;
            let Some((a, b)) = path.span(kind).filter(|(a, _)| depth > *a) else {
                self.leave(i);
                continue;
            };
            if blocked {
                continue;
            }
            let gland = kind == LayerKind::Gland;
            let slip = if gland { dd - dg } else { dd };
            // Kelvin-Voigt: the tissue's viscosity while it deforms elastically.
            let viscous = if dt > 0.0 {
                model.damping * slip / dt
            } else {
                0.0
            };
            let tip_here = depth <= b || gland;
            let mut at_tip = 0.0;
            if !self.punctured[i] {
                match press(model.layer(kind), depth - a, viscous) {
                    Some(f) => {
                        out.layers[i] += f;
                        at_tip += f;
                        blocked = true;
                    }
                    None => {
                        self.punctured[i] = true;
                        out.punctured.push(kind);
                    }
                }
            }
            if self.punctured[i] {
                let inside = (depth.min(b) - a).max(0.0);
                let friction = self.rub(model, kind, inside, slip, dt);
                out.layers[i] += friction;
                if gland {
                    out.gland_friction = friction;
                    out.gland_friction_at = a + 0.5 * inside;
                }
                if tip_here {
                    let f = self.cut(model, kind, slip, viscous);
                    out.layers[i] += f;
                    at_tip += f;
                } else {
                    self.cutting[i] = 0.0;
                }
            }
            if tip_here || blocked {
                out.tip_layer = Some(kind);
            }
            if gland {
                out.gland_at_tip = at_tip;
            }
            if tip_here {
                break;
            }
        }
        out.needle = out.layers.iter().sum();
        out
    }

    /// The needle's and the gland's motion since the previous call.
    fn advance(&mut self, depth: f64, gland_shift: f64) -> (f64, f64) {
        let moved = match self.last {
            Some((d0, g0)) => (depth - d0, gland_shift - g0),
            None => (0.0, 0.0),
        };
        self.last = Some((depth, gland_shift));
        moved
    }

    /// Layer `i` no longer reached: its surface whole again, nothing held.
    fn leave(&mut self, i: usize) {
        self.punctured[i] = false;
        self.friction[i] = 0.0;
        self.cutting[i] = 0.0;
    }

    /// The friction of punctured layer `kind` along `inside` metres of
    /// shaft (Coulomb plus the rate term, through Dahl's presliding).
    #[inline]
    fn rub(
        &mut self,
        model: &TissueModel,
        kind: LayerKind,
        inside: f64,
        slip: f64,
        dt: f64,
    ) -> f64 {
        let (i, layer) = (kind as usize, model.layer(kind));
        let rate = if dt > 0.0 { slip.abs() / dt } else { 0.0 };
        let fc = (layer.friction + model.friction_viscous * rate) * inside;
        self.friction[i] = dahl(self.friction[i], fc, slip, model.presliding);
        self.friction[i]
    }

    /// The cutting force at the tip in layer `kind`: it builds over the
    /// presliding distance up to the layer's cutting force, viscous while
    /// the tissue ahead deforms, not once it is cut.
    #[inline]
    fn cut(&mut self, model: &TissueModel, kind: LayerKind, slip: f64, viscous: f64) -> f64 {
        let (i, layer) = (kind as usize, model.layer(kind));
        let stiffness = layer.cutting / model.presliding;
        let cut = (self.cutting[i] + stiffness * slip).clamp(0.0, layer.cutting);
        self.cutting[i] = cut;
        if cut > 0.0 && cut < layer.cutting {
            (cut + viscous).max(0.0)
        } else {
            cut
        }
    }
}

/// A surface not yet punctured, pressed `into` metres: the force it holds
/// the tip back with, or none once it gives (the elastic force reaches its
/// puncture force).
#[inline]
fn press(layer: &super::Layer, into: f64, viscous: f64) -> Option<f64> {
    let elastic = layer.stiffness * into;
    (elastic < layer.puncture).then(|| (elastic + viscous).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rectal wall's friction once the tip is past it and the bristle
    /// has slid far beyond its presliding length: `(mu + b v) L` at the
    /// steady speed `v`, for a wall of length `L`.
    fn wall_friction_at(v: f64, b: f64) -> f64 {
        let mut model = TissueModel::clinical();
        model.friction_viscous = b;
        let path = Path {
            ee_exit: 0.010,
            wall_exit: 0.013,
            gland: None,
        };
        let dt = 2e-3;
        let mut state = NeedleTissue::default();
        let mut depth = 0.0;
        let mut last = Interaction::default();
        while depth < 0.050 {
            depth += v * dt;
            last = state.step(&model, &path, depth, 0.0, dt);
        }
        last.layers[LayerKind::RectalWall as usize]
    }

    /// Two insertion speeds give the friction the closed form says: with
    /// the wall's mu = 0.01 N/mm, b = 1e-3 N s/mm^2 and L = 3 mm, 0.09 N at
    /// 20 mm/s and 0.045 N at 5 mm/s, a ratio of 2, to 1 %; without b
    /// the two are equal.
    #[test]
    fn friction_grows_with_speed_as_the_modified_karnopp_model_says() {
        let b = 1e-3 * 1e6; // N s/mm^2 to N s/m^2
        let (fast, slow) = (wall_friction_at(0.020, b), wall_friction_at(0.005, b));
        let mu = 0.01e3;
        let length = 0.003;
        let closed = |v: f64| (mu + b * v) * length;
        assert!(
            (fast - closed(0.020)).abs() < 0.01 * closed(0.020),
            "{fast} N"
        );
        assert!(
            (slow - closed(0.005)).abs() < 0.01 * closed(0.005),
            "{slow} N"
        );
        let ratio = fast / slow;
        assert!((ratio - 2.0).abs() < 0.02, "ratio {ratio}");
        let (fast, slow) = (wall_friction_at(0.020, 0.0), wall_friction_at(0.005, 0.0));
        assert!(
            (fast - slow).abs() < 1e-12 && (fast - mu * length).abs() < 1e-12,
            "{fast} {slow}"
        );
    }
}
