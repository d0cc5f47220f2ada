//! `[hydro]`: the SPH parameters.

use super::check::*;
use super::ConfigError;
use crate::core::hydro::sph::{self as hydro, HydroParams};
use serde::{Deserialize, Serialize};

/// `[hydro]`: SPH accuracy knobs (seed ch. 3 §3.2.2).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HydroConfig {
    /// Neighbour number: the kernel holds N_ngb initial gas-particle masses (default 50), in [8, 500].
    pub neighbours: f64,
    /// Adiabatic index γ (default 5/3), in (1, 3].
    pub gamma: f64,
    /// Monaghan viscosity α (default 0.8), in [0, 5].
    pub viscosity_alpha: f64,
    /// Balsara switch against shear viscosity (default true).
    pub balsara: bool,
    /// Courant factor C of Δt = C h / max v_sig, h the kernel support (default 0.3), in [0.01, 1].
    pub courant: f64,
    /// Relative tolerance on the kernel mass of the h iteration (default 1e-4), in [1e-10, 0.1].
    pub h_tolerance: f64,
    /// Largest smoothing length [kpc] (default 100).
    pub h_max_kpc: f64,
    /// Time-step limiter: neighbour bins differ by at most this many (default 2, a factor 4;
    /// Saitoh & Makino 2009); 0 switches the limiter off.
    pub limiter_bins: u8,
}

impl Default for HydroConfig {
    fn default() -> Self {
        let d = HydroParams::default();
        Self {
            neighbours: d.n_ngb,
            gamma: d.gamma,
            viscosity_alpha: d.alpha,
            balsara: d.balsara,
            courant: d.courant,
            h_tolerance: d.h_tolerance,
            h_max_kpc: 100.0,
            limiter_bins: 2,
        }
    }
}

impl HydroConfig {
    /// Checks `[hydro]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let h = self;
        number_in("hydro.neighbours", h.neighbours, 8.0, 500.0)?;
        check(
            h.gamma > 1.0 && h.gamma <= 3.0,
            "hydro.gamma",
            h.gamma,
            "a number in (1, 3]",
        )?;
        in_range(
            "hydro.viscosity_alpha",
            h.viscosity_alpha,
            hydro::VISCOSITY_ALPHA_RANGE,
        )?;
        in_range("hydro.courant", h.courant, hydro::COURANT_RANGE)?;
        number_in("hydro.h_tolerance", h.h_tolerance, 1e-10, 0.1)?;
        positive("hydro.h_max_kpc", h.h_max_kpc)?;
        int_in("hydro.limiter_bins", h.limiter_bins as usize, 0, 20)?;
        Ok(())
    }
}
