//! The simulated volume: open (galaxies) or a periodic box (hydro test boxes).
//!
//! In a periodic box positions are kept in [0, L) on each axis and a neighbour is
//! found through the nearest of its images; every search radius must stay below
//! half the smallest side so that no particle is seen twice.

use glam::DVec3;

/// Boundary conditions of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Boundary {
    /// Open boundaries: nothing wraps.
    #[default]
    Open,
    /// A periodic box [0, L_x) × [0, L_y) × [0, L_z).
    Periodic {
        /// Box sides [kpc].
        size: DVec3,
    },
}

/// Up to eight shifted copies of a query point (itself first).
#[derive(Clone, Copy, Debug)]
pub struct Images {
    shifts: [DVec3; 8],
    len: usize,
}

impl Images {
    /// The shifted points.
    pub fn as_slice(&self) -> &[DVec3] {
        &self.shifts[..self.len]
    }
}

impl Boundary {
    /// Brings a position back into the box (no-op for open boundaries).
    #[inline]
    pub fn wrap(&self, x: DVec3) -> DVec3 {
        match self {
            Boundary::Open => x,
            Boundary::Periodic { size } => {
                let mut y = x - *size * (x / *size).floor();
                // Rounding can land exactly on L; keep the half-open interval.
                for a in 0..3 {
                    if y[a] >= size[a] {
                        y[a] -= size[a];
                    }
                }
                y
            }
        }
    }

    /// The separation a − b through the nearest image.
    #[inline]
    pub fn separation(&self, a: DVec3, b: DVec3) -> DVec3 {
        let d = a - b;
        match self {
            Boundary::Open => d,
            Boundary::Periodic { size } => d - *size * (d / *size).round(),
        }
    }

    /// Largest search radius the box allows [kpc] (infinite when open).
    pub fn max_radius(&self) -> f64 {
        match self {
            Boundary::Open => f64::INFINITY,
            Boundary::Periodic { size } => 0.5 * size.min_element(),
        }
    }

    /// The copies of `x` (itself, and its images across the faces it is within
    /// `reach` of) that a search within `reach` must start from.
    pub fn images(&self, x: DVec3, reach: f64) -> Images {
        let mut out = Images {
            shifts: [x; 8],
            len: 1,
        };
        if let Boundary::Periodic { size } = self {
            for a in 0..3 {
                let shift = if x[a] < reach {
                    size[a]
                } else if x[a] > size[a] - reach {
                    -size[a]
                } else {
                    continue;
                };
                for k in 0..out.len {
                    let mut y = out.shifts[k];
                    y[a] += shift;
                    out.shifts[out.len + k] = y;
                }
                out.len *= 2;
            }
        }
        out
    }

    /// Writes into `out` the shifts (zero first) of the box [lo, hi] whose
    /// images a search within `reach` from any of its points must cover: per
    /// axis none, +L, −L or both. The shifts of each point's own
    /// [`Boundary::images`] are among them and in the same order (each axis
    /// appends the shifts it adds after those before), so a walk from the
    /// box image by image finds what each point's walks find, in their order.
    pub fn box_shifts(&self, lo: DVec3, hi: DVec3, reach: f64, out: &mut Vec<DVec3>) {
        out.clear();
        out.push(DVec3::ZERO);
        if let Boundary::Periodic { size } = self {
            for a in 0..3 {
                let n = out.len();
                for (near, shift) in [
                    (lo[a] < reach, size[a]),
                    (hi[a] > size[a] - reach, -size[a]),
                ] {
                    if near {
                        for k in 0..n {
                            let mut t = out[k];
                            t[a] += shift;
                            out.push(t);
                        }
                    }
                }
            }
        }
    }

    /// Whether a search from `x` within `reach` goes through the image
    /// shifted by `s` (one of [`Boundary::box_shifts`]): the test of
    /// [`Boundary::images`], axis by axis.
    #[inline]
    pub fn takes_shift(&self, x: DVec3, reach: f64, s: DVec3) -> bool {
        match self {
            Boundary::Open => true,
            Boundary::Periodic { size } => (0..3).all(|a| {
                if s[a] > 0.0 {
                    x[a] < reach
                } else if s[a] < 0.0 {
                    x[a] >= reach && x[a] > size[a] - reach
                } else {
                    true
                }
            }),
        }
    }

    /// Volume of the box [kpc³] (infinite when open).
    pub fn volume(&self) -> f64 {
        match self {
            Boundary::Open => f64::INFINITY,
            Boundary::Periodic { size } => size.x * size.y * size.z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wrapping, nearest-image separations and the images near a corner.
    #[test]
    fn periodic_box_wraps_and_images() {
        let b = Boundary::Periodic {
            size: DVec3::new(1.0, 2.0, 4.0),
        };
        let w = b.wrap(DVec3::new(-0.25, 2.5, 9.0));
        assert!((w - DVec3::new(0.75, 0.5, 1.0)).length() < 1e-15);
        let d = b.separation(DVec3::new(0.95, 0.1, 3.9), DVec3::new(0.05, 1.9, 0.1));
        assert!((d - DVec3::new(-0.1, 0.2, -0.2)).length() < 1e-12);
        let im = b.images(DVec3::new(0.05, 1.0, 3.95), 0.1);
        assert_eq!(im.as_slice().len(), 4);
        let corner = DVec3::new(1.05, 1.0, -0.05);
        assert!(im.as_slice().iter().any(|y| (*y - corner).length() < 1e-12));
        assert_eq!(Boundary::Open.images(DVec3::ZERO, 1.0).as_slice().len(), 1);
    }
}
