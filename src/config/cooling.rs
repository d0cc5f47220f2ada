//! `[cooling]`: the energy floor and the cooling options.

use super::check::*;
use super::ConfigError;
use serde::{Deserialize, Serialize};

/// `[cooling]`: radiative cooling (seed ch. 4 §3).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CoolingConfig {
    /// Temperature of the energy floor for atomic gas [K] (default 100, the seed's), in [1, 1e4].
    pub floor_k: f64,
    /// HD cooling with x_HD = 1e-5 x_H2 (default false, as in the seed's runs).
    pub hd: bool,
}

impl Default for CoolingConfig {
    fn default() -> Self {
        Self {
            floor_k: 100.0,
            hd: false,
        }
    }
}

impl CoolingConfig {
    /// Checks `[cooling]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        number_in("cooling.floor_k", self.floor_k, 1.0, 1e4)?;
        Ok(())
    }
}
