//! Helpers shared by the integration tests.

use glam::DVec3;

/// The points of a `side`³ cubic lattice of spacing `dx` starting at the origin.
pub fn cubic_lattice(side: usize, dx: f64) -> Vec<DVec3> {
    let mut pos = Vec::with_capacity(side * side * side);
    for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                pos.push(DVec3::new(i as f64, j as f64, k as f64) * dx);
            }
        }
    }
    pos
}
