//! Group walks of the tree for gravity: one walk per group of particles builds an
//! interaction list (cells accepted as multipoles, particles taken one by one),
//! then a vectorised kernel evaluates it for each active particle of the group.
//!
//! Lists are evaluated in f32 on coordinates relative to the group centre,
//! accumulated in 16 independent lanes (a fixed summation order, so results do
//! not depend on thread count); cells are summed with monopole and quadrupole
//! (eq. 3.10). The criterion is in [`super::criterion`], the lists in
//! [`super::lists`], the kernels in [`super::kernels`].

use super::criterion::{Criterion, Opening};
use super::kernels::{eval_target, FlushDenormals};
use super::lists::{push_cell, walk_cells, Lists};
use super::local::Local;
use super::summary::Summary;
use super::types::{Forces, OldAcc, PendingExport, WalkStats};
use crate::core::tree::{Tree, NONE};
use crate::core::units::G;
use glam::DVec3;
use rayon::prelude::*;

pub(crate) const OPEN_FACTOR: f64 = 4.0;

/// Tree gravity at the active particles: writes the acceleration [internal units]
/// and potential [(km/s)²] of every particle `i` with `active[i]` (all when
/// `active` is `None`) into `acc[i]`, `pot[i]`; others are left untouched.
/// `support_h` is the spline support h = 2.8 ε [kpc]; `old_acc` (particle order)
/// feeds the relative criterion.
pub fn tree_gravity(
    tree: &Tree,
    opening: Opening,
    support_h: f64,
    active: Option<&[bool]>,
    old_acc: Option<&[f64]>,
    acc: &mut [DVec3],
    pot: &mut [f64],
) -> WalkStats {
    let old = old_acc.map(|a| move |i: usize| a[i]);
    let old: Option<&OldAcc<'_>> = old.as_ref().map(|f| f as &OldAcc<'_>);
    let (res, stats) = gravity_at(tree, opening, support_h, active, old);
    for (i, r) in res {
        acc[i as usize] = DVec3::new(r[0], r[1], r[2]);
        pot[i as usize] = r[3];
    }
    stats
}

/// Tree gravity at the active particles (all when `active` is `None`):
/// (particle index, [a_x, a_y, a_z, φ]) for each, in tree order, and the
/// walk's counts. Costs what the active particles cost: the super-groups
/// holding none are not visited, nothing is done per inactive particle.
pub fn gravity_at(
    tree: &Tree,
    opening: Opening,
    support_h: f64,
    active: Option<&[bool]>,
    old_acc: Option<&OldAcc<'_>>,
) -> (Vec<(u32, [f64; 4])>, WalkStats) {
    let (res, stats, _) = gravity_at_with(tree, opening, support_h, active, old_acc, &[], true);
    (res.forces, stats)
}

/// [`gravity_at`] with the other ranks' tree summaries (`remote`, see
/// [`super::remote`]): their cells each group accepts join its list, and the
/// ones it must open are returned as exports (offsets into the result) for
/// their owners to finish; without `potential`, φ is not computed (0).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gravity_at_with(
    tree: &Tree,
    opening: Opening,
    support_h: f64,
    active: Option<&[bool]>,
    old_acc: Option<&OldAcc<'_>>,
    remote: &[Summary],
    potential: bool,
) -> (Forces, WalkStats, Vec<PendingExport>) {
    let n = tree.len();
    if n == 0 {
        return (Forces::default(), WalkStats::default(), Vec::new());
    }
    // Tree positions of the targets, ascending.
    let targets: Vec<u32> = match active {
        None => (0..n as u32).collect(),
        // Filtered in tree order: ascending without a sort.
        Some(a) => (0..n as u32)
            .into_par_iter()
            .filter(|&k| a[tree.order[k as usize] as usize])
            .collect(),
    };
    // One job per super-group with targets: its groups and its targets.
    let jobs: Vec<(u32, &[u32], &[u32])> = tree
        .split_by_cells(&tree.supers, &targets, |t| t as usize)
        .expect("targets sorted")
        .into_iter()
        .map(|(s, r)| (s, tree.groups_in(s), &targets[r]))
        .collect();
    type JobResult = (Forces, WalkStats, Vec<PendingExport>);
    let per_job: Vec<JobResult> = jobs
        .into_par_iter()
        .map_init(Walker::default, |w, (s, groups, targets)| {
            let mut out = Forces {
                forces: Vec::with_capacity(targets.len()),
                costs: Vec::with_capacity(targets.len()),
            };
            let mut exports = Vec::new();
            let stats = w.walk_super(
                tree,
                s,
                groups,
                targets,
                (opening, support_h, old_acc, potential),
                (remote, &mut exports),
                &mut out,
            );
            (out, stats, exports)
        })
        .collect();
    let mut stats = WalkStats::default();
    let mut res = Forces {
        forces: Vec::with_capacity(targets.len()),
        costs: Vec::with_capacity(targets.len()),
    };
    let mut exports = Vec::new();
    for (out, st, ex) in per_job {
        stats += st;
        let offset = res.forces.len() as u32;
        exports.extend(ex.into_iter().map(|mut e| {
            e.first += offset;
            e
        }));
        res.forces.extend(out.forces);
        res.costs.extend(out.costs);
    }
    (res, stats, exports)
}

/// One thread's interaction lists and scratch, reused between super-groups.
#[derive(Default)]
pub(crate) struct Walker {
    /// Cells accepted for the whole super-group (cells only, padded), evaluated
    /// as a list of their own rather than copied into each group's.
    pub(crate) shared: Lists,
    /// The number of those cells (before padding).
    pub(crate) shared_len: usize,
    /// The accepted cells whose local expansion about the super-group's
    /// centre is as accurate as the criterion asks ([`Criterion::local`]),
    /// summed into it.
    pub(crate) local: Local,
    /// The cells left for its groups to decide.
    pub(crate) deferred: Vec<u32>,
    /// One group's complete lists.
    pub(crate) lists: Lists,
}

impl Walker {
    /// Forces on the targets (ascending tree positions) of super-group `s`
    /// (whose groups are `groups`), appended to `out` as (particle, result):
    /// one walk for the super-group's box decides the cells that every one of
    /// its groups would accept and opens the ones much larger than it, then
    /// each group with targets walks only the cells left. The lists are the
    /// ones a walk per group would build (what is accepted for a box is
    /// accepted for every box inside), but for the large cells opened early;
    /// coordinates relative to the super-group centre.
    /// With other ranks (`remote` non-empty) each group also walks their
    /// summaries: the cells it accepts join its list, the ones it must open
    /// become an export to their owner.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn walk_super(
        &mut self,
        tree: &Tree,
        s: u32,
        groups: &[u32],
        targets: &[u32],
        (opening, h, old_acc, potential): (Opening, f64, Option<&OldAcc<'_>>, bool),
        (remote, exports): (&[Summary], &mut Vec<PendingExport>),
        out: &mut Forces,
    ) -> WalkStats {
        let sn = &tree.nodes[s as usize];
        let centre = 0.5 * (sn.lo + sn.hi);
        self.prepare(tree, s, targets, opening, h, old_acc);
        let shared_cost = self.shared_terms() as u64;
        let mut stats = WalkStats::default();
        let per_group = tree.split_by_cells(groups, targets, |t| t as usize);
        for (g, r) in per_group.expect("targets sorted") {
            let mine = &targets[r];
            self.group_lists(tree, g, mine, centre, opening, h, old_acc);
            if !remote.is_empty() {
                let gn = &tree.nodes[g as usize];
                let amin = smallest_old(tree, mine, old_acc);
                let crit = Criterion::new(opening, amin, h);
                for summary in remote {
                    let roots = summary.walk(&crit, gn.lo, gn.hi, centre, &mut self.lists);
                    if !roots.is_empty() {
                        exports.push(PendingExport::new(
                            summary.rank,
                            (centre, gn.lo, gn.hi, amin),
                            roots,
                            mine.iter().map(|&k| tree.pos[k as usize]),
                            out.forces.len() as u32,
                        ));
                    }
                }
            }
            let cost = (self.lists.stats(1).interactions() + shared_cost) as u32;
            stats += self.lists.stats(mine.len() as u64);
            stats.node_interactions += shared_cost * mine.len() as u64;
            self.lists.pad();
            let _ftz = FlushDenormals::new();
            for &k in mine {
                let r = self.eval(tree.pos[k as usize] - centre, h, potential);
                out.forces.push((
                    tree.order[k as usize],
                    [r[0] * G, r[1] * G, r[2] * G, r[3] * G],
                ));
                out.costs.push(cost);
            }
        }
        stats
    }

    /// Terms a target of the current group evaluates beyond its own lists:
    /// the shared cells and, when it holds any, the local expansion.
    pub(crate) fn shared_terms(&self) -> usize {
        self.shared_len + usize::from(self.local.cells > 0)
    }

    /// [a, φ] (unit G) at offset `t` from the super-group centre from the
    /// shared list, the group's (padded) lists and the local expansion (φ
    /// 0 without `potential`).
    #[inline]
    pub(crate) fn eval(&self, t: DVec3, h: f64, potential: bool) -> [f64; 4] {
        let both = [&self.shared, &self.lists];
        let mut r = eval_target(
            [t.x as f32, t.y as f32, t.z as f32],
            &both,
            h as f32,
            potential,
        );
        let local = self.local.at(t);
        for (a, b) in r.iter_mut().zip(local).take(if potential { 4 } else { 3 }) {
            *a += b;
        }
        r
    }

    /// The super-group walk: the cells accepted for the box of `s` (to
    /// `shared`) and the roots left to its groups (to `deferred`).
    pub(crate) fn prepare(
        &mut self,
        tree: &Tree,
        s: u32,
        targets: &[u32],
        opening: Opening,
        h: f64,
        old_acc: Option<&OldAcc<'_>>,
    ) {
        let sn = &tree.nodes[s as usize];
        let centre = 0.5 * (sn.lo + sn.hi);
        let crit = Criterion::new(opening, smallest_old(tree, targets, old_acc), h);
        self.shared.clear();
        self.local.clear();
        self.deferred.clear();
        let half = 0.5 * (sn.hi - sn.lo).length();
        let walk = &tree.walk;
        let (s, s_end) = (s as usize, sn.next as usize);
        let mut n = 0usize;
        while n < walk.len() {
            let w = &walk[n];
            let ancestor = n < s && w.next as usize > s;
            if w.mass == 0.0 {
                n = w.next as usize;
            } else if crit.accepts(w, sn.lo, sn.hi) {
                let node = &tree.nodes[n];
                let y = centre - node.com;
                if crit.local(node.mass, y.length_squared(), half) {
                    self.local.add(y, node.mass, &node.quad);
                } else {
                    push_cell(&mut self.shared, node, centre);
                }
                n = w.next as usize;
            } else if w.child != NONE
                && (ancestor || ((n < s || n >= s_end) && w.size > OPEN_FACTOR * sn.size))
            {
                // An ancestor of the super-group, or a cell much larger than it: open here.
                n = w.child as usize;
            } else {
                self.deferred.push(n as u32);
                n = w.next as usize;
            }
        }
        self.shared_len = self.shared.cells[0].len();
        self.shared.pad();
    }

    /// The complete lists of group `g` for its `targets` (after
    /// [`Walker::prepare`] of its super-group, whose centre is `centre`).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn group_lists(
        &mut self,
        tree: &Tree,
        g: u32,
        targets: &[u32],
        centre: DVec3,
        opening: Opening,
        h: f64,
        old_acc: Option<&OldAcc<'_>>,
    ) {
        let gn = &tree.nodes[g as usize];
        let crit = Criterion::new(opening, smallest_old(tree, targets, old_acc), h);
        self.lists.clear();
        for &root in &self.deferred {
            walk_cells(
                tree,
                root as usize,
                &crit,
                gn.lo,
                gn.hi,
                centre,
                &mut self.lists,
            );
        }
    }
}

/// The smallest old acceleration among the targets (tree positions; 0
/// without old accelerations).
pub(crate) fn smallest_old(tree: &Tree, targets: &[u32], old_acc: Option<&OldAcc<'_>>) -> f64 {
    match old_acc {
        Some(a) => targets
            .iter()
            .map(|&k| a(tree.order[k as usize] as usize))
            .fold(f64::INFINITY, f64::min),
        None => 0.0,
    }
}
