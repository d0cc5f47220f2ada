//! Supernova feedback at the birth of each new star (seed ch. 4 §6, eqs.
//! 4.43–4.44): E = α_fb ε_SN m_*, ε_SN = 1e49 erg M☉⁻¹ (one 1e51 erg SNII per
//! 100 M☉ formed), shared among the gas inside the star's own smoothing sphere
//! (solved over the gas alone, without a remnant at the star's position) with
//! kernel weights W(r_i0, h_0) / Σ_k W(r_k0, h_0) that sum to one; and the
//! seed's variants: kinetic (momentum, fiducial), thermal with cooling switched
//! off, kinetic with hydrodynamic decoupling, a fixed number of neighbours, a
//! boost in dense gas. The feedback phase of a step (`apply.rs`) plans each star's shares
//! with [`FeedbackParams::plan`] (`plan.rs`) and gives each with
//! [`FeedbackParams::inject`], which hands it to its model's file
//! (`kinetic.rs`, `thermal.rs`, `decoupled.rs`).

mod apply;
mod decoupled;
mod kinetic;
mod plan;
pub mod section;
mod thermal;

use crate::core::units::ENERGY_UNIT_ERG;
use glam::DVec3;

/// Allowed feedback efficiency α_fb (dimensionless).
pub const EFFICIENCY_RANGE: crate::core::range::Range = crate::core::range::Range::new(0.0, 1.0);

/// SNII energy per unit stellar mass formed [erg M☉⁻¹] (seed: 1e51 erg per 100 M☉).
pub const EPSILON_SN_ERG_PER_MSUN: f64 = 1e49;

/// How the energy is given.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum FeedbackModel {
    /// Velocity kicks √(2E_i/m_i) away from the star (Navarro & White 1993; the seed's fiducial).
    KineticMomentum,
    /// Heating, with cooling switched off on the heated gas for a time.
    Thermal {
        /// How long cooling stays off [internal time].
        cooling_off: f64,
    },
    /// Kicks, the kicked gas decoupled from hydro forces (Springel & Hernquist 2003).
    KineticDecoupled {
        /// Longest decoupling [internal time].
        max_time: f64,
        /// Recoupled earlier when n_H falls below this [cm⁻³].
        recouple_nh_cm3: f64,
    },
}

/// Feedback parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeedbackParams {
    /// The model.
    pub model: FeedbackModel,
    /// Efficiency α_fb: the fraction of ε_SN given to the gas.
    pub efficiency: f64,
    /// Only about this many neighbours, each chosen with probability N_fb / N_ngb
    /// (the seed's fixed-neighbour variant); `None`: all.
    pub neighbours: Option<u32>,
    /// Twice the energy (at most 1e51 erg per SN) for stars born above this n_H [cm⁻³].
    pub dense_boost_nh_cm3: Option<f64>,
    /// Seed of the neighbour choice.
    pub seed: u64,
}

impl Default for FeedbackParams {
    fn default() -> Self {
        Self {
            model: FeedbackModel::KineticMomentum,
            efficiency: 0.1,
            neighbours: None,
            dense_boost_nh_cm3: None,
            seed: 0,
        }
    }
}

/// A star just born, as feedback sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Birth {
    /// Star id.
    pub id: u64,
    /// Position [kpc].
    pub pos: DVec3,
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Smoothing length guess (the parent's) [kpc].
    pub h: f64,
    /// n_H of the parent gas [cm⁻³].
    pub n_h: f64,
    /// Tree position of the remnant gas at the star's position, if any.
    pub remnant: Option<usize>,
}

/// Energy one gas neighbour receives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Share {
    /// Gas tree position.
    pub k: usize,
    /// Unit vector from the star to the neighbour.
    pub dir: DVec3,
    /// Energy [1e10 M☉ (km/s)²].
    pub energy: f64,
    /// Kernel weight (the weights of a star sum to one).
    pub weight: f64,
}

impl FeedbackParams {
    /// Gives one share `s` of a star's energy to gas particle `j` at time `t`
    /// [internal], as the model does: thermal raises its entropy at fixed density
    /// by E/m, switches its cooling off and raises its signal velocity to twice
    /// the new sound speed; the kinetic models kick it by sqrt(2E/m) along the
    /// share's direction, its signal velocity at least the sum of this step's
    /// kicks (`kicks`, per particle: the seed's feedback limiter), and the
    /// decoupled model decouples it.
    pub fn inject(
        &self,
        s: &Share,
        j: usize,
        p: &mut crate::core::particles::Particles,
        gamma: f64,
        t: f64,
        kicks: &mut std::collections::BTreeMap<usize, DVec3>,
    ) {
        match self.model {
            FeedbackModel::Thermal { cooling_off } => thermal::heat(s, j, p, gamma, t, cooling_off),
            FeedbackModel::KineticMomentum => kinetic::kick(s, j, p, kicks),
            FeedbackModel::KineticDecoupled { max_time, .. } => {
                kinetic::kick(s, j, p, kicks);
                decoupled::decouple(j, p, t, max_time);
            }
        }
    }

    /// Energy of a star of mass m [1e10 M☉] born in gas of n_H [cm⁻³]; [1e10 M☉ (km/s)²].
    pub fn energy(&self, mass: f64, n_h: f64) -> f64 {
        let mut alpha = self.efficiency;
        if self.dense_boost_nh_cm3.is_some_and(|t| n_h > t) {
            alpha = (2.0 * alpha).min(1.0);
        }
        alpha * EPSILON_SN_ERG_PER_MSUN * mass * crate::core::units::MASS_UNIT_MSUN
            / ENERGY_UNIT_ERG
    }
}
