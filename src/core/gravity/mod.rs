//! Self-gravity: the family of gravity models (none, tree, direct sum).
//!
//! Every model softens with the cubic spline of eq. 3.13 at the same
//! Plummer-equivalent ε, so the tree and the direct sum differ only by the
//! multipole truncation.

pub mod direct;
pub mod softening;

use crate::core::particles::Particles;
use crate::core::tree::walk::{tree_gravity, Opening, WalkStats};
use crate::core::tree::{KeptTree, Tree, TreeShape};
use glam::DVec3;
use rayon::prelude::*;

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
            shape: TreeShape::default(),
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
    /// Counts of the last walk.
    pub last_walk: WalkStats,
}

impl Gravity {
    /// A solver of the given model.
    pub fn new(model: GravityModel, params: GravityParams) -> Self {
        Self {
            model,
            params,
            kept: KeptTree::default(),
            last_walk: WalkStats::default(),
        }
    }

    /// The tree of the last force computation (tree model only).
    pub fn tree(&self) -> Option<&Tree> {
        self.kept.tree.as_ref()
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
        let h = softening::support_for_epsilon(self.params.softening);
        match self.model {
            GravityModel::None => {
                for i in 0..p.len() {
                    if active.is_none_or(|a| a[i]) {
                        acc[i] = DVec3::ZERO;
                        pot[i] = 0.0;
                    }
                }
            }
            GravityModel::Direct => {
                let targets: Vec<usize> = (0..p.len())
                    .filter(|&i| active.is_none_or(|a| a[i]))
                    .collect();
                let res: Vec<(DVec3, f64)> = targets
                    .par_iter()
                    .map(|&i| direct::direct_at(&p.pos, &p.mass, p.pos[i], h))
                    .collect();
                for (&i, (a, ph)) in targets.iter().zip(res) {
                    acc[i] = a;
                    pot[i] = ph;
                }
                let n = targets.len() as u64;
                self.last_walk = WalkStats {
                    targets: n,
                    node_interactions: 0,
                    particle_interactions: n * p.len() as u64,
                };
            }
            GravityModel::Tree => {
                if self.kept.tree.as_ref().is_none_or(|t| t.len() != p.len()) {
                    self.prepare(p);
                }
                let tree = self.kept.tree.as_ref().expect("tree prepared");
                self.last_walk =
                    tree_gravity(tree, self.params.opening, h, active, old_acc, acc, pot);
            }
        }
    }
}
