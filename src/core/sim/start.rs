//! A run's start from initial conditions (the first forces, bins and half
//! kick, over ranks or on one process) and its restore from a state.

use super::*;
use crate::core::cooling::Cooling;
use crate::core::domain::{self, Comm};
use crate::core::gravity::{Gravity, GravityModel, GravityParams};
use crate::core::h2::H2;
use crate::core::hydro::sph::Hydro;
use crate::core::integrator::{TimeLine, MAX_BIN};
use crate::core::particles::{Particles, Species};
use crate::core::tree::{KeptTree, Moments};
use crate::core::units::GAMMA_MONATOMIC;
use std::sync::Arc;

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
}
