//! Allowed ranges of parameters, written once: next to the parameter structs
//! they bound, and used by the scene-file validation, the run-time parameter
//! table and the ROS 2 parameter descriptors alike.

/// A closed interval [min, max] of allowed values (in the parameter's own unit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
}

impl Range {
    /// [min, max].
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    /// True for a finite `v` in [min, max].
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && v >= self.min && v <= self.max
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}, {}]", self.min, self.max)
    }
}

/// A value outside its allowed range, as a scene-file check reports it: the
/// key, the value given and what is allowed (the config layer's
/// `ConfigError::Invalid`).
#[derive(Clone, Debug, PartialEq)]
pub struct Invalid {
    /// Dotted key path (`feedback.efficiency`).
    pub key: String,
    /// The value given.
    pub value: String,
    /// The allowed values.
    pub allowed: String,
}

impl Invalid {
    /// `key` = `value` refused, with what is `allowed`.
    pub fn new(key: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// `Ok` when `ok`, else the [`Invalid`] of `key` = `value` with what is `allowed`.
pub fn check(
    ok: bool,
    key: &str,
    value: impl std::fmt::Display,
    allowed: &str,
) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err(Invalid::new(key, value, allowed))
    }
}

/// An integer key in [lo, hi].
pub fn int_in(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), Invalid> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("an integer in [{lo}, {hi}]"),
    )
}

/// A number key in the closed interval [lo, hi].
pub fn number_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), Invalid> {
    check(
        (lo..=hi).contains(&v),
        key,
        v,
        &format!("a number in [{lo}, {hi}]"),
    )
}

/// A number key in a parameter's [`Range`].
pub fn in_range(key: &str, v: f64, r: Range) -> Result<(), Invalid> {
    check(r.contains(v), key, v, &format!("a number in {r}"))
}
