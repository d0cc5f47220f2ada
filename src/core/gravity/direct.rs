//! O(N²) direct summation with the same spline softening: the reference that the
//! tree is measured against, and a solver in its own right for small N.

use super::softening::spline_factors;
use crate::core::units::G;
use glam::DVec3;
use rayon::prelude::*;

/// Acceleration [internal] and potential [(km/s)²] at each of `targets` (particle
/// indices) from all the sources, by direct summation in f64. A source at zero
/// distance (the target itself) is skipped.
pub fn direct_sum(
    pos: &[DVec3],
    mass: &[f64],
    targets: &[usize],
    support_h: f64,
) -> Vec<(DVec3, f64)> {
    targets
        .par_iter()
        .map(|&i| direct_at(pos, mass, pos[i], support_h))
        .collect()
}

/// Acceleration and potential at point `x` from all sources, skipping any source
/// exactly at `x`.
pub fn direct_at(pos: &[DVec3], mass: &[f64], x: DVec3, support_h: f64) -> (DVec3, f64) {
    let mut acc = DVec3::ZERO;
    let mut pot = 0.0;
    for (p, &m) in pos.iter().zip(mass) {
        let d = x - *p;
        let r2 = d.length_squared();
        if r2 == 0.0 {
            continue;
        }
        let (g, ph) = spline_factors(r2.sqrt(), support_h);
        acc -= d * (m * g);
        pot -= m * ph;
    }
    (acc * G, pot * G)
}
