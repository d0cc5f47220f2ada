//! The SPH part of a step (seed ch. 4 §2.2): predicted state of the inactive
//! gas (eqs. 4.4–4.7), density and smoothing length of the active gas, velocity
//! gradients, pressure forces with viscosity, the Courant step (eq. 4.2), and the
//! Saitoh & Makino (2009) limiter that keeps neighbour time bins within a factor
//! 2^[`HydroParams::limiter_bins`] of each other.
//!
//! The loops over particles live here; the kernel sums are in [`super::density`]
//! and [`super::forces`]. The gas block of [`Particles`] is indexed by particle
//! index (gas comes first); the tree holds the gas only.

use super::density::{density_all_with, DensityParams};
use super::forces::{balsara, hydro_forces_with, GasView, Neighbours, Viscosity, FEW_TARGETS};
use crate::core::integrator::{TimeLine, MAX_BIN};
use crate::core::particles::{Particles, Species};
use crate::core::space::Boundary;
use crate::core::tree::neighbours::{for_each_pair, for_each_pair_among, Pool};
use crate::core::tree::{cell_h_max, KeptTree, Moments, Tree, TreeShape};
use crate::core::units::GAMMA_MONATOMIC;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Allowed Courant factor C (dimensionless; below 0.01 steps are wastefully short).
pub const COURANT_RANGE: crate::core::range::Range = crate::core::range::Range::new(0.01, 1.0);
/// Allowed Monaghan viscosity α (dimensionless).
pub const VISCOSITY_ALPHA_RANGE: crate::core::range::Range =
    crate::core::range::Range::new(0.0, 5.0);

/// Rounds of [`Hydro::limit_bins`] at most (each lowers bins by one limiter
/// step along a chain of neighbours).
pub const LIMIT_ROUNDS: usize = 64;

/// SPH parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HydroParams {
    /// Neighbour number setting the kernel mass M = N_ngb m_gas (eq. 3.37; default 50).
    pub n_ngb: f64,
    /// Adiabatic index γ (default 5/3).
    pub gamma: f64,
    /// Monaghan viscosity α (default 0.8).
    pub alpha: f64,
    /// Apply the Balsara switch (default true).
    pub balsara: bool,
    /// Courant factor C of Δt = C h / max v_sig (eq. 4.2, h the kernel support;
    /// default 0.3, GADGET-2's 2 × 0.15).
    pub courant: f64,
    /// Tolerance on the enclosed kernel mass, relative (default 1e-4).
    pub h_tolerance: f64,
    /// Largest smoothing length [kpc].
    pub h_max: f64,
    /// Neighbour bins may differ by at most this many bins (2: a factor 4, Saitoh
    /// & Makino 2009); `None` switches the limiter and the wake-up off.
    pub limiter_bins: Option<u8>,
    /// Leaf and group sizes of the gas tree.
    pub shape: TreeShape,
}

impl Default for HydroParams {
    fn default() -> Self {
        Self {
            n_ngb: 50.0,
            gamma: GAMMA_MONATOMIC,
            alpha: 0.8,
            balsara: true,
            courant: 0.3,
            h_tolerance: 1e-4,
            h_max: 1e3,
            limiter_bins: Some(2),
            shape: TreeShape::GAS,
        }
    }
}

/// Counts of the last SPH force computation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HydroStats {
    /// Active gas particles.
    pub active: usize,
    /// Smoothing-length iterations summed over the active particles.
    pub h_iterations: u64,
    /// Particles woken up by the limiter in the last kick.
    pub woken: usize,
    /// Wall time of the last computation [s]: prediction and tree, density
    /// loop, force loop.
    pub seconds: [f64; 3],
}

/// The SPH solver of a run.
#[derive(Clone, Debug)]
pub struct Hydro {
    /// Its parameters.
    pub params: HydroParams,
    /// Boundary conditions.
    pub boundary: Boundary,
    /// Mass inside a kernel, N_ngb × the mean initial gas mass [1e10 M☉].
    pub kernel_mass: f64,
    /// Counts of the last force computation.
    pub stats: HydroStats,
    /// The gas tree, kept between steps (rebuilt or refitted each step).
    pub kept: KeptTree,
    /// Largest smoothing length per gas-tree cell and the tree-order smoothing
    /// lengths of the last force computation [kpc] (empty before the first).
    cells: (Vec<f64>, Vec<f64>),
    /// The targets of the last force computation (tree positions) and the
    /// neighbours each met there, for the limiter's wake-ups (empty
    /// without the limiter).
    met: (Vec<usize>, Neighbours),
    /// Over ranks: the tree of this rank's own gas (the ghost queries; `kept`
    /// is then the tree of the own gas and the ghosts).
    pub(super) local: KeptTree,
    /// Over ranks: the ghosts of the last force computation.
    pub(super) halo: Option<super::halo::Halo>,
    /// The gas predicted to the force time, in tree order, kept between
    /// steps so that a step writes into memory it already has.
    predicted: Predicted,
    /// Predict every gas particle at every step, even with few targets (a
    /// check of the sparse prediction, which gives the same bits; default
    /// false).
    pub predict_all: bool,
}

/// Every gas particle predicted to the force time, in tree order: what the
/// density and force loops read of their neighbours.
#[derive(Clone, Debug, Default)]
struct Predicted {
    /// Velocity [km/s].
    vel: Vec<DVec3>,
    /// Entropy A [internal units].
    entropy: Vec<f64>,
    /// Density [1e10 M☉/kpc³].
    rho: Vec<f64>,
    /// grad-h term f (eq. 3.40).
    f_grad: Vec<f64>,
    /// Pressure [1e10 M☉/kpc³ (km/s)²].
    pressure: Vec<f64>,
    /// Sound speed [km/s].
    sound_speed: Vec<f64>,
    /// Balsara switch (of the particle's last force computation).
    balsara: Vec<f64>,
    /// Time bin.
    bins: Vec<u8>,
}

/// Particles per task of the prediction passes (a multiple of 64: the
/// sparse pass takes the marks 64 to a word).
const PREDICT_CHUNK: usize = 2048;

impl Predicted {
    /// Sized for `n` particles (the entries are overwritten before they are read).
    fn resize(&mut self, n: usize) {
        self.vel.resize(n, DVec3::ZERO);
        for v in [
            &mut self.entropy,
            &mut self.rho,
            &mut self.f_grad,
            &mut self.pressure,
            &mut self.sound_speed,
            &mut self.balsara,
        ] {
            v.resize(n, 0.0);
        }
        self.bins.resize(n, 0);
    }
}

impl Hydro {
    /// A solver for the gas of `p`.
    pub fn new(params: HydroParams, boundary: Boundary, p: &Particles) -> Self {
        let ng = p.count(Species::Gas);
        let mean = if ng > 0 {
            p.mass[..ng].iter().sum::<f64>() / ng as f64
        } else {
            0.0
        };
        let mut params = params;
        params.h_max = params.h_max.min(0.998 * boundary.max_radius());
        Self {
            params,
            boundary,
            kernel_mass: params.n_ngb * mean,
            stats: HydroStats::default(),
            kept: KeptTree::of(Moments::Boxes),
            cells: (Vec::new(), Vec::new()),
            met: Default::default(),
            local: KeptTree::of(Moments::Boxes),
            halo: None,
            predicted: Predicted::default(),
            predict_all: false,
        }
    }

    /// The gas tree of the last force computation (on the positions of that step).
    pub fn gas_tree(&self) -> Option<&Tree> {
        self.kept.tree.as_ref()
    }

    /// The gas tree with its per-cell largest and tree-order smoothing lengths,
    /// once a force computation has filled them.
    fn neighbour_tree(&self) -> Option<(&Tree, &[f64], &[f64])> {
        let t = self.kept.tree.as_ref()?;
        let (hmax, h) = &self.cells;
        (hmax.len() == t.nodes.len() && h.len() == t.len()).then_some((t, hmax, h))
    }

    /// Density-solver parameters (the fixed kernel mass, tolerance, h_max).
    pub fn density_params(&self) -> DensityParams {
        DensityParams {
            kernel_mass: self.kernel_mass,
            tolerance: self.params.h_tolerance,
            h_max: self.params.h_max,
        }
    }

    /// Pressure [1e10 M☉/kpc³ (km/s)²] and sound speed [km/s] from A and ρ.
    #[inline]
    pub fn pressure_and_sound_speed(&self, entropy: f64, rho: f64) -> (f64, f64) {
        let g = self.params.gamma;
        let a_r = entropy * super::eos::rho_gamma_minus_one(g, rho);
        let p = a_r * rho;
        let c = if rho > 0.0 { (g * a_r).sqrt() } else { 0.0 };
        (p, c)
    }

    /// Computes density, gradients and forces of the active gas at integer time
    /// `ti` on the current positions, stores them in `p.gas`, and returns the
    /// hydro acceleration of each gas particle (zero when inactive) and the
    /// shortest neighbour bin of each.
    pub fn forces(
        &mut self,
        p: &mut Particles,
        tl: &TimeLine,
        ti: u64,
        active: &[bool],
    ) -> (Vec<DVec3>, Vec<u8>) {
        self.forces_with(p, tl, ti, active, None)
    }

    /// [`Hydro::forces`], with `refresh` (over ranks) called after the
    /// density loop: it returns the new (h, ρ, f, ∇·v, |∇×v|) of the ghosts
    /// their owners just updated, by tree position.
    pub(super) fn forces_with(
        &mut self,
        p: &mut Particles,
        tl: &TimeLine,
        ti: u64,
        active: &[bool],
        refresh: Option<&super::halo::Refresh<'_>>,
    ) -> (Vec<DVec3>, Vec<u8>) {
        let ng = p.count(Species::Gas);
        let mut acc = vec![DVec3::ZERO; ng];
        let mut min_bin = vec![MAX_BIN; ng];
        if ng == 0 {
            self.kept.invalidate();
            self.stats = HydroStats::default();
            // Over ranks the refresh is collective: this rank takes part.
            if let Some(f) = refresh {
                f(&Tree::default(), &[], &[]);
            }
            return (acc, min_bin);
        }
        let clock = std::time::Instant::now();
        let n_active = active[..ng].iter().filter(|&&a| a).count();
        self.kept
            .update(&p.pos[..ng], &p.mass[..ng], self.params.shape, n_active);
        let tree = self.kept.tree.as_ref().expect("gas tree");
        let targets: Vec<usize> = tree
            .order
            .par_iter()
            .enumerate()
            .filter(|&(_, &i)| active[i as usize])
            .map(|(k, _)| k)
            .collect();
        let t_now = tl.time(ti);
        // With few targets (most steps) only what their loops read is
        // predicted: every smoothing length (the cells' largest h decides
        // which neighbours a search meets), each velocity as the density
        // loop meets it, and the rest at the candidates of the force loop's
        // pools. Otherwise everything, in passes over every gas particle.
        // The same expressions either way, so the same bits.
        let sparse = targets.len() * FEW_TARGETS < ng && !self.predict_all;
        let mut pr = std::mem::take(&mut self.predicted);
        let mut h = std::mem::take(&mut self.cells.1);
        pr.resize(ng);
        h.resize(ng, 0.0);
        let c = PREDICT_CHUNK;
        if sparse {
            (h.par_chunks_mut(c), tree.order.par_chunks(c))
                .into_par_iter()
                .for_each(|(h, order)| {
                    for (h, &i) in h.iter_mut().zip(order) {
                        *h = predicted_h(p, tl, t_now, i as usize);
                    }
                });
        } else {
            (
                pr.vel.par_chunks_mut(c),
                pr.entropy.par_chunks_mut(c),
                pr.rho.par_chunks_mut(c),
                h.par_chunks_mut(c),
                tree.order.par_chunks(c),
            )
                .into_par_iter()
                .for_each(|(vel, ent, rho, h, order)| {
                    for (j, &i) in order.iter().enumerate() {
                        (vel[j], ent[j], rho[j], h[j]) = predicted(p, tl, t_now, i as usize);
                    }
                });
            (
                pr.f_grad.par_chunks_mut(c),
                pr.balsara.par_chunks_mut(c),
                pr.bins.par_chunks_mut(c),
                tree.order.par_chunks(c),
            )
                .into_par_iter()
                .for_each(|(f, bal, bin, order)| {
                    for (j, &i) in order.iter().enumerate() {
                        (f[j], bal[j], bin[j]) = gathered(p, i as usize);
                    }
                });
        }
        let dp = self.density_params();
        let guesses: Vec<f64> = targets.iter().map(|&k| h[k]).collect();
        let t_tree = clock.elapsed().as_secs_f64();
        let dens = if sparse {
            let vel = |k: usize| predicted_vel(p, tl, t_now, tree.order[k] as usize);
            density_all_with(tree, &self.boundary, &targets, &guesses, &dp, Some(&vel))
        } else {
            let vel = |k: usize| pr.vel[k];
            density_all_with(tree, &self.boundary, &targets, &guesses, &dp, Some(&vel))
        };
        let t_density = clock.elapsed().as_secs_f64();
        let h_iterations = dens.iter().map(|d| d.iterations as u64).sum();
        for (&k, d) in targets.iter().zip(&dens) {
            h[k] = d.h;
        }
        let ghosts = refresh.map_or_else(Vec::new, |f| f(tree, &targets, &dens));
        for &(k, v) in &ghosts {
            h[k] = v[0];
        }
        let hmax = cell_h_max(tree, &h);
        if sparse {
            // The candidates of every pool the force loop fills, then the
            // prediction of those.
            let needed: Vec<AtomicU64> = (0..ng.div_ceil(64)).map(|_| AtomicU64::new(0)).collect();
            let mark = |k: usize| needed[k / 64].fetch_or(1 << (k % 64), Ordering::Relaxed);
            let jobs = tree
                .split_by_cells(&tree.groups, &targets, |t| t)
                .expect("targets ascending in tree order");
            jobs.into_par_iter()
                .for_each_init(Pool::default, |pool: &mut Pool, (_, range)| {
                    pool.fill_pairs(tree, &self.boundary, &targets[range], (&hmax, &h));
                    for &k in pool.members() {
                        mark(k as usize);
                    }
                });
            for &k in &targets {
                mark(k);
            }
            (
                pr.vel.par_chunks_mut(c),
                pr.entropy.par_chunks_mut(c),
                pr.rho.par_chunks_mut(c),
                pr.f_grad.par_chunks_mut(c),
                pr.balsara.par_chunks_mut(c),
                pr.bins.par_chunks_mut(c),
                pr.pressure.par_chunks_mut(c),
                pr.sound_speed.par_chunks_mut(c),
                tree.order.par_chunks(c),
                needed.par_chunks(c / 64),
            )
                .into_par_iter()
                .for_each(|(vel, ent, rho, f, bal, bin, pres, cs, order, words)| {
                    for (w, word) in words.iter().enumerate() {
                        let mut bits = word.load(Ordering::Relaxed);
                        while bits != 0 {
                            let j = 64 * w + bits.trailing_zeros() as usize;
                            bits &= bits - 1;
                            let i = order[j] as usize;
                            let (v, a, r, _) = predicted(p, tl, t_now, i);
                            (vel[j], ent[j], rho[j]) = (v, a, r);
                            (f[j], bal[j], bin[j]) = gathered(p, i);
                            (pres[j], cs[j]) = self.pressure_and_sound_speed(a, r);
                        }
                    }
                });
        }
        let Predicted {
            vel,
            entropy,
            rho,
            f_grad,
            pressure,
            sound_speed,
            balsara: bal,
            bins,
        } = &mut pr;
        for (&k, d) in targets.iter().zip(&dens) {
            rho[k] = d.rho;
            f_grad[k] = d.f_grad;
        }
        for &(k, v) in &ghosts {
            rho[k] = v[1];
            f_grad[k] = v[2];
        }
        // The equation of state: at the new densities (and, without the
        // sparse pass, at every predicted one).
        if sparse {
            let renewed = targets.iter().copied().chain(ghosts.iter().map(|g| g.0));
            for k in renewed {
                (pressure[k], sound_speed[k]) = self.pressure_and_sound_speed(entropy[k], rho[k]);
            }
        } else {
            (
                pressure.par_chunks_mut(c),
                sound_speed.par_chunks_mut(c),
                entropy.par_chunks(c),
                rho.par_chunks(c),
            )
                .into_par_iter()
                .for_each(|(pres, cs, ent, rho)| {
                    for j in 0..pres.len() {
                        (pres[j], cs[j]) = self.pressure_and_sound_speed(ent[j], rho[j]);
                    }
                });
        }
        let decoupled: Vec<bool> = if p.gas.decoupled_until.iter().any(|&u| u > t_now) {
            tree.order
                .iter()
                .map(|&i| p.gas.decoupled_until[i as usize] > t_now)
                .collect()
        } else {
            Vec::new()
        };
        let view = GasView {
            vel,
            h: &h,
            rho,
            f_grad,
            pressure,
            sound_speed,
            time_bin: bins,
            decoupled: &decoupled,
            boundary: self.boundary,
        };
        for (&k, d) in targets.iter().zip(&dens) {
            bal[k] = balsara(d.div_v, d.curl_v.length(), sound_speed[k], h[k]);
        }
        // The owners' ghosts that were active get their switch as the owner
        // computes it (same inputs, same formula).
        for &(k, v) in &ghosts {
            bal[k] = balsara(v[3], v[4], sound_speed[k], h[k]);
        }
        let visc = Viscosity {
            alpha: self.params.alpha,
            gamma: self.params.gamma,
            balsara: self.params.balsara,
        };
        let record = self.params.limiter_bins.is_some();
        let (forces, met) = hydro_forces_with(tree, &hmax, &view, bal, &visc, &targets, record);
        let g = &mut p.gas;
        for ((&k, d), f) in targets.iter().zip(&dens).zip(&forces) {
            let i = tree.order[k] as usize;
            g.rho[i] = d.rho;
            g.h[i] = d.h;
            g.f_grad[i] = d.f_grad;
            g.n_ngb[i] = d.n_ngb;
            g.div_v[i] = d.div_v;
            g.curl_v[i] = d.curl_v.length();
            g.grad_rho[i] = f.grad_rho;
            g.balsara[i] = bal[k];
            g.v_sig_max[i] = f.v_sig_max;
            g.da_dt[i] = f.da_dt;
            acc[i] = f.acc;
            min_bin[i] = f.min_ngb_bin;
        }
        let t_forces = clock.elapsed().as_secs_f64();
        self.stats = HydroStats {
            active: targets.len(),
            h_iterations,
            woken: 0,
            seconds: [t_tree, t_density - t_tree, t_forces - t_density],
        };
        self.cells = (hmax, h);
        self.predicted = pr;
        self.met = (targets, met);
        (acc, min_bin)
    }

    /// The Courant step of gas particle i, C h / max v_sig (eq. 4.2) [internal time].
    pub fn courant_dt(&self, p: &Particles, i: usize) -> f64 {
        let v = p.gas.v_sig_max[i];
        if v > 0.0 {
            self.params.courant * p.gas.h[i] / v
        } else {
            f64::INFINITY
        }
    }

    /// Lowers `bins` (gas order) until every pair of neighbours of the last force
    /// computation is within the limiter's bin difference (used at start-up,
    /// when every particle begins its step at once).
    pub fn limit_bins(&self, bins: &mut [u8]) {
        for _ in 0..LIMIT_ROUNDS {
            let lowered = self.lowered(bins, bins.len());
            if lowered.is_empty() {
                return;
            }
            for (i, b) in lowered {
                bins[i] = b;
            }
        }
    }

    /// One round of [`Hydro::limit_bins`]: the particles below `n_own`
    /// (particle order) whose bin must come down to within the limiter's
    /// difference of a neighbour's in `bins`, with their new bin.
    pub(super) fn lowered(&self, bins: &[u8], n_own: usize) -> Vec<(usize, u8)> {
        let (Some(d), Some((tree, hmax, h))) = (self.params.limiter_bins, self.neighbour_tree())
        else {
            return Vec::new();
        };
        let tb: Vec<u8> = tree.order.iter().map(|&i| bins[i as usize]).collect();
        let own: Vec<usize> = (0..tree.len())
            .filter(|&k| (tree.order[k] as usize) < n_own)
            .collect();
        // One candidate walk per group, shared by its particles (the pairs
        // of a walk per particle, in its order).
        let jobs = tree
            .split_by_cells(&tree.groups, &own, |k| k)
            .expect("groups cover the tree");
        let per_group: Vec<Vec<(usize, u8)>> = jobs
            .into_par_iter()
            .map_init(Pool::default, |pool: &mut Pool, (_, range)| {
                let mine = &own[range];
                pool.fill_pairs(tree, &self.boundary, mine, (hmax, h));
                mine.iter()
                    .filter_map(|&k| {
                        let mut m = tb[k];
                        for_each_pair_among(tree, pool, &self.boundary, hmax, h, k, |j, _, _| {
                            m = m.min(tb[j].saturating_add(d));
                        });
                        (m < tb[k]).then_some((tree.order[k] as usize, m))
                    })
                    .collect()
            })
            .collect();
        per_group.into_iter().flatten().collect()
    }

    /// The wake-ups that the bins just assigned at integer time `ti` call for:
    /// every gas neighbour j of a particle kicked now with bin b whose step ends
    /// after the first multiple of 2^(b + limiter_bins) past `ti` gets that
    /// multiple as its new end (the earliest such end when several neighbours
    /// ask). Returns (particle, new end) pairs sorted by particle.
    pub fn wake_ups(&self, p: &Particles, active: &[bool], ti: u64) -> Vec<(usize, u64)> {
        earliest(self.asks(p, active, ti))
    }

    /// Every wake-up the active gas asks of its neighbours at `ti`, unmerged
    /// (see [`Hydro::wake_ups`]).
    pub(super) fn asks(&self, p: &Particles, active: &[bool], ti: u64) -> Vec<(usize, u64)> {
        let (Some(d), Some((tree, hmax, h))) = (self.params.limiter_bins, self.neighbour_tree())
        else {
            return Vec::new();
        };
        // The pairs of the force loop on this tree, as it met them; else a
        // search of the tree (the same pairs).
        let (targets, met) = &self.met;
        let recorded = met.offsets.len() == targets.len() + 1;
        let asks_of = |k: usize, t: Option<usize>| -> Vec<(usize, u64)> {
            let i = tree.order[k] as usize;
            let limit = p.time_bin[i] as u32 + d as u32;
            let mut out = Vec::new();
            if limit < MAX_BIN as u32 {
                let ti_w = ((ti >> limit) + 1) << limit;
                let mut visit = |j: usize| {
                    let jj = tree.order[j] as usize;
                    if p.ti_end[jj] > ti_w {
                        out.push((jj, ti_w));
                    }
                };
                match t {
                    Some(t) => met.of(t).iter().for_each(|&j| visit(j as usize)),
                    None => for_each_pair(tree, &self.boundary, hmax, h, k, |j, _, _| visit(j)),
                }
            }
            out
        };
        if recorded {
            targets
                .par_iter()
                .enumerate()
                .filter(|(_, &k)| active[tree.order[k] as usize])
                .flat_map_iter(|(t, &k)| asks_of(k, Some(t)))
                .collect()
        } else {
            (0..tree.len())
                .into_par_iter()
                .filter(|&k| active[tree.order[k] as usize])
                .flat_map_iter(|k| asks_of(k, None))
                .collect()
        }
    }

    /// Total thermal energy Σ m u of the gas at integer time `ti` [1e10 M☉ (km/s)²],
    /// with predicted entropies and densities.
    pub fn thermal_energy(&self, p: &Particles, tl: &TimeLine, ti: u64) -> f64 {
        thermal_energy(p, tl, ti, self.params.gamma)
    }
}

/// Each particle of `asks` once, at the earliest of its times, sorted by particle.
pub(super) fn earliest(asks: Vec<(usize, u64)>) -> Vec<(usize, u64)> {
    let mut best: std::collections::BTreeMap<usize, u64> = Default::default();
    for (j, t) in asks {
        let e = best.entry(j).or_insert(t);
        *e = (*e).min(t);
    }
    best.into_iter().collect()
}

/// Gas particle i predicted to time `t` [internal]: velocity and entropy from
/// the middle of its step with the last derivatives (eqs. 4.4, 4.7), density
/// and smoothing length from its start with ∇·v (eqs. 4.5, 4.6).
#[inline]
pub(crate) fn predicted(p: &Particles, tl: &TimeLine, t: f64, i: usize) -> (DVec3, f64, f64, f64) {
    let g = &p.gas;
    let t_mid = mid_step(p, tl, i);
    let vel = predicted_vel(p, tl, t, i);
    // Strong cooling extrapolated past its kick would drive A below
    // zero; as GADGET-2 does, the prediction keeps at least half of A.
    let a = (g.entropy[i] + g.da_dt[i] * (t - t_mid)).max(0.5 * g.entropy[i]);
    let e = expansion(p, tl, t, i);
    (vel, a, g.rho[i] / (e * e * e), g.h[i] * e)
}

/// The middle of particle i's step [internal time].
#[inline]
fn mid_step(p: &Particles, tl: &TimeLine, i: usize) -> f64 {
    0.5 * (tl.time(p.ti_begin[i]) + tl.time(p.ti_end[i]))
}

/// Particle i's velocity predicted to `t` [km/s] (that of [`predicted`]).
#[inline]
fn predicted_vel(p: &Particles, tl: &TimeLine, t: f64, i: usize) -> DVec3 {
    p.vel[i] + p.acc[i] * (t - mid_step(p, tl, i))
}

/// Gas particle i's smoothing length predicted to `t` [kpc] (that of [`predicted`]).
#[inline]
fn predicted_h(p: &Particles, tl: &TimeLine, t: f64, i: usize) -> f64 {
    p.gas.h[i] * expansion(p, tl, t, i)
}

/// The factor e^(∇·v (t − t_begin) / 3) by which gas particle i's smoothing
/// length grew since the start of its step: one exponential serves ρ too,
/// e^(−x) = (e^(x/3))^(−3).
#[inline]
fn expansion(p: &Particles, tl: &TimeLine, t: f64, i: usize) -> f64 {
    (p.gas.div_v[i] * (t - tl.time(p.ti_begin[i])) / 3.0).exp()
}

/// What the loops read of gas particle i as it is: f (eq. 3.40), the Balsara
/// switch and the time bin.
#[inline]
fn gathered(p: &Particles, i: usize) -> (f64, f64, u8) {
    (p.gas.f_grad[i], p.gas.balsara[i], p.time_bin[i])
}

/// Thermal energy of the gas at integer time `ti` [1e10 M☉ (km/s)²] for
/// adiabatic index γ, from the entropies and densities predicted to then.
pub fn thermal_energy(p: &Particles, tl: &TimeLine, ti: u64, gamma: f64) -> f64 {
    let t = tl.time(ti);
    let [e] = crate::core::par::chunked_sum(p.count(Species::Gas), |i| {
        let (_, a, rho, _) = predicted(p, tl, t, i);
        [p.mass[i] * super::eos::u_from_entropy(gamma, a, rho)]
    });
    e
}
