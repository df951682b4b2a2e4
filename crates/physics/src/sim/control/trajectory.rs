//! A joint's motion from rest to rest: a trapezoidal (or triangular)
//! velocity profile under a speed and an acceleration limit.

/// A rest-to-rest trapezoidal (or triangular) velocity profile on one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trapezoid {
    start: f64,
    end: f64,
    v: f64,
    a: f64,
    t_acc: f64,
    t_flat: f64,
}

impl Trapezoid {
    /// From `start` to `end` with speed at most `v_max` and acceleration `a_max` (both > 0).
    pub fn new(start: f64, end: f64, v_max: f64, a_max: f64) -> Self {
        let dist = (end - start).abs();
        // Triangular when the distance is too short to reach v_max.
        let v = v_max.min((dist * a_max).sqrt());
        let t_acc = if a_max > 0.0 { v / a_max } else { 0.0 };
        let t_flat = if v > 0.0 { (dist - v * t_acc) / v } else { 0.0 };
        Self {
            start,
            end,
            v,
            a: a_max,
            t_acc,
            t_flat: t_flat.max(0.0),
        }
    }

    /// Total duration, seconds.
    pub fn duration(&self) -> f64 {
        2.0 * self.t_acc + self.t_flat
    }

    /// Position and velocity at time `t` since the start.
    pub fn sample(&self, t: f64) -> (f64, f64) {
        let dir = (self.end - self.start).signum();
        let (s, v) = if t <= 0.0 {
            (0.0, 0.0)
        } else if t < self.t_acc {
            (0.5 * self.a * t * t, self.a * t)
        } else if t < self.t_acc + self.t_flat {
            (
                0.5 * self.v * self.t_acc + self.v * (t - self.t_acc),
                self.v,
            )
        } else if t < self.duration() {
            let r = self.duration() - t;
            let total = self.v * (self.t_acc + self.t_flat);
            (total - 0.5 * self.a * r * r, self.a * r)
        } else {
            return (self.end, 0.0);
        };
        (self.start + dir * s, dir * v)
    }
}
