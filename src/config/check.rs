//! The checks every section's validation uses: a value out of its range
//! names its key and the allowed range.

use super::ConfigError;
use crate::core::range::Range;

pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

pub(crate) fn check(
    ok: bool,
    key: &str,
    value: impl std::fmt::Display,
    allowed: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(key, value, allowed))
    }
}

/// An integer key in [lo, hi].
pub(crate) fn int_in(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("an integer in [{lo}, {hi}]"),
    )
}

/// A number key in the closed interval [lo, hi].
pub(crate) fn number_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("a number in [{lo}, {hi}]"),
    )
}

/// A number key in a parameter's [`Range`].
pub(crate) fn in_range(key: &str, v: f64, r: Range) -> Result<(), ConfigError> {
    check(r.contains(v), key, v, &format!("a number in {r}"))
}

pub(crate) fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    check(v.is_finite() && v > 0.0, key, v, "a finite number > 0")
}
