//! Which part of the gland the robot can reach (docs/model.md S8): Monte Carlo over
//! the gland, each sample classified by every constraint that stops it, with
//! a confidence interval on the reachable fraction and the smallest ranges of
//! motion the sample needs.
//!
//! Samples are drawn in fixed chunks, each from its own generator seeded from
//! the run's seed and the chunk's index, so the numbers depend on the seed
//! and the sample count only, never on the thread count.

use crate::collision::{Constraint, Constraints, Scene};
use crate::geometry::{Sampling, rng_stream, sample_in_gland};
use crate::kinematics::JointValues;
use crate::model::JointId;
use crate::rom::Interval;
use rayon::prelude::*;

/// Samples per chunk: one generator each, and rayon's unit of work.
const CHUNK: usize = 16_384;

/// The two-sided 95 % normal quantile.
const Z95: f64 = 1.959_963_984_540_054;

/// Which ranges of motion the samples are held to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Limits {
    /// The URDF's joint limits.
    Urdf,
    /// The closed-form ranges the gland needs (as `rom` derives them).
    Derived,
    /// The course notes' spans (2 R, 2 atan(R / D), (r + gap + 2 R) / sin a), placed to reach the most.
    Seed,
}

impl Limits {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Limits::Urdf => "urdf",
            Limits::Derived => "derived",
            Limits::Seed => "seed",
        }
    }
}

/// Ranges of motion of the three joints, SI (m, rad, m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranges {
    /// Translation.
    pub translation: Interval,
    /// Rotation.
    pub rotation: Interval,
    /// Insertion.
    pub insertion: Interval,
}

impl Ranges {
    /// The range of joint `id`.
    pub fn get(&self, id: JointId) -> Interval {
        match id {
            JointId::Translation => self.translation,
            JointId::Rotation => self.rotation,
            JointId::Insertion => self.insertion,
        }
    }

    /// Sets the range of joint `id`.
    pub fn set(&mut self, id: JointId, range: Interval) {
        match id {
            JointId::Translation => self.translation = range,
            JointId::Rotation => self.rotation = range,
            JointId::Insertion => self.insertion = range,
        }
    }

    /// The joints of `q` that fall outside.
    #[inline]
    pub fn violations(&self, q: &JointValues) -> Constraints {
        let mut out = Constraints::default();
        for id in JointId::ALL {
            let r = self.get(id);
            let v = q.get(id);
            if !(v >= r.lo && v <= r.hi) {
                out.insert(Constraint::of_joint(id));
            }
        }
        out
    }

    fn empty() -> Self {
        let e = Interval {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        };
        Self {
            translation: e,
            rotation: e,
            insertion: e,
        }
    }

    fn include(&mut self, q: &JointValues) {
        for id in JointId::ALL {
            let mut r = self.get(id);
            r.lo = r.lo.min(q.get(id));
            r.hi = r.hi.max(q.get(id));
            self.set(id, r);
        }
    }

    fn merge(&mut self, other: &Ranges) {
        for id in JointId::ALL {
            let (a, b) = (self.get(id), other.get(id));
            self.set(
                id,
                Interval {
                    lo: a.lo.min(b.lo),
                    hi: a.hi.max(b.hi),
                },
            );
        }
    }
}

/// How the samples are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReachConfig {
    /// Number of samples.
    pub samples: usize,
    /// Seed of the run.
    pub seed: u64,
    /// Volume-uniform, or the course notes' uniform length.
    pub sampling: Sampling,
}

/// A fraction with its 95 % Wilson score interval.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Fraction {
    /// Successes over trials.
    pub value: f64,
    /// Lower end of the 95 % interval.
    pub ci95_lo: f64,
    /// Upper end of the 95 % interval.
    pub ci95_hi: f64,
}

impl Fraction {
    /// `k` successes in `n` trials (n > 0), with Wilson's interval, which
    /// stays inside [0, 1] and is honest at 0 and 1 of n.
    pub fn wilson(k: usize, n: usize) -> Self {
        let n_f = n.max(1) as f64;
        let p = k as f64 / n_f;
        let z2 = Z95 * Z95;
        let denom = 1.0 + z2 / n_f;
        let centre = (p + z2 / (2.0 * n_f)) / denom;
        let half = Z95 * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt() / denom;
        Self {
            value: p,
            ci95_lo: (centre - half).max(0.0),
            ci95_hi: (centre + half).min(1.0),
        }
    }
}

/// The counts of one reach analysis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tally {
    /// Samples drawn.
    pub samples: usize,
    /// Samples nothing stops.
    pub reachable: usize,
    /// Per constraint (in [`Constraint::ALL`] order), the samples it stops.
    pub stopped_by: [usize; 5],
    /// Per constraint, the samples it alone stops: the volume that widening
    /// that constraint alone would win back.
    pub only: [usize; 5],
    /// The extent of each joint over all samples: the smallest ranges that
    /// reach every sample.
    pub needed: Ranges,
}

impl Tally {
    fn new() -> Self {
        Self {
            samples: 0,
            reachable: 0,
            stopped_by: [0; 5],
            only: [0; 5],
            needed: Ranges::empty(),
        }
    }

    fn add(&mut self, q: &JointValues, stopped: Constraints) {
        self.samples += 1;
        self.needed.include(q);
        if stopped.is_empty() {
            self.reachable += 1;
            return;
        }
        for (i, c) in Constraint::ALL.into_iter().enumerate() {
            if stopped.contains(c) {
                self.stopped_by[i] += 1;
                if stopped.len() == 1 {
                    self.only[i] += 1;
                }
            }
        }
    }

    fn merge(mut self, other: Tally) -> Tally {
        self.samples += other.samples;
        self.reachable += other.reachable;
        for i in 0..5 {
            self.stopped_by[i] += other.stopped_by[i];
            self.only[i] += other.only[i];
        }
        self.needed.merge(&other.needed);
        self
    }

    /// The reachable fraction with its confidence interval.
    pub fn fraction(&self) -> Fraction {
        Fraction::wilson(self.reachable, self.samples)
    }

    /// The constraint that stops the most samples, if any stops one.
    pub fn worst(&self) -> Option<Constraint> {
        let (i, n) = self
            .stopped_by
            .iter()
            .enumerate()
            .max_by_key(|(i, n)| (**n, std::cmp::Reverse(*i)))?;
        (*n > 0).then_some(Constraint::ALL[i])
    }
}

/// One sample's IK and the constraints that do not depend on the limits.
#[derive(Clone, Copy, Debug)]
struct Sample {
    q: JointValues,
    fixed: Constraints,
}

fn for_chunk(scene: &Scene, config: &ReachConfig, chunk: usize, mut f: impl FnMut(Sample)) {
    let mut rng = rng_stream(config.seed, chunk as u64, 0);
    let start = chunk * CHUNK;
    let end = (start + CHUNK).min(config.samples);
    let from = scene.rest().translation;
    let kin = scene.kinematics();
    for _ in start..end {
        let p = sample_in_gland(scene.gland(), config.sampling, &mut rng);
        let q = kin.ik_joints(&p);
        f(Sample {
            q,
            fixed: scene.geometric_constraints(from, &p, &q),
        });
    }
}

fn chunks(config: &ReachConfig) -> usize {
    config.samples.div_ceil(CHUNK)
}

/// Classifies `config.samples` gland points against `ranges` and the
/// collision constraints of `scene`, in parallel, with no per-sample allocation.
pub fn analyse(scene: &Scene, ranges: &Ranges, config: &ReachConfig) -> Tally {
    (0..chunks(config))
        .into_par_iter()
        .map(|c| {
            let mut t = Tally::new();
            for_chunk(scene, config, c, |s| {
                let mut stopped = s.fixed;
                for v in ranges.violations(&s.q).iter() {
                    stopped.insert(v);
                }
                t.add(&s.q, stopped);
            });
            t
        })
        .reduce(Tally::new, Tally::merge)
}

/// Ranges of the given spans placed to reach as many samples as they can,
/// and the tally with them. Coordinate ascent: each joint's window in turn
/// slides to cover the most samples that the other two windows and the
/// collision constraints let through, until no window moves.
pub fn place_spans(
    scene: &Scene,
    spans: [f64; 3],
    start: &Ranges,
    config: &ReachConfig,
) -> (Ranges, Tally) {
    let samples: Vec<Sample> = (0..chunks(config))
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut v = Vec::with_capacity(CHUNK);
            for_chunk(scene, config, c, |s| v.push(s));
            v
        })
        .collect();
    let mut ranges = *start;
    for (id, span) in JointId::ALL.into_iter().zip(spans) {
        let mid = 0.5 * (start.get(id).lo + start.get(id).hi);
        ranges.set(
            id,
            Interval {
                lo: mid - 0.5 * span,
                hi: mid + 0.5 * span,
            },
        );
    }
    for _round in 0..8 {
        let mut moved = false;
        for (id, span) in JointId::ALL.into_iter().zip(spans) {
            let mut values: Vec<f64> = samples
                .par_iter()
                .filter(|s| {
                    s.fixed.is_empty()
                        && ranges
                            .violations(&s.q)
                            .iter()
                            .all(|c| c == Constraint::of_joint(id))
                })
                .map(|s| s.q.get(id))
                .collect();
            values.par_sort_unstable_by(f64::total_cmp);
            if let Some(best) = best_window(&values, span)
                && best != ranges.get(id)
            {
                ranges.set(id, best);
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
    let tally = samples
        .par_iter()
        .fold(Tally::new, |mut t, s| {
            let mut stopped = s.fixed;
            for v in ranges.violations(&s.q).iter() {
                stopped.insert(v);
            }
            t.add(&s.q, stopped);
            t
        })
        .reduce(Tally::new, Tally::merge);
    (ranges, tally)
}

/// The window of width `span` over sorted `values` that covers the most of
/// them, centred on the values it covers; none for no values.
fn best_window(values: &[f64], span: f64) -> Option<Interval> {
    let (mut best_i, mut best_j, mut j) = (0, 0, 0);
    for i in 0..values.len() {
        j = j.max(i);
        while j < values.len() && values[j] - values[i] <= span {
            j += 1;
        }
        if j - i > best_j - best_i {
            (best_i, best_j) = (i, j);
        }
    }
    if best_j == 0 {
        return None;
    }
    let (a, b) = (values[best_i], values[best_j - 1]);
    let slack = span - (b - a);
    Some(Interval {
        lo: a - 0.5 * slack,
        hi: b + 0.5 * slack,
    })
}
