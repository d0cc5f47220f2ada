//! Group walks of the tree for gravity: one walk per group of particles builds an
//! interaction list (cells accepted as multipoles, particles taken one by one),
//! then a vectorised kernel evaluates it for each active particle of the group.
//!
//! A cell is accepted as a multipole for the whole group when its centre of mass
//! is farther than `rmax + h` from the group's bounding box (so the multipole
//! series converges and every pair is beyond the softening) and the opening
//! criterion holds: geometric `l < θ d`, or GADGET's relative criterion
//! `G M l² / d⁴ ≤ α |a_old|` with the group's smallest old acceleration. Lists are
//! evaluated in f32 on coordinates relative to the group centre, accumulated in
//! 16 independent lanes (a fixed summation order, so results do not depend on
//! thread count); cells are summed with monopole and quadrupole (eq. 3.10).

use super::local::{Local, LOCAL_ERROR_SHARE, LOCAL_REACH};
use super::{Tree, WalkNode, NONE};
use crate::core::gravity::softening::{spline_factors_f32, spline_hessian_factors_f32};
use crate::core::units::G;
use glam::DVec3;
use rayon::prelude::*;

/// How cells are accepted as multipoles.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Opening {
    /// Barnes–Hut: accept when the cell size over its distance is below θ.
    Geometric {
        /// Opening angle θ (dimensionless).
        theta: f64,
    },
    /// GADGET's relative criterion: accept when the estimated quadrupole-order error
    /// G M l²/d⁴ is below α times the particle's old acceleration; falls back to the
    /// geometric θ where no old acceleration is known.
    Relative {
        /// Tolerated relative force error α (dimensionless).
        alpha: f64,
        /// Opening angle used where the old acceleration is unknown (zero).
        theta_fallback: f64,
    },
}

impl Opening {
    /// Sets θ: the geometric criterion's angle, or the relative criterion's fallback.
    pub fn set_theta(&mut self, theta: f64) {
        match self {
            Opening::Geometric { theta: t } => *t = theta,
            Opening::Relative { theta_fallback, .. } => *theta_fallback = theta,
        }
    }
}

/// What a gravity walk counted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WalkStats {
    /// Target particles evaluated.
    pub targets: u64,
    /// Target–cell (multipole) interactions.
    pub node_interactions: u64,
    /// Target–particle interactions.
    pub particle_interactions: u64,
}

impl WalkStats {
    /// All interactions evaluated.
    pub fn interactions(&self) -> u64 {
        self.node_interactions + self.particle_interactions
    }
}

impl std::ops::AddAssign for WalkStats {
    fn add_assign(&mut self, o: Self) {
        self.targets += o.targets;
        self.node_interactions += o.node_interactions;
        self.particle_interactions += o.particle_interactions;
    }
}

const LANES: usize = 16;
/// A cell turned down by the opening criterion may still act through its
/// softened multipole when the group box lies beyond this many times its
/// `rmax` (squared here). At 2 rmax the relaxed 3 × 40 000 galaxy keeps its
/// err_p99 (1.72e-3 against 1.69e-3) with 12% fewer interactions and a 3–9%
/// faster gravity pass; at 1 rmax p99 grows to 2.4e-3
/// (`reports/bench/throughput.md`, session 22).
const SOFT_REACH2: f64 = 4.0;
const OPEN_FACTOR: f64 = 4.0;
/// Coordinate given to padding entries (zero mass): far beyond any softening from
/// the group centre, yet near enough that 1/r⁷ stays a normal f32 (denormals cost
/// a microcode assist each, which made the kernels ten times slower).
const PAD_COORD: f32 = 1.0e4;

/// Interaction lists of one group, reused between groups by each thread.
#[derive(Default)]
pub(super) struct Lists {
    /// Particles that may be within the softening of a target: x, y, z, m.
    near: [Vec<f32>; 4],
    /// Particles beyond the softening of every target: x, y, z, m.
    far: [Vec<f32>; 4],
    /// Cells: x, y, z, m, qxx, qyy, qzz, qxy, qxz, qyz.
    cells: [Vec<f32>; 10],
    /// Cells within the softening of the group, taken with the softened
    /// kernel: x, y, z, m, qxx, qyy, qzz, qxy, qxz, qyz, Σ m |d|².
    soft: [Vec<f32>; 11],
}

impl Lists {
    /// The interactions of `k` targets with these lists (before padding).
    pub(super) fn stats(&self, k: u64) -> WalkStats {
        WalkStats {
            targets: k,
            node_interactions: (self.cells[0].len() + self.soft[0].len()) as u64 * k,
            particle_interactions: (self.near[0].len() + self.far[0].len()) as u64 * k,
        }
    }

    pub(super) fn clear(&mut self) {
        self.near.iter_mut().for_each(Vec::clear);
        self.far.iter_mut().for_each(Vec::clear);
        self.cells.iter_mut().for_each(Vec::clear);
        self.soft.iter_mut().for_each(Vec::clear);
    }

    pub(super) fn pad(&mut self) {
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

/// Squared distance from point `p` to the box [lo, hi] (zero inside).
#[inline]
fn point_box_distance2(p: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let d = (lo - p).max(DVec3::ZERO).max(p - hi);
    d.length_squared()
}

/// Distance between boxes [alo, ahi] and [blo, bhi] (zero when they overlap).
#[inline]
fn box_box_distance(alo: DVec3, ahi: DVec3, blo: DVec3, bhi: DVec3) -> f64 {
    let d = (alo - bhi).max(DVec3::ZERO).max(blo - ahi);
    d.length()
}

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

/// The old acceleration |a| of particle i [internal units], for the relative criterion.
pub type OldAcc<'a> = dyn Fn(usize) -> f64 + Sync + 'a;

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

/// What [`gravity_at_with`] computed: forces (as [`gravity_at`]) and the
/// interactions of each, in the same order.
#[derive(Default)]
pub struct Forces {
    /// (particle index, [a_x, a_y, a_z, φ]).
    pub forces: Vec<(u32, [f64; 4])>,
    /// Interactions evaluated for each on this rank.
    pub costs: Vec<u32>,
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
    remote: &[super::remote::Summary],
    potential: bool,
) -> (Forces, WalkStats, Vec<super::remote::PendingExport>) {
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
    type JobResult = (Forces, WalkStats, Vec<super::remote::PendingExport>);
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

/// The opening criterion of one walk level, in squared form (no square root
/// per visited cell).
#[derive(Clone, Copy)]
pub(super) struct Criterion {
    /// θ² of the geometric criterion (0 for the relative one).
    theta2: f64,
    /// α |a|_min / G of the relative criterion (`None`: geometric).
    relative: Option<f64>,
    /// The softening support h [kpc].
    h: f64,
}

impl Criterion {
    /// The criterion for targets whose smallest old acceleration is `amin`.
    pub(super) fn new(opening: Opening, amin: f64, h: f64) -> Self {
        match opening {
            Opening::Geometric { theta } => Self {
                theta2: theta * theta,
                relative: None,
                h,
            },
            // Without an old acceleration the relative criterion has no scale: use θ.
            Opening::Relative { theta_fallback, .. } if !(amin > 0.0 && amin.is_finite()) => Self {
                theta2: theta_fallback * theta_fallback,
                relative: None,
                h,
            },
            Opening::Relative { alpha, .. } => Self {
                theta2: 0.0,
                relative: Some(alpha * amin / G),
                h,
            },
        }
    }

    /// True when cell `w` may act as a multipole on every point of [lo, hi]:
    /// its centre of mass beyond `rmax + h` from the box (the series converges,
    /// no pair inside the softening) and the opening criterion met. Whatever
    /// is accepted for a box is accepted for every box inside it.
    #[inline(always)]
    pub(super) fn accepts(&self, w: &WalkNode, lo: DVec3, hi: DVec3) -> bool {
        self.take(w, lo, hi) == Take::Cell
    }

    /// How cell `w` acts on every point of [lo, hi] in a walk that may go
    /// on into its children: as a multipole when the opening criterion is
    /// met and its centre of mass lies beyond `rmax + h` of the box (what
    /// [`Criterion::accepts`] asks); else, when the criterion is met and the box lies
    /// beyond 2 `rmax` of its centre of mass (no point within twice the
    /// cell's sphere), through the softened kernel's multipole (monopole,
    /// quadrupole and second moment: the softened potential is smoother than
    /// 1/r, so its series' error is no larger than the Newtonian one the
    /// criterion bounds); else opened. What is taken for a box is taken for
    /// every box inside it.
    #[inline(always)]
    pub(super) fn take(&self, w: &WalkNode, lo: DVec3, hi: DVec3) -> Take {
        let d2 = point_box_distance2(w.com, lo, hi);
        let met = match self.relative {
            None => w.size * w.size < self.theta2 * d2,
            Some(scale) => w.mass * w.size * w.size <= scale * d2 * d2,
        };
        let reach = w.rmax + self.h;
        if !met {
            Take::Open
        } else if d2 > reach * reach {
            Take::Cell
        } else if d2 > SOFT_REACH2 * w.rmax * w.rmax {
            Take::Soft
        } else {
            Take::Open
        }
    }

    /// True when a cell (mass `m`) accepted for a box of half-diagonal
    /// `half` [kpc], its centre of mass at squared distance `d2` from the
    /// box's centre, may join the box's local expansion
    /// ([`super::local`]): at least [`LOCAL_REACH`] half-diagonals away,
    /// and the expansion's truncation, at most ~4 m R³/d⁵ (R = `half`),
    /// within [`LOCAL_ERROR_SHARE`] of what the criterion allows a cell:
    /// α |a|min / G for the relative one, θ³ m/d² for the geometric one
    /// (a quadrupole cell's error at l/d = θ).
    #[inline]
    pub(super) fn local(&self, m: f64, d2: f64, half: f64) -> bool {
        let reach = LOCAL_REACH * half;
        if d2 < reach * reach {
            return false;
        }
        let r3 = half * half * half;
        match self.relative {
            Some(scale) => 4.0 * m * r3 <= LOCAL_ERROR_SHARE * scale * d2 * d2 * d2.sqrt(),
            None => {
                let theta3 = self.theta2 * self.theta2.sqrt();
                4.0 * r3 <= LOCAL_ERROR_SHARE * theta3 * d2 * d2.sqrt()
            }
        }
    }
}

/// What a walk does with a cell ([`Criterion::take`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Take {
    /// Summed as a multipole.
    Cell,
    /// Summed as a softened multipole.
    Soft,
    /// Opened.
    Open,
}

/// One thread's interaction lists and scratch, reused between super-groups.
#[derive(Default)]
struct Walker {
    /// Cells accepted for the whole super-group (cells only, padded), evaluated
    /// as a list of their own rather than copied into each group's.
    shared: Lists,
    /// The number of those cells (before padding).
    shared_len: usize,
    /// The accepted cells whose local expansion about the super-group's
    /// centre is as accurate as the criterion asks ([`Criterion::local`]),
    /// summed into it.
    local: Local,
    /// The cells left for its groups to decide.
    deferred: Vec<u32>,
    /// One group's complete lists.
    lists: Lists,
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
    fn walk_super(
        &mut self,
        tree: &Tree,
        s: u32,
        groups: &[u32],
        targets: &[u32],
        (opening, h, old_acc, potential): (Opening, f64, Option<&OldAcc<'_>>, bool),
        (remote, exports): (
            &[super::remote::Summary],
            &mut Vec<super::remote::PendingExport>,
        ),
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
                        exports.push(super::remote::PendingExport::new(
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
    fn shared_terms(&self) -> usize {
        self.shared_len + usize::from(self.local.cells > 0)
    }

    /// [a, φ] (unit G) at offset `t` from the super-group centre from the
    /// shared list, the group's (padded) lists and the local expansion (φ
    /// 0 without `potential`).
    #[inline]
    fn eval(&self, t: DVec3, h: f64, potential: bool) -> [f64; 4] {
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
    fn prepare(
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
    fn group_lists(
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
fn smallest_old(tree: &Tree, targets: &[u32], old_acc: Option<&OldAcc<'_>>) -> f64 {
    match old_acc {
        Some(a) => targets
            .iter()
            .map(|&k| a(tree.order[k as usize] as usize))
            .fold(f64::INFINITY, f64::min),
        None => 0.0,
    }
}

/// Appends cell `node` to the cell list, relative to `centre`.
#[inline]
fn push_cell(lists: &mut Lists, node: &super::Node, centre: DVec3) {
    push_multipole(lists, node.com, node.mass, &node.quad, centre);
}

/// Appends a multipole (centre of mass [kpc], mass, quadrupole) to the cell
/// list, relative to `centre`.
#[inline]
pub(super) fn push_multipole(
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
fn push_columns(c: &mut [Vec<f32>], com: DVec3, mass: f64, quad: &[f64; 6], centre: DVec3) {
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
fn push_soft(lists: &mut Lists, node: &super::Node, centre: DVec3) {
    push_columns(&mut lists.soft, node.com, node.mass, &node.quad, centre);
    lists.soft[10].push(node.spread as f32);
}

/// Walks the subtree of `root` for the group box [glo, ghi]: accepted cells to
/// the cell list (or, failing that, to the softened-cell list), the particles
/// of the leaves it opens to the near list (within the softening of the box)
/// or the far list, relative to `centre`.
pub(super) fn walk_cells(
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

/// Sets the flush-to-zero and denormals-are-zero bits of MXCSR while alive and
/// restores the caller's value on drop. The f32 kernels meet denormals in real
/// data (products of small masses and large distances), and each one costs a
/// microcode assist: with the bits set the evaluation ran 5.7× faster (1.5e8 →
/// 8.3e8 interactions/s on one core) for contributions below 1e-38 that do not
/// matter at f32 precision. Deterministic: the same bits on every thread.
pub(super) struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushDenormals {
    #[inline]
    pub(super) fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let mut saved: u32 = 0;
            // SAFETY: stmxcsr/ldmxcsr only read and write the SSE control register
            // through a local variable.
            unsafe {
                std::arch::asm!("stmxcsr [{}]", in(reg) &mut saved, options(nostack));
                let set = saved | 0x8040;
                std::arch::asm!("ldmxcsr [{}]", in(reg) &set, options(nostack, readonly));
            }
            Self { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {}
    }
}

impl Drop for FlushDenormals {
    #[inline]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the value saved in `new`.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &self.saved, options(nostack, readonly));
        }
    }
}

/// Forces the portable kernels (for the bench's side-by-side of the two).
static PORTABLE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Uses the portable kernels (1/√ by square root and division, vectorised by
/// the compiler for AVX2 where the CPU has it) instead of the AVX2 + FMA ones
/// when `on`: the gravity bench times both in alternating windows.
#[doc(hidden)]
pub fn use_portable_kernels(on: bool) {
    PORTABLE.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Evaluates one target against the four lists of each of `lists` (all
/// padded), in that order, picking the widest vector unit available at run
/// time: [a, φ]; without `potential` the AVX2 kernels skip φ (a quarter of
/// a softened pair's work) and φ is 0, the accelerations the same bits.
pub(super) fn eval_target(t: [f32; 3], lists: &[&Lists], h: f32, potential: bool) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if !PORTABLE.load(std::sync::atomic::Ordering::Relaxed) {
        // AVX2 first: on these Xeons the 512-bit divide and square root are
        // slower per lane than two 256-bit ones (measured 1.4e9 vs 8e8 cell
        // interactions/s on one core).
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function is compiled for.
            return if potential {
                unsafe { eval_target_avx2::<true>(t, lists, h) }
            } else {
                unsafe { eval_target_avx2::<false>(t, lists, h) }
            };
        }
    }
    #[cfg(target_arch = "x86_64")]
    // SAFETY: as above.
    let r = if std::arch::is_x86_feature_detected!("avx2") {
        unsafe { eval_target_avx2_portable(t, lists, h) }
    } else {
        eval_target_generic(t, lists, h)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let r = eval_target_generic(t, lists, h);
    // The portable kernels always sum φ.
    [r[0], r[1], r[2], if potential { r[3] } else { 0.0 }]
}

/// The portable kernels compiled for AVX2 (the compiler vectorises the lanes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn eval_target_avx2_portable(t: [f32; 3], lists: &[&Lists], h: f32) -> [f64; 4] {
    eval_target_generic(t, lists, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn eval_target_avx2<const POT: bool>(t: [f32; 3], lists: &[&Lists], h: f32) -> [f64; 4] {
    let mut acc = [[0.0f32; LANES]; 4];
    // The lists are padded to a multiple of LANES, as the kernels read them.
    // Empty lists skipped (the shared list has cells only): no zero lanes merged.
    for l in lists {
        if !l.far[0].is_empty() {
            avx2::eval_far::<POT>(t, &l.far, &mut acc);
        }
        if !l.near[0].is_empty() {
            avx2::eval_near::<POT>(t, &l.near, h, &mut acc);
        }
        if !l.cells[0].is_empty() {
            avx2::eval_cells::<POT>(t, &l.cells, &mut acc);
        }
        if !l.soft[0].is_empty() {
            avx2::eval_soft::<POT>(t, &l.soft, h, &mut acc);
        }
    }
    let mut out = [0.0f64; 4];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.iter().map(|&v| v as f64).sum();
    }
    out
}

/// The far-particle and cell kernels in AVX2 + FMA: the same lanes and the
/// same summation order as the portable ones (element s + j into lane j), with
/// 1/√r² from the hardware estimate refined by one Newton step (relative
/// error ~1e-7, at f32 precision) instead of a square root and a division,
/// which cost ten times more cycles per lane on these cores.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::LANES;
    use std::arch::x86_64::*;

    /// 1/√x to f32 precision: rsqrt estimate (12 bits) and one Newton step
    /// (also the gravity bench's direct-sum ceiling).
    #[inline(always)]
    pub(crate) unsafe fn rsqrt(x: __m256) -> __m256 {
        let y = _mm256_rsqrt_ps(x);
        let xyy = _mm256_mul_ps(_mm256_mul_ps(x, y), y);
        // y (3 − x y²) / 2
        _mm256_mul_ps(
            _mm256_mul_ps(_mm256_set1_ps(0.5), y),
            _mm256_sub_ps(_mm256_set1_ps(3.0), xyy),
        )
    }

    #[inline(always)]
    unsafe fn load(v: &[f32], at: usize) -> __m256 {
        debug_assert!(at + 8 <= v.len());
        _mm256_loadu_ps(v.as_ptr().add(at))
    }

    /// The target's coordinates in all 8 lanes.
    #[inline(always)]
    unsafe fn splat(t: [f32; 3]) -> [__m256; 3] {
        [
            _mm256_set1_ps(t[0]),
            _mm256_set1_ps(t[1]),
            _mm256_set1_ps(t[2]),
        ]
    }

    /// Target minus entries o..o + 8 of a list (x, y, z first) and its square.
    #[inline(always)]
    unsafe fn separation(
        t: &[__m256; 3],
        l: &[Vec<f32>],
        o: usize,
    ) -> (__m256, __m256, __m256, __m256) {
        let dx = _mm256_sub_ps(t[0], load(&l[0], o));
        let dy = _mm256_sub_ps(t[1], load(&l[1], o));
        let dz = _mm256_sub_ps(t[2], load(&l[2], o));
        let r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
        (dx, dy, dz, r2)
    }

    /// Adds two halves of lane accumulators into `out`.
    #[inline(always)]
    unsafe fn merge(out: &mut [[f32; LANES]; 4], acc: &[[__m256; 2]; 4]) {
        for (o, a) in out.iter_mut().zip(acc) {
            let mut lanes = [0.0f32; LANES];
            _mm256_storeu_ps(lanes.as_mut_ptr(), a[0]);
            _mm256_storeu_ps(lanes.as_mut_ptr().add(8), a[1]);
            for (x, y) in o.iter_mut().zip(lanes) {
                *x += y;
            }
        }
    }

    /// Newtonian point masses: a −= m r/r³, φ −= m/r (G applied by the caller).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval_far<const POT: bool>(
        t: [f32; 3],
        l: &[Vec<f32>; 4],
        out: &mut [[f32; LANES]; 4],
    ) {
        let t = splat(t);
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        let n = l[0].len();
        // One half of the 16 lanes at a time, the same sums in each: four
        // accumulators live rather than eight, no spills to the stack.
        for part in 0..2 {
            let mut a = [_mm256_setzero_ps(); 4];
            for o in (8 * part..n).step_by(LANES) {
                let (dx, dy, dz, r2) = separation(&t, l, o);
                let m = load(&l[3], o);
                let rinv = rsqrt(r2);
                let mr = _mm256_mul_ps(m, rinv);
                let mr3 = _mm256_mul_ps(_mm256_mul_ps(mr, rinv), rinv);
                a[0] = _mm256_fnmadd_ps(mr3, dx, a[0]);
                a[1] = _mm256_fnmadd_ps(mr3, dy, a[1]);
                a[2] = _mm256_fnmadd_ps(mr3, dz, a[2]);
                if POT {
                    a[3] = _mm256_sub_ps(a[3], mr);
                }
            }
            for (acc, a) in acc.iter_mut().zip(a) {
                acc[part] = a;
            }
        }
        merge(out, &acc);
    }

    /// The spline's constants at support h, for [`Spline::factors`].
    struct Spline {
        h: __m256,
        hinv: __m256,
        h3: __m256,
        h3inv: __m256,
    }

    impl Spline {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn new(h: f32) -> Self {
            Self {
                h: _mm256_set1_ps(h),
                hinv: _mm256_set1_ps(1.0 / h),
                h3: _mm256_set1_ps(h * h * h),
                h3inv: _mm256_set1_ps(1.0 / (h * h * h)),
            }
        }

        /// The force and potential factors (g, p) of a unit mass at
        /// u = r/h (`rinv` = 1/r, `rinv3` = 1/r³), the spline's three pieces
        /// blended by mask (Newtonian from u = 1).
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        unsafe fn factors(&self, u: __m256, rinv: __m256, rinv3: __m256) -> (__m256, __m256) {
            let c = |v: f32| _mm256_set1_ps(v);
            let u2 = _mm256_mul_ps(u, u);
            // The two inner pieces share their factors 1/h³ and 1/h, applied
            // once after the blend (the same products, so the same bits).
            // u < 1/2
            let g_in = _mm256_fmadd_ps(
                u2,
                _mm256_fmsub_ps(c(32.0), u, c(192.0 / 5.0)),
                c(32.0 / 3.0),
            );
            let p_in = _mm256_fnmadd_ps(
                u2,
                _mm256_fmadd_ps(
                    u2,
                    _mm256_fmsub_ps(c(32.0 / 5.0), u, c(48.0 / 5.0)),
                    c(16.0 / 3.0),
                ),
                c(14.0 / 5.0),
            );
            // 1/2 <= u < 1
            let poly_g = _mm256_fmadd_ps(
                u,
                _mm256_fmadd_ps(
                    u,
                    _mm256_fmadd_ps(u, c(-32.0 / 3.0), c(192.0 / 5.0)),
                    c(-48.0),
                ),
                c(64.0 / 3.0),
            );
            let g_mid = _mm256_fnmadd_ps(c(1.0 / 15.0), _mm256_mul_ps(rinv3, self.h3), poly_g);
            // −(u² (…) + (r⁻¹h/15 − 16/5)), negated exactly by the signs of
            // the fused operations (round to nearest is symmetric): times
            // 1/h it is the −1/h × (…) of the piece.
            let minus_poly_p = _mm256_fnmadd_ps(
                u2,
                _mm256_fmadd_ps(
                    u,
                    _mm256_fmadd_ps(
                        u,
                        _mm256_fmadd_ps(u, c(-32.0 / 15.0), c(48.0 / 5.0)),
                        c(-16.0),
                    ),
                    c(32.0 / 3.0),
                ),
                _mm256_fnmadd_ps(c(1.0 / 15.0), _mm256_mul_ps(rinv, self.h), c(16.0 / 5.0)),
            );
            let inner = _mm256_cmp_ps::<_CMP_LT_OQ>(u, c(0.5));
            let within = _mm256_cmp_ps::<_CMP_LT_OQ>(u, c(1.0));
            let g_soft = _mm256_mul_ps(self.h3inv, _mm256_blendv_ps(g_mid, g_in, inner));
            let p_soft = _mm256_mul_ps(self.hinv, _mm256_blendv_ps(minus_poly_p, p_in, inner));
            let g = _mm256_blendv_ps(rinv3, g_soft, within);
            let p = _mm256_blendv_ps(rinv, p_soft, within);
            (g, p)
        }
    }

    /// Spline-softened point masses (eq. 3.13, the branches of
    /// `spline_factors_f32` blended by mask); a source at zero distance (the
    /// target itself) is skipped.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval_near<const POT: bool>(
        t: [f32; 3],
        l: &[Vec<f32>; 4],
        h: f32,
        out: &mut [[f32; LANES]; 4],
    ) {
        let t = splat(t);
        let c = |v: f32| _mm256_set1_ps(v);
        let spline = Spline::new(h);
        let (one, zero) = (c(1.0), _mm256_setzero_ps());
        let hinv = spline.hinv;
        // Beyond this r² every lane's u = r/h (from the rsqrt estimate, relative
        // error < 1e-6) is ≥ 1, so the blend below would pick the Newtonian
        // factors: eight such sources take them directly, with the same bits.
        let outside2 = c(h * h * (1.0 + 1.0e-5));
        let tiny = c(f32::MIN_POSITIVE);
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        let n = l[0].len();
        // One half of the 16 lanes at a time, the same sums in each: four
        // accumulators live rather than eight, no spills to the stack.
        for part in 0..2 {
            let mut a = [_mm256_setzero_ps(); 4];
            for o in (8 * part..n).step_by(LANES) {
                let (dx, dy, dz, r2) = separation(&t, l, o);
                if _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(r2, outside2)) == 0xff {
                    let m = load(&l[3], o);
                    let rinv = rsqrt(r2);
                    let rinv3 = _mm256_mul_ps(_mm256_mul_ps(rinv, rinv), rinv);
                    let mg = _mm256_mul_ps(m, rinv3);
                    a[0] = _mm256_fnmadd_ps(mg, dx, a[0]);
                    a[1] = _mm256_fnmadd_ps(mg, dy, a[1]);
                    a[2] = _mm256_fnmadd_ps(mg, dz, a[2]);
                    if POT {
                        a[3] = _mm256_fnmadd_ps(m, rinv, a[3]);
                    }
                    continue;
                }
                // A source at zero distance has zero separation: without φ
                // a finite factor times it adds +0 to sums that start at +0
                // and never become −0, so a floor on r² skips it (the inner
                // piece's factor is finite there; the others, infinite, are
                // blended away). With φ its mass is masked.
                let (r2, m) = if POT {
                    let valid = _mm256_cmp_ps::<_CMP_GT_OQ>(r2, zero);
                    (
                        _mm256_blendv_ps(one, r2, valid),
                        _mm256_and_ps(load(&l[3], o), valid),
                    )
                } else {
                    (_mm256_max_ps(r2, tiny), load(&l[3], o))
                };
                let rinv = rsqrt(r2);
                let u = _mm256_mul_ps(_mm256_mul_ps(r2, rinv), hinv);
                let rinv3 = _mm256_mul_ps(_mm256_mul_ps(rinv, rinv), rinv);
                let (g, p) = spline.factors(u, rinv, rinv3);
                let mg = _mm256_mul_ps(m, g);
                a[0] = _mm256_fnmadd_ps(mg, dx, a[0]);
                a[1] = _mm256_fnmadd_ps(mg, dy, a[1]);
                a[2] = _mm256_fnmadd_ps(mg, dz, a[2]);
                if POT {
                    a[3] = _mm256_fnmadd_ps(m, p, a[3]);
                }
            }
            for (acc, a) in acc.iter_mut().zip(a) {
                acc[part] = a;
            }
        }
        merge(out, &acc);
    }

    /// Q x (components) and x·Q·x for the cells at `o` of a cell list
    /// (columns 4..10 the quadrupole xx yy zz xy xz yz).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn quad_apply(
        c: &[Vec<f32>],
        o: usize,
        dx: __m256,
        dy: __m256,
        dz: __m256,
    ) -> (__m256, __m256, __m256, __m256) {
        let (qxx, qyy, qzz) = (load(&c[4], o), load(&c[5], o), load(&c[6], o));
        let (qxy, qxz, qyz) = (load(&c[7], o), load(&c[8], o), load(&c[9], o));
        let qx = _mm256_fmadd_ps(qxz, dz, _mm256_fmadd_ps(qxy, dy, _mm256_mul_ps(qxx, dx)));
        let qy = _mm256_fmadd_ps(qyz, dz, _mm256_fmadd_ps(qyy, dy, _mm256_mul_ps(qxy, dx)));
        let qz = _mm256_fmadd_ps(qzz, dz, _mm256_fmadd_ps(qyz, dy, _mm256_mul_ps(qxz, dx)));
        let rqr = _mm256_fmadd_ps(dz, qz, _mm256_fmadd_ps(dy, qy, _mm256_mul_ps(dx, qx)));
        (qx, qy, qz, rqr)
    }

    /// acc += radial · x + f · (Q x), per component.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn add_radial_and_quad(
        acc: &mut [__m256; 4],
        radial: __m256,
        x: [__m256; 3],
        f: __m256,
        qx: [__m256; 3],
    ) {
        for c in 0..3 {
            acc[c] = _mm256_add_ps(
                acc[c],
                _mm256_fmadd_ps(radial, x[c], _mm256_mul_ps(qx[c], f)),
            );
        }
    }

    /// Cells: monopole plus quadrupole of eq. 3.10 and its gradient.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval_cells<const POT: bool>(
        t: [f32; 3],
        c: &[Vec<f32>; 10],
        out: &mut [[f32; LANES]; 4],
    ) {
        let t = splat(t);
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        let n = c[0].len();
        // One half of the 16 lanes at a time, the same sums in each: four
        // accumulators live rather than eight, no spills to the stack.
        for part in 0..2 {
            let mut a = [_mm256_setzero_ps(); 4];
            for o in (8 * part..n).step_by(LANES) {
                let (dx, dy, dz, r2) = separation(&t, c, o);
                let m = load(&c[3], o);
                let rinv = rsqrt(r2);
                let rinv2 = _mm256_mul_ps(rinv, rinv);
                let rinv3 = _mm256_mul_ps(rinv, rinv2);
                let rinv5 = _mm256_mul_ps(rinv3, rinv2);
                let (qx, qy, qz, rqr) = quad_apply(c, o, dx, dy, dz);
                // radial = −m/r³ − 5/2 (r·Q·r)/r⁷
                let radial = _mm256_fnmadd_ps(
                    _mm256_mul_ps(_mm256_set1_ps(2.5), rqr),
                    _mm256_mul_ps(rinv5, rinv2),
                    _mm256_sub_ps(_mm256_setzero_ps(), _mm256_mul_ps(m, rinv3)),
                );
                add_radial_and_quad(&mut a, radial, [dx, dy, dz], rinv5, [qx, qy, qz]);
                // φ −= m/r + (r·Q·r)/(2 r⁵)
                let phi = _mm256_fmadd_ps(
                    _mm256_mul_ps(_mm256_set1_ps(0.5), rqr),
                    rinv5,
                    _mm256_mul_ps(m, rinv),
                );
                if POT {
                    a[3] = _mm256_sub_ps(a[3], phi);
                }
            }
            for (acc, a) in acc.iter_mut().zip(a) {
                acc[part] = a;
            }
        }
        merge(out, &acc);
    }

    /// Cells within the softening: the terms of the portable `eval_soft`,
    /// the spline's pieces blended by mask.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval_soft<const POT: bool>(
        t: [f32; 3],
        c: &[Vec<f32>; 11],
        h: f32,
        out: &mut [[f32; LANES]; 4],
    ) {
        let t = splat(t);
        let k = |v: f32| _mm256_set1_ps(v);
        let spline = Spline::new(h);
        let (hv, hinv) = (spline.h, spline.hinv);
        let h5inv = k(1.0 / (h * h * h * h * h));
        let h7inv = k(1.0 / (h * h * h * h * h * h * h));
        let (half, one) = (k(0.5), k(1.0));
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        let n = c[0].len();
        // One half of the 16 lanes at a time, the same sums in each: four
        // accumulators live rather than eight, no spills to the stack.
        for part in 0..2 {
            let mut a = [_mm256_setzero_ps(); 4];
            for o in (8 * part..n).step_by(LANES) {
                let (dx, dy, dz, r2) = separation(&t, c, o);
                let m = load(&c[3], o);
                let rinv = rsqrt(r2);
                let rinv2 = _mm256_mul_ps(rinv, rinv);
                let rinv3 = _mm256_mul_ps(rinv2, rinv);
                let rinv5 = _mm256_mul_ps(rinv3, rinv2);
                let u = _mm256_mul_ps(_mm256_mul_ps(r2, rinv), hinv);
                let ui = _mm256_mul_ps(hv, rinv);
                let ui2 = _mm256_mul_ps(ui, ui);
                let ui3 = _mm256_mul_ps(ui2, ui);
                let ui5 = _mm256_mul_ps(ui3, ui2);
                let (g, p) = spline.factors(u, rinv, rinv3);
                // p2, p3 (`spline_hessian_factors`).
                let p2_in = _mm256_mul_ps(h5inv, _mm256_fnmadd_ps(k(96.0), u, k(384.0 / 5.0)));
                let p3_in = _mm256_mul_ps(_mm256_mul_ps(k(-96.0), h7inv), ui);
                let p2_mid = _mm256_mul_ps(
                    h5inv,
                    _mm256_fnmadd_ps(
                        k(0.2),
                        ui5,
                        _mm256_fmadd_ps(k(32.0), u, _mm256_fmsub_ps(k(48.0), ui, k(384.0 / 5.0))),
                    ),
                );
                let p3_mid = _mm256_mul_ps(
                    h7inv,
                    _mm256_fmadd_ps(
                        ui5,
                        ui2,
                        _mm256_fmsub_ps(k(32.0), ui, _mm256_mul_ps(k(48.0), ui3)),
                    ),
                );
                let p2_out = _mm256_mul_ps(k(3.0), rinv5);
                let p3_out = _mm256_mul_ps(k(-15.0), _mm256_mul_ps(rinv5, rinv2));
                let inner = _mm256_cmp_ps::<_CMP_LT_OQ>(u, half);
                let within = _mm256_cmp_ps::<_CMP_LT_OQ>(u, one);
                let pick = |o: __m256, m: __m256, i: __m256| {
                    _mm256_blendv_ps(o, _mm256_blendv_ps(m, i, inner), within)
                };
                let p2 = pick(p2_out, p2_mid, p2_in);
                let p3 = pick(p3_out, p3_mid, p3_in);
                let sp = load(&c[10], o);
                let (qx, qy, qz, rqr) = quad_apply(c, o, dx, dy, dz);
                let sixth = k(1.0 / 6.0);
                // radial = −m g + (p3 rqr + S (5 p2 + r² p3)) / 6
                let s_r = _mm256_mul_ps(sp, _mm256_fmadd_ps(r2, p3, _mm256_mul_ps(k(5.0), p2)));
                let radial =
                    _mm256_fmsub_ps(_mm256_fmadd_ps(p3, rqr, s_r), sixth, _mm256_mul_ps(m, g));
                let qf = _mm256_mul_ps(p2, k(1.0 / 3.0));
                add_radial_and_quad(&mut a, radial, [dx, dy, dz], qf, [qx, qy, qz]);
                // φ −= m p + (p2 rqr + S (r² p2 − 3 g)) / 6
                let s_p = _mm256_mul_ps(sp, _mm256_fmsub_ps(r2, p2, _mm256_mul_ps(k(3.0), g)));
                let phi =
                    _mm256_fmadd_ps(_mm256_fmadd_ps(p2, rqr, s_p), sixth, _mm256_mul_ps(m, p));
                if POT {
                    a[3] = _mm256_sub_ps(a[3], phi);
                }
            }
            for (acc, a) in acc.iter_mut().zip(a) {
                acc[part] = a;
            }
        }
        merge(out, &acc);
    }
}

#[inline(always)]
fn eval_target_generic(t: [f32; 3], lists: &[&Lists], h: f32) -> [f64; 4] {
    let mut acc = [[0.0f32; LANES]; 4];
    for l in lists {
        eval_far(t, &l.far, &mut acc);
        eval_near(t, &l.near, h, &mut acc);
        eval_cells(t, &l.cells, &mut acc);
        eval_soft(t, &l.soft, h, &mut acc);
    }
    let mut out = [0.0f64; 4];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.iter().map(|&v| v as f64).sum();
    }
    out
}

/// Adds lane accumulators into `out`.
#[inline(always)]
fn merge(out: &mut [[f32; LANES]; 4], acc: &[[f32; LANES]; 4]) {
    for (o, a) in out.iter_mut().zip(acc) {
        for (x, y) in o.iter_mut().zip(a) {
            *x += *y;
        }
    }
}

/// Newtonian point masses: a -= m r/r³, φ -= m/r (G applied by the caller).
#[inline(always)]
fn eval_far(t: [f32; 3], l: &[Vec<f32>; 4], out: &mut [[f32; LANES]; 4]) {
    // Local accumulators stay in registers; the caller's array would be a
    // loop-carried dependency through memory.
    let mut acc = [[0.0f32; LANES]; 4];
    let n = l[0].len();
    for s in (0..n).step_by(LANES) {
        let (x, y, z, m) = (
            &l[0][s..s + LANES],
            &l[1][s..s + LANES],
            &l[2][s..s + LANES],
            &l[3][s..s + LANES],
        );
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = 1.0 / r2.sqrt();
            let mr = m[j] * rinv;
            let mr3 = mr * rinv * rinv;
            acc[0][j] -= mr3 * dx;
            acc[1][j] -= mr3 * dy;
            acc[2][j] -= mr3 * dz;
            acc[3][j] -= mr;
        }
    }
    merge(out, &acc);
}

/// Spline-softened point masses; a source at zero distance (the target) is skipped.
#[inline(always)]
fn eval_near(t: [f32; 3], l: &[Vec<f32>; 4], h: f32, out: &mut [[f32; LANES]; 4]) {
    let mut acc = [[0.0f32; LANES]; 4];
    let n = l[0].len();
    let hinv = 1.0 / h;
    for s in (0..n).step_by(LANES) {
        let (x, y, z, m) = (
            &l[0][s..s + LANES],
            &l[1][s..s + LANES],
            &l[2][s..s + LANES],
            &l[3][s..s + LANES],
        );
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let valid = r2 > 0.0;
            let r2 = if valid { r2 } else { 1.0 };
            let mj = if valid { m[j] } else { 0.0 };
            let (g, p) = spline_factors_f32(r2, h, hinv);
            acc[0][j] -= mj * g * dx;
            acc[1][j] -= mj * g * dy;
            acc[2][j] -= mj * g * dz;
            acc[3][j] -= mj * p;
        }
    }
    merge(out, &acc);
}

/// Cells: monopole plus quadrupole of eq. 3.10 and its gradient.
#[inline(always)]
fn eval_cells(t: [f32; 3], c: &[Vec<f32>; 10], out: &mut [[f32; LANES]; 4]) {
    let mut acc = [[0.0f32; LANES]; 4];
    let n = c[0].len();
    for s in (0..n).step_by(LANES) {
        let sl = |i: usize| &c[i][s..s + LANES];
        let (x, y, z, m) = (sl(0), sl(1), sl(2), sl(3));
        let (qxx, qyy, qzz, qxy, qxz, qyz) = (sl(4), sl(5), sl(6), sl(7), sl(8), sl(9));
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = 1.0 / r2.sqrt();
            let rinv2 = rinv * rinv;
            let rinv3 = rinv * rinv2;
            let rinv5 = rinv3 * rinv2;
            let q = [qxx[j], qyy[j], qzz[j], qxy[j], qxz[j], qyz[j]];
            let (qx, qy, qz, rqr) = quad_apply(q, dx, dy, dz);
            let radial = -m[j] * rinv3 - 2.5 * rqr * rinv5 * rinv2;
            acc[0][j] += radial * dx + qx * rinv5;
            acc[1][j] += radial * dy + qy * rinv5;
            acc[2][j] += radial * dz + qz * rinv5;
            acc[3][j] -= m[j] * rinv + 0.5 * rqr * rinv5;
        }
    }
    merge(out, &acc);
}

/// Q x (components) and x·Q·x, for the quadrupole xx yy zz xy xz yz `q`.
#[inline(always)]
fn quad_apply(q: [f32; 6], dx: f32, dy: f32, dz: f32) -> (f32, f32, f32, f32) {
    let [qxx, qyy, qzz, qxy, qxz, qyz] = q;
    let qx = qxx * dx + qxy * dy + qxz * dz;
    let qy = qxy * dx + qyy * dy + qyz * dz;
    let qz = qxz * dx + qyz * dy + qzz * dz;
    (qx, qy, qz, dx * qx + dy * qy + dz * qz)
}

/// Cells within the softening: the softened kernel's monopole, quadrupole
/// and second-moment terms. With p the potential factor of a unit mass
/// (φ = −m p), g its force factor and p2, p3 its higher radial factors
/// (`spline_hessian_factors`), a cell of traceless quadrupole Q and second
/// moment S = Σ m |d|² gives at offset x
/// φ = −m p − [p2 (x·Q·x) + S (r² p2 − 3 g)] / 6 and
/// a = [−m g + (p3 (x·Q·x) + S (5 p2 + r² p3)) / 6] x + (p2 / 3) Q x;
/// beyond h these are the Newtonian terms of [`eval_cells`] (the S terms vanish).
#[inline(always)]
fn eval_soft(t: [f32; 3], c: &[Vec<f32>; 11], h: f32, out: &mut [[f32; LANES]; 4]) {
    let mut acc = [[0.0f32; LANES]; 4];
    let n = c[0].len();
    let hinv = 1.0 / h;
    for s in (0..n).step_by(LANES) {
        let sl = |i: usize| &c[i][s..s + LANES];
        let (x, y, z, m) = (sl(0), sl(1), sl(2), sl(3));
        let (qxx, qyy, qzz, qxy, qxz, qyz) = (sl(4), sl(5), sl(6), sl(7), sl(8), sl(9));
        let spread = sl(10);
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = 1.0 / r2.sqrt();
            let (g, p) = spline_factors_f32(r2, h, hinv);
            let (p2, p3) = spline_hessian_factors_f32(r2, rinv, h, hinv);
            let q = [qxx[j], qyy[j], qzz[j], qxy[j], qxz[j], qyz[j]];
            let (qx, qy, qz, rqr) = quad_apply(q, dx, dy, dz);
            let sj = spread[j];
            let radial = -m[j] * g + (p3 * rqr + sj * (5.0 * p2 + r2 * p3)) * (1.0 / 6.0);
            let qf = p2 * (1.0 / 3.0);
            acc[0][j] += radial * dx + qf * qx;
            acc[1][j] += radial * dy + qf * qy;
            acc[2][j] += radial * dz + qf * qz;
            acc[3][j] -= m[j] * p + (p2 * rqr + sj * (r2 * p2 - 3.0 * g)) * (1.0 / 6.0);
        }
    }
    merge(out, &acc);
}

/// Single-threaded split of a full tree-gravity pass into list building and list
/// evaluation: returns (walk seconds, evaluation seconds, interactions).
#[doc(hidden)]
pub fn profile_split(tree: &Tree, opening: Opening, support_h: f64) -> (f64, f64, u64) {
    let mut w = Walker::default();
    let mut out = vec![[0.0f64; 4]; 4096];
    let (mut tw, mut te, mut ni) = (0.0, 0.0, 0u64);
    for_each_group_lists(
        tree,
        opening,
        support_h,
        &mut w,
        |w, targets, centre, dt| {
            tw += dt;
            let t1 = std::time::Instant::now();
            w.lists.pad();
            let _ftz = FlushDenormals::new();
            for &k in targets {
                out[k as usize % 4096] = w.eval(tree.pos[k as usize] - centre, support_h, true);
            }
            te += t1.elapsed().as_secs_f64();
            let l = &w.lists;
            ni += (w.shared_terms()
                + l.cells[0].len()
                + l.soft[0].len()
                + l.near[0].len()
                + l.far[0].len()) as u64
                * targets.len() as u64;
        },
    );
    std::hint::black_box(&out);
    (tw, te, ni)
}

/// Builds every group's lists of a full pass (every particle a target) and
/// hands them to `f` with the group's targets, the super-group centre and the
/// seconds spent building.
fn for_each_group_lists(
    tree: &Tree,
    opening: Opening,
    h: f64,
    w: &mut Walker,
    mut f: impl FnMut(&mut Walker, &[u32], DVec3, f64),
) {
    let all: Vec<u32> = (0..tree.len() as u32).collect();
    for &s in &tree.supers {
        let sn = &tree.nodes[s as usize];
        let end = sn.first + sn.count;
        let mine = tree.groups_in(s);
        let centre = 0.5 * (sn.lo + sn.hi);
        let t0 = std::time::Instant::now();
        w.prepare(
            tree,
            s,
            &all[sn.first as usize..end as usize],
            opening,
            h,
            None,
        );
        let mut dt = t0.elapsed().as_secs_f64();
        for &g in mine {
            let gn = &tree.nodes[g as usize];
            let targets = &all[gn.first as usize..(gn.first + gn.count) as usize];
            let t0 = std::time::Instant::now();
            w.group_lists(tree, g, targets, centre, opening, h, None);
            dt += t0.elapsed().as_secs_f64();
            f(w, targets, centre, dt);
            dt = 0.0;
        }
    }
}

/// Interaction-list lengths of a full pass, summed over the targets: (cells,
/// softened ones included; near particles within the softening of the group;
/// far particles).
#[doc(hidden)]
pub fn list_composition(tree: &Tree, opening: Opening, support_h: f64) -> (u64, u64, u64) {
    let mut w = Walker::default();
    let (mut c, mut nn, mut f) = (0u64, 0u64, 0u64);
    for_each_group_lists(tree, opening, support_h, &mut w, |w, targets, _, _| {
        let k = targets.len() as u64;
        c += (w.shared_terms() + w.lists.cells[0].len() + w.lists.soft[0].len()) as u64 * k;
        nn += w.lists.near[0].len() as u64 * k;
        f += w.lists.far[0].len() as u64 * k;
    });
    (c, nn, f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The AVX2 kernels (rsqrt with a Newton step, branches blended by mask)
    /// give the portable kernels' sums to f32 precision, for near particles
    /// spanning every branch of the spline (and one at zero distance), far
    /// particles and quadrupole cells.
    #[test]
    fn avx2_kernels_match_portable_ones() {
        #[cfg(target_arch = "x86_64")]
        {
            if !(std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma"))
            {
                return;
            }
            let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
            let h = 0.6f32;
            let mut lists = Lists::default();
            let push = |v: &mut [Vec<f32>], x: [f32; 3], rest: &[f32]| {
                for (c, val) in v.iter_mut().zip(x.iter().chain(rest)) {
                    c.push(*val);
                }
            };
            let t = [0.1f32, -0.2, 0.05];
            push(&mut lists.near, t, &[1.0]);
            for _ in 0..200 {
                let r = rng.random_range(0.0..1.5 * h);
                let d = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
                let x =
                    DVec3::new(t[0] as f64, t[1] as f64, t[2] as f64) + d.normalize() * r as f64;
                push(
                    &mut lists.near,
                    [x.x as f32, x.y as f32, x.z as f32],
                    &[rng.random_range(0.1..1.0)],
                );
            }
            for _ in 0..100 {
                let x: [f32; 3] = [
                    rng.random_range(2.0..5.0),
                    rng.random_range(-3.0..3.0),
                    rng.random(),
                ];
                push(&mut lists.far, x, &[rng.random_range(0.1..1.0)]);
                let q: Vec<f32> = (0..7)
                    .map(|k| {
                        if k == 0 {
                            5.0
                        } else {
                            rng.random_range(-0.5..0.5)
                        }
                    })
                    .collect();
                push(&mut lists.cells, [x[1] + 4.0, x[0], x[2]], &q);
            }
            lists.pad();
            let portable = eval_target_generic(t, &[&lists], h);
            // SAFETY: the features were detected above.
            let fast = unsafe { eval_target_avx2::<true>(t, &[&lists], h) };
            let scale: f64 = portable[..3].iter().map(|a| a * a).sum::<f64>().sqrt();
            for k in 0..3 {
                assert!(
                    (fast[k] - portable[k]).abs() < 1e-5 * scale,
                    "{k}: {fast:?} {portable:?}"
                );
            }
            assert!(
                (fast[3] - portable[3]).abs() < 1e-5 * portable[3].abs(),
                "{fast:?} {portable:?}"
            );
            // Without the potential: the same accelerations, bit for bit, and φ = 0.
            // SAFETY: as above.
            let no_phi = unsafe { eval_target_avx2::<false>(t, &[&lists], h) };
            assert_eq!(no_phi, [fast[0], fast[1], fast[2], 0.0]);
            // Each list alone, so that one kernel's error cannot hide behind another's sum.
            for which in 0..3 {
                let mut one = Lists::default();
                match which {
                    0 => one.near = lists.near.clone(),
                    1 => one.far = lists.far.clone(),
                    _ => one.cells = lists.cells.clone(),
                }
                let a = eval_target_generic(t, &[&one], h);
                // SAFETY: as above.
                let b = unsafe { eval_target_avx2::<true>(t, &[&one], h) };
                let s: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
                for k in 0..4 {
                    assert!(
                        (a[k] - b[k]).abs() < 2e-6 * s,
                        "list {which} component {k}: {a:?} {b:?}"
                    );
                }
            }
        }
    }

    /// A cell within the softening, taken through the softened kernel's
    /// multipole (monopole, quadrupole, second moment), gives the direct f64
    /// sum of its spline-softened particles far better than its softened
    /// monopole does, on every piece of the spline and across its joints;
    /// the AVX2 kernel gives the portable one's sums.
    #[test]
    fn softened_cells_match_the_direct_sum_within_the_softening() {
        use crate::core::gravity::softening::spline_factors;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let h = 0.6;
        let pts: Vec<(DVec3, f64)> = (0..24)
            .map(|_| {
                let d = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
                (d * 0.06, rng.random_range(0.5..1.5))
            })
            .collect();
        let m: f64 = pts.iter().map(|p| p.1).sum();
        let com = pts.iter().map(|p| p.0 * p.1).sum::<DVec3>() / m;
        let (mut q, mut spread) = ([0.0; 6], 0.0);
        for &(x, mi) in &pts {
            super::super::add_point_quadrupole(&mut q, x - com, mi);
            spread += mi * (x - com).length_squared();
        }
        let (mut worst_soft, mut worst_mono) = (0.0f64, 0.0f64);
        for k in 0..40 {
            // Targets from 0.15 h to 1.3 h of the cell, in varied directions.
            let r = h * (0.15 + 0.029 * k as f64);
            let dir = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
            let t = com + dir.normalize() * r;
            let mut exact = [0.0f64; 4];
            for &(x, mi) in &pts {
                let d = t - x;
                let (g, p) = spline_factors(d.length(), h);
                for c in 0..3 {
                    exact[c] -= mi * g * d[c];
                }
                exact[3] -= mi * p;
            }
            // Relative to the target's own position, as the walk's centre.
            let rel = com - t;
            let mut soft = Lists::default();
            for (c, v) in soft.soft.iter_mut().zip(
                [rel.x, rel.y, rel.z, m]
                    .into_iter()
                    .chain(q)
                    .chain([spread]),
            ) {
                c.push(v as f32);
            }
            let mut mono = Lists::default();
            for (c, v) in mono.near.iter_mut().zip([rel.x, rel.y, rel.z, m]) {
                c.push(v as f32);
            }
            soft.pad();
            mono.pad();
            let a = eval_target_generic([0.0; 3], &[&soft], h as f32);
            let b = eval_target_generic([0.0; 3], &[&mono], h as f32);
            let norm = exact[..3].iter().map(|v| v * v).sum::<f64>().sqrt();
            let err = |f: [f64; 4]| {
                (0..3)
                    .map(|c| (f[c] - exact[c]).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / norm
            };
            worst_soft = worst_soft.max(err(a));
            worst_mono = worst_mono.max(err(b));
            assert!(
                (a[3] - exact[3]).abs() < 1e-4 * exact[3].abs(),
                "r {r}: φ {} {}",
                a[3],
                exact[3]
            );
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features were detected.
                let f = unsafe { eval_target_avx2::<true>([0.0; 3], &[&soft], h as f32) };
                for c in 0..4 {
                    assert!(
                        (f[c] - a[c]).abs() < 1e-5 * norm.max(a[3].abs()),
                        "r {r} {c}: {f:?} {a:?}"
                    );
                }
                // SAFETY: as above.
                let g = unsafe { eval_target_avx2::<false>([0.0; 3], &[&soft], h as f32) };
                assert_eq!(g, [f[0], f[1], f[2], 0.0], "without φ, r {r}");
            }
        }
        assert!(
            worst_mono > 1e-3,
            "the cell is extended enough to test: {worst_mono}"
        );
        assert!(
            worst_soft < 0.05 * worst_mono,
            "softened multipole {worst_soft} vs monopole {worst_mono}"
        );
    }
}
