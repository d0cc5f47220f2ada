//! `[h2]`: the molecular fraction's parameters (the core's `H2Params`, checked here).

use super::check::*;
use super::ConfigError;
use crate::core::h2::{self, H2Params};

/// Checks `[h2]` (the core's [`H2Params`]).
pub(super) fn validate_h2(q: &H2Params) -> Result<(), ConfigError> {
    in_range("h2.uv_scale", q.uv_scale, h2::UV_SCALE_RANGE)?;
    number_in(
        "h2.fuv_luminosity_erg_s_msun",
        q.fuv_luminosity_erg_s_msun,
        0.0,
        1e40,
    )?;
    check(
        q.young_age_myr > 0.0 && q.young_age_myr <= 1e4,
        "h2.young_age_myr",
        q.young_age_myr,
        "a number in (0, 1e4]",
    )?;
    number_in("h2.t_max_k", q.t_max_k, 10.0, 1e9)?;
    check(
        q.opening_angle > 0.0 && q.opening_angle <= 1.2,
        "h2.opening_angle",
        q.opening_angle,
        "a number in (0, 1.2]",
    )?;
    Ok(())
}
