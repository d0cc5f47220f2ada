//! Barnes–Hut octree (seed ch. 3 §2.2.2) built from Morton-ordered particles.
//!
//! Build: keys on a bounding cube, one parallel sort, then a depth-first split of
//! the sorted key array (each cell a contiguous range of it), so the build is
//! O(N log N) and the node array is in depth-first order with a skip pointer
//! (`next`) that makes the walks stackless. Nodes carry the monopole and the
//! quadrupole (eqs. 3.9–3.11) about their centre of mass and the bounding box of
//! their particles. Cells whose particle count first falls below `group_size`
//! are the *groups* that share one walk and one interaction list.

mod build;
mod insert;
pub mod kept;
mod moments;
pub mod morton;
pub mod neighbours;
mod query;
#[cfg(test)]
mod tests;

pub use kept::KeptTree;
pub use moments::{add_point_quadrupole, cell_h_max};
pub use query::super_parts;

use glam::DVec3;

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
    /// `reports/bench/history/throughput-sessions-7-29.md`, session 20.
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
    /// Number of particles in the tree.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True for a tree without particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}
