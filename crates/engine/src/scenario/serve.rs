//! `[serve]`: the robot server's defaults and the faults it injects.

use serde::Deserialize;

/// A fault `serve` injects: `startup` or `JOINT@SECONDS`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultSpec {
    /// START_UP answers "not ready".
    Startup,
    /// The joint's motor stops responding this many simulated seconds into a move.
    Hardware(crate::model::JointId, f64),
}

/// Parses a fault as the command line and `[serve] faults` write it.
pub fn parse_fault(s: &str) -> Result<FaultSpec, String> {
    if s == "startup" {
        return Ok(FaultSpec::Startup);
    }
    let (joint, after) = s
        .split_once('@')
        .ok_or_else(|| format!("'{s}': expected `startup` or JOINT@SECONDS, e.g. insertion@1.5"))?;
    let id = crate::model::JointId::ALL
        .into_iter()
        .find(|j| j.name() == joint)
        .ok_or_else(|| format!("'{joint}' is not a joint: translation, rotation or insertion"))?;
    let t: f64 = after
        .parse()
        .map_err(|_| format!("'{after}' is not a number of seconds"))?;
    if !(t.is_finite() && t >= 0.0) {
        return Err(format!(
            "the fault time must be a finite number of seconds >= 0, got {t}"
        ));
    }
    Ok(FaultSpec::Hardware(id, t))
}

/// `[serve]`: the robot server's defaults (the command line overrides them).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ServeSection {
    /// TCP port.
    pub port: u16,
    /// Simulated seconds per wall second.
    pub speed: f64,
    /// `CURRENT_POSITION` messages per wall second while moving.
    pub stream_hz: f64,
    /// Faults to inject: `startup`, `JOINT@SECONDS`.
    pub faults: Vec<String>,
}

impl Default for ServeSection {
    fn default() -> Self {
        Self {
            port: 18944,
            speed: 1.0,
            stream_hz: 10.0,
            faults: Vec::new(),
        }
    }
}
