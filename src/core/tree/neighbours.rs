//! Neighbour search through the tree: every particle within a radius of a point,
//! opening only the cells whose bounding box comes within that radius, in an
//! open volume or through the images of a periodic box.

use super::{Tree, NONE};
use crate::core::space::Boundary;
use glam::DVec3;

/// Calls `f(k, x − x_k, r²)` for every tree position k within `radius` of `x`,
/// the separation taken through the nearest periodic image.
pub fn for_each_within_in(
    tree: &Tree,
    boundary: &Boundary,
    x: DVec3,
    radius: f64,
    mut f: impl FnMut(usize, DVec3, f64),
) {
    let r2max = radius * radius;
    for &y in boundary.images(x, radius).as_slice() {
        walk(
            tree,
            y,
            |_| radius,
            |k| {
                let d = y - tree.pos[k];
                let r2 = d.length_squared();
                if r2 < r2max {
                    f(k, d, r2);
                }
            },
        );
    }
}

/// Calls `f(j, x_i − x_j, r)` for every j ≠ i with 0 < r < max(h_i, h_j): the
/// symmetric neighbour set of SPH pair forces. `hmax` is each cell's largest h
/// and `h` the tree-order smoothing lengths.
pub fn for_each_pair(
    tree: &Tree,
    boundary: &Boundary,
    hmax: &[f64],
    h: &[f64],
    i: usize,
    mut f: impl FnMut(usize, DVec3, f64),
) {
    let hi = h[i];
    let reach = hi.max(hmax.first().copied().unwrap_or(0.0));
    for &y in boundary.images(tree.pos[i], reach).as_slice() {
        walk(
            tree,
            y,
            |n| hi.max(hmax[n]),
            |j| {
                let rij = y - tree.pos[j];
                let r2 = rij.length_squared();
                let hij = hi.max(h[j]);
                // Coincident particles exert no pair force (the kernel gradient is zero there).
                if r2 < hij * hij && r2 > 0.0 {
                    f(j, rij, r2.sqrt());
                }
            },
        );
    }
}

/// Stackless depth-first walk: visits every particle of every leaf whose bounding
/// box comes closer to `x` than `reach(node)`.
#[inline]
fn walk(tree: &Tree, x: DVec3, reach: impl Fn(usize) -> f64, mut visit: impl FnMut(usize)) {
    let nodes = &tree.nodes;
    let mut n = 0usize;
    while n < nodes.len() {
        let node = &nodes[n];
        let d = (node.lo - x).max(DVec3::ZERO).max(x - node.hi);
        let r = reach(n);
        if d.length_squared() >= r * r {
            n = node.next as usize;
        } else if node.child == NONE {
            for k in node.first as usize..(node.first + node.count) as usize {
                visit(k);
            }
            n = node.next as usize;
        } else {
            n = node.child as usize;
        }
    }
}
