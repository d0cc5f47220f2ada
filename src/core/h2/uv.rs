//! The FUV flux of young stars at gas particles, summed through a tree like a
//! 1/r² force (seed ch. 4 §4): the tree of the young stars carries their
//! luminosity as its "mass", so each cell's monopole is the cell's luminosity
//! at its centre of light, accepted when its size over its distance is below θ.
//! Each target is softened by ε (flux L / 4π(r² + ε²)), so a star inside a gas
//! particle does not give it an infinite field.

use crate::core::tree::{Tree, TreeShape, NONE};
use glam::DVec3;
use std::f64::consts::PI;

/// Young stars as sources: positions [kpc] and luminosities [erg s⁻¹].
#[derive(Clone, Debug, Default)]
pub struct Sources {
    tree: Tree,
    theta: f64,
}

impl Sources {
    /// Builds the tree of sources, opened with angle `theta`.
    pub fn new(pos: &[DVec3], lum: &[f64], theta: f64) -> Self {
        let shape = TreeShape {
            leaf_size: 8,
            group_size: 8,
            ..TreeShape::default()
        };
        Self {
            tree: Tree::build(pos, lum, shape),
            theta,
        }
    }

    /// Number of sources.
    pub fn len(&self) -> usize {
        self.tree.len()
    }

    /// True without sources.
    pub fn is_empty(&self) -> bool {
        self.tree.is_empty()
    }

    /// Total luminosity [erg s⁻¹].
    pub fn total(&self) -> f64 {
        self.tree.nodes.first().map_or(0.0, |n| n.mass)
    }

    /// Flux at `x` [erg s⁻¹ kpc⁻²] with softening `eps` [kpc], through the tree.
    pub fn flux_at(&self, x: DVec3, eps: f64) -> f64 {
        let t = &self.tree;
        let e2 = eps * eps;
        let mut sum = 0.0;
        let mut k = 0usize;
        // The walk's one-cache-line cells; the full node only for a leaf's range.
        while k < t.walk.len() {
            let n = &t.walk[k];
            let d2 = (n.com - x).length_squared();
            let far = d2 > n.rmax * n.rmax && n.size * n.size < self.theta * self.theta * d2;
            if far || n.child == NONE {
                if far {
                    sum += n.mass / (d2 + e2);
                } else {
                    let leaf = &t.nodes[k];
                    let r = leaf.first as usize..(leaf.first + leaf.count) as usize;
                    for (p, l) in t.pos[r.clone()].iter().zip(&t.mass[r]) {
                        sum += l / ((*p - x).length_squared() + e2);
                    }
                }
                k = n.next as usize;
            } else {
                k = n.child as usize;
            }
        }
        sum / (4.0 * PI)
    }

    /// The same flux by direct summation over every source (the reference).
    pub fn flux_direct(&self, x: DVec3, eps: f64) -> f64 {
        let t = &self.tree;
        let s: f64 = t
            .pos
            .iter()
            .zip(&t.mass)
            .map(|(p, l)| l / ((*p - x).length_squared() + eps * eps))
            .sum();
        s / (4.0 * PI)
    }
}
