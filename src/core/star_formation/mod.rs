//! Stochastic star formation (seed ch. 4 §5, eq. 4.42; Katz 1992): an active gas
//! particle denser than n_H,min, cooler than T_max and in a converging flow
//! spawns a star of mass m_g,initial / N_g→* with probability
//! p = (m_g / m_*) (1 − exp(−c* Δt / t_ff)), t_ff = sqrt(3π / (32 G ρ)); the last
//! spawn takes the whole remaining gas. The draw for a particle at a step comes
//! from a generator seeded by (run seed, particle id, step), so the result does
//! not depend on threads or order.

mod births;

use crate::core::units::{n_h_cm3, temperature_k_h2, G};
use rand::{Rng, SeedableRng};

/// Allowed efficiency c* per free-fall time (dimensionless).
pub const EFFICIENCY_RANGE: crate::core::range::Range = crate::core::range::Range::new(0.0, 1.0);
/// Allowed density threshold n_H,min [cm⁻³].
pub const THRESHOLD_NH_CM3_RANGE: crate::core::range::Range =
    crate::core::range::Range::new(1e-3, 1e6);

/// Star formation parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SfParams {
    /// Efficiency per free-fall time c* (seed: 0.1).
    pub efficiency: f64,
    /// Density threshold n_H,min [cm⁻³] (seed: 0.1).
    pub threshold_nh_cm3: f64,
    /// Largest temperature of star-forming gas [K] (seed: 3e4).
    pub t_max_k: f64,
    /// Stars spawned per gas particle N_g→* (seed: 4).
    pub stars_per_gas: u32,
    /// Require a converging flow, ∇·v < 0 (seed: yes).
    pub converging_flow: bool,
    /// Seed of the draws.
    pub seed: u64,
}

impl Default for SfParams {
    fn default() -> Self {
        Self {
            efficiency: 0.1,
            threshold_nh_cm3: 0.1,
            t_max_k: 3e4,
            stars_per_gas: 4,
            converging_flow: true,
            seed: 0,
        }
    }
}

/// Window of the star formation rate: the mass of the stars younger than this
/// over this time [Myr] (the seed's definition).
pub const SFR_WINDOW_MYR: f64 = 10.0;

/// Free-fall time sqrt(3π / (32 G ρ)) [internal time] of density ρ [internal].
pub fn free_fall_time(rho: f64) -> f64 {
    (3.0 * std::f64::consts::PI / (32.0 * G * rho)).sqrt()
}

/// A uniform number in [0, 1) for (seed, particle id, step, stream): the same
/// whatever the thread or the order of the calls.
pub fn uniform(seed: u64, id: u64, step: u64, stream: u64) -> f64 {
    // SplitMix64 finaliser on the combined counter, then ChaCha12 seeded with it
    // (named, not `StdRng`, whose algorithm rand may change between versions).
    let z = seed
        ^ id.wrapping_mul(crate::core::mix::GOLDEN_GAMMA)
        ^ step.wrapping_mul(0xD1B5_4A32_D192_ED03)
        ^ stream.wrapping_mul(0x94D0_49BB_1331_11EB);
    rand_chacha::ChaCha12Rng::seed_from_u64(crate::core::mix::mix64(z)).random::<f64>()
}

/// What one gas particle does at its kick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Forms nothing.
    Nothing,
    /// Spawns a star of this mass [1e10 M☉] and stays gas.
    Spawn(f64),
    /// Turns into a star whole.
    Convert,
}

/// The gas state the decision needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GasState {
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Initial mass [1e10 M☉].
    pub initial_mass: f64,
    /// Density [internal].
    pub rho: f64,
    /// Specific internal energy [(km/s)²].
    pub u: f64,
    /// H2 fraction (for the temperature).
    pub f_h2: f64,
    /// ∇·v [km/s/kpc].
    pub div_v: f64,
}

impl GasState {
    /// The state of gas particle i of `p` (adiabatic index γ).
    pub fn of(p: &crate::core::particles::Particles, i: usize, gamma: f64) -> Self {
        let g = &p.gas;
        Self {
            mass: p.mass[i],
            initial_mass: g.initial_mass[i],
            rho: g.rho[i],
            u: crate::core::hydro::eos::u_from_entropy(gamma, g.entropy[i], g.rho[i]),
            f_h2: g.h2_fraction[i],
            div_v: g.div_v[i],
        }
    }
}

impl SfParams {
    /// True when the gas may form stars (density, temperature, converging flow).
    pub fn eligible(&self, g: &GasState, gamma: f64) -> bool {
        n_h_cm3(g.rho) > self.threshold_nh_cm3
            && (g.div_v < 0.0 || !self.converging_flow)
            && temperature_k_h2(g.u, gamma, g.f_h2) < self.t_max_k
    }

    /// Mass of a spawned star [1e10 M☉].
    pub fn star_mass(&self, g: &GasState) -> f64 {
        g.initial_mass / self.stars_per_gas as f64
    }

    /// Probability of a spawn over a step `dt` [internal] (eq. 4.42), at most 1.
    pub fn probability(&self, g: &GasState, dt: f64) -> f64 {
        let m_star = self.star_mass(g);
        let x = self.efficiency * dt / free_fall_time(g.rho);
        (g.mass / m_star * -(-x).exp_m1()).min(1.0)
    }

    /// The decision for gas particle `id` at step `step` after a step `dt`.
    pub fn decide(&self, g: &GasState, gamma: f64, dt: f64, id: u64, step: u64) -> Outcome {
        if dt <= 0.0 || !self.eligible(g, gamma) {
            return Outcome::Nothing;
        }
        if uniform(self.seed, id, step, 0) >= self.probability(g, dt) {
            return Outcome::Nothing;
        }
        let m_star = self.star_mass(g);
        // The last spawn takes what is left (a remnant below half a star is not kept).
        if g.mass < 1.5 * m_star {
            Outcome::Convert
        } else {
            Outcome::Spawn(m_star)
        }
    }
}
