//! `[time]`: the end time, longest step and accuracy of the integrator.

use super::check::*;
use super::ConfigError;
use serde::{Deserialize, Serialize};

/// `[time]`: integration accuracy and run length.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Simulated time at which the run stops [Myr] (default 100).
    pub end_myr: f64,
    /// Longest time step [Myr] (default 1).
    pub max_dt_myr: f64,
    /// η of Δt = sqrt(2 η ε / |a|) (default 0.025, GADGET's).
    pub eta: f64,
    /// Reorder particles along the Morton curve every this many steps (default 64; 0 never).
    pub reorder_every: u64,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            end_myr: 100.0,
            max_dt_myr: 1.0,
            eta: 0.025,
            reorder_every: 64,
        }
    }
}

impl TimeConfig {
    /// Checks `[time]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let t = self;
        positive("time.end_myr", t.end_myr)?;
        positive("time.max_dt_myr", t.max_dt_myr)?;
        check(
            t.eta > 0.0 && t.eta <= 10.0,
            "time.eta",
            t.eta,
            "a number in (0, 10]",
        )?;
        Ok(())
    }
}
