//! Self-gravity: the family of gravity models (none, tree, direct sum).
//!
//! Every model softens with the cubic spline of eq. 3.13 at the same
//! Plummer-equivalent ε, so the tree and the direct sum differ only by the
//! multipole truncation.

pub mod criterion;
pub mod direct;
pub mod kernels;
pub mod lists;
pub mod local;
pub mod profile;
pub mod remote;
pub mod softening;
pub mod summary;
pub mod types;
pub mod walk;

pub use criterion::Opening;
pub use kernels::use_portable_kernels;
pub use profile::{list_composition, profile_split};
pub use types::{OldAcc, WalkStats};
pub use walk::{gravity_at, tree_gravity};

use crate::core::particles::Particles;
use crate::core::tree::{KeptTree, TreeShape};
use glam::DVec3;
use rayon::prelude::*;
use walk::gravity_at_with;

/// Allowed opening angle θ of the geometric criterion (dimensionless; below
/// 0.05 the walk is a slow direct sum).
pub const OPENING_ANGLE_RANGE: crate::core::range::Range =
    crate::core::range::Range::new(0.05, 1.2);

/// Parameters shared by the gravity models.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GravityParams {
    /// Plummer-equivalent softening ε [kpc]; the spline reaches Newtonian at 2.8 ε.
    pub softening: f64,
    /// Opening criterion of the tree walk.
    pub opening: Opening,
    /// Leaf and group sizes of the tree.
    pub shape: TreeShape,
}

impl Default for GravityParams {
    fn default() -> Self {
        Self {
            softening: 0.01,
            opening: Opening::Geometric { theta: 0.7 },
            shape: TreeShape::GRAVITY,
        }
    }
}

/// Which gravity model a scene uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum GravityModel {
    /// No self-gravity: accelerations are zero and nothing is computed.
    None,
    /// Barnes–Hut tree with quadrupoles.
    Tree,
    /// O(N²) direct summation.
    Direct,
}

/// The gravity solver of a run: a model, its parameters, and the tree kept
/// between steps.
#[derive(Clone, Debug)]
pub struct Gravity {
    /// The model in use.
    pub model: GravityModel,
    /// Its parameters (may change between steps).
    pub params: GravityParams,
    /// The tree of the last force computation (tree model only), rebuilt or
    /// refitted each step.
    pub kept: KeptTree,
    /// Counts of the last walk (on several ranks: this rank's interactions,
    /// its own targets' and those walked for other ranks).
    pub last_walk: WalkStats,
    /// The ranks of a multi-process run (`None`: one process): the tree
    /// model then takes its sources from every rank ([`remote`]).
    pub comm: Option<std::sync::Arc<dyn crate::core::domain::Comm>>,
    /// What the force computations exchanged with the other ranks, summed
    /// since the start.
    pub exchange: remote::ExchangeStats,
    /// Interactions of each force the last tree computation returned, in
    /// its order (empty for the other models).
    pub last_costs: Vec<u32>,
}

impl Gravity {
    /// A solver of the given model.
    pub fn new(model: GravityModel, params: GravityParams) -> Self {
        Self {
            model,
            params,
            kept: KeptTree::default(),
            last_walk: WalkStats::default(),
            comm: None,
            exchange: Default::default(),
            last_costs: Vec::new(),
        }
    }

    /// Builds the tree anew (tree model) on the particles' current positions.
    pub fn prepare(&mut self, p: &Particles) {
        if self.model == GravityModel::Tree {
            self.kept.invalidate();
            self.update(p, p.len());
        }
    }

    /// Brings the tree (tree model) to the particles' current positions for a
    /// step that computes `n_active` forces: refitted, or rebuilt when the
    /// particles changed or enough were updated since the build
    /// ([`TreeShape::rebuild_fraction`]).
    pub fn update(&mut self, p: &Particles, n_active: usize) {
        if self.model == GravityModel::Tree {
            self.kept
                .update(&p.pos, &p.mass, self.params.shape, n_active);
        }
    }

    /// Accelerations and potentials at the active particles (all when `active` is
    /// `None`), written into `acc` and `pot`; `old_acc` (|a| per particle) feeds the
    /// relative opening criterion. Call [`Gravity::prepare`] after the particles moved.
    pub fn accelerations(
        &mut self,
        p: &Particles,
        active: Option<&[bool]>,
        old_acc: Option<&[f64]>,
        acc: &mut [DVec3],
        pot: &mut [f64],
    ) {
        let old = old_acc.map(|a| move |i: usize| a[i]);
        let old: Option<&OldAcc<'_>> = old.as_ref().map(|f| f as &OldAcc<'_>);
        for (i, r) in self.at(p, active, old, true) {
            acc[i as usize] = DVec3::new(r[0], r[1], r[2]);
            pot[i as usize] = r[3];
        }
    }

    /// Accelerations and potentials at the active particles (all when `active`
    /// is `None`): (particle index, [a_x, a_y, a_z, φ]) for each [internal
    /// units, (km/s)²], at a cost in proportion to their number; `old_acc`
    /// gives |a| of a particle for the relative criterion. Without
    /// `potential` φ is 0 and the tree walk skips it (the same accelerations,
    /// 10–15% less time on the galaxy).
    pub fn at(
        &mut self,
        p: &Particles,
        active: Option<&[bool]>,
        old_acc: Option<&OldAcc<'_>>,
        potential: bool,
    ) -> Vec<(u32, [f64; 4])> {
        let h = softening::support_for_epsilon(self.params.softening);
        let targets = || -> Vec<u32> {
            match active {
                None => (0..p.len() as u32).collect(),
                Some(a) => (0..p.len() as u32).filter(|&i| a[i as usize]).collect(),
            }
        };
        match self.model {
            GravityModel::None => targets().into_iter().map(|i| (i, [0.0; 4])).collect(),
            GravityModel::Direct => {
                let targets = targets();
                // Over ranks every rank's particles are the sources, rank
                // after rank (the direct sum is for small N: all are sent).
                let gathered: Option<(Vec<DVec3>, Vec<f64>)> = self.comm.as_ref().map(|c| {
                    let all: Vec<(Vec<DVec3>, Vec<f64>)> =
                        crate::core::domain::gather_all(&**c, &(p.pos.clone(), p.mass.clone()));
                    let (mut pos, mut mass) = (Vec::new(), Vec::new());
                    for (x, m) in all {
                        pos.extend(x);
                        mass.extend(m);
                    }
                    (pos, mass)
                });
                let (pos, mass) = gathered
                    .as_ref()
                    .map_or((&p.pos[..], &p.mass[..]), |(x, m)| (&x[..], &m[..]));
                let res: Vec<(u32, [f64; 4])> = targets
                    .par_iter()
                    .map(|&i| {
                        let (a, ph) = direct::direct_at(pos, mass, p.pos[i as usize], h);
                        (i, [a.x, a.y, a.z, if potential { ph } else { 0.0 }])
                    })
                    .collect();
                let n = targets.len() as u64;
                self.last_walk = WalkStats {
                    targets: n,
                    node_interactions: 0,
                    particle_interactions: n * pos.len() as u64,
                };
                res
            }
            GravityModel::Tree => {
                if self.kept.tree.as_ref().is_none_or(|t| t.len() != p.len()) {
                    self.prepare(p);
                }
                let tree = self.kept.tree.as_ref().expect("tree prepared");
                let (res, stats) = match &self.comm {
                    Some(c) => {
                        let (res, stats, xs) = remote::gravity_over_ranks(
                            &**c,
                            tree,
                            self.params.opening,
                            h,
                            active,
                            old_acc,
                            potential,
                        );
                        self.exchange += xs;
                        (res, stats)
                    }
                    None => {
                        let (res, stats, _) = gravity_at_with(
                            tree,
                            self.params.opening,
                            h,
                            active,
                            old_acc,
                            &[],
                            potential,
                        );
                        (res, stats)
                    }
                };
                self.last_walk = stats;
                self.last_costs = res.costs;
                res.forces
            }
        }
    }
}
