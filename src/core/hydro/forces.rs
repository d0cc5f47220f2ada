//! SPH forces (seed ch. 3 §3.2.2): the conservative grad-h force of eq. 3.39,
//! Monaghan viscosity with the signal velocity (eq. 3.31) and the Balsara
//! switch, the entropy change of eq. 3.34, and the maximal signal velocity for
//! the Courant step (eq. 4.2), and the density gradient of eq. 4.39 (for the H2
//! column density), which needs the neighbours' densities. The velocity
//! gradients come from the density loop.
//!
//! Every pair (i, j) closer than max(h_i, h_j) is found from both sides (the walk
//! uses each cell's largest h), and its terms are antisymmetric, so the total
//! momentum change vanishes to round-off. All slices are in tree order.

use super::pairs::{Gathered, Side};
use crate::core::space::Boundary;
use crate::core::tree::neighbours::{for_each_pair_among, Pool, NARROW};
use crate::core::tree::Tree;
use glam::DVec3;
use rayon::prelude::*;

/// Per-particle inputs of the force loop, in tree order.
#[derive(Clone, Copy, Debug)]
pub struct GasView<'a> {
    /// Velocities (predicted, at the force time) [km/s].
    pub vel: &'a [DVec3],
    /// Smoothing lengths [kpc].
    pub h: &'a [f64],
    /// Densities [1e10 M☉/kpc³].
    pub rho: &'a [f64],
    /// grad-h terms f (eq. 3.40).
    pub f_grad: &'a [f64],
    /// Pressures P = A ρ^γ [1e10 M☉/kpc³ (km/s)²].
    pub pressure: &'a [f64],
    /// Sound speeds sqrt(γ P / ρ) [km/s].
    pub sound_speed: &'a [f64],
    /// Time bins at the start of the kick (for the neighbour-bin limiter).
    pub time_bin: &'a [u8],
    /// Particles decoupled from hydro forces (kinetic feedback winds): they
    /// neither feel nor exert pressure and viscous forces (empty: none).
    pub decoupled: &'a [bool],
    /// Boundary conditions.
    pub boundary: Boundary,
}

/// Hydrodynamic acceleration and entropy change of one particle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HydroForce {
    /// Acceleration [km/s per internal time unit].
    pub acc: DVec3,
    /// dA/dt from viscosity (eq. 3.34) [entropy units per internal time].
    pub da_dt: f64,
    /// Largest signal velocity c_i + c_j − 3 w_ij over the neighbours [km/s].
    pub v_sig_max: f64,
    /// Shortest time bin among the neighbours (the particle's own if it has none).
    pub min_ngb_bin: u8,
    /// Density gradient of eq. 4.39, ∇ρ_i = Σ_j m_j (ρ_j − ρ_i) ∇_i W(r_ij, h_i) / ρ_i,
    /// zero for a uniform density [1e10 M☉/kpc⁴].
    pub grad_rho: DVec3,
}

/// Viscosity parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viscosity {
    /// Monaghan α (GADGET-2 default 0.8 in its signal-velocity form; Springel 2005).
    pub alpha: f64,
    /// Adiabatic index γ.
    pub gamma: f64,
    /// Apply the Balsara switch.
    pub balsara: bool,
}

/// Below one target per this many gas particles the force loop takes each
/// neighbour's [`Side`] as it meets it rather than all of them first (a
/// target meets ~60 neighbours: beyond ~1/60 of the gas the table is cheaper).
pub(super) const FEW_TARGETS: usize = 64;

/// The Balsara factor |∇·v| / (|∇·v| + |∇×v| + 1e-4 c/h) (1 in pure compression,
/// 0 in pure shear).
pub fn balsara(div_v: f64, curl_v: f64, c: f64, h: f64) -> f64 {
    let d = div_v.abs();
    d / (d + curl_v + 1e-4 * c / h)
}

/// Hydro accelerations, viscous entropy changes and signal velocities of the
/// particles in `targets`; `balsara_f` holds each particle's switch (1 without it).
pub fn hydro_forces(
    tree: &Tree,
    hmax: &[f64],
    g: &GasView,
    balsara_f: &[f64],
    visc: &Viscosity,
    targets: &[usize],
) -> Vec<HydroForce> {
    hydro_forces_with(tree, hmax, g, balsara_f, visc, targets, false).0
}

/// The neighbours each target of a force loop met, in its pair order: those
/// of target t (tree positions) are [`Neighbours::of`]`(t)`. The limiter's
/// wake-ups read them instead of searching the tree again.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Neighbours {
    /// Where each target's neighbours start, counted over all the targets'
    /// lists in turn (one more than the targets).
    pub offsets: Vec<usize>,
    /// The lists of consecutive targets (one tree group's each), kept apart:
    /// joining them was a serial copy of every pair.
    parts: Vec<Vec<u32>>,
    /// The offset at which each part starts.
    starts: Vec<usize>,
}

impl Neighbours {
    /// The neighbours of target t.
    pub fn of(&self, t: usize) -> &[u32] {
        let (a, b) = (self.offsets[t], self.offsets[t + 1]);
        // The last part starting at or before a holds the list (an empty
        // list may sit at the end of the part before: empty there too).
        let p = self.starts.partition_point(|&s| s <= a) - 1;
        &self.parts[p][a - self.starts[p]..b - self.starts[p]]
    }

    /// The lists of consecutive targets, kept as parts.
    fn from_parts(parts: Vec<Vec<u32>>, lens: impl Iterator<Item = usize>) -> Self {
        let mut offsets = vec![0];
        for l in lens {
            offsets.push(offsets.last().copied().unwrap_or(0) + l);
        }
        let mut starts = Vec::with_capacity(parts.len());
        let mut at = 0;
        for part in &parts {
            starts.push(at);
            at += part.len();
        }
        Self {
            offsets,
            parts,
            starts,
        }
    }
}

/// [`hydro_forces`], and with `record` the neighbours each target met
/// (empty without).
pub fn hydro_forces_with(
    tree: &Tree,
    hmax: &[f64],
    g: &GasView,
    balsara_f: &[f64],
    visc: &Viscosity,
    targets: &[usize],
    record: bool,
) -> (Vec<HydroForce>, Neighbours) {
    // Each particle's side of a pair in one place, its factors taken once;
    // with few targets (most steps), for the neighbours met only: the same
    // expression, so the same bits.
    let side = |j: usize| Side {
        v: g.vel[j].to_array(),
        rho: g.rho[j],
        term: g.f_grad[j] * g.pressure[j] / (g.rho[j] * g.rho[j]),
        inv_h: 1.0 / g.h[j],
        c: g.sound_speed[j],
        bal: balsara_f[j],
        m: tree.mass[j],
        on: if !g.decoupled.is_empty() && g.decoupled[j] {
            0.0
        } else {
            1.0
        },
    };
    let sides: Vec<Side> = if targets.len() * FEW_TARGETS < g.h.len() {
        Vec::new()
    } else {
        (0..g.h.len()).into_par_iter().map(side).collect()
    };
    let side_of = |j: usize| {
        if sides.is_empty() {
            side(j)
        } else {
            sides[j]
        }
    };
    // A target's pairs gathered, then summed four at a time.
    let pair_force = |i: usize, among: &Pool, met: &mut Vec<u32>, pairs: &mut Gathered| {
        let mut min_ngb_bin = g.time_bin[i];
        pairs.clear();
        for_each_pair_among(tree, among, &g.boundary, hmax, g.h, i, |j, rij, r| {
            if record {
                met.push(j as u32);
            }
            min_ngb_bin = min_ngb_bin.min(g.time_bin[j]);
            if sides.is_empty() {
                pairs.push(rij.to_array(), r, &side(j));
            } else {
                pairs.push(rij.to_array(), r, &sides[j]);
            }
        });
        let me = &side_of(i);
        let s = pairs.sums(me, visc.alpha, visc.balsara);
        let rhoi = g.rho[i];
        HydroForce {
            acc: -DVec3::from_array(s.acc),
            da_dt: 0.5 * (visc.gamma - 1.0)
                / crate::core::hydro::eos::rho_gamma_minus_one(visc.gamma, rhoi)
                * s.heat,
            v_sig_max: s.v_sig_max.max(2.0 * g.sound_speed[i]),
            min_ngb_bin,
            grad_rho: DVec3::from_array(s.grad_rho) / rhoi,
        }
    };
    // One candidate walk per tree group with targets and image, shared by
    // its targets (the same pairs, in the same order, as a walk per target).
    let jobs = tree
        .split_by_cells(&tree.groups, targets, |t| t)
        .expect("targets ascending in tree order");
    #[allow(clippy::type_complexity)]
    let per_group: Vec<(Vec<HydroForce>, Vec<usize>, Vec<u32>)> = jobs
        .into_par_iter()
        .map_init(
            || (Pool::default(), Pool::default(), Gathered::default()),
            |(candidates, narrow, pairs), (_, range)| {
                let mine = &targets[range];
                candidates.fill_pairs(tree, &g.boundary, mine, (hmax, g.h));
                let mut met = Vec::new();
                let mut lens = Vec::with_capacity(if record { mine.len() } else { 0 });
                let mut forces = Vec::with_capacity(mine.len());
                // Consecutive targets (close in tree order) scan the part of
                // the group's pool their own box may meet; a part of fewer
                // (a small group, or the last part) scans the whole pool,
                // which its narrowing would cost as much as it saves.
                for part in mine.chunks(NARROW) {
                    let among = if part.len() < NARROW {
                        &*candidates
                    } else {
                        let h_box = part.iter().map(|&i| g.h[i]).fold(0.0, f64::max);
                        candidates.narrow_to(tree.bounds_of(part.iter().copied()), h_box, narrow);
                        &*narrow
                    };
                    for &i in part {
                        let before = met.len();
                        forces.push(pair_force(i, among, &mut met, pairs));
                        if record {
                            lens.push(met.len() - before);
                        }
                    }
                }
                (forces, lens, met)
            },
        )
        .collect();
    let mut forces = Vec::with_capacity(targets.len());
    let (mut lens, mut lists) = (Vec::new(), Vec::new());
    for (f, l, m) in per_group {
        forces.extend(f);
        lens.extend(l);
        lists.push(m);
    }
    let met = if record {
        Neighbours::from_parts(lists, lens.into_iter())
    } else {
        Neighbours::default()
    };
    (forces, met)
}
