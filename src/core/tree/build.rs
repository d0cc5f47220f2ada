//! The build: keys on a bounding cube, one parallel sort, then a depth-first
//! split of the sorted key array (each cell a contiguous range of it), the
//! subtrees of large ranges cut in parallel; or the cells of a saved layout.

use super::{morton, Moments, Node, Tree, TreeLayout, TreeShape, NONE, SUPER_GROUP_FACTOR};
use glam::DVec3;
use rayon::prelude::*;

impl Tree {
    /// Builds the tree of the given particles, its cells with multipoles.
    pub fn build(pos: &[DVec3], mass: &[f64], shape: TreeShape) -> Tree {
        Self::build_as(pos, mass, shape, Moments::Multipoles)
    }

    /// Builds the tree of the given particles, its cells holding `moments`.
    pub fn build_as(pos: &[DVec3], mass: &[f64], shape: TreeShape, moments: Moments) -> Tree {
        assert_eq!(pos.len(), mass.len());
        let n = pos.len();
        let mut tree = Tree {
            moments,
            ..Tree::default()
        };
        if n == 0 {
            return tree;
        }
        let (lo, side) = morton::bounding_cube(pos);
        let mut keyed: Vec<(u64, u32)> = pos
            .par_iter()
            .enumerate()
            .map(|(i, p)| (morton::key(*p, lo, side), i as u32))
            .collect();
        // Keys with the index as tie-break are unique, so the order is
        // deterministic. (A parallel merge sort, which starts parallel where
        // this quicksort partitions the whole array on the calling thread,
        // cost more CPU than it saved: 2.9% against 1.4% of the samples.)
        keyed.par_sort_unstable();
        tree.order = keyed.par_iter().map(|&(_, i)| i).collect();
        tree.fill_slots();
        tree.keys = keyed.par_iter().map(|&(k, _)| k).collect();
        tree.pos = tree.order.par_iter().map(|&i| pos[i as usize]).collect();
        tree.mass = tree.order.par_iter().map(|&i| mass[i as usize]).collect();
        tree.cut(shape, PARALLEL_SPLIT);
        tree.compute_moments();
        tree
    }

    /// The cells of a tree built earlier (its [`TreeLayout`]) over the current
    /// positions and masses: the same nodes and groups as the tree the layout
    /// came from, with moments and boxes from `pos` and `mass` (see [`Tree::refit`]).
    pub fn from_layout(
        layout: &TreeLayout,
        pos: &[DVec3],
        mass: &[f64],
        shape: TreeShape,
        moments: Moments,
    ) -> Tree {
        assert_eq!(layout.order.len(), layout.keys.len());
        let n = layout.order.len();
        let mut tree = Tree {
            order: layout.order.clone(),
            keys: layout.keys.clone(),
            moments,
            ..Tree::default()
        };
        tree.fill_slots();
        if n == 0 {
            return tree;
        }
        // The cells were cut from the build's keys; the particles inserted
        // since then join the cells of the entries they follow, as
        // `insert_beside` placed them.
        let ins = &layout.inserted;
        if ins.is_empty() {
            tree.cut(shape, PARALLEL_SPLIT);
        } else {
            let mut skip = ins.iter().peekable();
            tree.keys = (0..n)
                .filter(|&k| {
                    let inserted = skip.peek() == Some(&&(k as u32));
                    if inserted {
                        skip.next();
                    }
                    !inserted
                })
                .map(|k| layout.keys[k])
                .collect();
            tree.cut(shape, PARALLEL_SPLIT);
            // Entry j of `ins` follows ins[j] − j entries of the build.
            let after: Vec<u32> = ins.iter().enumerate().map(|(j, &q)| q - j as u32).collect();
            tree.shift_cells(&after);
            tree.keys = layout.keys.clone();
            tree.inserted = ins.clone();
        }
        tree.refit(pos, mass);
        tree
    }

    /// `slot` from `order`.
    pub(super) fn fill_slots(&mut self) {
        self.slot = vec![0; self.order.len()];
        for (k, &i) in self.order.iter().enumerate() {
            self.slot[i as usize] = k as u32;
        }
    }

    /// The cells, groups and super-groups of the keys (in tree order), the
    /// subtrees of ranges of at least `parallel` particles cut in parallel
    /// (the same cells in the same depth-first order for any `parallel`).
    pub(super) fn cut(&mut self, shape: TreeShape, parallel: usize) {
        let n = self.keys.len();
        let mut cells = Cells::default();
        cells.nodes.reserve(2 * n / shape.leaf_size.max(1) + 16);
        split(
            &self.keys,
            &mut cells,
            0..n,
            0,
            shape,
            (false, false),
            parallel,
        );
        self.nodes = cells
            .nodes
            .par_iter()
            .map(|c| Node {
                first: c.first,
                count: c.count,
                child: c.child,
                next: c.next,
                ..Default::default()
            })
            .collect();
        self.groups = cells.groups;
        self.supers = cells.supers;
    }
}
/// Ranges of at least this many particles have their children's subtrees
/// cut in parallel.
pub(super) const PARALLEL_SPLIT: usize = 4096;

/// One cell of a cut: its range and links only (16 bytes), so that the
/// subtrees cut in parallel are appended without moving whole [`Node`]s.
#[derive(Clone, Copy)]
pub(super) struct Cut {
    pub(crate) first: u32,
    pub(crate) count: u32,
    pub(crate) child: u32,
    pub(crate) next: u32,
}

/// Cells in depth-first order with their groups and super-groups, indices
/// from 0 (see [`Cells::append`]).
#[derive(Default)]
pub(super) struct Cells {
    pub(crate) nodes: Vec<Cut>,
    pub(crate) groups: Vec<u32>,
    pub(crate) supers: Vec<u32>,
}

impl Cells {
    /// Appends the cells of a subtree cut on its own, its indices shifted
    /// past this one's.
    pub(super) fn append(&mut self, other: Cells) {
        let o = self.nodes.len() as u32;
        self.nodes.extend(other.nodes.into_iter().map(|mut n| {
            if n.child != NONE {
                n.child += o;
            }
            n.next += o;
            n
        }));
        self.groups.extend(other.groups.iter().map(|g| g + o));
        self.supers.extend(other.supers.iter().map(|g| g + o));
    }
}

/// Appends to `out` the cell of tree range `r` of `keys` at Morton `level`
/// and its subtree; `inside` says whether an ancestor is a group and a
/// super-group. Children of ranges of at least `parallel` particles are cut
/// in parallel and appended in order.
pub(super) fn split(
    keys: &[u64],
    out: &mut Cells,
    r: std::ops::Range<usize>,
    level: u32,
    shape: TreeShape,
    inside: (bool, bool),
    parallel: usize,
) {
    let (lo, hi) = (r.start, r.end);
    let (in_group, in_super) = inside;
    let count = hi - lo;
    let me = out.nodes.len();
    let is_group = !in_group && (count <= shape.group_size);
    let is_super = !in_super && (count <= SUPER_GROUP_FACTOR * shape.group_size);
    // Find the level at which the range first splits into several octants
    // (cells with a single non-empty child are collapsed into their child).
    let mut level = level;
    // The octant boundaries, distinct and ascending (no allocation per cell).
    let mut bounds = [0usize; 9];
    let mut nb = 0;
    let leaf = count <= shape.leaf_size || level >= morton::BITS;
    if !leaf {
        loop {
            if level >= morton::BITS {
                break;
            }
            let shift = 3 * (morton::BITS - 1 - level);
            bounds[0] = lo;
            nb = 1;
            let keys = &keys[lo..hi];
            for oct in 1..8u64 {
                let prefix_hi = (keys[0] >> (shift + 3) << 3) | oct;
                let at = lo + keys.partition_point(|&k| (k >> shift) < prefix_hi);
                if at != bounds[nb - 1] {
                    bounds[nb] = at;
                    nb += 1;
                }
            }
            if hi != bounds[nb - 1] {
                bounds[nb] = hi;
                nb += 1;
            }
            level += 1;
            if nb > 2 {
                break;
            }
        }
    }
    let bounds = &bounds[..nb];
    let leaf = leaf || bounds.len() <= 2;
    out.nodes.push(Cut {
        first: lo as u32,
        count: count as u32,
        child: if leaf { NONE } else { (me + 1) as u32 },
        next: 0,
    });
    if is_group || (leaf && !in_group) {
        out.groups.push(me as u32);
    }
    if is_super || (leaf && !in_super) {
        out.supers.push(me as u32);
    }
    if !leaf {
        let inside = (in_group || is_group, in_super || is_super);
        if count >= parallel {
            let parts: Vec<Cells> = bounds
                .windows(2)
                .collect::<Vec<_>>()
                .into_par_iter()
                .map(|w| {
                    let mut c = Cells::default();
                    split(keys, &mut c, w[0]..w[1], level, shape, inside, parallel);
                    c
                })
                .collect();
            for c in parts {
                out.append(c);
            }
        } else {
            for w in bounds.windows(2) {
                split(keys, out, w[0]..w[1], level, shape, inside, parallel);
            }
        }
    }
    let end = out.nodes.len() as u32;
    out.nodes[me].next = end;
}
