//! `[branch]`: the variants forked from a run and when.

use super::check::*;
use super::ConfigError;
use serde::{Deserialize, Serialize};

/// The variant of a branched run that continues the run as it was (no
/// overrides): its folder, its line in the recordings' plots.
pub const BASE_VARIANT: &str = "base";

/// `[branch]`: fork the run at one time into `base` and variants, as
/// `baryon run --branch-at-myr T --variant ...` does (the command line wins).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BranchConfig {
    /// Simulated time of the fork [Myr] (none: no fork).
    pub at_myr: Option<f64>,
    /// The variants, each `[NAME:]KEY=VALUE[,KEY=VALUE...]` (run-time physics
    /// parameters and module switches `h2 = on|off`, ...).
    pub variants: Vec<String>,
    /// The variants side by side on `/baryon/comparison` and in
    /// `comparison.csv` every this much simulated time [Myr] (default 1), in (0, 1e5].
    pub compare_every_myr: f64,
}

impl Default for BranchConfig {
    fn default() -> Self {
        Self {
            at_myr: None,
            variants: Vec::new(),
            compare_every_myr: 1.0,
        }
    }
}

impl BranchConfig {
    /// Checks `[branch]`: a time ≥ 0 with at least one variant, or neither.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(t) = self.at_myr {
            check(
                t.is_finite() && t >= 0.0,
                "branch.at_myr",
                t,
                "a time >= 0 [Myr]",
            )?;
        }
        check(
            self.compare_every_myr > 0.0 && self.compare_every_myr <= 1e5,
            "branch.compare_every_myr",
            self.compare_every_myr,
            "a time in (0, 1e5] [Myr]",
        )?;
        check(
            self.at_myr.is_some() != self.variants.is_empty(),
            "branch.variants",
            format!("{:?}", self.variants),
            "at least one variant with branch.at_myr, none without it",
        )
    }
}
