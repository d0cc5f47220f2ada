//! Interaction lists: the cells and particles one group's walk accepted, as
//! f32 columns relative to the group centre, padded to the kernels' lanes;
//! and the walk of one subtree into them.

use super::criterion::{box_box_distance, Criterion, Take};
use super::types::WalkStats;
use crate::core::tree::{Node, Tree, NONE};
use glam::DVec3;

pub(crate) const LANES: usize = 16;

/// Coordinate given to padding entries (zero mass): far beyond any softening from
/// the group centre, yet near enough that 1/r⁷ stays a normal f32 (denormals cost
/// a microcode assist each, which made the kernels ten times slower).
pub(crate) const PAD_COORD: f32 = 1.0e4;

/// Interaction lists of one group, reused between groups by each thread.
#[derive(Default)]
pub(crate) struct Lists {
    /// Particles that may be within the softening of a target: x, y, z, m.
    pub(crate) near: [Vec<f32>; 4],
    /// Particles beyond the softening of every target: x, y, z, m.
    pub(crate) far: [Vec<f32>; 4],
    /// Cells: x, y, z, m, qxx, qyy, qzz, qxy, qxz, qyz.
    pub(crate) cells: [Vec<f32>; 10],
    /// Cells within the softening of the group, taken with the softened
    /// kernel: x, y, z, m, qxx, qyy, qzz, qxy, qxz, qyz, Σ m |d|².
    pub(crate) soft: [Vec<f32>; 11],
}

impl Lists {
    /// The interactions of `k` targets with these lists (before padding).
    pub(crate) fn stats(&self, k: u64) -> WalkStats {
        WalkStats {
            targets: k,
            node_interactions: (self.cells[0].len() + self.soft[0].len()) as u64 * k,
            particle_interactions: (self.near[0].len() + self.far[0].len()) as u64 * k,
        }
    }

    pub(crate) fn clear(&mut self) {
        self.near.iter_mut().for_each(Vec::clear);
        self.far.iter_mut().for_each(Vec::clear);
        self.cells.iter_mut().for_each(Vec::clear);
        self.soft.iter_mut().for_each(Vec::clear);
    }

    pub(crate) fn pad(&mut self) {
        fn pad_list(v: &mut [Vec<f32>]) {
            while !v[0].len().is_multiple_of(LANES) {
                v[0].push(PAD_COORD);
                for c in v[1..].iter_mut() {
                    c.push(0.0);
                }
            }
        }
        pad_list(&mut self.near);
        pad_list(&mut self.far);
        pad_list(&mut self.cells);
        pad_list(&mut self.soft);
    }
}

/// Appends cell `node` to the cell list, relative to `centre`.
#[inline]
pub(crate) fn push_cell(lists: &mut Lists, node: &Node, centre: DVec3) {
    push_multipole(lists, node.com, node.mass, &node.quad, centre);
}

/// Appends a multipole (centre of mass [kpc], mass, quadrupole) to the cell
/// list, relative to `centre`.
#[inline]
pub(crate) fn push_multipole(
    lists: &mut Lists,
    com: DVec3,
    mass: f64,
    quad: &[f64; 6],
    centre: DVec3,
) {
    push_columns(&mut lists.cells, com, mass, quad, centre);
}

/// Appends a multipole's first ten columns (x, y, z relative to `centre`, m,
/// the quadrupole) to the columns `c` of a cell list.
#[inline]
pub(crate) fn push_columns(
    c: &mut [Vec<f32>],
    com: DVec3,
    mass: f64,
    quad: &[f64; 6],
    centre: DVec3,
) {
    let rel = com - centre;
    c[0].push(rel.x as f32);
    c[1].push(rel.y as f32);
    c[2].push(rel.z as f32);
    c[3].push(mass as f32);
    for (j, q) in quad.iter().enumerate() {
        c[4 + j].push(*q as f32);
    }
}

/// Appends cell `node` to the softened-cell list, relative to `centre`.
#[inline]
pub(crate) fn push_soft(lists: &mut Lists, node: &Node, centre: DVec3) {
    push_columns(&mut lists.soft, node.com, node.mass, &node.quad, centre);
    lists.soft[10].push(node.spread as f32);
}

/// Walks the subtree of `root` for the group box [glo, ghi]: accepted cells to
/// the cell list (or, failing that, to the softened-cell list), the particles
/// of the leaves it opens to the near list (within the softening of the box)
/// or the far list, relative to `centre`.
pub(crate) fn walk_cells(
    tree: &Tree,
    root: usize,
    crit: &Criterion,
    glo: DVec3,
    ghi: DVec3,
    centre: DVec3,
    lists: &mut Lists,
) {
    let walk = &tree.walk;
    let end = walk[root].next as usize;
    let mut n = root;
    while n < end {
        let w = &walk[n];
        if w.mass == 0.0 {
            n = w.next as usize;
            continue;
        }
        match crit.take(w, glo, ghi) {
            Take::Cell => push_cell(lists, &tree.nodes[n], centre),
            Take::Soft => push_soft(lists, &tree.nodes[n], centre),
            Take::Open if w.child != NONE => {
                n = w.child as usize;
                continue;
            }
            Take::Open => {
                let node = &tree.nodes[n];
                let list = if box_box_distance(node.lo, node.hi, glo, ghi) > crit.h {
                    &mut lists.far
                } else {
                    &mut lists.near
                };
                // One exact-size extend per component: no capacity check per particle.
                let ks = node.first as usize..(node.first + node.count) as usize;
                let pos = &tree.pos[ks.clone()];
                list[0].extend(pos.iter().map(|x| (x.x - centre.x) as f32));
                list[1].extend(pos.iter().map(|x| (x.y - centre.y) as f32));
                list[2].extend(pos.iter().map(|x| (x.z - centre.z) as f32));
                list[3].extend(tree.mass[ks].iter().map(|&m| m as f32));
            }
        }
        n = w.next as usize;
    }
}
