//! The state of a run and its step: drift to the next kick time, forces for the
//! active particles, kick with new time bins (seed ch. 4 §2.2).

use crate::core::cooling::Cooling;
use crate::core::diagnostics::Energies;
use crate::core::gravity::{Gravity, GravityModel, GravityParams};
use crate::core::h2::{H2Params, H2};
use crate::core::hydro::sph::{Hydro, HydroParams};
use crate::core::integrator::{allowed_bin, gravity_dt, ticks, TimeLine, MAX_BIN};
use crate::core::particles::{GasFields, Particles, Species};
use crate::core::space::Boundary;
use crate::core::tree::morton;
use glam::DVec3;
use rayon::prelude::*;

/// Time-integration parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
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
}

impl Physics {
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
        }
    }
}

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
        mut particles: Particles,
        physics: Physics,
        time_params: TimeParams,
        t_begin: f64,
    ) -> Self {
        for x in &mut particles.pos {
            *x = physics.boundary.wrap(*x);
        }
        reorder_along_curve(&mut particles);
        let n = particles.len();
        let hydro = physics
            .hydro
            .map(|h| Hydro::new(h, physics.boundary, &particles));
        let gamma = physics.hydro.map_or(5.0 / 3.0, |h| h.gamma);
        let mut sim = Self {
            particles,
            gravity: Gravity::new(physics.gravity_model, physics.gravity),
            hydro,
            cooling: physics
                .cooling_floor_k
                .map(|f| Cooling::with_options(f, gamma, physics.cooling_hd, true)),
            h2: physics.h2.map(|h| H2::new(h, gamma)),
            boundary: physics.boundary,
            time_params,
            timeline: TimeLine {
                t_begin,
                dt_max: time_params.dt_max,
            },
            ti_current: 0,
            step: 0,
            active: vec![true; n],
        };
        sim.particles.time_bin.fill(MAX_BIN);
        sim.particles.ti_begin.fill(0);
        sim.particles.ti_end.fill(0);
        sim.compute_forces();
        sim.update_h2();
        let mut bins: Vec<u8> = (0..n)
            .map(|i| sim.timeline.bin_for(sim.wanted_dt(i)))
            .collect();
        let ng = sim.particles.count(Species::Gas);
        if let Some(h) = &sim.hydro {
            h.limit_bins(&mut bins[..ng]);
        }
        let tl = sim.timeline;
        let kicks: Vec<(u8, f64)> = bins.iter().map(|&b| (b, 0.5 * tl.dt(b))).collect();
        let all = vec![true; n];
        sim.apply_kicks(&kicks, &all, 0);
        sim
    }

    /// Kicks the flagged particles by kicks[i] = (new bin, kick length), starting
    /// their new step at `ti`; the gas entropies (viscosity and cooling) in parallel.
    fn apply_kicks(&mut self, kicks: &[(u8, f64)], active: &[bool], ti: u64) {
        let ng = self.particles.count(Species::Gas);
        let hydro = self.hydro.is_some();
        let cooling = self.cooling.as_ref();
        let g = &self.particles.gas;
        let entropy: Vec<(f64, f64)> = (0..ng)
            .into_par_iter()
            .map(|i| {
                if active[i] {
                    entropy_kick(g, i, kicks[i].1, hydro, cooling)
                } else {
                    (g.entropy[i], g.da_dt[i])
                }
            })
            .collect();
        let p = &mut self.particles;
        for (i, &(a, da)) in entropy.iter().enumerate() {
            p.gas.entropy[i] = a;
            p.gas.da_dt[i] = da;
        }
        for (i, &(bin, kick)) in kicks.iter().enumerate() {
            if !active[i] {
                continue;
            }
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
            h2.update(&mut self.particles, &self.active, t);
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
        (0..p.len())
            .map(|i| p.ti_end[i])
            .min()
            .unwrap_or(self.ti_current + ticks(MAX_BIN))
    }

    /// Advances to the next kick time and kicks the particles whose step ends there.
    pub fn step(&mut self) -> StepReport {
        let ti_next = self.ti_next_kick();
        let dt_drift = self.timeline.time(ti_next) - self.time();
        self.step += 1;
        if self.time_params.reorder_every > 0
            && self.step.is_multiple_of(self.time_params.reorder_every)
        {
            reorder_along_curve(&mut self.particles);
        }
        let boundary = self.boundary;
        let p = &mut self.particles;
        p.pos
            .par_iter_mut()
            .zip(p.vel.par_iter())
            .for_each(|(x, v)| *x = boundary.wrap(*x + *v * dt_drift));
        self.ti_current = ti_next;
        let ti = ti_next;
        let n = p.len();
        self.active = (0..n).map(|i| p.ti_end[i] == ti).collect();
        let n_active = self.active.iter().filter(|&&a| a).count();
        let min_ngb = self.compute_forces();
        self.update_h2();
        let ng = self.particles.count(Species::Gas);
        let limiter = self.hydro.as_ref().and_then(|h| h.params.limiter_bins);
        let wanted: Vec<u8> = (0..n)
            .map(|i| {
                if !self.active[i] {
                    return 0;
                }
                let mut b = self.timeline.bin_for(self.wanted_dt(i));
                if let (Some(d), true) = (limiter, i < ng) {
                    b = b.min(min_ngb[i].saturating_add(d));
                }
                b
            })
            .collect();
        let tl = self.timeline;
        let p = &self.particles;
        let kicks: Vec<(u8, f64)> = wanted
            .iter()
            .enumerate()
            .map(|(i, &want)| {
                if !self.active[i] {
                    return (0, 0.0);
                }
                let dt_old = tl.time(ti) - tl.time(p.ti_begin[i]);
                let new = allowed_bin(p.time_bin[i], want, ti);
                (new, 0.5 * (dt_old + tl.dt(new)))
            })
            .collect();
        let active = std::mem::take(&mut self.active);
        self.apply_kicks(&kicks, &active, ti);
        self.active = active;
        let mut woken = 0;
        if let Some(h) = &mut self.hydro {
            let wake = h.wake_ups(&self.particles, &self.active, ti);
            woken = wake.len();
            h.stats.woken = woken;
            let p = &mut self.particles;
            for (j, ti_w) in wake {
                // The opening half kick assumed the planned step; redo it for the shorter one.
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
        }
        let p = &self.particles;
        let min_bin = p.time_bin.iter().copied().min().unwrap_or(MAX_BIN);
        let n_active_gas = self.active[..ng].iter().filter(|&&a| a).count();
        StepReport {
            step: self.step,
            time: self.time(),
            dt_min: tl.dt(min_bin),
            n_active,
            synchronised: n_active == n,
            interactions: self.gravity.last_walk.interactions(),
            n_active_gas,
            woken,
        }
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
        for (quantity, module, ok) in checks {
            let bad: Vec<usize> = (0..p.len()).filter(|&i| !ok(p, i)).collect();
            if let Some(&first) = bad.iter().min_by_key(|&&i| p.id[i]) {
                return Err(NonFinite {
                    step: self.step,
                    id: p.id[first],
                    species: p.species_of(first).name(),
                    quantity,
                    module,
                    count: bad.len(),
                });
            }
        }
        Ok(())
    }

    /// Forces on the particles flagged active, on the current positions: gravity
    /// for every species, plus pressure and viscosity for the gas. Returns the
    /// shortest neighbour bin of each gas particle.
    fn compute_forces(&mut self) -> Vec<u8> {
        let p = &mut self.particles;
        self.gravity.prepare(p);
        let old: Vec<f64> = p.acc.iter().map(|a| a.length()).collect();
        // Inactive particles keep their accelerations; the gas prediction below
        // still reads the old ones from `p.acc`.
        let mut acc = p.acc.clone();
        let mut pot = std::mem::take(&mut p.pot);
        self.gravity
            .accelerations(p, Some(&self.active), Some(&old), &mut acc, &mut pot);
        p.pot = pot;
        let mut min_ngb = Vec::new();
        if let Some(h) = &mut self.hydro {
            let (hydro_acc, bins) = h.forces(p, &self.timeline, self.ti_current, &self.active);
            for (i, a) in hydro_acc.iter().enumerate() {
                if self.active[i] {
                    acc[i] += *a;
                }
            }
            min_ngb = bins;
        }
        p.acc = acc;
        min_ngb
    }

    /// Velocities at the current time: the half-step velocity moved back (or on) to
    /// now with the particle's last acceleration; exact for particles just kicked.
    pub fn synchronous_velocities(&self) -> Vec<DVec3> {
        let p = &self.particles;
        let t = self.time();
        (0..p.len())
            .map(|i| {
                let t_mid = self
                    .timeline
                    .time(p.ti_begin[i] + (p.ti_end[i] - p.ti_begin[i]) / 2);
                p.vel[i] - p.acc[i] * (t_mid - t)
            })
            .collect()
    }

    /// Kinetic, potential and total energy and total momentum at the current time;
    /// potentials of particles not active in the last step are recomputed on the
    /// current positions.
    pub fn energies(&mut self) -> Energies {
        let n = self.particles.len();
        let stale: Vec<bool> = self.active.iter().map(|a| !a).collect();
        let mut pot = self.particles.pot.clone();
        if stale.iter().any(|&s| s) {
            let mut acc = vec![DVec3::ZERO; n];
            self.gravity
                .accelerations(&self.particles, Some(&stale), None, &mut acc, &mut pot);
        }
        let vel = self.synchronous_velocities();
        let mut e = Energies::of(&self.particles.mass, &vel, &pot);
        if self.hydro.is_some() || self.cooling.is_some() || self.h2.is_some() {
            let gamma = self.hydro.as_ref().map_or(5.0 / 3.0, |h| h.params.gamma);
            e.thermal = crate::core::hydro::sph::thermal_energy(
                &self.particles,
                &self.timeline,
                self.ti_current,
                gamma,
            );
        }
        e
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

/// Sorts each species block of `p` along the Morton curve of the whole set.
pub fn reorder_along_curve(p: &mut Particles) {
    let (lo, side) = morton::bounding_cube(&p.pos);
    let keys: Vec<u64> = p.pos.iter().map(|x| morton::key(*x, lo, side)).collect();
    p.sort_blocks_by_key(&keys);
}
