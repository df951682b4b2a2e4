//! The free parameters `needle-twin validate --fit` fitted to the
//! calibration set (`assets/validation/published.toml`, `set =
//! "calibration"`), read from the file it writes,
//! `assets/validation/fitted.toml`, which is built into the program.

use std::sync::OnceLock;

/// The file, as built in.
pub const TEXT: &str = crate::builtin::FITTED;

/// The fitted values.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Fitted {
    /// The clinical preset's.
    pub clinical: ClinicalFit,
    /// The phantom preset's.
    pub phantom: PhantomFit,
}

/// The clinical preset's fitted values.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ClinicalFit {
    /// The gland's motion before an insertion, RMS per axis, mm.
    pub motion_rms_mm: f64,
    /// The curvature's white noise along the path, 1/m per sqrt(m).
    pub wander_per_m_sqrt_m: f64,
}

/// The phantom preset's fitted values.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct PhantomFit {
    /// The curvature's white noise along the path, 1/m per sqrt(m).
    pub wander_per_m_sqrt_m: f64,
}

/// The values built in (the file is checked by this module's test: a
/// program built from a broken file does not pass its tests).
pub fn fitted() -> &'static Fitted {
    static FITTED: OnceLock<Fitted> = OnceLock::new();
    FITTED.get_or_init(|| {
        toml::from_str(TEXT).expect("assets/validation/fitted.toml is built in and tested")
    })
}

/// What the calibration set fits each value to by default, in
/// [`Fitted::to_toml`]'s order (the clinical wander, the clinical motion,
/// the phantom wander).
pub const FITTED_TO: [&str; 3] = [
    "the median tip deflection of halstuch2018",
    "the mean target displacement of xu2010",
    "the mean overall error of seifabadi2013",
];

impl Fitted {
    /// The values as assets/validation/fitted.toml holds them, saying what
    /// each was fitted to (`to`: [`FITTED_TO`], or the user's file).
    pub fn to_toml(&self, to: [&str; 3]) -> String {
        format!(
            "# The free parameters fitted by `needle-twin validate --fit` (the presets\n\
             # read assets/validation/fitted.toml; rerun the fit after changing the model).\n\n\
             [clinical]\n\
             # The curvature's white noise along the path, fitted to {}.\n\
             wander_per_m_sqrt_m = {:?}\n\
             # RMS per axis of the gland's motion before an insertion, fitted to {}.\n\
             motion_rms_mm = {:?}\n\n\
             [phantom]\n\
             # The curvature's white noise along the path, fitted to {}.\n\
             wander_per_m_sqrt_m = {:?}\n",
            to[0],
            self.clinical.wander_per_m_sqrt_m,
            to[1],
            self.clinical.motion_rms_mm,
            to[2],
            self.phantom.wander_per_m_sqrt_m,
        )
    }
}

/// Bisection steps of a fit: the range over 2^14, a thousandth of a
/// millimetre of motion, about 0.001 /m of curvature.
pub const FIT_STEPS: usize = 14;

/// The value in `range` at which `at` (growing over the range) reaches
/// `goal`, by [`FIT_STEPS`] halvings, and `at` there.
pub fn bisect<E>(
    [mut lo, mut hi]: [f64; 2],
    goal: f64,
    mut at: impl FnMut(f64) -> Result<f64, E>,
) -> Result<(f64, f64), E> {
    for _ in 0..FIT_STEPS {
        let mid = 0.5 * (lo + hi);
        if at(mid)? < goal {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let value = 0.5 * (lo + hi);
    Ok((value, at(value)?))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_built_in_file_reads_back_from_the_text_it_is_written_as() {
        let f = *super::fitted();
        let text = f.to_toml(super::FITTED_TO);
        assert_eq!(toml::from_str::<super::Fitted>(&text).unwrap(), f);
        assert_eq!(text, super::TEXT, "fitted.toml is what --fit writes");
    }

    #[test]
    fn bisection_finds_the_root_of_a_line_to_its_step() {
        // 2x - 1 = 0.5 at x = 0.75; 14 halvings of [0, 2] leave 2 / 2^15.
        let (x, at) = super::bisect::<()>([0.0, 2.0], 0.5, |x| Ok(2.0 * x - 1.0)).unwrap();
        assert!((x - 0.75).abs() <= 2.0 / 2f64.powi(15), "{x}");
        assert!((at - 0.5).abs() <= 4.0 / 2f64.powi(15), "{at}");
    }

    #[test]
    fn the_built_in_file_parses_to_finite_values() {
        let f = super::fitted();
        assert!(f.clinical.motion_rms_mm.is_finite() && f.clinical.motion_rms_mm >= 0.0);
        assert!(
            f.phantom.wander_per_m_sqrt_m.is_finite() && f.clinical.wander_per_m_sqrt_m.is_finite()
        );
    }
}
