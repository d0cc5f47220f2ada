//! The engine: the state of a run and its step — drift to the next kick
//! time, forces for the active particles, kick with new time bins (seed ch. 4
//! §2.2), one function per phase. What the modules do in a step lives in
//! their folders (births in `star_formation/`, feedback in `feedback/`); here
//! only their order. Construction and restore are in `start.rs`, the
//! checkpoint's contents in `state.rs`, the ranks in `ranks.rs`, the global
//! numbers in `census.rs`, the finiteness check in `health.rs`.

mod census;
mod health;
mod ranks;
mod start;
mod state;

pub use health::NonFinite;
pub use ranks::{MEMORY_SHARE, REBALANCE_AT};
pub use state::{CoolingState, GravityState, HydroState, RankSplit, SimState, TreeStates};

use crate::core::cooling::Cooling;
use crate::core::domain::Comm;
use crate::core::feedback::{Birth, FeedbackParams};
use crate::core::gravity::{Gravity, GravityModel, GravityParams};
use crate::core::h2::{H2Params, Prior, H2};
use crate::core::hydro::halo::GROWTH;
use crate::core::hydro::sph::{Hydro, HydroParams};
use crate::core::integrator::{allowed_bin, gravity_dt, ticks, TimeLine, MAX_BIN};
use crate::core::particles::{GasFields, Particles, Species};
use crate::core::space::Boundary;
use crate::core::star_formation::SfParams;
use crate::core::tree::morton;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::Arc;

/// Time-integration parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimeParams {
    /// Accuracy parameter η of the criterion Δt = sqrt(2 η ε / |a|) (eq. 4.1); GADGET's 0.025.
    pub eta: f64,
    /// Longest allowed step [internal time units].
    pub dt_max: f64,
    /// Reorder each species block along the Morton curve every this many steps.
    pub reorder_every: u64,
}

impl Default for TimeParams {
    fn default() -> Self {
        Self {
            eta: 0.025,
            dt_max: 1e-3,
            reorder_every: 64,
        }
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Step number (1 for the first step after the start).
    pub step: u64,
    /// Simulated time after the step [internal time units].
    pub time: f64,
    /// Shortest step length in use after the step [internal time units].
    pub dt_min: f64,
    /// Particles kicked in this step.
    pub n_active: usize,
    /// True when every particle was active (all bins synchronised).
    pub synchronised: bool,
    /// Interactions evaluated by the gravity walk.
    pub interactions: u64,
    /// Gas particles kicked in this step.
    pub n_active_gas: usize,
    /// Gas particles whose step the limiter shortened in this step.
    pub woken: usize,
    /// Stars formed in this step.
    pub stars_formed: usize,
    /// Stellar mass formed in this step [1e10 M☉].
    pub mass_formed: f64,
    /// Simulated time since the previous step [internal time units].
    pub dt_step: f64,
    /// Wall time of the step's parts.
    pub timings: StepTimings,
}

/// Wall-clock time of one step's parts [s].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepTimings {
    /// Tree build and gravity walk.
    pub gravity: f64,
    /// SPH density and forces.
    pub hydro: f64,
    /// Molecular fraction, and the kicks with their cooling.
    pub h2_cooling_kick: f64,
    /// Star formation, recoupling and feedback.
    pub star_formation_feedback: f64,
    /// The whole step (the rest: drift, time bins, limiter).
    pub total: f64,
}

/// Running totals of star formation and feedback since the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StarTotals {
    /// Stars formed.
    pub stars_formed: u64,
    /// Stellar mass formed [1e10 M☉].
    pub mass_formed: f64,
    /// Feedback energy given to the gas [1e10 M☉ (km/s)²].
    pub feedback_energy: f64,
    /// Gas particles that received feedback (counted once per star).
    pub feedback_shares: u64,
}

/// The physics of a run besides time integration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// Gravity model.
    pub gravity_model: GravityModel,
    /// Gravity parameters.
    pub gravity: GravityParams,
    /// SPH parameters, `None` when the scene has no hydro (gas then moves ballistically).
    pub hydro: Option<HydroParams>,
    /// Boundary conditions.
    pub boundary: Boundary,
    /// Radiative cooling: the temperature of the energy floor [K], `None` without cooling.
    pub cooling_floor_k: Option<f64>,
    /// HD cooling on (with cooling).
    pub cooling_hd: bool,
    /// The molecular fraction (KMT with the UV of young stars), `None` to keep f_H2 fixed.
    pub h2: Option<H2Params>,
    /// Stochastic star formation, `None` without.
    pub star_formation: Option<SfParams>,
    /// Supernova feedback of the new stars, `None` without.
    pub feedback: Option<FeedbackParams>,
}

impl Physics {
    /// The first part of this physics that a run over several ranks cannot
    /// do (`None`: all of it).
    pub fn not_distributed(&self) -> Option<&'static str> {
        if self.boundary != Boundary::Open && self.gravity_model != GravityModel::None {
            Some("gravity in a periodic box")
        } else {
            None
        }
    }

    /// SPH alone (no gravity, no cooling) with the given boundaries.
    pub fn gas_only(boundary: Boundary, hydro: HydroParams) -> Self {
        Self {
            gravity_model: GravityModel::None,
            gravity: GravityParams::default(),
            hydro: Some(hydro),
            boundary,
            cooling_floor_k: None,
            cooling_hd: false,
            h2: None,
            star_formation: None,
            feedback: None,
        }
    }

    /// Gravity alone, in an open volume.
    pub fn gravity_only(model: GravityModel, params: GravityParams) -> Self {
        Self {
            gravity_model: model,
            gravity: params,
            hydro: None,
            boundary: Boundary::Open,
            cooling_floor_k: None,
            cooling_hd: false,
            h2: None,
            star_formation: None,
            feedback: None,
        }
    }
}

/// A run: particles, solvers, and the integer clock.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// All particles.
    pub particles: Particles,
    /// The gravity solver.
    pub gravity: Gravity,
    /// The SPH solver (`None` without hydro).
    pub hydro: Option<Hydro>,
    /// Radiative cooling (`None` without it).
    pub cooling: Option<Cooling>,
    /// The molecular fraction (`None`: f_H2 stays as set).
    pub h2: Option<H2>,
    /// Star formation parameters (`None` without).
    pub star_formation: Option<SfParams>,
    /// Feedback parameters (`None` without).
    pub feedback: Option<FeedbackParams>,
    /// Totals of star formation and feedback.
    pub star_totals: StarTotals,
    /// Id given to the next star formed.
    pub next_id: u64,
    /// Boundary conditions.
    pub boundary: Boundary,
    /// Time-integration parameters.
    pub time_params: TimeParams,
    /// Mapping between integer ticks and simulated time.
    pub timeline: TimeLine,
    /// Current integer time [ticks].
    pub ti_current: u64,
    /// Steps taken.
    pub step: u64,
    /// Which particles were active in the last step.
    pub(crate) active: Vec<bool>,
    /// The ranks of a multi-process run (`None`: one process); this rank
    /// holds its domain's particles only.
    pub(crate) comm: Option<Arc<dyn Comm>>,
    /// Times the domains were cut again since the start.
    pub rebalances: u64,
    /// Whether the next step computes the potentials of its active particles
    /// (true unless set otherwise; the runner asks only on the steps that
    /// report energies). A step where every particle is active
    /// computes them regardless.
    pub want_potentials: bool,
    /// Whether the last step computed the potentials of its active particles.
    pub(crate) potentials_fresh: bool,
}

impl Simulation {
    /// Kicks the particles of `kicks` = (index, new bin, kick length), starting
    /// their new step at `ti`; the gas entropies (viscosity and cooling) in parallel.
    fn apply_kicks(&mut self, kicks: &[Kick], ti: u64) {
        let ng = self.particles.count(Species::Gas);
        let hydro = self.hydro.is_some();
        let cooling = self.cooling.as_ref();
        let g = &self.particles.gas;
        let t = self.timeline.time(ti);
        let gas = kicks.partition_point(|k| k.0 < ng);
        let entropy: Vec<(f64, f64)> = kicks[..gas]
            .par_iter()
            .map(|&(i, _, dt)| {
                // Thermal feedback switches cooling off for a while.
                let c = cooling.filter(|_| g.cooling_off_until[i] <= t);
                entropy_kick(g, i, dt, hydro, c)
            })
            .collect();
        let p = &mut self.particles;
        for (&(i, _, _), &(a, da)) in kicks.iter().zip(&entropy) {
            p.gas.entropy[i] = a;
            p.gas.da_dt[i] = da;
        }
        for &(i, bin, kick) in kicks {
            p.vel[i] += p.acc[i] * kick;
            p.time_bin[i] = bin;
            p.ti_begin[i] = ti;
            p.ti_end[i] = ti + ticks(bin);
        }
    }

    /// The molecular fraction of the active gas, before cooling (seed ch. 4 §4).
    fn update_h2(&mut self) {
        let t = self.time();
        if let Some(h2) = &mut self.h2 {
            let prior = self.star_formation.as_ref().map(|sf| Prior {
                star_formation: sf,
                t_begin: self.timeline.t_begin,
            });
            h2.update_over(
                &mut self.particles,
                &self.active,
                t,
                self.comm.as_deref(),
                prior,
            );
        }
    }

    /// The step particle i asks for after its force computation: the gravity
    /// criterion (eq. 4.1, with gravity on) and, for gas, the Courant one (eq. 4.2)
    /// [internal time units].
    fn wanted_dt(&self, i: usize) -> f64 {
        let p = &self.particles;
        let mut dt = if self.gravity.model == GravityModel::None {
            f64::INFINITY
        } else {
            gravity_dt(
                self.time_params.eta,
                self.gravity.params.softening,
                p.acc[i].length(),
            )
        };
        if let Some(h) = &self.hydro {
            if i < p.count(Species::Gas) {
                dt = dt.min(h.courant_dt(p, i));
            }
        }
        dt
    }

    /// Current simulated time [internal time units].
    pub fn time(&self) -> f64 {
        self.timeline.time(self.ti_current)
    }

    /// Which particles were kicked in the last step.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// Integer time at which the next particles end their step.
    pub fn ti_next_kick(&self) -> u64 {
        let p = &self.particles;
        let mine = p
            .ti_end
            .par_iter()
            .copied()
            .min()
            .unwrap_or(self.ti_current + ticks(MAX_BIN));
        self.min_over_ranks(mine)
    }

    /// Advances to the next kick time and kicks the particles whose step ends
    /// there, phase after phase (seed ch. 4 §2.2; ARCHITECTURE.md lists them).
    pub fn step(&mut self) -> StepReport {
        let started = std::time::Instant::now();
        let mut t = StepTimings::default();
        let ti = self.ti_next_kick();
        let dt_drift = self.timeline.time(ti) - self.time();
        self.step += 1;
        self.drift(ti, dt_drift);
        let (births, mass_formed) = timed(&mut t.star_formation_feedback, || self.births(ti));
        let n_active = self.active.iter().filter(|&&a| a).count();
        let min_ngb = self.compute_forces(&mut t, &births);
        let fb_wake = timed(&mut t.star_formation_feedback, || {
            self.apply_feedback(&births, ti)
        });
        timed(&mut t.h2_cooling_kick, || self.update_h2());
        let kicks = self.new_bins(ti, &min_ngb);
        timed(&mut t.h2_cooling_kick, || self.apply_kicks(&kicks, ti));
        let woken = self.wake_ups(ti, fb_wake);
        t.total = started.elapsed().as_secs_f64();
        self.report(n_active, woken, &births, mass_formed, dt_drift, t)
    }

    /// Drift: every particle moves to `ti` with its half-step velocity (every
    /// `reorder_every` steps the blocks are re-sorted along the curve first);
    /// the particles whose step ends at `ti` become the active ones.
    fn drift(&mut self, ti: u64, dt: f64) {
        if self.time_params.reorder_every > 0
            && self.step.is_multiple_of(self.time_params.reorder_every)
        {
            self.rebalance();
            reorder_along_curve(&mut self.particles);
            self.invalidate_trees();
        }
        let boundary = self.boundary;
        let p = &mut self.particles;
        p.pos
            .par_iter_mut()
            .zip(p.vel.par_iter())
            .for_each(|(x, v)| *x = boundary.wrap(*x + *v * dt));
        self.ti_current = ti;
        self.active = p.ti_end.par_iter().map(|&t| t == ti).collect();
    }

    /// Births: star formation among the active gas, then the recoupling of
    /// decoupled gas. Returns the births and the stellar mass formed.
    fn births(&mut self, ti: u64) -> (Vec<Birth>, f64) {
        let formed = self.form_stars(ti);
        self.recouple();
        formed
    }

    /// Bins: the new bin and kick length of each active particle — the bin its
    /// criteria ask for (eq. 4.1, the Courant step), at most `limiter_bins`
    /// above its shortest neighbour's, then as the timeline allows (seed fig. 4.2).
    fn new_bins(&self, ti: u64, min_ngb: &[u8]) -> Vec<Kick> {
        let ng = self.particles.count(Species::Gas);
        let limiter = self.hydro.as_ref().and_then(|h| h.params.limiter_bins);
        let tl = self.timeline;
        let p = &self.particles;
        // In parallel; collected in particle order.
        (0..p.len())
            .into_par_iter()
            .filter(|&i| self.active[i])
            .map(|i| {
                let mut want = tl.bin_for(self.wanted_dt(i));
                if let (Some(d), true) = (limiter, i < ng) {
                    want = want.min(min_ngb[i].saturating_add(d));
                }
                let dt_old = tl.time(ti) - tl.time(p.ti_begin[i]);
                let new = allowed_bin(p.time_bin[i], want, ti);
                (i, new, 0.5 * (dt_old + tl.dt(new)))
            })
            .collect()
    }

    /// Wake-ups: gas whose step ends too far after a kicked neighbour's (the
    /// limiter, Saitoh & Makino 2009) or that feedback reached (`fb_wake`) has
    /// its step cut, its opening half kick redone for the shorter step.
    /// Returns how many were woken.
    fn wake_ups(&mut self, ti: u64, fb_wake: Vec<(usize, u64)>) -> usize {
        let Some(h) = &mut self.hydro else { return 0 };
        let asked = match &self.comm {
            Some(c) => h.wake_ups_over_ranks(&**c, &self.particles, &self.active, ti),
            None => h.wake_ups(&self.particles, &self.active, ti),
        };
        let wake = merge_wake_ups(asked, fb_wake);
        h.stats.woken = wake.len();
        let tl = self.timeline;
        let p = &mut self.particles;
        for &(j, ti_w) in &wake {
            let t_beg = tl.time(p.ti_begin[j]);
            let dt_planned = tl.time(p.ti_end[j]) - t_beg;
            let dt_new = tl.time(ti_w) - t_beg;
            let undo = 0.5 * (dt_planned - dt_new);
            p.vel[j] -= p.acc[j] * undo;
            p.gas.entropy[j] -= p.gas.da_dt[j] * undo;
            p.ti_end[j] = ti_w;
            // ti_w is a multiple of 2^bin for this bin, so later bins nest.
            p.time_bin[j] = ti_w.trailing_zeros().min(p.time_bin[j] as u32) as u8;
        }
        wake.len()
    }

    /// What the step did.
    fn report(
        &self,
        n_active: usize,
        woken: usize,
        births: &[Birth],
        mass_formed: f64,
        dt_step: f64,
        timings: StepTimings,
    ) -> StepReport {
        let p = &self.particles;
        let ng = p.count(Species::Gas);
        let min_bin = p.time_bin.iter().copied().min().unwrap_or(MAX_BIN) as u64;
        let min_bin = self.min_over_ranks(min_bin) as u8;
        let n_active_gas = self.active[..ng].iter().filter(|&&a| a).count();
        // One collective for the step's counts (on several ranks).
        let counts = self.sum_over_ranks(&[
            n_active as f64,
            p.len() as f64,
            self.gravity.last_walk.interactions() as f64,
            n_active_gas as f64,
            woken as f64,
            births.len() as f64,
            mass_formed,
        ]);
        let n_active = counts[0] as usize;
        StepReport {
            step: self.step,
            time: self.time(),
            dt_min: self.timeline.dt(min_bin),
            n_active,
            synchronised: n_active == counts[1] as usize,
            interactions: counts[2] as u64,
            n_active_gas: counts[3] as usize,
            woken: counts[4] as usize,
            stars_formed: counts[5] as usize,
            mass_formed: counts[6],
            dt_step,
            timings,
        }
    }

    /// Forces on the particles flagged active, on the current positions: gravity
    /// for every species, plus pressure and viscosity for the gas. Returns the
    /// shortest neighbour bin of each gas particle.
    fn compute_forces(&mut self, timings: &mut StepTimings, births: &[Birth]) -> Vec<u8> {
        // Over ranks the ghosts also cover the new stars' feedback spheres.
        let spheres: Vec<(DVec3, f64)> = births.iter().map(|b| (b.pos, GROWTH * b.h)).collect();
        let clock = std::time::Instant::now();
        let n_active = self.active.iter().filter(|&&a| a).count();
        // The potentials only feed the energies: computed on the steps that
        // report them and on synchronised ones (then exact for everyone).
        // The runner sets `want_potentials` alike on every rank, so the
        // collective is called by all or none.
        let potentials = self.want_potentials || {
            let counts = self.sum_over_ranks(&[n_active as f64, self.particles.len() as f64]);
            counts[0] == counts[1]
        };
        let p = &mut self.particles;
        self.gravity.update(p, n_active);
        // Results come per active particle: the inactive keep their
        // accelerations, and the gas prediction below still reads the old ones
        // from `p.acc`.
        let old_acc = |i: usize| p.acc[i].length();
        let gravity = self
            .gravity
            .at(p, Some(&self.active), Some(&old_acc), potentials);
        self.potentials_fresh = potentials;
        timings.gravity = clock.elapsed().as_secs_f64();
        let clock = std::time::Instant::now();
        let mut min_ngb = Vec::new();
        let mut hydro_acc = Vec::new();
        if let Some(h) = &mut self.hydro {
            let (tl, ti) = (&self.timeline, self.ti_current);
            (hydro_acc, min_ngb) = match &self.comm {
                Some(c) => h.forces_over_ranks(&**c, p, tl, ti, &self.active, &spheres),
                None => h.forces(p, tl, ti, &self.active),
            };
        }
        let costs = std::mem::take(&mut self.gravity.last_costs);
        for (&(i, _), &c) in gravity.iter().zip(&costs) {
            p.grav_cost[i as usize] = c;
        }
        for (i, r) in gravity {
            let i = i as usize;
            let a = DVec3::new(r[0], r[1], r[2]);
            p.acc[i] = match hydro_acc.get(i) {
                Some(h) => a + *h,
                None => a,
            };
            if potentials {
                p.pot[i] = r[3];
            }
        }
        timings.hydro = clock.elapsed().as_secs_f64();
        min_ngb
    }

    /// Drops the kept gravity and gas trees (after the particles were
    /// reordered): the next step builds them anew.
    fn invalidate_trees(&mut self) {
        self.gravity.kept.invalidate();
        if let Some(h) = &mut self.hydro {
            h.kept.invalidate();
        }
    }
}
/// Gas particle i's entropy and dA/dt after a kick of `dt`: with the viscous
/// dA/dt of the last force computation (with hydro), and with cooling
/// integrated at fixed density over the same interval (eq. 4.30), after which
/// dA/dt is the total rate used to predict the entropy until the next kick.
fn entropy_kick(
    g: &GasFields,
    i: usize,
    dt: f64,
    hydro: bool,
    cooling: Option<&Cooling>,
) -> (f64, f64) {
    let visc = if hydro { g.da_dt[i] } else { 0.0 };
    match cooling {
        Some(c) if dt > 0.0 => {
            let a = c.cool_entropy(
                g.entropy[i],
                g.rho[i],
                visc,
                dt,
                g.metallicity[i],
                g.h2_fraction[i],
            );
            (a, (a - g.entropy[i]) / dt)
        }
        _ => (g.entropy[i] + visc * dt, g.da_dt[i]),
    }
}

/// One particle's kick: index, new bin, kick length [internal time].
type Kick = (usize, u8, f64);

/// Sorts each species block of `p` along the Morton curve of the whole set.
pub fn reorder_along_curve(p: &mut Particles) {
    let (lo, side) = morton::bounding_cube(&p.pos);
    let keys: Vec<u64> = p.pos.iter().map(|x| morton::key(*x, lo, side)).collect();
    p.sort_blocks_by_key(&keys);
}

/// Runs `f`, adding its wall time [s] to `slot`.
fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let clock = std::time::Instant::now();
    let r = f();
    *slot += clock.elapsed().as_secs_f64();
    r
}

/// The limiter's wake-ups and feedback's, each particle once at the earliest
/// of its times (in index order when feedback adds any).
fn merge_wake_ups(limiter: Vec<(usize, u64)>, feedback: Vec<(usize, u64)>) -> Vec<(usize, u64)> {
    if feedback.is_empty() {
        return limiter;
    }
    let mut best: std::collections::BTreeMap<usize, u64> = limiter.into_iter().collect();
    for (j, t) in feedback {
        let e = best.entry(j).or_insert(t);
        *e = (*e).min(t);
    }
    best.into_iter().collect()
}
