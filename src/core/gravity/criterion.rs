//! The opening criterion of the tree walks: which cells act on a group as
//! multipoles, as softened multipoles, or are opened. A cell is accepted as a
//! multipole for the whole group when its centre of mass is farther than
//! `rmax + h` from the group's bounding box (so the multipole series converges
//! and every pair is beyond the softening) and the opening criterion holds:
//! geometric `l < θ d`, or GADGET's relative criterion `G M l² / d⁴ ≤ α |a_old|`
//! with the group's smallest old acceleration.

use super::local::{LOCAL_ERROR_SHARE, LOCAL_REACH};
use crate::core::tree::WalkNode;
use crate::core::units::G;
use glam::DVec3;

/// How cells are accepted as multipoles.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Opening {
    /// Barnes–Hut: accept when the cell size over its distance is below θ.
    Geometric {
        /// Opening angle θ (dimensionless).
        theta: f64,
    },
    /// GADGET's relative criterion: accept when the estimated quadrupole-order error
    /// G M l²/d⁴ is below α times the particle's old acceleration; falls back to the
    /// geometric θ where no old acceleration is known.
    Relative {
        /// Tolerated relative force error α (dimensionless).
        alpha: f64,
        /// Opening angle used where the old acceleration is unknown (zero).
        theta_fallback: f64,
    },
}

impl Opening {
    /// Sets θ: the geometric criterion's angle, or the relative criterion's fallback.
    pub fn set_theta(&mut self, theta: f64) {
        match self {
            Opening::Geometric { theta: t } => *t = theta,
            Opening::Relative { theta_fallback, .. } => *theta_fallback = theta,
        }
    }
}

/// A cell turned down by the opening criterion may still act through its
/// softened multipole when the group box lies beyond this many times its
/// `rmax` (squared here). At 2 rmax the relaxed 3 × 40 000 galaxy keeps its
/// err_p99 (1.72e-3 against 1.69e-3) with 12% fewer interactions and a 3–9%
/// faster gravity pass; at 1 rmax p99 grows to 2.4e-3
/// (`reports/bench/history/throughput-sessions-7-29.md`, session 22).
pub(crate) const SOFT_REACH2: f64 = 4.0;

/// Squared distance from point `p` to the box [lo, hi] (zero inside).
#[inline]
pub(crate) fn point_box_distance2(p: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let d = (lo - p).max(DVec3::ZERO).max(p - hi);
    d.length_squared()
}

/// Distance between boxes [alo, ahi] and [blo, bhi] (zero when they overlap).
#[inline]
pub(crate) fn box_box_distance(alo: DVec3, ahi: DVec3, blo: DVec3, bhi: DVec3) -> f64 {
    let d = (alo - bhi).max(DVec3::ZERO).max(blo - ahi);
    d.length()
}

/// The opening criterion of one walk level, in squared form (no square root
/// per visited cell).
#[derive(Clone, Copy)]
pub(crate) struct Criterion {
    /// θ² of the geometric criterion (0 for the relative one).
    pub(crate) theta2: f64,
    /// α |a|_min / G of the relative criterion (`None`: geometric).
    pub(crate) relative: Option<f64>,
    /// The softening support h [kpc].
    pub(crate) h: f64,
}

impl Criterion {
    /// The criterion for targets whose smallest old acceleration is `amin`.
    pub(crate) fn new(opening: Opening, amin: f64, h: f64) -> Self {
        match opening {
            Opening::Geometric { theta } => Self {
                theta2: theta * theta,
                relative: None,
                h,
            },
            // Without an old acceleration the relative criterion has no scale: use θ.
            Opening::Relative { theta_fallback, .. } if !(amin > 0.0 && amin.is_finite()) => Self {
                theta2: theta_fallback * theta_fallback,
                relative: None,
                h,
            },
            Opening::Relative { alpha, .. } => Self {
                theta2: 0.0,
                relative: Some(alpha * amin / G),
                h,
            },
        }
    }

    /// True when cell `w` may act as a multipole on every point of [lo, hi]:
    /// its centre of mass beyond `rmax + h` from the box (the series converges,
    /// no pair inside the softening) and the opening criterion met. Whatever
    /// is accepted for a box is accepted for every box inside it.
    #[inline(always)]
    pub(crate) fn accepts(&self, w: &WalkNode, lo: DVec3, hi: DVec3) -> bool {
        self.take(w, lo, hi) == Take::Cell
    }

    /// How cell `w` acts on every point of [lo, hi] in a walk that may go
    /// on into its children: as a multipole when the opening criterion is
    /// met and its centre of mass lies beyond `rmax + h` of the box (what
    /// [`Criterion::accepts`] asks); else, when the criterion is met and the box lies
    /// beyond 2 `rmax` of its centre of mass (no point within twice the
    /// cell's sphere), through the softened kernel's multipole (monopole,
    /// quadrupole and second moment: the softened potential is smoother than
    /// 1/r, so its series' error is no larger than the Newtonian one the
    /// criterion bounds); else opened. What is taken for a box is taken for
    /// every box inside it.
    #[inline(always)]
    pub(crate) fn take(&self, w: &WalkNode, lo: DVec3, hi: DVec3) -> Take {
        let d2 = point_box_distance2(w.com, lo, hi);
        let met = match self.relative {
            None => w.size * w.size < self.theta2 * d2,
            Some(scale) => w.mass * w.size * w.size <= scale * d2 * d2,
        };
        let reach = w.rmax + self.h;
        if !met {
            Take::Open
        } else if d2 > reach * reach {
            Take::Cell
        } else if d2 > SOFT_REACH2 * w.rmax * w.rmax {
            Take::Soft
        } else {
            Take::Open
        }
    }

    /// True when a cell (mass `m`) accepted for a box of half-diagonal
    /// `half` [kpc], its centre of mass at squared distance `d2` from the
    /// box's centre, may join the box's local expansion
    /// ([`super::local`]): at least [`LOCAL_REACH`] half-diagonals away,
    /// and the expansion's truncation, at most ~4 m R³/d⁵ (R = `half`),
    /// within [`LOCAL_ERROR_SHARE`] of what the criterion allows a cell:
    /// α |a|min / G for the relative one, θ³ m/d² for the geometric one
    /// (a quadrupole cell's error at l/d = θ).
    #[inline]
    pub(crate) fn local(&self, m: f64, d2: f64, half: f64) -> bool {
        let reach = LOCAL_REACH * half;
        if d2 < reach * reach {
            return false;
        }
        let r3 = half * half * half;
        match self.relative {
            Some(scale) => 4.0 * m * r3 <= LOCAL_ERROR_SHARE * scale * d2 * d2 * d2.sqrt(),
            None => {
                let theta3 = self.theta2 * self.theta2.sqrt();
                4.0 * r3 <= LOCAL_ERROR_SHARE * theta3 * d2 * d2.sqrt()
            }
        }
    }
}

/// What a walk does with a cell ([`Criterion::take`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Take {
    /// Summed as a multipole.
    Cell,
    /// Summed as a softened multipole.
    Soft,
    /// Opened.
    Open,
}
