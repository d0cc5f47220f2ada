//! `[gravity]`: the gravity model, softening and opening criterion.

use super::check::*;
use super::ConfigError;
use crate::core::gravity;
use serde::{Deserialize, Serialize};

/// `gravity.solver`: how forces are summed.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GravitySolver {
    /// Barnes–Hut octree (default).
    #[default]
    Tree,
    /// Direct summation, O(N²).
    Direct,
}

/// `gravity.opening`: the tree's opening criterion.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OpeningCriterion {
    /// l/d < θ (default).
    #[default]
    Geometric,
    /// GADGET's relative criterion on the force error.
    Relative,
}

/// `[gravity]`: solver and accuracy knobs.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GravityConfig {
    /// `"tree"` (default) or `"direct"`.
    pub solver: GravitySolver,
    /// `"geometric"` (default, l/d < θ) or `"relative"` (GADGET's criterion).
    pub opening: OpeningCriterion,
    /// Opening angle θ of the geometric criterion (default 0.7), in [0.05, 1.2].
    pub opening_angle: f64,
    /// Tolerance α of the relative criterion (default 0.0025), in (0, 0.1].
    pub relative_tolerance: f64,
    /// Plummer-equivalent softening ε [kpc] (default 0.01); the spline support is 2.8 ε.
    pub softening_kpc: f64,
    /// Largest number of particles in a gravity-tree leaf (default 32), in [1, 64].
    pub leaf_size: usize,
    /// Largest number of particles sharing one gravity walk (default 256), in
    /// [leaf_size, 4096].
    pub group_size: usize,
    /// Rebuild the gravity and gas trees once forces were computed on them for
    /// this fraction of their particles since the build, and refit them to the
    /// drifted positions at the other steps (GADGET-2's
    /// `TreeDomainUpdateFrequency`; default 0.1, in [0, 10]; 0 rebuilds every step).
    pub tree_rebuild_fraction: f64,
}

impl Default for GravityConfig {
    fn default() -> Self {
        Self {
            solver: GravitySolver::Tree,
            opening: OpeningCriterion::Geometric,
            opening_angle: 0.7,
            relative_tolerance: 0.0025,
            softening_kpc: 0.01,
            leaf_size: crate::core::tree::TreeShape::GRAVITY.leaf_size,
            group_size: crate::core::tree::TreeShape::GRAVITY.group_size,
            tree_rebuild_fraction: crate::core::tree::DEFAULT_REBUILD_FRACTION,
        }
    }
}

impl GravityConfig {
    /// Checks `[gravity]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let g = self;
        in_range(
            "gravity.opening_angle",
            g.opening_angle,
            gravity::OPENING_ANGLE_RANGE,
        )?;
        check(
            g.relative_tolerance > 0.0 && g.relative_tolerance <= 0.1,
            "gravity.relative_tolerance",
            g.relative_tolerance,
            "a number in (0, 0.1]",
        )?;
        positive("gravity.softening_kpc", g.softening_kpc)?;
        check(
            (1..=64).contains(&g.leaf_size),
            "gravity.leaf_size",
            g.leaf_size,
            "an integer in [1, 64]",
        )?;
        check(
            g.group_size >= g.leaf_size && g.group_size <= 4096,
            "gravity.group_size",
            g.group_size,
            "an integer in [gravity.leaf_size, 4096]",
        )?;
        in_range(
            "gravity.tree_rebuild_fraction",
            g.tree_rebuild_fraction,
            crate::core::tree::REBUILD_FRACTION_RANGE,
        )?;
        Ok(())
    }
}
