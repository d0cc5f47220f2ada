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
    reach: impl Fn(usize) -> f64 + Copy,
    out: &mut Vec<u32>,
) {
    walk(tree, lo, hi, reach, |k| out.push(k as u32));
}

/// The candidates one search box shares among its points, image by image of
/// a periodic box (one image, unshifted, when open): what a search from any
/// point of the box finds, so that searches from a group of points walk the
/// tree once per image. Beside the tree positions it keeps them in f32
/// relative to the box's centre, with their h, so that a point's scan of the
/// pool tests eight candidates at a time before the exact test.
#[derive(Clone, Debug, Default)]
pub struct Pool {
    /// Tree positions, image after image, each image padded to a multiple
    /// of [`LANES`] (the pads lie far away and never pass a test).
    list: Vec<u32>,
    /// The shift of each image [kpc] (zero first).
    shifts: Vec<DVec3>,
    /// Where each image's candidates end in `list` (padded).
    ends: Vec<usize>,
    /// The box's centre [kpc].
    centre: DVec3,
    /// Candidate position minus its image's shift, minus the centre [kpc], f32.
    rel: [Vec<f32>; 3],
    /// The candidates' h [kpc] (zero when the pool is filled without them), f32.
    h: Vec<f32>,
    /// The squared half-diagonal of the box [kpc²]: with the radius tested,
    /// the scale of the f32 coordinates' rounding.
    scale2: f64,
}

/// Candidates the pool's scan tests at a time.
pub const LANES: usize = 8;

/// Consecutive points of a group (close in tree order) that scan one part of
/// its pool narrowed to their own box ([`Pool::narrow_to`]) in the SPH
/// loops: 8, 16 and 32 were within the noise of each other, 3–10% off the
/// full step's force loop at 3 × 160 000.
pub const NARROW: usize = 32;

/// Blocks of [`LANES`] candidates whose masks a scan takes at a time.
const MASK_BLOCKS: usize = 64;

/// A pad's coordinate: its squared distance to any point overflows to +∞.
const FAR: f32 = 1e30;

impl Pool {
    /// Fills the pool for the box [lo, hi]: through every image a search
    /// within `image_reach` from a point of the box takes, every tree position
    /// in a leaf closer to the shifted box than `reach(node)`, in the
    /// depth-first order of the per-point walks (see [`candidates_near_box`]);
    /// `h` (tree order) gives the candidates' smoothing lengths for
    /// [`for_each_pair_among`].
    pub fn fill(
        &mut self,
        tree: &Tree,
        boundary: &Boundary,
        (lo, hi): (DVec3, DVec3),
        image_reach: f64,
        reach: impl Fn(usize) -> f64 + Copy,
        h: Option<&[f64]>,
    ) {
        self.clear();
        self.centre = 0.5 * (lo + hi);
        self.scale2 = 0.25 * (hi - lo).length_squared();
        boundary.box_shifts(lo, hi, image_reach, &mut self.shifts);
        for i in 0..self.shifts.len() {
            let s = self.shifts[i];
            let start = self.list.len();
            walk(tree, lo + s, hi + s, reach, |k| self.list.push(k as u32));
            for &k in &self.list[start..] {
                let q = tree.pos[k as usize] - s - self.centre;
                self.rel[0].push(q.x as f32);
                self.rel[1].push(q.y as f32);
                self.rel[2].push(q.z as f32);
                self.h.push(h.map_or(0.0, |h| h[k as usize] as f32));
            }
            self.end_image();
        }
    }

    /// Forgets every candidate and image's end.
    fn clear(&mut self) {
        self.list.clear();
        self.ends.clear();
        self.h.clear();
        for r in &mut self.rel {
            r.clear();
        }
    }

    /// Ends the current image's candidates: pads them to a multiple of
    /// [`LANES`] (far away, never passing a test) and records the end.
    fn end_image(&mut self) {
        while !self.list.len().is_multiple_of(LANES) {
            self.list.push(0);
            for r in &mut self.rel {
                r.push(FAR);
            }
            self.h.push(0.0);
        }
        self.ends.push(self.list.len());
    }

    /// The candidates' tree positions, image after image (with pads at 0).
    pub fn members(&self) -> &[u32] {
        &self.list
    }

    /// Into `out`, the candidates of this pool that a pair search from a
    /// point of the box [lo, hi] inside this pool's box, with radius
    /// max(h, h_k) for an h ≤ `h_box`, may meet, in their order, with the
    /// same images, centre and f32 values: [`Pool::each_within`] then
    /// yields from `out` exactly what it yields from this pool for such a
    /// search (a candidate left out lies farther from the box than its
    /// radius by more than the scan's margins), and scans fewer.
    pub fn narrow_to(&self, (lo, hi): (DVec3, DVec3), h_box: f64, out: &mut Pool) {
        out.clear();
        out.shifts.clone_from(&self.shifts);
        (out.centre, out.scale2) = (self.centre, self.scale2);
        let (lo, hi) = (lo - self.centre, hi - self.centre);
        // Ten times the scan's margins (1e-4 relative, 1e-5 d²): whatever
        // passes a point's f32 test passes this one.
        let slack = 1e-4 * self.scale2;
        let mut start = 0;
        for &end in &self.ends {
            for k in start..end {
                let q = DVec3::new(
                    self.rel[0][k] as f64,
                    self.rel[1][k] as f64,
                    self.rel[2][k] as f64,
                );
                let d = (lo - q).max(DVec3::ZERO).max(q - hi);
                let lim = h_box.max(self.h[k] as f64);
                if d.length_squared() < lim * lim * 1.001 + slack {
                    out.list.push(self.list[k]);
                    for (r, s) in out.rel.iter_mut().zip(&self.rel) {
                        r.push(s[k]);
                    }
                    out.h.push(self.h[k]);
                }
            }
            out.end_image();
            start = end;
        }
    }

    /// Calls `f(k, y)` for every candidate k of the images a search from `x`
    /// (a point of the box) within `image_reach` takes whose squared distance
    /// to `x` in f32 is below `limit2(h_k)` (a squared radius in f32) with a
    /// margin for the f32 rounding, y being the image of `x` it was found
    /// through. Every candidate the exact test r² < limit2 (in f64) keeps
    /// passes, so with `image_reach` and the limits at most the pool's reach,
    /// the exact test on what this yields leaves exactly what the point's own
    /// walks (its [`Boundary::images`] in order) find, in their order.
    #[inline]
    pub fn each_within(
        &self,
        boundary: &Boundary,
        x: DVec3,
        image_reach: f64,
        limit2: impl Fn(f32) -> f32 + Copy,
        mut f: impl FnMut(usize, DVec3),
    ) {
        // The point lies in the box and a candidate that passes within the
        // radius ρ of it, so their coordinates are below d + ρ (d the
        // half-diagonal) and their f32 rounding moves r² by less than
        // ~1e-6 ρ (d + ρ) < 1e-6 (d² + 2ρ²): the margins 1e-4 ρ² + 1e-5 d²
        // are a hundred times that.
        let slack = (1e-5 * self.scale2) as f32;
        let p = x - self.centre;
        let point = [p.x as f32, p.y as f32, p.z as f32];
        let mut start = 0;
        let mut masks = [0u8; MASK_BLOCKS];
        for (&s, &end) in self.shifts.iter().zip(&self.ends) {
            if boundary.takes_shift(x, image_reach, s) {
                let y = x + s;
                // The lanes' tests a run of blocks at a time, then the
                // passing candidates in order.
                for at in (start..end).step_by(LANES * MASK_BLOCKS) {
                    let to = (at + LANES * MASK_BLOCKS).min(end);
                    let masks = &mut masks[..(to - at) / LANES];
                    self.masks(at, point, limit2, slack, masks);
                    for (c, &m) in masks.iter().enumerate() {
                        let mut mask = m as u32;
                        let o = at + c * LANES;
                        while mask != 0 {
                            let l = mask.trailing_zeros() as usize;
                            mask &= mask - 1;
                            f(self.list[o + l] as usize, y);
                        }
                    }
                }
            }
            start = end;
        }
    }

    /// The lane masks of the blocks of [`LANES`] candidates from `at` on
    /// (one bit per candidate whose f32 squared distance to `point` is below
    /// its limit with the margins), in AVX2 registers where the CPU has
    /// them: the same IEEE operations (no FMA), so the same bits.
    #[inline]
    fn masks(
        &self,
        at: usize,
        point: [f32; 3],
        limit2: impl Fn(f32) -> f32 + Copy,
        slack: f32,
        out: &mut [u8],
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.masks_avx2(at, point, limit2, slack, out) };
        }
        self.masks_in(at, point, limit2, slack, out);
    }

    /// [`Pool::masks`] compiled for AVX2 (eight lanes in one register).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn masks_avx2(
        &self,
        at: usize,
        point: [f32; 3],
        limit2: impl Fn(f32) -> f32 + Copy,
        slack: f32,
        out: &mut [u8],
    ) {
        self.masks_in(at, point, limit2, slack, out);
    }

    /// The body of [`Pool::masks`].
    #[inline(always)]
    fn masks_in(
        &self,
        at: usize,
        [px, py, pz]: [f32; 3],
        limit2: impl Fn(f32) -> f32 + Copy,
        slack: f32,
        out: &mut [u8],
    ) {
        let to = at + LANES * out.len();
        let (xs, ys, zs, hs) = (
            &self.rel[0][at..to],
            &self.rel[1][at..to],
            &self.rel[2][at..to],
            &self.h[at..to],
        );
        for (c, m) in out.iter_mut().enumerate() {
            let o = c * LANES;
            let mut mask = 0u8;
            for l in 0..LANES {
                let dx = px - xs[o + l];
                let dy = py - ys[o + l];
                let dz = pz - zs[o + l];
                let r2 = dx * dx + dy * dy + dz * dz;
                let lim = limit2(hs[o + l]);
                mask |= ((r2 < lim * 1.0001 + slack) as u8) << l;
            }
            *m = mask;
        }
    }

    /// Fills the pool for SPH pairs from the points `ks` (tree positions;
    /// `hmax`: each cell's largest h; `h`: tree order), for their box
    /// ([`Tree::bounds_of`]) and their largest h.
    pub fn fill_pairs(
        &mut self,
        tree: &Tree,
        boundary: &Boundary,
        ks: &[usize],
        (hmax, h): (&[f64], &[f64]),
    ) {
        let h_box = ks.iter().map(|&k| h[k]).fold(0.0, f64::max);
        let image_reach = h_box.max(hmax.first().copied().unwrap_or(0.0));
        let reach = |c: usize| h_box.max(hmax[c]);
        let bounds = tree.bounds_of(ks.iter().copied());
        self.fill(tree, boundary, bounds, image_reach, reach, Some(h));
    }
}

/// [`for_each_pair`] over a pool from [`Pool::fill_pairs`] for points
/// holding i: the same pairs in the same order.
pub fn for_each_pair_among(
    tree: &Tree,
    pool: &Pool,
    boundary: &Boundary,
    hmax: &[f64],
    h: &[f64],
    i: usize,
    mut f: impl FnMut(usize, DVec3, f64),
) {
    let hi = h[i];
    let reach = hi.max(hmax.first().copied().unwrap_or(0.0));
    let hi32 = hi as f32;
    let limit2 = |hj: f32| {
        let m = hi32.max(hj);
        m * m
    };
    pool.each_within(boundary, tree.pos[i], reach, limit2, |j, y| {
        let rij = y - tree.pos[j];
        let r2 = rij.length_squared();
        let hij = hi.max(h[j]);
        if r2 < hij * hij && r2 > 0.0 {
            f(j, rij, r2.sqrt());
        }
    });
}

/// Stackless depth-first walk: visits every particle of every leaf whose bounding
/// box comes closer to the box [lo, hi] (a point when lo = hi) than `reach(node)`.
#[inline]
fn walk(
    tree: &Tree,
    lo: DVec3,
    hi: DVec3,
    reach: impl Fn(usize) -> f64 + Copy,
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

    /// Candidates shared by a group's box (or the box of a few of its
    /// points) give every target of the group the same pairs, in the same order, as its own walk (so the SPH sums stay
    /// bit-identical), and the same neighbours within a radius, in an open
    /// volume and through the images of a periodic box; there, the pairs are
    /// also those of a direct search over nearest-image separations. A
    /// pool narrowed to a few points' box gives them the same pairs again.
    #[test]
    fn shared_candidates_equal_per_target_walks() {
        let size = DVec3::new(1.0, 1.0, 0.5);
        for boundary in [Boundary::Open, Boundary::Periodic { size }] {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
            let n = 4000;
            let pos: Vec<DVec3> = (0..n)
                .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()) * size)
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
            let mut pool = Pool::default();
            let (mut checked, mut through_images, mut narrowed) = (0, 0, 0);
            for (n_g, &g) in tree.groups.iter().step_by(5).enumerate() {
                let node = &tree.nodes[g as usize];
                // Every point of the group, or (every other group) a few of
                // them: a pool for their smaller box.
                let stride = if n_g % 2 == 0 { 1 } else { 7 };
                let mine: Vec<usize> = (node.first as usize..(node.first + node.count) as usize)
                    .step_by(stride)
                    .collect();
                pool.fill_pairs(&tree, &boundary, &mine, (&hmax, &h));
                for &i in &mine {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    for_each_pair(&tree, &boundary, &hmax, &h, i, |j, d, r| a.push((j, d, r)));
                    for_each_pair_among(&tree, &pool, &boundary, &hmax, &h, i, |j, d, r| {
                        b.push((j, d, r))
                    });
                    assert!(!a.is_empty());
                    assert_eq!(a, b);
                    if boundary != Boundary::Open {
                        let mut direct: Vec<usize> = (0..n)
                            .filter(|&j| {
                                let r = boundary.separation(tree.pos[i], tree.pos[j]).length();
                                j != i && r < h[i].max(h[j])
                            })
                            .collect();
                        let mut found: Vec<usize> = a.iter().map(|t| t.0).collect();
                        through_images += a
                            .iter()
                            .filter(|t| (t.1 - (tree.pos[i] - tree.pos[t.0])).length() > 0.1)
                            .count();
                        direct.sort_unstable();
                        found.sort_unstable();
                        assert_eq!(found, direct);
                    }
                    checked += 1;
                }
                // A few of them at a time scan the pool narrowed to their
                // own box: the same pairs in the same order, from fewer.
                let mut narrow = Pool::default();
                for part in mine.chunks(5) {
                    let h_box = part.iter().map(|&i| h[i]).fold(0.0, f64::max);
                    pool.narrow_to(tree.bounds_of(part.iter().copied()), h_box, &mut narrow);
                    narrowed += usize::from(narrow.members().len() < pool.members().len());
                    for &i in part {
                        let (mut a, mut b) = (Vec::new(), Vec::new());
                        for_each_pair_among(&tree, &pool, &boundary, &hmax, &h, i, |j, d, r| {
                            a.push((j, d, r))
                        });
                        for_each_pair_among(&tree, &narrow, &boundary, &hmax, &h, i, |j, d, r| {
                            b.push((j, d, r))
                        });
                        assert_eq!(a, b);
                    }
                }
                let radius = 0.1;
                let bounds = tree.bounds_of(mine.iter().copied());
                pool.fill(&tree, &boundary, bounds, radius, |_| radius, None);
                for &i in &mine {
                    let x = tree.pos[i];
                    let mut a = Vec::new();
                    for_each_within_in(&tree, &boundary, x, radius, |k, d, r2| a.push((k, d, r2)));
                    let mut b = Vec::new();
                    let r2 = (radius * radius) as f32;
                    pool.each_within(
                        &boundary,
                        x,
                        radius,
                        |_| r2,
                        |k, y| {
                            let d = y - tree.pos[k];
                            if d.length_squared() < radius * radius {
                                b.push((k, d, d.length_squared()));
                            }
                        },
                    );
                    assert_eq!(a, b);
                }
            }
            assert!(checked > 100);
            assert!(narrowed > 20, "{narrowed}");
            assert!(
                boundary == Boundary::Open || through_images > 100,
                "{through_images}"
            );
        }
    }
}
