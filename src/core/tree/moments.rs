//! The cells' moments (monopole, quadrupole and second moment, eqs. 3.9–3.11)
//! and boxes, bottom-up over the subtrees of the super-groups in parallel;
//! the refit to moved particles (same cells, exact moments); the largest
//! smoothing length per cell.

use super::{super_parts, Moments, Node, Tree, WalkNode, NONE};
use glam::DVec3;
use rayon::prelude::*;

impl Tree {
    /// Moves the tree to new positions and masses of the same particles (same
    /// indices) without rebuilding it: the cells keep their particles, and
    /// every moment and bounding box is recomputed exactly from `pos` and
    /// `mass`. Walks on a refitted tree are as accurate as on a fresh one (the
    /// criteria read the true boxes); they only open more cells as the boxes
    /// of a stale partition grow and overlap (GADGET-2's dynamic tree update,
    /// with exact moments instead of drifted ones). O(N), no sort.
    pub fn refit(&mut self, pos: &[DVec3], mass: &[f64]) {
        assert_eq!(pos.len(), self.order.len(), "refit with other particles");
        assert_eq!(mass.len(), self.order.len(), "refit with other particles");
        let order = &self.order;
        self.pos.resize(order.len(), DVec3::ZERO);
        self.mass.resize(order.len(), 0.0);
        self.pos
            .par_iter_mut()
            .zip(self.mass.par_iter_mut())
            .zip(order.par_iter())
            .for_each(|((x, m), &i)| {
                *x = pos[i as usize];
                *m = mass[i as usize];
            });
        self.compute_moments();
    }

    /// Mass, centre of mass, quadrupole and bounding box of every cell, bottom-up
    /// (leaves from their particles, parents from children): each
    /// super-group's subtree in parallel, then the cells above them.
    pub(super) fn compute_moments(&mut self) {
        self.walk = match self.moments {
            Moments::Boxes => {
                self.bottom_up(combine_boxes);
                Vec::new()
            }
            Moments::Multipoles => {
                // Every leaf lies in a super-group: its moments come from its
                // particles.
                self.bottom_up(|nodes, base, i, pos, mass| {
                    if nodes[i].child == NONE {
                        leaf_moments(&mut nodes[i], pos, mass);
                    }
                    combine_children(nodes, base, i);
                });
                self.nodes
                    .par_iter()
                    .map(|n| WalkNode {
                        com: n.com,
                        mass: n.mass,
                        size: n.size,
                        rmax: n.rmax,
                        child: n.child,
                        next: n.next,
                    })
                    .collect()
            }
        };
    }

    /// Calls `one(nodes, base, i, pos, mass)` for every cell i, children
    /// before parents: within each super-group's subtree in parallel (the
    /// subtrees are disjoint ranges of the depth-first array, `nodes` the
    /// part from cell `base` on), then for the few cells above them.
    pub(super) fn bottom_up(
        &mut self,
        one: impl Fn(&mut [Node], usize, usize, &[DVec3], &[f64]) + Sync,
    ) {
        let (pos, mass) = (&self.pos, &self.mass);
        let ends = self.super_ends();
        let (parts, above) = super_parts(&self.supers, &ends, &mut self.nodes);
        parts.into_par_iter().for_each(|(base, nodes)| {
            for i in (0..nodes.len()).rev() {
                one(nodes, base, i, pos, mass);
            }
        });
        for &i in above.iter().rev() {
            one(&mut self.nodes, 0, i, pos, mass);
        }
    }
}
/// Mass, centre of mass, quadrupole and box of a leaf from its particles
/// (tree-order `pos`, `mass`).
pub(super) fn leaf_moments(node: &mut Node, pos: &[DVec3], mass: &[f64]) {
    let r = node.first as usize..(node.first + node.count) as usize;
    let mut m = 0.0;
    let mut mx = DVec3::ZERO;
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for k in r.clone() {
        m += mass[k];
        mx += pos[k] * mass[k];
        lo = lo.min(pos[k]);
        hi = hi.max(pos[k]);
    }
    let com = if m > 0.0 { mx / m } else { 0.5 * (lo + hi) };
    let (mut q, mut spread) = ([0.0; 6], 0.0);
    for k in r {
        add_point_quadrupole(&mut q, pos[k] - com, mass[k]);
        spread += mass[k] * (pos[k] - com).length_squared();
    }
    node.mass = m;
    node.com = com;
    node.quad = q;
    node.spread = spread;
    node.lo = lo;
    node.hi = hi;
}

/// Completes cell `i` of `nodes` (a slice of the node array that starts at
/// node `base` and holds the cell's subtree): an internal cell's moments and
/// box from its children's, then, for every cell, its size and `rmax`.
pub(super) fn combine_children(nodes: &mut [Node], base: usize, i: usize) {
    if nodes[i].child != NONE {
        let mut m = 0.0;
        let mut mx = DVec3::ZERO;
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let end = nodes[i].next as usize - base;
        let mut c = nodes[i].child as usize - base;
        while c < end {
            let ch = &nodes[c];
            m += ch.mass;
            mx += ch.com * ch.mass;
            lo = lo.min(ch.lo);
            hi = hi.max(ch.hi);
            c = ch.next as usize - base;
        }
        let com = if m > 0.0 { mx / m } else { 0.5 * (lo + hi) };
        let (mut q, mut spread) = ([0.0; 6], 0.0);
        let mut c = nodes[i].child as usize - base;
        while c < end {
            let ch = &nodes[c];
            for (a, b) in q.iter_mut().zip(ch.quad) {
                *a += b;
            }
            add_point_quadrupole(&mut q, ch.com - com, ch.mass);
            // Parallel axes: the child's own spread plus its centre's.
            spread += ch.spread + ch.mass * (ch.com - com).length_squared();
            c = ch.next as usize - base;
        }
        let node = &mut nodes[i];
        node.mass = m;
        node.com = com;
        node.quad = q;
        node.spread = spread;
        node.lo = lo;
        node.hi = hi;
    }
    let node = &mut nodes[i];
    node.size = (node.hi - node.lo).max_element();
    let far = DVec3::new(
        (node.com.x - node.lo.x).max(node.hi.x - node.com.x),
        (node.com.y - node.lo.y).max(node.hi.y - node.com.y),
        (node.com.z - node.lo.z).max(node.hi.z - node.com.z),
    );
    node.rmax = far.length();
}

/// Mass and bounding box of cell i (nodes from `base` on) from its particles
/// or its children (which follow it in depth-first order), the centre of
/// mass at the box's centre: [`Moments::Boxes`].
pub(super) fn combine_boxes(
    nodes: &mut [Node],
    base: usize,
    i: usize,
    pos: &[DVec3],
    mass: &[f64],
) {
    let mut m = 0.0;
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    if nodes[i].child == NONE {
        let r = nodes[i].first as usize..(nodes[i].first + nodes[i].count) as usize;
        for (x, mk) in pos[r.clone()].iter().zip(&mass[r]) {
            m += mk;
            lo = lo.min(*x);
            hi = hi.max(*x);
        }
    } else {
        let end = nodes[i].next as usize - base;
        let mut c = nodes[i].child as usize - base;
        while c < end {
            let ch = &nodes[c];
            m += ch.mass;
            lo = lo.min(ch.lo);
            hi = hi.max(ch.hi);
            c = ch.next as usize - base;
        }
    }
    let node = &mut nodes[i];
    node.mass = m;
    node.com = 0.5 * (lo + hi);
    node.lo = lo;
    node.hi = hi;
    node.size = (hi - lo).max_element();
    node.rmax = 0.5 * (hi - lo).length();
}

/// Adds the quadrupole m (3 d dᵀ − |d|² I) of a point mass at offset `d` (eq. 3.11).
#[inline]
pub fn add_point_quadrupole(q: &mut [f64; 6], d: DVec3, m: f64) {
    let d2 = d.length_squared();
    q[0] += m * (3.0 * d.x * d.x - d2);
    q[1] += m * (3.0 * d.y * d.y - d2);
    q[2] += m * (3.0 * d.z * d.z - d2);
    q[3] += m * 3.0 * d.x * d.y;
    q[4] += m * 3.0 * d.x * d.z;
    q[5] += m * 3.0 * d.y * d.z;
}

/// The largest smoothing length in each cell of `tree` (tree-order `h`).
pub fn cell_h_max(tree: &Tree, h: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; tree.nodes.len()];
    let nodes = &tree.nodes;
    // One cell from its particles or its children (already done: they
    // follow it in depth-first order); `part` holds cells from `base` on.
    let one = |part: &mut [f64], base: usize, i: usize| {
        let node = &nodes[i];
        part[i - base] = if node.child == NONE {
            h[node.first as usize..(node.first + node.count) as usize]
                .iter()
                .copied()
                .fold(0.0, f64::max)
        } else {
            let mut m: f64 = 0.0;
            let mut c = node.child as usize;
            while c < node.next as usize {
                m = m.max(part[c - base]);
                c = nodes[c].next as usize;
            }
            m
        };
    };
    // Each super-group's subtree in parallel, then the cells above them.
    let ends = tree.super_ends();
    let (parts, above) = super_parts(&tree.supers, &ends, &mut out);
    parts.into_par_iter().for_each(|(base, part)| {
        for i in (base..base + part.len()).rev() {
            one(part, base, i);
        }
    });
    for &i in above.iter().rev() {
        one(&mut out, 0, i);
    }
    out
}
