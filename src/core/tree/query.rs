//! Queries of a tree's groups and super-groups: their ends, the box of some
//! particles, sorted items split by cells, the groups of a super-group, and
//! the disjoint parts a bottom-up pass takes in parallel.

use super::Tree;
use glam::DVec3;

impl Tree {
    /// The end (skip pointer) of each super-group's subtree.
    pub fn super_ends(&self) -> Vec<usize> {
        self.supers
            .iter()
            .map(|&sp| self.nodes[sp as usize].next as usize)
            .collect()
    }

    /// The bounding box [kpc] of the points at tree positions `ks` (empty:
    /// lower corner +∞, upper −∞). An SPH candidate pool for some of a
    /// cell's points is built for their box, not the cell's: with few of
    /// them (most steps) it is smaller, and what serves a box serves every
    /// point in it. (Gravity lists keep the group's box: see
    /// `sparse_active_walk_gives_the_full_pass_forces`.)
    pub fn bounds_of(&self, ks: impl IntoIterator<Item = usize>) -> (DVec3, DVec3) {
        ks.into_iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), k| (lo.min(self.pos[k]), hi.max(self.pos[k])),
        )
    }

    /// The cells of `cells` (depth-first, their ranges tiling the tree order:
    /// `groups` or `supers`) that hold items of `sorted`, each with the range
    /// of `sorted` it holds; `at(t)` is item t's tree position. `None` when
    /// the positions are not ascending.
    pub fn split_by_cells<T: Copy>(
        &self,
        cells: &[u32],
        sorted: &[T],
        at: impl Fn(T) -> usize,
    ) -> Option<Vec<(u32, std::ops::Range<usize>)>> {
        let mut out = Vec::new();
        let mut from = 0;
        for &c in cells {
            if from == sorted.len() {
                break;
            }
            let node = &self.nodes[c as usize];
            let end = (node.first + node.count) as usize;
            let k = from + sorted[from..].partition_point(|&t| at(t) < end);
            if k > from {
                out.push((c, from..k));
                from = k;
            }
        }
        (from == sorted.len()).then_some(out)
    }

    /// The groups inside cell `s` (a super-group or any cell holding whole groups).
    pub fn groups_in(&self, s: u32) -> &[u32] {
        let node = &self.nodes[s as usize];
        let first = |g: &u32| self.nodes[*g as usize].first;
        let lo = self.groups.partition_point(|g| first(g) < node.first);
        let hi = self
            .groups
            .partition_point(|g| first(g) < node.first + node.count);
        &self.groups[lo..hi]
    }
}
/// `v` (one item per cell, depth-first) cut into the subtrees of the
/// super-groups `supers` (their ends `ends`), each with the index of its
/// first cell, and the indices of the cells above them: the disjoint parts a
/// bottom-up pass can take in parallel.
pub fn super_parts<'a, T>(
    supers: &[u32],
    ends: &[usize],
    v: &'a mut [T],
) -> (Vec<(usize, &'a mut [T])>, Vec<usize>) {
    let mut parts: Vec<(usize, &mut [T])> = Vec::with_capacity(supers.len());
    let mut rest: &mut [T] = v;
    let mut at = 0usize;
    let mut above: Vec<usize> = Vec::new();
    for (&sp, &end) in supers.iter().zip(ends) {
        let sp = sp as usize;
        above.extend(at..sp);
        let (_, tail) = std::mem::take(&mut rest).split_at_mut(sp - at);
        let (mine, tail) = tail.split_at_mut(end - sp);
        parts.push((sp, mine));
        rest = tail;
        at = end;
    }
    above.extend(at..at + rest.len());
    (parts, above)
}
