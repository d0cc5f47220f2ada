//! Global diagnostics of a particle state: energies, momentum, Lagrangian radii.

pub mod galaxy;

use crate::core::par::chunked_sum;
use glam::DVec3;

/// The global numbers of a state that every output reports (stats.csv, the
/// stats message, the Rerun plots): computed in one place, [`crate::core::sim::Simulation::census`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Census {
    /// Particles of every species on every rank.
    pub n_particles: u64,
    /// Gas mass [M☉].
    pub gas_mass_msun: f64,
    /// Stellar mass: disc, bulge and new stars [M☉].
    pub star_mass_msun: f64,
    /// Mass of the stars formed during the run [M☉].
    pub new_star_mass_msun: f64,
    /// Star formation rate: the mass of stars younger than
    /// [`crate::core::star_formation::SFR_WINDOW_MYR`] over that window [M☉/yr] (the seed's definition).
    pub sfr_msun_per_yr: f64,
    /// Mass-weighted H2 fraction of the gas's hydrogen (dimensionless).
    pub h2_fraction: f64,
    /// Mass fraction of the gas below 1000 K (dimensionless).
    pub cold_fraction: f64,
    /// Stars formed since the start (every rank's).
    pub stars_formed: u64,
    /// Supernova energy injected since the start [1e10 M☉ (km/s)²].
    pub feedback_energy: f64,
}

/// Energies and momentum of a state, in internal units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Kinetic energy Σ ½ m v² [1e10 M☉ (km/s)²].
    pub kinetic: f64,
    /// Gravitational potential energy ½ Σ m φ [1e10 M☉ (km/s)²].
    pub potential: f64,
    /// Thermal energy of the gas Σ m u [1e10 M☉ (km/s)²].
    pub thermal: f64,
    /// Linear momentum Σ m v [1e10 M☉ km/s].
    pub momentum: DVec3,
}

impl Energies {
    /// Sums over particles with masses, velocities (`vel(i)` [km/s]) and
    /// potentials, in fixed chunks added in order (the same bits whatever
    /// the thread count).
    pub fn of(mass: &[f64], vel: impl Fn(usize) -> DVec3 + Sync, pot: &[f64]) -> Self {
        let [kinetic, potential, px, py, pz] = chunked_sum(mass.len(), |i| {
            let v = vel(i);
            let p = v * mass[i];
            [
                0.5 * mass[i] * v.length_squared(),
                0.5 * mass[i] * pot[i],
                p.x,
                p.y,
                p.z,
            ]
        });
        Energies {
            kinetic,
            potential,
            thermal: 0.0,
            momentum: DVec3::new(px, py, pz),
        }
    }

    /// Total energy [1e10 M☉ (km/s)²].
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential + self.thermal
    }
}

/// Radii [kpc] about `centre` enclosing the given mass fractions (each in (0, 1]).
pub fn lagrangian_radii(pos: &[DVec3], mass: &[f64], centre: DVec3, fractions: &[f64]) -> Vec<f64> {
    let mut rm: Vec<(f64, f64)> = pos
        .iter()
        .zip(mass)
        .map(|(p, &m)| ((*p - centre).length(), m))
        .collect();
    rm.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = mass.iter().sum();
    fractions
        .iter()
        .map(|&f| {
            let mut cum = 0.0;
            for &(r, m) in &rm {
                cum += m;
                if cum >= f * total {
                    return r;
                }
            }
            rm.last().map_or(0.0, |x| x.0)
        })
        .collect()
}

/// Mass fraction of the gas colder than `t_cold` [K] (the seed's cold phase,
/// fig. 5.13: below 1000 K), from each particle's entropy, density and H2
/// fraction (0 without gas).
pub fn cold_gas_fraction(p: &crate::core::particles::Particles, gamma: f64, t_cold: f64) -> f64 {
    use crate::core::particles::Species;
    use crate::core::units::{mu_neutral, BOLTZMANN_CGS, ENERGY_PER_MASS_UNIT_CGS, PROTON_MASS_G};
    let g = &p.gas;
    let ng = p.count(Species::Gas);
    // Below the ionisation plateau a particle is cold when its neutral
    // temperature T = μ(f) m_p ε A ρ^(γ−1) / k is below t_cold; at γ = 5/3
    // that is (μ m_p ε A / k)³ ρ² < t_cold³, with no root per particle (the
    // census takes it every step).
    // (cold mass, all mass) for a test of coldness per particle, inlined
    // into the sum (the census takes it every step).
    fn split(
        p: &crate::core::particles::Particles,
        ng: usize,
        is_cold: impl Fn(usize) -> bool + Sync,
    ) -> [f64; 2] {
        chunked_sum(ng, |i| {
            let m = p.mass[i];
            [if is_cold(i) { m } else { 0.0 }, m]
        })
    }
    let [cold, all] = if gamma == 5.0 / 3.0 && t_cold <= 1e4 {
        let k = PROTON_MASS_G * ENERGY_PER_MASS_UNIT_CGS / BOLTZMANN_CGS;
        let t3 = t_cold * t_cold * t_cold;
        split(p, ng, |i| {
            let a = mu_neutral(g.h2_fraction[i]) * k * g.entropy[i];
            a * a * a * g.rho[i] * g.rho[i] < t3
        })
    } else {
        split(p, ng, |i| {
            let u = crate::core::hydro::eos::u_from_entropy(gamma, g.entropy[i], g.rho[i]);
            crate::core::units::temperature_k_h2(u, gamma, g.h2_fraction[i]) < t_cold
        })
    };
    if all > 0.0 {
        cold / all
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use crate::core::particles::Particles;
    use crate::core::units::temperature_k_h2;
    use glam::DVec3;
    use rand::{Rng, SeedableRng};

    /// The cold fraction without roots is the mass fraction of the particles
    /// whose temperature, taken one by one, is below the threshold: gas from
    /// 30 K to 10⁵ K at densities over six decades and any H2 fraction.
    #[test]
    fn cold_fraction_counts_the_particles_below_the_threshold() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let gamma = 5.0 / 3.0;
        let mut p = Particles::new();
        for k in 0..3000 {
            p.push_gas(
                k,
                rng.random_range(0.5..2.0),
                DVec3::ZERO,
                DVec3::ZERO,
                1.0,
                0.1,
            );
        }
        let (mut cold, mut all) = (0.0, 0.0);
        for i in 0..p.len() {
            let rho: f64 = 10f64.powf(rng.random_range(-6.0..0.0));
            let t_want: f64 = 10f64.powf(rng.random_range(1.5..5.0));
            let f = rng.random_range(0.0..1.0);
            p.gas.rho[i] = rho;
            p.gas.h2_fraction[i] = f;
            // The entropy of neutral gas at t_want (the ionised branch above
            // 10⁴ K: either way the temperature is read back below).
            let u = t_want / temperature_k_h2(1.0, gamma, f);
            p.gas.entropy[i] = crate::core::hydro::eos::entropy_from_u(gamma, u, rho);
            let u = crate::core::hydro::eos::u_from_entropy(gamma, p.gas.entropy[i], rho);
            let t = temperature_k_h2(u, gamma, f);
            all += p.mass[i];
            if t < 1000.0 {
                cold += p.mass[i];
            }
        }
        let want = cold / all;
        assert!(want > 0.2 && want < 0.6, "both sides are sampled: {want}");
        let got = super::cold_gas_fraction(&p, gamma, 1000.0);
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
}
