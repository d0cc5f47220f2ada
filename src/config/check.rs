//! The checks every section's validation uses: a value out of its range
//! names its key and the allowed range (the core's checks of
//! [`crate::core::range`], as [`ConfigError::Invalid`]).

use super::ConfigError;
use crate::core::range::{self, Invalid, Range};

impl From<Invalid> for ConfigError {
    fn from(e: Invalid) -> Self {
        ConfigError::Invalid {
            key: e.key,
            value: e.value,
            allowed: e.allowed,
        }
    }
}

/// The error of `key` = `value` with what is `allowed`.
pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
    Invalid::new(key, value, allowed).into()
}

/// `Ok` when `ok`, else the error of `key` = `value` with what is `allowed`.
pub(crate) fn check(
    ok: bool,
    key: &str,
    value: impl std::fmt::Display,
    allowed: &str,
) -> Result<(), ConfigError> {
    Ok(range::check(ok, key, value, allowed)?)
}

/// An integer key in [lo, hi].
pub(crate) fn int_in(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    Ok(range::int_in(key, v, lo, hi)?)
}

/// A number key in the closed interval [lo, hi].
pub(crate) fn number_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    Ok(range::number_in(key, v, lo, hi)?)
}

/// A number key in a parameter's [`Range`].
pub(crate) fn in_range(key: &str, v: f64, r: Range) -> Result<(), ConfigError> {
    Ok(range::in_range(key, v, r)?)
}

/// A finite number key > 0.
pub(crate) fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    check(v.is_finite() && v > 0.0, key, v, "a finite number > 0")
}
