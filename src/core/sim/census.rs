//! The global numbers every output reports: masses, SFR, H2 and cold
//! fractions, energies, and the particles as they are at the current time.

use super::*;
use crate::core::diagnostics::Energies;
use crate::core::integrator::TimeLine;
use crate::core::particles::{Particles, Species};
use crate::core::units::{GAMMA_MONATOMIC, MASS_UNIT_MSUN};
use glam::DVec3;
use rayon::prelude::*;

impl Simulation {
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
                    let [m] = crate::core::par::chunked_sum(r.len(), |i| [p.mass[r.start + i]]);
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
    pub(crate) fn energies_with(&self, pot: &[f64]) -> Energies {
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
/// Velocities of `p` at time `t` [internal]: each half-step velocity moved
/// back (or on) to `t` with the particle's last acceleration.
pub(super) fn synchronous_velocities(p: &Particles, tl: &TimeLine, t: f64) -> Vec<DVec3> {
    (0..p.len())
        .into_par_iter()
        .map(|i| synchronous_velocity(p, tl, t, i))
        .collect()
}

/// Particle i's velocity at time `t` [internal] from its mid-step one.
#[inline]
pub(super) fn synchronous_velocity(p: &Particles, tl: &TimeLine, t: f64, i: usize) -> DVec3 {
    let t_mid = tl.time(p.ti_begin[i] + (p.ti_end[i] - p.ti_begin[i]) / 2);
    p.vel[i] - p.acc[i] * (t_mid - t)
}
