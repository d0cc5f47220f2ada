//! `[star_formation]`: the threshold, efficiency and mass of the stochastic rule.

use super::check::*;
use super::ConfigError;
use crate::core::star_formation::{self, SfParams};
use serde::{Deserialize, Serialize};

/// `[star_formation]`: stochastic star formation (seed ch. 4 §5).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StarFormationConfig {
    /// Efficiency per free-fall time c* (default 0.1), in [0, 1].
    pub efficiency: f64,
    /// Density threshold n_H,min [cm⁻³] (default 0.1), in [1e-3, 1e6].
    pub threshold_nh_cm3: f64,
    /// Largest temperature of star-forming gas [K] (default 3e4), in [10, 1e9].
    pub t_max_k: f64,
    /// Star particles spawned per gas particle N_g→* (default 4), in [1, 64].
    pub stars_per_gas: u32,
    /// Only gas in a converging flow (∇·v < 0) forms stars (default true, the seed's criterion).
    pub converging_flow: bool,
}

impl Default for StarFormationConfig {
    fn default() -> Self {
        let d = SfParams::default();
        Self {
            efficiency: d.efficiency,
            threshold_nh_cm3: d.threshold_nh_cm3,
            t_max_k: d.t_max_k,
            stars_per_gas: d.stars_per_gas,
            converging_flow: d.converging_flow,
        }
    }
}

impl StarFormationConfig {
    /// Checks `[star_formation]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = self;
        in_range(
            "star_formation.efficiency",
            c.efficiency,
            star_formation::EFFICIENCY_RANGE,
        )?;
        in_range(
            "star_formation.threshold_nh_cm3",
            c.threshold_nh_cm3,
            star_formation::THRESHOLD_NH_CM3_RANGE,
        )?;
        number_in("star_formation.t_max_k", c.t_max_k, 10.0, 1e9)?;
        int_in(
            "star_formation.stars_per_gas",
            c.stars_per_gas as usize,
            1,
            64,
        )?;
        Ok(())
    }
}
