//! The state of a run and its step: drift to the next kick time, forces for the
//! active particles, kick with new time bins (seed ch. 4 §2.2).

use crate::core::cooling::Cooling;
use crate::core::diagnostics::Energies;
use crate::core::domain::{self, Comm};
use crate::core::feedback::{Birth, FeedbackModel, FeedbackParams};
use crate::core::gravity::{Gravity, GravityModel, GravityParams};
use crate::core::h2::{H2Params, Prior, H2};
use crate::core::hydro::halo::GROWTH;
use crate::core::hydro::sph::{Hydro, HydroParams};
use crate::core::integrator::{allowed_bin, gravity_dt, ticks, TimeLine, MAX_BIN};
use crate::core::particles::{GasFields, Particles, Species};
use crate::core::space::Boundary;
use crate::core::star_formation::{GasState, Outcome, SfParams};
use crate::core::tree::{morton, KeptTree, Moments, TreeLayout};
use crate::core::units::{GAMMA_MONATOMIC, MASS_UNIT_MSUN};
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

/// On several ranks, the domains are cut again when one rank's share of the
/// work exceeds the mean by this factor (checked at the reordering steps,
/// `time.reorder_every`; see `Simulation::rebalance`).
pub const REBALANCE_AT: f64 = 1.1;

/// The weight of the particle count in the domain cut, against the work's
/// (so that no rank holds far more particles than the others).
pub const MEMORY_SHARE: f64 = 0.1;

/// A non-finite value found in the particle state after a step.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("non-finite {quantity} of particle id {id} ({species}) after step {step}, from the {module} module ({count} particle(s) affected); the run stops")]
pub struct NonFinite {
    /// Step at which it appeared.
    pub step: u64,
    /// Id of the first particle (lowest id) with a non-finite value.
    pub id: u64,
    /// Its species.
    pub species: &'static str,
    /// Which quantity (`acceleration`, `potential`, `velocity`, `position`).
    pub quantity: &'static str,
    /// The module that computes it (`gravity` or `integrator`).
    pub module: &'static str,
    /// How many particles have a non-finite value of that quantity.
    pub count: usize,
}

/// Everything a run needs to continue bit-identically: the particle state, the
/// clock, the physics parameters as they are now (run-time changes included),
/// the totals, and the partitions of the kept trees (their moments and the
/// cooling table are rebuilt).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimState {
    /// All particles.
    pub particles: Particles,
    /// Gravity model and parameters.
    pub gravity: GravityState,
    /// SPH parameters and the fixed kernel mass.
    pub hydro: Option<HydroState>,
    /// Cooling settings.
    pub cooling: Option<CoolingState>,
    /// Molecular-fraction parameters.
    pub h2: Option<H2Params>,
    /// Star formation parameters.
    pub star_formation: Option<SfParams>,
    /// Feedback parameters.
    pub feedback: Option<FeedbackParams>,
    /// Boundary conditions.
    pub boundary: Boundary,
    /// Time-integration parameters.
    pub time_params: TimeParams,
    /// The timeline.
    pub timeline: TimeLine,
    /// Current integer time [ticks].
    pub ti_current: u64,
    /// Steps taken.
    pub step: u64,
    /// Which particles were active in the last step.
    pub active: Vec<bool>,
    /// Totals of star formation and feedback.
    pub star_totals: StarTotals,
    /// Id of the next star.
    pub next_id: u64,
    /// The kept trees' partitions.
    pub trees: TreeStates,
    /// Written over ranks: how the state splits back into them (`None`: one
    /// process's state).
    pub ranks: Option<RankSplit>,
}

/// How a state written over K ranks ([`Simulation::state_over_ranks`])
/// splits back into them: its species blocks hold rank 0's particles, then
/// rank 1's, ….
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RankSplit {
    /// Per rank, its particles of each species.
    pub counts: Vec<[usize; 5]>,
    /// Per rank, its kept trees.
    pub trees: Vec<TreeStates>,
    /// Per rank, its star totals.
    pub totals: Vec<StarTotals>,
}

impl SimState {
    /// The states of K ranks in one (rank order), with their split.
    pub fn merged(states: Vec<SimState>) -> SimState {
        let counts: Vec<[usize; 5]> = states
            .iter()
            .map(|s| Species::ALL.map(|sp| s.particles.count(sp)))
            .collect();
        let mut active = Vec::new();
        for sp in Species::ALL {
            for s in &states {
                active.extend_from_slice(&s.active[s.particles.range(sp)]);
            }
        }
        let mut totals = StarTotals::default();
        for s in &states {
            totals.stars_formed += s.star_totals.stars_formed;
            totals.mass_formed += s.star_totals.mass_formed;
            totals.feedback_energy += s.star_totals.feedback_energy;
            totals.feedback_shares += s.star_totals.feedback_shares;
        }
        let parts: Vec<Particles> = states.iter().map(|s| s.particles.clone()).collect();
        let split = RankSplit {
            counts,
            trees: states.iter().map(|s| s.trees.clone()).collect(),
            totals: states.iter().map(|s| s.star_totals).collect(),
        };
        let mut out = states.into_iter().next().expect("one rank at least");
        out.particles = Particles::concat(&parts);
        out.active = active;
        out.star_totals = totals;
        out.trees = TreeStates::default();
        out.ranks = Some(split);
        out
    }

    /// Rank `r`'s state of a merged one, as it was when written.
    pub fn of_rank(&self, r: usize) -> SimState {
        let split = self.ranks.as_ref().expect("a state written over ranks");
        let mut idx = Vec::new();
        for sp in Species::ALL {
            let start = self.particles.range(sp).start;
            let before: usize = split.counts[..r].iter().map(|c| c[sp as usize]).sum();
            let n = split.counts[r][sp as usize];
            idx.extend(start + before..start + before + n);
        }
        SimState {
            particles: self.particles.select(&idx),
            active: idx.iter().map(|&i| self.active[i]).collect(),
            star_totals: split.totals[r],
            trees: split.trees[r].clone(),
            ranks: None,
            ..self.clone()
        }
    }
}

/// The kept trees as a checkpoint holds them: each one's layout and the
/// forces computed on it since its build (so the resumed run refits and
/// rebuilds them at the same steps as the run it continues).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TreeStates {
    /// The gravity tree over every particle.
    pub gravity: Option<(TreeLayout, u64)>,
    /// The gas tree.
    pub gas: Option<(TreeLayout, u64)>,
}

/// The gravity solver as a checkpoint holds it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GravityState {
    /// Model.
    pub model: GravityModel,
    /// Parameters (run-time changes included).
    pub params: GravityParams,
}

/// The SPH solver as a checkpoint holds it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HydroState {
    /// Parameters (run-time changes included).
    pub params: HydroParams,
    /// The fixed kernel mass [1e10 M☉].
    pub kernel_mass: f64,
}

/// Radiative cooling as a checkpoint holds it (the tables are rebuilt).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoolingState {
    /// Temperature of the energy floor [K].
    pub floor_k: f64,
    /// Adiabatic index γ.
    pub gamma: f64,
    /// HD cooling on.
    pub hd: bool,
    /// Substep settings of the isochoric integration.
    pub solver: crate::core::cooling::integrate::CoolingSolver,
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
    active: Vec<bool>,
    /// The ranks of a multi-process run (`None`: one process); this rank
    /// holds its domain's particles only.
    comm: Option<Arc<dyn Comm>>,
    /// Times the domains were cut again since the start.
    pub rebalances: u64,
    /// Whether the next step computes the potentials of its active particles
    /// (true unless set otherwise; the runner asks only on the steps that
    /// report energies). A step where every particle is active
    /// computes them regardless.
    pub want_potentials: bool,
    /// Whether the last step computed the potentials of its active particles.
    potentials_fresh: bool,
}

impl Simulation {
    /// Starts a gravity-only run in an open volume (see [`Simulation::with_physics`]).
    pub fn new(
        particles: Particles,
        model: GravityModel,
        gravity: GravityParams,
        time_params: TimeParams,
        t_begin: f64,
    ) -> Self {
        Self::with_physics(
            particles,
            Physics::gravity_only(model, gravity),
            time_params,
            t_begin,
        )
    }

    /// Starts a run at time `t_begin` [internal]: orders particles along the curve,
    /// computes every force, assigns bins and applies the opening half kick.
    pub fn with_physics(
        particles: Particles,
        physics: Physics,
        time_params: TimeParams,
        t_begin: f64,
    ) -> Self {
        Self::with_physics_on(particles, physics, time_params, t_begin, None)
    }

    /// [`Simulation::with_physics`] over the ranks of `comm`, or on one
    /// process with `None`: each rank passes a part of the initial
    /// conditions (any part: rank 0 all of them and the others none, say)
    /// and keeps its domain's, the Morton segments cut for equal counts.
    /// Panics where [`Physics::not_distributed`] names a module.
    pub fn with_physics_on(
        mut particles: Particles,
        physics: Physics,
        time_params: TimeParams,
        t_begin: f64,
        comm: Option<Arc<dyn Comm>>,
    ) -> Self {
        for x in &mut particles.pos {
            *x = physics.boundary.wrap(*x);
        }
        let mut next_id = particles.id.iter().max().map_or(0, |m| m + 1);
        let comm = comm.filter(|c| c.size() > 1);
        if let Some(c) = &comm {
            if let Some(what) = physics.not_distributed() {
                panic!("{what} does not run over ranks yet");
            }
            next_id = domain::gather_all(&**c, &next_id)
                .into_iter()
                .max()
                .unwrap_or(0);
            particles = domain::redistribute(&**c, &particles, None);
        }
        reorder_along_curve(&mut particles);
        let n = particles.len();
        let hydro = physics
            .hydro
            .map(|h| Hydro::new(h, physics.boundary, &particles));
        let gamma = physics.hydro.map_or(GAMMA_MONATOMIC, |h| h.gamma);
        let mut hydro = hydro;
        if let (Some(h), Some(c)) = (&mut hydro, &comm) {
            // The kernel mass from every rank's gas, not this rank's.
            let ng = particles.count(Species::Gas);
            let s = domain::sum_all(&**c, &[particles.mass[..ng].iter().sum(), ng as f64]);
            let mean = if s[1] > 0.0 { s[0] / s[1] } else { 0.0 };
            h.kernel_mass = h.params.n_ngb * mean;
        }
        let mut gravity = Gravity::new(physics.gravity_model, physics.gravity);
        gravity.comm = comm.clone();
        let mut sim = Self {
            particles,
            gravity,
            hydro,
            cooling: physics
                .cooling_floor_k
                .map(|f| Cooling::with_options(f, gamma, physics.cooling_hd, true)),
            h2: physics
                .h2
                .map(|h| H2::new(h, gamma, physics.gravity.softening)),
            star_formation: physics.star_formation,
            feedback: physics.feedback,
            star_totals: StarTotals::default(),
            next_id,
            boundary: physics.boundary,
            time_params,
            timeline: TimeLine {
                t_begin,
                dt_max: time_params.dt_max,
            },
            ti_current: 0,
            step: 0,
            active: vec![true; n],
            comm,
            rebalances: 0,
            want_potentials: true,
            potentials_fresh: false,
        };
        sim.particles.time_bin.fill(MAX_BIN);
        sim.particles.ti_begin.fill(0);
        sim.particles.ti_end.fill(0);
        // Over ranks, the stars of the initial conditions born now need their
        // gas among the ghosts of the first forces.
        let early = if sim.comm.is_some() {
            sim.births_in_initial_conditions(t_begin)
        } else {
            Vec::new()
        };
        sim.compute_forces(&mut StepTimings::default(), &early);
        // Stars placed in the initial conditions as born now give their feedback now.
        let births = sim.births_in_initial_conditions(t_begin);
        sim.star_totals.stars_formed += births.len() as u64;
        sim.apply_feedback(&births, 0);
        sim.update_h2();
        let mut bins: Vec<u8> = (0..n)
            .map(|i| sim.timeline.bin_for(sim.wanted_dt(i)))
            .collect();
        let ng = sim.particles.count(Species::Gas);
        if let Some(h) = &sim.hydro {
            match &sim.comm {
                Some(c) => h.limit_bins_over_ranks(&**c, &mut bins[..ng]),
                None => h.limit_bins(&mut bins[..ng]),
            }
        }
        let tl = sim.timeline;
        let kicks: Vec<Kick> = bins
            .iter()
            .enumerate()
            .map(|(i, &b)| (i, b, 0.5 * tl.dt(b)))
            .collect();
        sim.apply_kicks(&kicks, 0);
        // Over ranks, the first forces and bins measured each particle's
        // work: the curve is cut again for it (forces and bins travel with
        // the particles).
        if sim.rebalance() {
            reorder_along_curve(&mut sim.particles);
            sim.invalidate_trees();
            sim.active = vec![true; sim.particles.len()];
        }
        sim
    }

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

    /// The state to checkpoint.
    pub fn state(&self) -> SimState {
        SimState {
            particles: self.particles.clone(),
            gravity: GravityState {
                model: self.gravity.model,
                params: self.gravity.params,
            },
            hydro: self.hydro.as_ref().map(|h| HydroState {
                params: h.params,
                kernel_mass: h.kernel_mass,
            }),
            cooling: self.cooling.as_ref().map(|c| CoolingState {
                floor_k: c.floor_k,
                gamma: c.gamma,
                hd: c.model.hd,
                solver: c.solver,
            }),
            h2: self.h2.as_ref().map(|h| h.params),
            star_formation: self.star_formation,
            feedback: self.feedback,
            boundary: self.boundary,
            time_params: self.time_params,
            timeline: self.timeline,
            ti_current: self.ti_current,
            step: self.step,
            active: self.active.clone(),
            star_totals: self.star_totals,
            next_id: self.next_id,
            trees: TreeStates {
                gravity: self.gravity.kept.saved(),
                gas: self.hydro.as_ref().and_then(|h| h.kept.saved()),
            },
            ranks: None,
        }
    }

    /// Over ranks (collective): every rank's state merged on rank 0 (its
    /// split kept, so that the same K resumes exactly), `None` on the
    /// others; on one process its state.
    pub fn state_over_ranks(&self) -> Option<SimState> {
        self.merged_over_ranks(self.state())
    }

    /// Over ranks (collective): every rank's `state` (each its part, of
    /// the same step) merged on rank 0, `None` on the others; on one
    /// process `state` itself.
    pub fn merged_over_ranks(&self, state: SimState) -> Option<SimState> {
        let Some(c) = self.comm() else {
            return Some(state);
        };
        let got = c.gather_root(&domain::encode(&state))?;
        Some(SimState::merged(
            got.iter().map(|b| domain::decode(b)).collect(),
        ))
    }

    /// Puts this rank's state, restored by [`Simulation::from_state`], on
    /// the ranks of `comm`; with `cut` the curve is cut again for the
    /// particles every rank now holds (a state written on another number of
    /// ranks) and they migrate.
    pub fn join_ranks(&mut self, comm: Arc<dyn Comm>, cut: bool) {
        self.gravity.comm = Some(comm.clone());
        self.comm = Some(comm.clone());
        if cut {
            self.particles = domain::redistribute(&*comm, &self.particles, None);
            reorder_along_curve(&mut self.particles);
            self.invalidate_trees();
            let p = &self.particles;
            // The particles that began a step now were the last step's active ones.
            self.active = p.ti_begin.iter().map(|&t| t == self.ti_current).collect();
        }
    }

    /// Continues a run from its state, without recomputing anything: the next
    /// step is the one the checkpointed run would have taken.
    pub fn from_state(s: SimState) -> Self {
        let gamma = s.hydro.map_or(GAMMA_MONATOMIC, |h| h.params.gamma);
        let p = &s.particles;
        let ng = p.count(Species::Gas);
        let hydro = s.hydro.map(|hs| {
            let mut h = Hydro::new(hs.params, s.boundary, p);
            h.params = hs.params;
            h.kernel_mass = hs.kernel_mass;
            h.kept = KeptTree::restored(
                s.trees.gas.as_ref(),
                &p.pos[..ng],
                &p.mass[..ng],
                hs.params.shape,
                Moments::Boxes,
            );
            h
        });
        let mut gravity = Gravity::new(s.gravity.model, s.gravity.params);
        if gravity.model == GravityModel::Tree {
            gravity.kept = KeptTree::restored(
                s.trees.gravity.as_ref(),
                &p.pos,
                &p.mass,
                s.gravity.params.shape,
                Moments::Multipoles,
            );
        }
        Self {
            gravity,
            hydro,
            cooling: s.cooling.map(|cs| {
                let mut c = Cooling::with_options(cs.floor_k, cs.gamma, cs.hd, true);
                c.solver = cs.solver;
                c
            }),
            h2: s.h2.map(|h| H2::new(h, gamma, s.gravity.params.softening)),
            star_formation: s.star_formation,
            feedback: s.feedback,
            star_totals: s.star_totals,
            next_id: s.next_id,
            boundary: s.boundary,
            time_params: s.time_params,
            timeline: s.timeline,
            ti_current: s.ti_current,
            step: s.step,
            active: s.active,
            particles: s.particles,
            comm: None,
            rebalances: 0,
            want_potentials: true,
            potentials_fresh: false,
        }
    }

    /// The ranks of this run (`None`: one process).
    pub fn comm(&self) -> Option<&dyn Comm> {
        self.comm.as_deref()
    }

    /// Element-wise sums over the ranks, in rank order (`v` itself on one process).
    pub fn sum_over_ranks(&self, v: &[f64]) -> Vec<f64> {
        match self.comm() {
            Some(c) => domain::sum_all(c, v),
            None => v.to_vec(),
        }
    }

    /// The smallest value over the ranks.
    pub fn min_over_ranks(&self, v: u64) -> u64 {
        self.comm().map_or(v, |c| domain::min_all(c, v))
    }

    /// The sum of a count over the ranks.
    pub fn count_over_ranks(&self, v: u64) -> u64 {
        self.comm().map_or(v, |c| domain::count_all(c, v))
    }

    /// Number of particles on every rank.
    pub fn global_len(&self) -> usize {
        self.count_over_ranks(self.particles.len() as u64) as usize
    }

    /// On several ranks, at a reordering step: each particle's work per unit
    /// time is the interactions of its last force computation (on every
    /// rank) times 2^−bin; its weight is its share of that work, blended with
    /// its share of the particles by [`MEMORY_SHARE`] (GADGET-2 also
    /// balances memory against work). When one rank's weight exceeds the mean by [`REBALANCE_AT`],
    /// the curve is cut again for equal weights and the particles migrate.
    /// Returns true when they moved.
    fn rebalance(&mut self) -> bool {
        let Some(c) = self.comm.clone() else {
            return false;
        };
        let p = &self.particles;
        let rate: Vec<f64> = p
            .time_bin
            .iter()
            .zip(&p.grav_cost)
            .map(|(&b, &c)| (c.max(1) as f64) * (-(b as f64)).exp2())
            .collect();
        let sums = self.sum_over_ranks(&[p.len() as f64, rate.iter().sum()]);
        let weight: Vec<f64> = rate
            .iter()
            .map(|r| MEMORY_SHARE / sums[0] + (1.0 - MEMORY_SHARE) * r / sums[1])
            .collect();
        let held = domain::gather_all(&*c, &weight.iter().sum::<f64>());
        let mean = held.iter().sum::<f64>() / held.len() as f64;
        if held.iter().all(|&w| w <= REBALANCE_AT * mean) {
            return false;
        }
        self.particles = domain::redistribute(&*c, p, Some(&weight));
        self.rebalances += 1;
        true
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

    /// Star formation among the active gas (seed ch. 4 §5), before the forces so
    /// that the new stars get theirs: spawns and whole conversions, in gas order;
    /// each new star starts a step now (active). Returns the births, for feedback,
    /// and the stellar mass formed.
    fn form_stars(&mut self, ti: u64) -> (Vec<Birth>, f64) {
        let Some(sf) = self.star_formation else {
            return (Vec::new(), 0.0);
        };
        let gamma = self.gamma();
        let tl = self.timeline;
        let t = tl.time(ti);
        let step = self.step;
        let p = &self.particles;
        let ng = p.count(Species::Gas);
        let decisions: Vec<(usize, Outcome)> = (0..ng)
            .into_par_iter()
            .filter(|&i| self.active[i])
            .map(|i| {
                let state = GasState::of(p, i, gamma);
                let dt = t - tl.time(p.ti_begin[i]);
                (i, sf.decide(&state, gamma, dt, p.id[i], step))
            })
            .filter(|(_, o)| *o != Outcome::Nothing)
            .collect();
        // Over ranks the new stars' ids follow each other rank after rank:
        // every rank learns every rank's count of spawns (collective).
        let n_spawns = decisions
            .iter()
            .filter(|(_, o)| matches!(o, Outcome::Spawn(_)))
            .count() as u64;
        let mut first_id = self.next_id;
        if let Some(c) = self.comm() {
            let counts = domain::gather_all(c, &n_spawns);
            first_id += counts[..c.rank()].iter().sum::<u64>();
            let total: u64 = counts.iter().sum();
            self.next_id += total - n_spawns;
        }
        if decisions.is_empty() {
            return (Vec::new(), 0.0);
        }
        // Velocities at now (the kick closing the old step has not happened yet).
        let sync = |p: &Particles, i: usize| {
            let t_mid = tl.time(p.ti_begin[i] + (p.ti_end[i] - p.ti_begin[i]) / 2);
            p.vel[i] + p.acc[i] * (t - t_mid)
        };
        let n_h_of = |p: &Particles, i: usize| crate::core::units::n_h_cm3(p.gas.rho[i]);
        let mut births = Vec::new();
        let mut mass_formed = 0.0;
        // Whole conversions first (they move particles), then spawns (appended).
        let converted: Vec<usize> = decisions
            .iter()
            .filter(|(_, o)| *o == Outcome::Convert)
            .map(|&(i, _)| i)
            .collect();
        let conv_info: Vec<(DVec3, f64, f64, f64)> = converted
            .iter()
            .map(|&i| (sync(p, i), p.gas.h[i], n_h_of(p, i), p.mass[i]))
            .collect();
        let spawns: Vec<(usize, f64)> = decisions
            .iter()
            .filter_map(|&(i, o)| match o {
                Outcome::Spawn(m) => Some((i, m)),
                _ => None,
            })
            .collect();
        let p = &mut self.particles;
        if !converted.is_empty() {
            let perm = p.convert_gas_to_stars(&converted, t);
            self.active = perm.iter().map(|&k| self.active[k]).collect();
            // The gravity tree keeps its cells (same positions and masses); the
            // gas tree lost particles and is rebuilt.
            let mut new_of_old = vec![0; perm.len()];
            for (k, &old) in perm.iter().enumerate() {
                new_of_old[old] = k;
            }
            self.gravity.kept.renumber(&new_of_old);
            let first = p.len() - converted.len();
            for (k, &(v, h, n_h, m)) in conv_info.iter().enumerate() {
                let i = first + k;
                p.vel[i] = v;
                p.time_bin[i] = 0;
                p.ti_begin[i] = ti;
                p.ti_end[i] = ti;
                births.push(Birth {
                    id: p.id[i],
                    pos: p.pos[i],
                    mass: m,
                    h,
                    n_h,
                    remnant: None,
                });
                mass_formed += m;
            }
        }
        if !spawns.is_empty() {
            // The gravity tree takes the new stars beside their parents
            // (same position, the mass shared): no rebuild for a few births.
            let mut beside = Vec::with_capacity(spawns.len());
            for (parent, m) in spawns {
                // Kept gas keeps its order: the parent moved down by the
                // conversions before it (`converted` is ascending).
                let i = parent - converted.partition_point(|&c| c < parent);
                let v = sync(p, i);
                let (x, h, n_h, feh) = (p.pos[i], p.gas.h[i], n_h_of(p, i), p.gas.metallicity[i]);
                p.mass[i] -= m;
                let id = first_id;
                first_id += 1;
                self.next_id += 1;
                p.push_new_star(id, m, x, v, t, feh);
                let s = p.len() - 1;
                beside.push((s, i));
                // Born where its parent is: the parent's potential until its
                // own is computed (a step without potentials may follow).
                p.pot[s] = p.pot[i];
                p.time_bin[s] = 0;
                p.ti_begin[s] = ti;
                p.ti_end[s] = ti;
                self.active.push(true);
                births.push(Birth {
                    id,
                    pos: x,
                    mass: m,
                    h,
                    n_h,
                    // Resolved to a gas-tree position once the tree exists.
                    remnant: Some(i),
                });
                mass_formed += m;
            }
            self.gravity.kept.insert_beside(&beside);
        }
        self.star_totals.stars_formed += births.len() as u64;
        self.star_totals.mass_formed += mass_formed;
        (births, mass_formed)
    }

    /// The new stars of the initial conditions born at `t_begin` (a blast set by hand).
    fn births_in_initial_conditions(&self, t_begin: f64) -> Vec<Birth> {
        let p = &self.particles;
        let r = p.range(Species::NewStars);
        let ng = p.count(Species::Gas);
        let s = self.sum_over_ranks(&[p.gas.h[..ng].iter().sum::<f64>(), ng as f64]);
        let h = if s[1] > 0.0 { s[0] / s[1] } else { 0.0 };
        p.stars
            .birth_time
            .iter()
            .enumerate()
            .filter(|(_, &b)| b == t_begin)
            .map(|(k, _)| Birth {
                id: p.id[r.start + k],
                pos: p.pos[r.start + k],
                mass: p.mass[r.start + k],
                h,
                n_h: 0.0,
                remnant: None,
            })
            .collect()
    }

    /// Ends the decoupling of gas whose density fell below the recoupling threshold.
    fn recouple(&mut self) {
        let Some(FeedbackParams {
            model:
                FeedbackModel::KineticDecoupled {
                    recouple_nh_cm3, ..
                },
            ..
        }) = self.feedback
        else {
            return;
        };
        let g = &mut self.particles.gas;
        for (until, &rho) in g.decoupled_until.iter_mut().zip(&g.rho) {
            if *until > f64::NEG_INFINITY && crate::core::units::n_h_cm3(rho) < recouple_nh_cm3 {
                *until = f64::NEG_INFINITY;
            }
        }
    }

    /// Feedback of this step's new stars (seed ch. 4 §6) on the gas tree of this
    /// step's forces; raises the signal velocity of the gas it affects (the
    /// seed's feedback time-step limiter) and returns the wake-ups of inactive
    /// gas whose step is now too long.
    fn apply_feedback(&mut self, births: &[Birth], ti: u64) -> Vec<(usize, u64)> {
        let (Some(fb), Some(hydro)) = (self.feedback, self.hydro.as_ref()) else {
            return Vec::new();
        };
        let comm = self.comm.clone();
        let plans: Vec<Vec<crate::core::feedback::Share>> = match hydro.gas_tree() {
            Some(tree) if !births.is_empty() => {
                let mut tree_pos = vec![0usize; tree.len()];
                for (k, &i) in tree.order.iter().enumerate() {
                    tree_pos[i as usize] = k;
                }
                let dp = hydro.density_params();
                let boundary = self.boundary;
                births
                    .par_iter()
                    .map(|b| {
                        let b = Birth {
                            remnant: b.remnant.map(|i| tree_pos[i]),
                            ..*b
                        };
                        let (h0, shares) = fb.plan(&b, tree, &boundary, &dp);
                        // Over ranks the ghosts reach GROWTH h of the star's
                        // parent (see compute_forces): a sphere beyond that
                        // may miss another rank's gas.
                        if comm.is_some() && h0 > GROWTH * b.h {
                            tracing::warn!(
                                "feedback of star {} reaches {h0:.4} kpc, past the {:.4} kpc its ghosts cover: its weights may miss gas of other ranks",
                                b.id,
                                GROWTH * b.h
                            );
                        }
                        shares
                    })
                    .collect()
            }
            _ => Vec::new(),
        };
        if plans.is_empty() && comm.is_none() {
            return Vec::new();
        }
        let order: Vec<usize> = hydro
            .gas_tree()
            .map_or_else(Vec::new, |t| t.order.iter().map(|&i| i as usize).collect());
        let gamma = hydro.params.gamma;
        let t = self.timeline.time(ti);
        // Shares for other ranks' gas (ghosts here), to their owners:
        // (place in the owner's list, direction, energy, weight).
        type Remote = (u32, [f64; 3], f64, f64);
        let k = comm.as_ref().map_or(1, |c| c.size());
        let mut remote: Vec<Vec<Remote>> = vec![Vec::new(); k];
        let mut mine: Vec<(usize, crate::core::feedback::Share)> = Vec::new();
        for shares in &plans {
            for s in shares {
                let j = order[s.k];
                self.star_totals.feedback_energy += s.energy;
                self.star_totals.feedback_shares += 1;
                match hydro.ghost_of(j) {
                    Some((r, pos)) => remote[r].push((pos, s.dir.to_array(), s.energy, s.weight)),
                    None => mine.push((j, *s)),
                }
            }
        }
        if let Some(c) = &comm {
            for (r, v) in domain::exchange(&**c, &remote).into_iter().enumerate() {
                for (pos, dir, energy, weight) in v {
                    let s = crate::core::feedback::Share {
                        k: usize::MAX,
                        dir: DVec3::from_array(dir),
                        energy,
                        weight,
                    };
                    mine.push((hydro.sent_to(r, pos), s));
                }
            }
        }
        let p = &mut self.particles;
        let mut touched = Vec::new();
        // The kicks of this step's stars, summed per particle, for the limiter.
        let mut kick_sum: std::collections::BTreeMap<usize, DVec3> = Default::default();
        for (j, s) in &mine {
            fb.inject(s, *j, p, gamma, t, &mut kick_sum);
            touched.push(*j);
        }
        touched.sort_unstable();
        touched.dedup();
        let tl = self.timeline;
        let p = &self.particles;
        touched
            .into_iter()
            .filter(|&j| !self.active[j])
            .filter_map(|j| {
                let b = tl.bin_for(hydro.courant_dt(p, j));
                let ti_w = ((ti >> b) + 1) << b;
                (ti_w < p.ti_end[j]).then_some((j, ti_w))
            })
            .collect()
    }

    /// Adiabatic index of the gas (5/3 without hydro).
    pub fn gamma(&self) -> f64 {
        self.hydro
            .as_ref()
            .map_or(GAMMA_MONATOMIC, |h| h.params.gamma)
    }

    /// True when the gas has a thermal state (hydro, cooling or H2 on).
    pub fn has_thermal_gas(&self) -> bool {
        self.hydro.is_some() || self.cooling.is_some() || self.h2.is_some()
    }

    /// The global numbers every output reports (masses, SFR, H2 and cold fractions).
    pub fn census(&self) -> crate::core::diagnostics::Census {
        let p = &self.particles;
        // In parallel over fixed chunks (the census is taken every step).
        let mass_of = |ss: &[Species]| -> f64 {
            ss.iter()
                .map(|&s| {
                    let r = p.range(s);
                    let [m] =
                        crate::core::diagnostics::chunked_sum(r.len(), |i| [p.mass[r.start + i]]);
                    m
                })
                .sum::<f64>()
                * MASS_UNIT_MSUN
        };
        let gas = mass_of(&[Species::Gas]);
        // The fractions are mass-weighted over the gas: summed over ranks
        // weighted by each rank's gas mass.
        let s = self.sum_over_ranks(&[
            gas,
            mass_of(&[Species::Disc, Species::Bulge, Species::NewStars]),
            mass_of(&[Species::NewStars]),
            self.sfr_msun_per_yr(crate::core::star_formation::SFR_WINDOW_MYR),
            crate::core::h2::global_fraction(p) * gas,
            self.cold_gas_fraction() * gas,
            self.star_totals.stars_formed as f64,
            self.star_totals.feedback_energy,
            p.len() as f64,
        ]);
        let per_gas = |x: f64| if s[0] > 0.0 { x / s[0] } else { 0.0 };
        crate::core::diagnostics::Census {
            gas_mass_msun: s[0],
            star_mass_msun: s[1],
            new_star_mass_msun: s[2],
            sfr_msun_per_yr: s[3],
            h2_fraction: per_gas(s[4]),
            cold_fraction: per_gas(s[5]),
            stars_formed: s[6] as u64,
            feedback_energy: s[7],
            n_particles: s[8] as u64,
        }
    }

    /// Mass fraction of the gas below 1000 K (the seed's cold phase; 0 for scenes
    /// whose gas has no thermal state).
    pub fn cold_gas_fraction(&self) -> f64 {
        if !self.has_thermal_gas() {
            return 0.0;
        }
        crate::core::diagnostics::cold_gas_fraction(&self.particles, self.gamma(), 1000.0)
    }

    /// Star formation rate averaged over the last `window_myr` [M☉/yr]: the mass
    /// of the new stars younger than that over the window (the seed's definition
    /// with 10 Myr; low during the first window).
    pub fn sfr_msun_per_yr(&self, window_myr: f64) -> f64 {
        let p = &self.particles;
        let t = self.time();
        let w = crate::core::units::myr_to_internal(window_myr);
        let r = p.range(Species::NewStars);
        let m: f64 = p
            .star_ages(t)
            .zip(&p.mass[r])
            .filter(|(age, _)| (0.0..w).contains(age))
            .map(|(_, m)| m)
            .sum();
        m * MASS_UNIT_MSUN / (window_myr * 1e6)
    }

    /// Checks every particle's position, acceleration, potential and velocity, in
    /// the order a step computes them (drift, forces, kick), so that the first
    /// quantity found bad names the module where the value went wrong: a bad
    /// velocity shows first in its own particle's drifted position, a bad force
    /// in the accelerations before the kick spreads it to velocities.
    pub fn check_finite(&self) -> Result<(), NonFinite> {
        let p = &self.particles;
        type Check = (&'static str, &'static str, fn(&Particles, usize) -> bool);
        let checks: [Check; 7] = [
            ("position", "integrator (drift)", |p, i| {
                p.pos[i].is_finite()
            }),
            ("acceleration", "gravity or hydro forces", |p, i| {
                p.acc[i].is_finite()
            }),
            ("potential", "gravity", |p, i| p.pot[i].is_finite()),
            ("density", "hydro (density)", |p, i| {
                i >= p.count(Species::Gas) || p.gas.rho[i].is_finite()
            }),
            ("smoothing length", "hydro (density)", |p, i| {
                i >= p.count(Species::Gas) || p.gas.h[i].is_finite()
            }),
            ("velocity", "integrator (kick)", |p, i| p.vel[i].is_finite()),
            ("entropy", "hydro (entropy kick)", |p, i| {
                i >= p.count(Species::Gas) || p.gas.entropy[i].is_finite()
            }),
        ];
        // (check, lowest id, its species, count) of this rank's first failing check.
        let mut found: Option<(usize, u64, usize, usize)> = None;
        // One parallel scan of the arrays says whether any value is bad; only
        // then are the checks run one by one to name the first.
        let ng = p.count(Species::Gas);
        let g = &p.gas;
        let finite = |v: &[f64]| v.par_iter().all(|x| x.is_finite());
        let finite3 = |v: &[DVec3]| v.par_iter().all(|x| x.is_finite());
        let clean = finite3(&p.pos)
            && finite3(&p.acc)
            && finite(&p.pot)
            && finite(&g.rho[..ng])
            && finite(&g.h[..ng])
            && finite3(&p.vel)
            && finite(&g.entropy[..ng]);
        for (k, (_, _, ok)) in checks.iter().enumerate().filter(|_| !clean) {
            let bad: Vec<usize> = (0..p.len()).filter(|&i| !ok(p, i)).collect();
            if let Some(&first) = bad.iter().min_by_key(|&&i| p.id[i]) {
                found = Some((k, p.id[first], p.species_of(first) as usize, bad.len()));
                break;
            }
        }
        // Every rank learns of a failure anywhere (and stops with the same
        // message): the earliest check failing on any rank, its lowest id.
        if let Some(c) = self.comm() {
            let all: Vec<Option<(usize, u64, usize, usize)>> = domain::gather_all(c, &found);
            let first = all.iter().flatten().min_by_key(|f| (f.0, f.1)).copied();
            found = first.map(|(k, id, sp, _)| {
                let count = all.iter().flatten().filter(|f| f.0 == k).map(|f| f.3).sum();
                (k, id, sp, count)
            });
        }
        if let Some((k, id, species, count)) = found {
            let (quantity, module, _) = checks[k];
            return Err(NonFinite {
                step: self.step,
                id,
                species: Species::ALL[species].name(),
                quantity,
                module,
                count,
            });
        }
        Ok(())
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

    /// Velocities at the current time: the half-step velocity moved back (or on) to
    /// now with the particle's last acceleration; exact for particles just kicked.
    pub fn synchronous_velocities(&self) -> Vec<DVec3> {
        synchronous_velocities(&self.particles, &self.timeline, self.time())
    }

    /// `p` (this run's particles, or every rank's gathered) as they are at
    /// the current time, for snapshots: the state keeps velocities and
    /// entropies at the middle of each particle's step (kick-drift-kick) and
    /// densities and smoothing lengths at its start; these are moved to now
    /// as the force loop predicts them (exact for particles just kicked).
    pub fn at_current_time(&self, p: &Particles) -> Particles {
        let (tl, t) = (&self.timeline, self.time());
        let mut out = p.clone();
        out.vel = synchronous_velocities(p, tl, t);
        let gas: Vec<(f64, f64, f64)> = (0..p.count(Species::Gas))
            .into_par_iter()
            .map(|i| {
                let (_, a, rho, h) = crate::core::hydro::sph::predicted(p, tl, t, i);
                (a, rho, h)
            })
            .collect();
        for (i, (a, rho, h)) in gas.into_iter().enumerate() {
            out.gas.entropy[i] = a;
            out.gas.rho[i] = rho;
            out.gas.h[i] = h;
        }
        out
    }

    /// Drops the kept gravity and gas trees (after the particles were
    /// reordered): the next step builds them anew.
    fn invalidate_trees(&mut self) {
        self.gravity.kept.invalidate();
        if let Some(h) = &mut self.hydro {
            h.kept.invalidate();
        }
    }

    /// Kinetic, potential and total energy and total momentum at the current
    /// time, each particle's potential as its last force computation with
    /// potentials left it (exact at a synchronised step; elsewhere the
    /// inactive particles' potentials are as old as their last step with
    /// potentials: with [`Simulation::want_potentials`] always on, their own
    /// step, SWIFT's convention); no tree walk.
    pub fn energies_as_computed(&self) -> Energies {
        self.energies_with(&self.particles.pot)
    }

    /// Energies and momentum at the current time with the potentials `pot`.
    fn energies_with(&self, pot: &[f64]) -> Energies {
        let (p, tl, t) = (&self.particles, &self.timeline, self.time());
        // Each velocity as the sum meets it: no array of them.
        let mut e = Energies::of(&p.mass, |i| synchronous_velocity(p, tl, t, i), pot);
        if self.has_thermal_gas() {
            e.thermal = crate::core::hydro::sph::thermal_energy(
                &self.particles,
                &self.timeline,
                self.ti_current,
                self.gamma(),
            );
        }
        if self.comm.is_some() {
            let m = e.momentum;
            let s = self.sum_over_ranks(&[e.kinetic, e.potential, e.thermal, m.x, m.y, m.z]);
            e = Energies {
                kinetic: s[0],
                potential: s[1],
                thermal: s[2],
                momentum: DVec3::new(s[3], s[4], s[5]),
            };
        }
        e
    }

    /// Kinetic, potential and total energy and total momentum at the current time;
    /// potentials of particles not active in the last step are recomputed on the
    /// current positions.
    pub fn energies(&mut self) -> Energies {
        // Without self-gravity the potentials are zero: nothing to recompute.
        if self.gravity.model == crate::core::gravity::GravityModel::None {
            return self.energies_as_computed();
        }
        let n = self.particles.len();
        // Without potentials in the last step, every particle's is stale.
        let fresh = self.potentials_fresh;
        let stale: Vec<bool> = self.active.par_iter().map(|&a| !(a && fresh)).collect();
        let mut pot = self.particles.pot.clone();
        let n_stale = stale.iter().filter(|&&s| s).count() as u64;
        if self.count_over_ranks(n_stale) > 0 {
            let mut acc = vec![DVec3::ZERO; n];
            self.gravity
                .accelerations(&self.particles, Some(&stale), None, &mut acc, &mut pot);
        }
        self.energies_with(&pot)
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

/// Velocities of `p` at time `t` [internal]: each half-step velocity moved
/// back (or on) to `t` with the particle's last acceleration.
fn synchronous_velocities(p: &Particles, tl: &TimeLine, t: f64) -> Vec<DVec3> {
    (0..p.len())
        .into_par_iter()
        .map(|i| synchronous_velocity(p, tl, t, i))
        .collect()
}

/// Particle i's velocity at time `t` [internal] from its mid-step one.
#[inline]
fn synchronous_velocity(p: &Particles, tl: &TimeLine, t: f64, i: usize) -> DVec3 {
    let t_mid = tl.time(p.ti_begin[i] + (p.ti_end[i] - p.ti_begin[i]) / 2);
    p.vel[i] - p.acc[i] * (t_mid - t)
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
