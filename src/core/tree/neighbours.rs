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

/// The candidates that one search box shares among its points (open
/// boundaries): every tree position in a leaf whose bounding box comes closer
/// to the box [lo, hi] than `reach(node)`, appended to `out` in the
/// depth-first order of the per-point walks. When `reach(n)` is at least the
/// per-point reach for every point of the box, the candidates filtered by a
/// point's own radius are exactly, and in the same order, what that point's
/// own walk finds (what a walk skips lies beyond its radius), so searches from
/// a group of points walk the tree once.
pub fn candidates_near_box(
    tree: &Tree,
    lo: DVec3,
    hi: DVec3,
    reach: impl Fn(usize) -> f64,
    out: &mut Vec<u32>,
) {
    walk(tree, lo, hi, reach, |k| out.push(k as u32));
}

/// [`for_each_pair`] over shared candidates from [`candidates_near_box`] with
/// `reach(n) = max(h_box, hmax[n])`, `h_box` at least `h[i]` and i in the box
/// (open boundaries): the same pairs in the same order.
pub fn for_each_pair_among(
    tree: &Tree,
    candidates: &[u32],
    h: &[f64],
    i: usize,
    mut f: impl FnMut(usize, DVec3, f64),
) {
    let hi = h[i];
    let x = tree.pos[i];
    for &j in candidates {
        let j = j as usize;
        let rij = x - tree.pos[j];
        let r2 = rij.length_squared();
        let hij = hi.max(h[j]);
        if r2 < hij * hij && r2 > 0.0 {
            f(j, rij, r2.sqrt());
        }
    }
}

/// Stackless depth-first walk: visits every particle of every leaf whose bounding
/// box comes closer to the box [lo, hi] (a point when lo = hi) than `reach(node)`.
#[inline]
fn walk(
    tree: &Tree,
    lo: DVec3,
    hi: DVec3,
    reach: impl Fn(usize) -> f64,
    mut visit: impl FnMut(usize),
) {
    let nodes = &tree.nodes;
    let mut n = 0usize;
    while n < nodes.len() {
        let node = &nodes[n];
        let d = (node.lo - hi).max(DVec3::ZERO).max(lo - node.hi);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::tree::TreeShape;
    use rand::{Rng, SeedableRng};

    /// Candidates shared by a group's box give every target of the group the
    /// same pairs, in the same order, as its own walk (so the SPH sums stay
    /// bit-identical), and the same neighbours within a radius.
    #[test]
    fn shared_candidates_equal_per_target_walks() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let n = 4000;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(rng.random(), rng.random(), rng.random::<f64>() * 0.2))
            .collect();
        let mass = vec![1.0; n];
        let tree = Tree::build(&pos, &mass, TreeShape::default());
        let h: Vec<f64> = (0..n).map(|_| rng.random_range(0.02..0.12)).collect();
        let hmax: Vec<f64> = tree
            .nodes
            .iter()
            .map(|nd| {
                h[nd.first as usize..(nd.first + nd.count) as usize]
                    .iter()
                    .copied()
                    .fold(0.0, f64::max)
            })
            .collect();
        let open = Boundary::Open;
        let mut cands = Vec::new();
        let mut checked = 0;
        for &g in tree.groups.iter().step_by(7) {
            let node = &tree.nodes[g as usize];
            let mine = node.first as usize..(node.first + node.count) as usize;
            let h_box = h[mine.clone()].iter().copied().fold(0.0, f64::max);
            cands.clear();
            candidates_near_box(&tree, node.lo, node.hi, |m| h_box.max(hmax[m]), &mut cands);
            for i in mine.clone() {
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for_each_pair(&tree, &open, &hmax, &h, i, |j, d, r| a.push((j, d, r)));
                for_each_pair_among(&tree, &cands, &h, i, |j, d, r| b.push((j, d, r)));
                assert!(!a.is_empty());
                assert_eq!(a, b);
                checked += 1;
            }
            let radius = 0.1;
            cands.clear();
            candidates_near_box(&tree, node.lo, node.hi, |_| radius, &mut cands);
            for i in mine {
                let x = tree.pos[i];
                let mut a = Vec::new();
                for_each_within_in(&tree, &open, x, radius, |k, _, r2| a.push((k, r2)));
                let b: Vec<(usize, f64)> = cands
                    .iter()
                    .map(|&k| (k as usize, (x - tree.pos[k as usize]).length_squared()))
                    .filter(|&(_, r2)| r2 < radius * radius)
                    .collect();
                assert_eq!(a, b);
            }
        }
        assert!(checked > 100);
    }
}
