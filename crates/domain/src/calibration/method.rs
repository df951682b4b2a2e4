//! How a registration was made: the one name of a calibration method in
//! scenarios, studies, registration files, reports and recordings.

use serde::{Deserialize, Serialize};

/// A calibration method.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The course notes' six steps.
    Stepwise,
    /// Rigid least squares over every marker and pose.
    LeastSquares,
    /// A registration made elsewhere and given as a file (e.g. a Z-frame
    /// registration of the navigation software): the twin did not make it.
    Given,
}

impl Method {
    /// The methods the twin calibrates with from marker observations.
    pub const FROM_MARKERS: [Method; 2] = [Method::Stepwise, Method::LeastSquares];

    /// Its name in files and reports: `stepwise`, `least-squares`, `given`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Stepwise => "stepwise",
            Method::LeastSquares => "least-squares",
            Method::Given => "given",
        }
    }

    /// Its name in prose: `stepwise`, `least squares`, `given`.
    pub fn label(self) -> &'static str {
        match self {
            Method::Stepwise => "stepwise",
            Method::LeastSquares => "least squares",
            Method::Given => "given",
        }
    }

    /// Its name as a recording's entity path segment.
    pub fn entity(self) -> &'static str {
        match self {
            Method::Stepwise => "stepwise",
            Method::LeastSquares => "least_squares",
            Method::Given => "given",
        }
    }

    /// The method a registration file states: one of the names above; a
    /// file that names none, or another (a method the twin does not know),
    /// is a given registration.
    pub fn of_file(stated: Option<&str>) -> Self {
        match stated.map(str::trim) {
            Some("stepwise") => Method::Stepwise,
            Some("least-squares") => Method::LeastSquares,
            _ => Method::Given,
        }
    }
}
