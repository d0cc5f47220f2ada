//! New stars inserted beside their parents without a rebuild, the particles
//! renumbered after conversions, and the layout a checkpoint keeps.

use super::{Tree, TreeLayout};
use glam::DVec3;

impl Tree {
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
    pub(super) fn shift_cells(&mut self, after: &[u32]) {
        for node in &mut self.nodes {
            let (first, end) = (node.first, node.first + node.count);
            node.first = first + inserted_before(after, first);
            node.count = end + inserted_before(after, end) - node.first;
        }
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
}
/// How many of the entries inserted after `after[j]` current ones
/// (ascending) come before current entry k.
pub(super) fn inserted_before(after: &[u32], k: u32) -> u32 {
    after.partition_point(|&a| a <= k) as u32
}
