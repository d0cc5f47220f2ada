//! The ghosts of SPH over ranks: what a rank asks of the others (the boxes
//! of its active gas with their reach) and what an owner answers with; the
//! exchange itself is [`super::ranks`].

use super::density::DensityResult;
use crate::core::particles::Particles;
use crate::core::space::Boundary;
use crate::core::tree::neighbours::candidates_near_box;
use crate::core::tree::Tree;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The hook of [`Hydro::forces_with`] over ranks: given the tree, the
/// targets (tree positions) and their density results, the new
/// (h, ρ, f, ∇·v, |∇×v|) of the ghosts their owners updated, by tree position.
pub type Refresh<'a> = dyn Fn(&Tree, &[usize], &[DensityResult]) -> Vec<(usize, [f64; 5])> + 'a;

/// The smoothing length an active particle may reach in one density loop,
/// over its predicted one (the reach of the ghost exchange; doubled and
/// redone where a loop went beyond).
pub const GROWTH: f64 = 1.25;

/// Exchanges redone at most before a run over ranks gives up (h grew past
/// 2^7 times the growth in one step: a broken state).
pub(super) const MAX_TRIES: usize = 8;

/// A box of a rank's active gas and how far its neighbour sums reach [kpc].
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub(super) struct Reach {
    pub(super) lo: [f64; 3],
    pub(super) hi: [f64; 3],
    pub(super) h: f64,
}

/// The ghosts of the last SPH force computation over ranks.
#[derive(Clone, Debug, Default)]
pub struct Halo {
    /// This rank's gas then the ghosts, rank after rank: the set the SPH
    /// loops ran on (gas only).
    pub ext: Particles,
    /// This rank's gas count (the first of `ext`).
    pub n_own: usize,
    /// Per rank, this rank's gas indices sent to it as ghosts (ascending).
    pub sent: Vec<Vec<usize>>,
    /// Per rank, the index in `ext` of the first ghost from it.
    pub first: Vec<usize>,
}

/// The boxes of the active gas of `tree` (one per group with active
/// particles) with reach `hq` (tree order) at most.
pub(super) fn requests(tree: &Tree, hq: &[f64], active: &[bool]) -> Vec<Reach> {
    tree.groups
        .par_iter()
        .filter_map(|&g| {
            let node = &tree.nodes[g as usize];
            let range = node.first as usize..(node.first + node.count) as usize;
            let mut lo = DVec3::splat(f64::INFINITY);
            let mut hi = DVec3::splat(f64::NEG_INFINITY);
            let mut h: f64 = 0.0;
            for k in range.filter(|&k| active[tree.order[k] as usize]) {
                lo = lo.min(tree.pos[k]);
                hi = hi.max(tree.pos[k]);
                h = h.max(hq[k]);
            }
            (h > 0.0).then(|| Reach {
                lo: lo.to_array(),
                hi: hi.to_array(),
                h,
            })
        })
        .collect()
}

/// This rank's gas (ascending gas indices) that another rank's `boxes` can
/// meet: closer to a box than the box's reach or the particle's own `hq`
/// (tree order; `hmax` its largest per cell), through the periodic images.
pub(super) fn query(
    tree: &Tree,
    hq: &[f64],
    hmax: &[f64],
    boundary: &Boundary,
    boxes: &[Reach],
) -> Vec<usize> {
    if tree.nodes.is_empty() || boxes.is_empty() {
        return Vec::new();
    }
    let found: Vec<Vec<u32>> = boxes
        .par_iter()
        .map_init(Vec::new, |pool: &mut Vec<u32>, b| {
            let (lo, hi) = (DVec3::from_array(b.lo), DVec3::from_array(b.hi));
            let mut out = Vec::new();
            let mut shifts = Vec::new();
            boundary.box_shifts(lo, hi, b.h.max(hmax[0]), &mut shifts);
            for shift in shifts {
                let (lo, hi) = (lo + shift, hi + shift);
                pool.clear();
                candidates_near_box(tree, lo, hi, |n| b.h.max(hmax[n]), pool);
                out.extend(pool.iter().copied().filter(|&k| {
                    let x = tree.pos[k as usize];
                    let d = (lo - x).max(DVec3::ZERO).max(x - hi).length();
                    d < b.h.max(hq[k as usize])
                }));
            }
            out
        })
        .collect();
    let mut mark = vec![false; tree.len()];
    for k in found.into_iter().flatten() {
        mark[tree.order[k as usize] as usize] = true;
    }
    (0..mark.len()).filter(|&i| mark[i]).collect()
}
