//! Barnes–Hut octree (seed ch. 3 §2.2.2) built from Morton-ordered particles.
//!
//! Build: keys on a bounding cube, one parallel sort, then a depth-first split of
//! the sorted key array (each cell a contiguous range of it), so the build is
//! O(N log N) and the node array is in depth-first order with a skip pointer
//! (`next`) that makes the walks stackless. Nodes carry the monopole and the
//! quadrupole (eqs. 3.9–3.11) about their centre of mass and the bounding box of
//! their particles. Cells whose particle count first falls below `group_size`
//! are the *groups* that share one walk and one interaction list.

pub mod local;
pub mod morton;
pub mod neighbours;
pub mod remote;
pub mod walk;

use glam::DVec3;
use rayon::prelude::*;

/// Marks "no node" in `child`.
pub const NONE: u32 = u32::MAX;

/// What a tree's cells hold beyond their particle ranges.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Moments {
    /// Mass, centre of mass, quadrupole, spread and bounding box (gravity).
    #[default]
    Multipoles,
    /// Mass and bounding box only, the centre of mass left at the box's
    /// centre: what neighbour searches read (the gas tree), at a third of
    /// the refit's cost.
    Boxes,
}

/// Shape parameters of the tree.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TreeShape {
    /// A cell with at most this many particles is not split (a leaf).
    pub leaf_size: usize,
    /// A cell with at most this many particles whose parent has more is a group.
    pub group_size: usize,
    /// Rebuild the tree once the particles whose forces were computed on it
    /// since its build reach this fraction of all; refit it otherwise
    /// (GADGET-2's `TreeDomainUpdateFrequency`; 0 rebuilds every step).
    pub rebuild_fraction: f64,
}

impl TreeShape {
    /// The gas tree's shape (the neighbour searches and the SPH pools): leaves
    /// of 8, pools shared by groups of 64 (Sedov 48³ was fastest at 64).
    pub const GAS: TreeShape = TreeShape {
        leaf_size: 8,
        group_size: 64,
        rebuild_fraction: DEFAULT_REBUILD_FRACTION,
    };
    /// The gravity tree's shape: leaves of 32, one walk shared by groups of 256.
    /// Against 8 / 64, the relaxed 3 × 40 000 galaxy's gravity takes 0.8× the
    /// time at a smaller force error (the vectorised lists amortise the walk
    /// over more targets, and a leaf's particles are exact);
    /// `reports/bench/throughput.md`, session 20.
    pub const GRAVITY: TreeShape = TreeShape {
        leaf_size: 32,
        group_size: 256,
        rebuild_fraction: DEFAULT_REBUILD_FRACTION,
    };
}

impl Default for TreeShape {
    /// [`TreeShape::GAS`].
    fn default() -> Self {
        Self::GAS
    }
}

/// A super-group holds at most this many times `group_size` particles.
pub const SUPER_GROUP_FACTOR: usize = 8;

/// Default [`TreeShape::rebuild_fraction`].
pub const DEFAULT_REBUILD_FRACTION: f64 = 0.1;

/// Allowed [`TreeShape::rebuild_fraction`] (dimensionless).
pub const REBUILD_FRACTION_RANGE: crate::core::range::Range =
    crate::core::range::Range::new(0.0, 10.0);

/// A tree kept between steps: rebuilt when its particles changed or enough of
/// them were updated, refitted to the new positions otherwise.
#[derive(Clone, Debug, Default)]
pub struct KeptTree {
    /// The tree (`None` before the first step or after [`KeptTree::invalidate`]).
    pub tree: Option<Tree>,
    /// Forces computed on it since its build (particle count).
    pub since_build: u64,
    /// Builds so far.
    pub builds: u64,
    /// Refits so far.
    pub refits: u64,
    /// What its cells hold.
    pub moments: Moments,
}

impl KeptTree {
    /// The tree over `pos`, `mass` for a step that computes `n_active` forces:
    /// a fresh build when there is none, the particle count changed, or the
    /// forces since the last build plus these reach `shape.rebuild_fraction`
    /// of the particles; otherwise the same cells refitted.
    pub fn update(
        &mut self,
        pos: &[DVec3],
        mass: &[f64],
        shape: TreeShape,
        n_active: usize,
    ) -> &Tree {
        let n = pos.len();
        let limit = shape.rebuild_fraction * n as f64;
        let rebuild = match &self.tree {
            None => true,
            Some(t) => t.len() != n || (self.since_build + n_active as u64) as f64 > limit,
        };
        if rebuild {
            self.tree = Some(Tree::build_as(pos, mass, shape, self.moments));
            self.since_build = 0;
            self.builds += 1;
        } else {
            self.tree.as_mut().expect("kept tree").refit(pos, mass);
            self.since_build += n_active as u64;
            self.refits += 1;
        }
        self.tree.as_ref().expect("kept tree")
    }

    /// Forgets the tree: the next update builds one.
    pub fn invalidate(&mut self) {
        self.tree = None;
    }

    /// Places new particles beside their parents in the kept tree (see
    /// [`Tree::insert_beside`]): star formation need not rebuild it.
    pub fn insert_beside(&mut self, births: &[(usize, usize)]) {
        if let Some(t) = &mut self.tree {
            t.insert_beside(births);
        }
    }

    /// Renumbers the kept tree's particles after a permutation of their arrays
    /// (`new_of_old[i]`: the new index of old particle i).
    pub fn renumber(&mut self, new_of_old: &[usize]) {
        if let Some(t) = &mut self.tree {
            t.renumber(new_of_old);
        }
    }

    /// What a checkpoint keeps: the layout and the count since the build.
    pub fn saved(&self) -> Option<(TreeLayout, u64)> {
        self.tree.as_ref().map(|t| (t.layout(), self.since_build))
    }

    /// The kept tree of a checkpoint, refitted to `pos`, `mass` (the next
    /// update refits it again, as the run that wrote the checkpoint would).
    pub fn restored(
        saved: Option<&(TreeLayout, u64)>,
        pos: &[DVec3],
        mass: &[f64],
        shape: TreeShape,
        moments: Moments,
    ) -> Self {
        match saved {
            Some((layout, since)) if layout.order.len() == pos.len() => Self {
                tree: Some(Tree::from_layout(layout, pos, mass, shape, moments)),
                since_build: *since,
                ..Self::of(moments)
            },
            _ => Self::of(moments),
        }
    }

    /// An empty kept tree whose cells will hold `moments`.
    pub fn of(moments: Moments) -> Self {
        Self {
            moments,
            ..Self::default()
        }
    }
}

/// How many of the entries inserted after `after[j]` current ones
/// (ascending) come before current entry k.
fn inserted_before(after: &[u32], k: u32) -> u32 {
    after.partition_point(|&a| a <= k) as u32
}

/// One tree cell.
#[derive(Clone, Copy, Debug, Default)]
pub struct Node {
    /// Centre of mass [kpc].
    pub com: DVec3,
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Quadrupole tensor about the centre of mass (eq. 3.11), as xx, yy, zz, xy, xz, yz
    /// [1e10 M☉ kpc²].
    pub quad: [f64; 6],
    /// Second moment about the centre of mass, Σ m |x − com|² (the trace the
    /// traceless `quad` drops; the softened kernel's multipole needs it)
    /// [1e10 M☉ kpc²].
    pub spread: f64,
    /// Lower corner of the particles' bounding box [kpc].
    pub lo: DVec3,
    /// Upper corner of the particles' bounding box [kpc].
    pub hi: DVec3,
    /// Largest side of the bounding box [kpc]: the `l` of the opening angle l/d.
    pub size: f64,
    /// Largest distance from the centre of mass to a bounding-box corner [kpc].
    pub rmax: f64,
    /// First particle (tree order).
    pub first: u32,
    /// Number of particles.
    pub count: u32,
    /// Index of the first child (the next node in depth-first order), or [`NONE`] for a leaf.
    pub child: u32,
    /// Index of the node after this one's subtree (skip pointer); `nodes.len()` at the end.
    pub next: u32,
}

impl Node {
    /// True for a cell without children.
    pub fn is_leaf(&self) -> bool {
        self.child == NONE
    }
}

/// What a gravity walk reads of a cell at every visit, in one cache line
/// (the full [`Node`] is read only for the cells a walk accepts or opens).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub struct WalkNode {
    /// Centre of mass [kpc].
    pub com: DVec3,
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Largest side of the bounding box [kpc].
    pub size: f64,
    /// Largest distance from the centre of mass to a box corner [kpc].
    pub rmax: f64,
    /// First child, or [`NONE`] for a leaf.
    pub child: u32,
    /// Skip pointer.
    pub next: u32,
}

/// The partition of a tree, enough to rebuild its cells exactly (a checkpoint
/// holds it so that a resumed run walks the same cells as the run it continues).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TreeLayout {
    /// Tree position k holds particle `order[k]`.
    pub order: Vec<u32>,
    /// Morton keys of the build, in tree order.
    pub keys: Vec<u64>,
    /// Tree positions (ascending) of the particles placed beside their
    /// parents since the build ([`Tree::insert_beside`]): the cells were cut
    /// without them.
    pub inserted: Vec<u32>,
}

/// The tree over one set of particle positions and masses.
#[derive(Clone, Debug, Default)]
pub struct Tree {
    /// Tree position k holds particle `order[k]`.
    pub order: Vec<u32>,
    /// Particle i is at tree position `slot[i]` (the inverse of `order`).
    pub slot: Vec<u32>,
    /// Positions in tree order [kpc].
    pub pos: Vec<DVec3>,
    /// Masses in tree order [1e10 M☉].
    pub mass: Vec<f64>,
    /// Cells in depth-first order; node 0 is the root.
    pub nodes: Vec<Node>,
    /// Group cells, in depth-first order; their particle ranges tile 0..N in order.
    pub groups: Vec<u32>,
    /// Super-group cells (at most [`SUPER_GROUP_FACTOR`] × `group_size`
    /// particles, parent above): each holds whole groups, and their ranges tile
    /// 0..N too. A walk decides the far cells once per super-group.
    pub supers: Vec<u32>,
    /// Morton keys in tree order (an inserted particle has its parent's).
    pub keys: Vec<u64>,
    /// The walk's view of `nodes`, same indices.
    pub walk: Vec<WalkNode>,
    /// Tree positions (ascending) of the particles inserted since the build.
    pub inserted: Vec<u32>,
    /// What the cells hold (with [`Moments::Boxes`], `walk` is empty).
    pub moments: Moments,
}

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

    /// Places new particles in the cells of other ones without a rebuild:
    /// `births` holds (new particle, parent particle) indices, the new ones
    /// numbered after every particle the tree holds. Each goes right after
    /// its parent in tree order, into every cell holding the parent, with
    /// the parent's key (a star born where its gas is). The positions,
    /// masses and moments come with the [`Tree::refit`] that must follow
    /// before a walk (`KeptTree::update` refits it); the cells are those of
    /// the build with a few more particles, and [`Tree::layout`] records
    /// where they went.
    pub fn insert_beside(&mut self, births: &[(usize, usize)]) {
        if births.is_empty() {
            return;
        }
        // (parent's tree position, new particle), in tree order.
        let mut at: Vec<(u32, u32)> = births
            .iter()
            .map(|&(new, parent)| (self.slot[parent], new as u32))
            .collect();
        at.sort_unstable();
        let n = self.order.len();
        let (mut order, mut keys) = (
            Vec::with_capacity(n + at.len()),
            Vec::with_capacity(n + at.len()),
        );
        // The runs between parents copied whole (a birth costs no pass over
        // the particles but these copies).
        let mut copied = 0;
        for &(ps, new) in &at {
            let end = ps as usize + 1;
            order.extend_from_slice(&self.order[copied..end]);
            keys.extend_from_slice(&self.keys[copied..end]);
            order.push(new);
            keys.push(self.keys[ps as usize]);
            copied = end;
        }
        order.extend_from_slice(&self.order[copied..]);
        keys.extend_from_slice(&self.keys[copied..]);
        // Each new one follows parent position + 1 entries of the old order.
        let after: Vec<u32> = at.iter().map(|&(ps, _)| ps + 1).collect();
        let mut inserted: Vec<u32> = self
            .inserted
            .iter()
            .map(|&q| q + inserted_before(&after, q))
            .collect();
        inserted.extend(at.iter().enumerate().map(|(j, &(ps, _))| ps + 1 + j as u32));
        inserted.sort_unstable();
        self.shift_cells(&after);
        // Only the positions after the first parent moved.
        let moved = at[0].0 as usize + 1;
        self.order = order;
        self.keys = keys;
        self.inserted = inserted;
        self.slot.resize(self.order.len(), 0);
        for (k, &i) in self.order.iter().enumerate().skip(moved) {
            self.slot[i as usize] = k as u32;
        }
        // The tree now holds the new particles; their positions and masses
        // (and every moment) come with the refit that must follow.
        self.pos.resize(self.order.len(), DVec3::ZERO);
        self.mass.resize(self.order.len(), 0.0);
    }

    /// Widens the cells for entries inserted among theirs: an entry that
    /// follows `a` of the current ones (`after`, ascending) joins every cell
    /// holding entry a − 1, and the cells after it move up.
    fn shift_cells(&mut self, after: &[u32]) {
        for node in &mut self.nodes {
            let (first, end) = (node.first, node.first + node.count);
            node.first = first + inserted_before(after, first);
            node.count = end + inserted_before(after, end) - node.first;
        }
    }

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

    /// What rebuilds these cells: the particle order, the Morton keys of the
    /// build (its cells are a function of the keys alone) and the positions
    /// of the particles inserted since.
    pub fn layout(&self) -> TreeLayout {
        TreeLayout {
            order: self.order.clone(),
            keys: self.keys.clone(),
            inserted: self.inserted.clone(),
        }
    }

    /// Renumbers the particles after their arrays were permuted: `new_of_old[i]`
    /// is the new index of old particle i. The cells keep their particles.
    pub fn renumber(&mut self, new_of_old: &[usize]) {
        for i in &mut self.order {
            *i = new_of_old[*i as usize] as u32;
        }
        self.fill_slots();
    }

    /// `slot` from `order`.
    fn fill_slots(&mut self) {
        self.slot = vec![0; self.order.len()];
        for (k, &i) in self.order.iter().enumerate() {
            self.slot[i as usize] = k as u32;
        }
    }

    /// The cells, groups and super-groups of the keys (in tree order), the
    /// subtrees of ranges of at least `parallel` particles cut in parallel
    /// (the same cells in the same depth-first order for any `parallel`).
    fn cut(&mut self, shape: TreeShape, parallel: usize) {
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

    /// Mass, centre of mass, quadrupole and bounding box of every cell, bottom-up
    /// (leaves from their particles, parents from children): each
    /// super-group's subtree in parallel, then the cells above them.
    fn compute_moments(&mut self) {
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
    fn bottom_up(&mut self, one: impl Fn(&mut [Node], usize, usize, &[DVec3], &[f64]) + Sync) {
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

    /// Number of particles in the tree.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True for a tree without particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Mass, centre of mass, quadrupole and box of a leaf from its particles
/// (tree-order `pos`, `mass`).
fn leaf_moments(node: &mut Node, pos: &[DVec3], mass: &[f64]) {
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

/// Ranges of at least this many particles have their children's subtrees
/// cut in parallel.
const PARALLEL_SPLIT: usize = 4096;

/// One cell of a cut: its range and links only (16 bytes), so that the
/// subtrees cut in parallel are appended without moving whole [`Node`]s.
#[derive(Clone, Copy)]
struct Cut {
    first: u32,
    count: u32,
    child: u32,
    next: u32,
}

/// Cells in depth-first order with their groups and super-groups, indices
/// from 0 (see [`Cells::append`]).
#[derive(Default)]
struct Cells {
    nodes: Vec<Cut>,
    groups: Vec<u32>,
    supers: Vec<u32>,
}

impl Cells {
    /// Appends the cells of a subtree cut on its own, its indices shifted
    /// past this one's.
    fn append(&mut self, other: Cells) {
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
fn split(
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

/// Completes cell `i` of `nodes` (a slice of the node array that starts at
/// node `base` and holds the cell's subtree): an internal cell's moments and
/// box from its children's, then, for every cell, its size and `rmax`.
fn combine_children(nodes: &mut [Node], base: usize, i: usize) {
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
fn combine_boxes(nodes: &mut [Node], base: usize, i: usize, pos: &[DVec3], mass: &[f64]) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn cloud(n: usize, seed: u64) -> (Vec<DVec3>, Vec<f64>) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let pos = (0..n)
            .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let mass = (0..n).map(|_| rng.random_range(0.5..1.5)).collect();
        (pos, mass)
    }

    /// The cells cut in parallel are the serial cut's, index for index, and
    /// the per-cell largest h of the super-group pass is the plain maximum
    /// over each cell's particles.
    #[test]
    fn parallel_cut_is_the_serial_cut() {
        // A clustered cloud: deep, uneven subtrees.
        let (mut pos, mass) = cloud(30_000, 7);
        for (k, x) in pos.iter_mut().enumerate() {
            if k % 3 == 0 {
                *x = DVec3::splat(0.5) + (*x - DVec3::splat(0.5)) * 0.01;
            }
        }
        let shape = TreeShape::default();
        let tree = Tree::build(&pos, &mass, shape);
        for parallel in [64, 1000, usize::MAX] {
            let mut t = tree.clone();
            t.cut(shape, parallel);
            let key = |n: &Node| (n.first, n.count, n.child, n.next);
            assert_eq!(t.nodes.len(), tree.nodes.len(), "parallel {parallel}");
            assert!(t.nodes.iter().map(key).eq(tree.nodes.iter().map(key)));
            assert_eq!(t.groups, tree.groups);
            assert_eq!(t.supers, tree.supers);
        }
        let h: Vec<f64> = (0..tree.len())
            .map(|k| ((k * 7919) % 1000) as f64)
            .collect();
        let hmax = crate::core::hydro::forces::cell_h_max(&tree, &h);
        for (n, m) in tree.nodes.iter().zip(&hmax) {
            let r = n.first as usize..(n.first + n.count) as usize;
            assert_eq!(*m, h[r].iter().copied().fold(0.0, f64::max));
        }
    }

    /// Every node's moments equal those summed directly over its particles, groups
    /// tile the particle range in order, and skip pointers close every subtree.
    #[test]
    fn moments_match_direct_sums_over_cells() {
        let (pos, mass) = cloud(3000, 1);
        let tree = Tree::build(&pos, &mass, TreeShape::default());
        assert_exact(&tree);
    }

    /// After the particles moved (most a little, some across the volume) and
    /// changed mass, a refitted tree's moments and boxes are again the direct
    /// sums over its cells, the cells keep their particles, and the tree
    /// rebuilt from its layout (as a checkpoint restores it) is the same tree.
    #[test]
    fn refitted_tree_is_exact_and_restores_from_its_layout() {
        let (pos, mass) = cloud(3000, 2);
        let mut tree = Tree::build(&pos, &mass, TreeShape::default());
        let cells: Vec<(u32, u32)> = tree.nodes.iter().map(|n| (n.first, n.count)).collect();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let moved: Vec<DVec3> = pos
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let step = if i % 100 == 0 { 0.8 } else { 0.01 };
                x + step * DVec3::new(rng.random(), rng.random(), rng.random())
            })
            .collect();
        let mass2: Vec<f64> = mass
            .iter()
            .map(|m| m * rng.random_range(0.5..1.0))
            .collect();
        tree.refit(&moved, &mass2);
        assert_exact(&tree);
        let after: Vec<(u32, u32)> = tree.nodes.iter().map(|n| (n.first, n.count)).collect();
        assert_eq!(cells, after);
        for (k, &i) in tree.order.iter().enumerate() {
            assert_eq!(tree.pos[k], moved[i as usize]);
        }
        let restored = Tree::from_layout(
            &tree.layout(),
            &moved,
            &mass2,
            TreeShape::default(),
            Moments::Multipoles,
        );
        assert_eq!(restored.groups, tree.groups);
        assert_eq!(restored.supers, tree.supers);
        for (a, b) in restored.nodes.iter().zip(&tree.nodes) {
            assert_eq!(
                (a.com, a.mass, a.quad, a.spread, a.lo, a.hi),
                (b.com, b.mass, b.quad, b.spread, b.lo, b.hi)
            );
            assert_eq!(
                (a.first, a.count, a.child, a.next),
                (b.first, b.count, b.child, b.next)
            );
        }
    }

    /// A boxes-only tree (the gas tree's) has the multipole tree's cells,
    /// masses and bounding boxes, each box the tight box of its particles
    /// (a direct min/max), built, refitted to moved particles and restored
    /// from its layout.
    #[test]
    fn boxes_only_tree_has_the_multipole_trees_cells_and_boxes() {
        let (pos, mass) = cloud(3000, 8);
        let shape = TreeShape::GAS;
        let same = |a: &Tree, b: &Tree| {
            assert_eq!(a.nodes.len(), b.nodes.len());
            assert_eq!((&a.groups, &a.supers), (&b.groups, &b.supers));
            for (x, y) in a.nodes.iter().zip(&b.nodes) {
                assert_eq!(
                    (x.first, x.count, x.child, x.next, x.lo, x.hi),
                    (y.first, y.count, y.child, y.next, y.lo, y.hi)
                );
                assert!((x.mass - y.mass).abs() <= 1e-12 * y.mass);
            }
        };
        let tight = |t: &Tree| {
            for n in &t.nodes {
                let r = n.first as usize..(n.first + n.count) as usize;
                let lo = t.pos[r.clone()]
                    .iter()
                    .fold(DVec3::INFINITY, |a, &x| a.min(x));
                let hi = t.pos[r].iter().fold(DVec3::NEG_INFINITY, |a, &x| a.max(x));
                assert_eq!((n.lo, n.hi), (lo, hi));
                assert_eq!(n.com, 0.5 * (lo + hi));
            }
            assert!(t.walk.is_empty());
        };
        let mut boxes = Tree::build_as(&pos, &mass, shape, Moments::Boxes);
        let mut full = Tree::build(&pos, &mass, shape);
        same(&boxes, &full);
        tight(&boxes);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let moved: Vec<DVec3> = pos
            .iter()
            .map(|&x| x + 0.05 * DVec3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        boxes.refit(&moved, &mass);
        full.refit(&moved, &mass);
        same(&boxes, &full);
        tight(&boxes);
        let restored = Tree::from_layout(&boxes.layout(), &moved, &mass, shape, Moments::Boxes);
        same(&restored, &full);
        tight(&restored);
    }

    /// Particles inserted beside their parents (a star born where its gas
    /// is, the mass shared), in two rounds with moves between and a parent
    /// born to twice: the refitted tree is exact over its cells (moments,
    /// boxes, groups tiling the order), each child sits in its parent's leaf,
    /// every particle is held once, and the tree restored from the layout
    /// (as a checkpoint restores it) is the same tree.
    #[test]
    fn births_join_their_parents_cells_and_restore_from_the_layout() {
        let (mut pos, mut mass) = cloud(3000, 5);
        let shape = TreeShape {
            rebuild_fraction: 1.0,
            ..TreeShape::default()
        };
        let mut kept = KeptTree::default();
        kept.update(&pos, &mass, shape, 0);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(6);
        for (round, parents) in [
            (0..3000).step_by(97).collect::<Vec<_>>(),
            vec![5, 97, 97, 1200, 2999],
        ]
        .into_iter()
        .enumerate()
        {
            for x in pos.iter_mut() {
                *x += 0.01 * DVec3::new(rng.random(), rng.random(), rng.random());
            }
            let births: Vec<(usize, usize)> = parents
                .iter()
                .map(|&parent| {
                    pos.push(pos[parent]);
                    mass.push(0.25 * mass[parent]);
                    mass[parent] *= 0.75;
                    (pos.len() - 1, parent)
                })
                .collect();
            kept.insert_beside(&births);
            kept.update(&pos, &mass, shape, 10);
            assert_eq!(
                (kept.builds, kept.refits),
                (1, round as u64 + 1),
                "refitted, not rebuilt"
            );
            let tree = kept.tree.as_ref().unwrap();
            assert_exact(tree);
            let mut seen = tree.order.clone();
            seen.sort_unstable();
            assert!(
                seen.iter().enumerate().all(|(k, &i)| k == i as usize),
                "round {round}"
            );
            let leaf_of = |k: u32| {
                tree.nodes
                    .iter()
                    .position(|n| n.child == NONE && n.first <= k && k < n.first + n.count)
            };
            for &(new, parent) in &births {
                let (a, b) = (tree.slot[new], tree.slot[parent]);
                assert_eq!(
                    leaf_of(a),
                    leaf_of(b),
                    "round {round}: {new} beside {parent}"
                );
            }
            let restored = Tree::from_layout(&tree.layout(), &pos, &mass, shape, tree.moments);
            assert_eq!(restored.groups, tree.groups);
            assert_eq!(restored.supers, tree.supers);
            assert_eq!(restored.order, tree.order);
            for (a, b) in restored.nodes.iter().zip(&tree.nodes) {
                assert_eq!(
                    (a.first, a.count, a.child, a.next, a.com, a.mass, a.quad),
                    (b.first, b.count, b.child, b.next, b.com, b.mass, b.quad)
                );
            }
        }
        assert_eq!(kept.tree.unwrap().inserted.len(), 31 + 5);
    }

    /// A kept tree is rebuilt when the particle count changes or the forces
    /// since its build pass the fraction, and refitted otherwise.
    #[test]
    fn kept_tree_rebuilds_by_the_fraction() {
        let (pos, mass) = cloud(1000, 4);
        let shape = TreeShape {
            rebuild_fraction: 0.1,
            ..TreeShape::default()
        };
        let mut kept = KeptTree::default();
        kept.update(&pos, &mass, shape, 1000);
        assert_eq!((kept.builds, kept.refits), (1, 0));
        for _ in 0..4 {
            kept.update(&pos, &mass, shape, 20);
        }
        assert_eq!((kept.builds, kept.refits, kept.since_build), (1, 4, 80));
        kept.update(&pos, &mass, shape, 30); // 80 + 30 > 100
        assert_eq!((kept.builds, kept.since_build), (2, 0));
        kept.update(&pos[..999], &mass[..999], shape, 1);
        assert_eq!(kept.builds, 3);
    }

    /// Every node's moments and box are the direct sums over its particles, the
    /// groups tile the particle range in order, skip pointers close every subtree.
    fn assert_exact(tree: &Tree) {
        for node in &tree.nodes {
            let r = node.first as usize..(node.first + node.count) as usize;
            let m: f64 = tree.mass[r.clone()].iter().sum();
            let com = r.clone().map(|k| tree.pos[k] * tree.mass[k]).sum::<DVec3>() / m;
            let (mut q, mut spread) = ([0.0; 6], 0.0);
            for k in r.clone() {
                add_point_quadrupole(&mut q, tree.pos[k] - com, tree.mass[k]);
                spread += tree.mass[k] * (tree.pos[k] - com).length_squared();
            }
            assert!((node.mass - m).abs() < 1e-12 * m);
            assert!((node.com - com).length() < 1e-12);
            for (a, b) in node.quad.iter().zip(q) {
                assert!((a - b).abs() < 1e-10 * m, "{a} {b}");
            }
            assert!(
                (node.spread - spread).abs() < 1e-10 * m,
                "{} {spread}",
                node.spread
            );
            for k in r {
                assert!(tree.pos[k].cmpge(node.lo).all() && tree.pos[k].cmple(node.hi).all());
            }
        }
        for cells in [&tree.groups, &tree.supers] {
            let mut expect = 0;
            for &g in cells {
                let node = &tree.nodes[g as usize];
                assert_eq!(node.first as usize, expect);
                expect += node.count as usize;
            }
            assert_eq!(expect, tree.len());
        }
        for &s in &tree.supers {
            let node = &tree.nodes[s as usize];
            let inside: u32 = tree
                .groups_in(s)
                .iter()
                .map(|&g| tree.nodes[g as usize].count)
                .sum();
            assert_eq!(inside, node.count, "a super-group holds whole groups");
        }
        assert_eq!(tree.nodes[0].next as usize, tree.nodes.len());
    }

    /// Identical positions (which no octree level can separate) end in one leaf.
    #[test]
    fn coincident_particles_build() {
        let pos = vec![DVec3::ONE; 100];
        let mass = vec![1.0; 100];
        let tree = Tree::build(&pos, &mass, TreeShape::default());
        assert_eq!(tree.nodes[0].count, 100);
        assert_eq!(tree.groups.len(), 1);
    }
}
