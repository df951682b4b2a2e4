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

#[cfg(test)]
mod tests {
    #[test]
    fn the_built_in_file_parses_to_finite_values() {
        let f = super::fitted();
        assert!(f.clinical.motion_rms_mm.is_finite() && f.clinical.motion_rms_mm >= 0.0);
        assert!(
            f.phantom.wander_per_m_sqrt_m.is_finite() && f.clinical.wander_per_m_sqrt_m.is_finite()
        );
    }
}
