//! Neighbour search through the tree: every particle within a radius of a point,
//! opening only the cells whose bounding box comes within that radius.

use super::{Tree, NONE};
use glam::DVec3;

/// Calls `f(k, r²)` for every tree position k whose particle lies within `radius`
/// of `x` (open boundaries).
pub fn for_each_within(tree: &Tree, x: DVec3, radius: f64, mut f: impl FnMut(usize, f64)) {
    let r2max = radius * radius;
    let nodes = &tree.nodes;
    let mut n = 0usize;
    while n < nodes.len() {
        let node = &nodes[n];
        let d = (node.lo - x).max(DVec3::ZERO).max(x - node.hi);
        if d.length_squared() > r2max {
            n = node.next as usize;
        } else if node.child == NONE {
            for k in node.first as usize..(node.first + node.count) as usize {
                let r2 = (tree.pos[k] - x).length_squared();
                if r2 < r2max {
                    f(k, r2);
                }
            }
            n = node.next as usize;
        } else {
            n = node.child as usize;
        }
    }
}
