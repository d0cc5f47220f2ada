//! `[feedback]` of a scene file: the model and its keys (units in their
//! names), their checks and the conversion to [`FeedbackParams`]. Kept in
//! the family's folder so that a new model is added here, beside its
//! injection; the config layer re-exports the section.

use super::{FeedbackModel, FeedbackParams};
use crate::core::range::{in_range, int_in, number_in, Invalid};
use crate::core::units::myr_to_internal;
use serde::{Deserialize, Serialize};

/// `feedback.model`: how a new star's supernova energy reaches the gas.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackKind {
    /// Kicks along the radial direction (the seed's fiducial, default).
    #[default]
    KineticMomentum,
    /// Heating with cooling switched off for a while.
    Thermal,
    /// Kicks with the kicked gas decoupled from the hydrodynamics for a while.
    KineticDecoupled,
}

/// `[feedback]`: supernova feedback (seed ch. 4 §6).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackConfig {
    /// `"kinetic_momentum"` (default, the seed's fiducial), `"thermal"` or `"kinetic_decoupled"`.
    pub model: FeedbackKind,
    /// Efficiency α_fb: fraction of the 1e51 erg per SNII (per 100 M☉) given to the gas (default 0.1), in [0, 1].
    pub efficiency: f64,
    /// Thermal model: cooling off on heated gas for this long [Myr] (default 30), in [0, 1e4].
    pub cooling_off_myr: f64,
    /// Decoupled model: longest decoupling [Myr] (default 10), in [0, 1e4].
    pub decoupled_max_myr: f64,
    /// Decoupled model: recoupled below this n_H [cm⁻³] (default 0.1), in [0, 1e6].
    pub recouple_nh_cm3: f64,
    /// Only about this many neighbours get feedback, each with probability N/N_ngb (default 0: all), in [0, 1000].
    pub neighbours: u32,
    /// Feedback doubled (at most 1e51 erg per SN) for stars born above this n_H [cm⁻³] (default 0: off), in [0, 1e8].
    pub dense_boost_nh_cm3: f64,
}

impl Default for FeedbackConfig {
    fn default() -> Self {
        Self {
            model: FeedbackKind::KineticMomentum,
            efficiency: 0.1,
            cooling_off_myr: 30.0,
            decoupled_max_myr: 10.0,
            recouple_nh_cm3: 0.1,
            neighbours: 0,
            dense_boost_nh_cm3: 0.0,
        }
    }
}

impl FeedbackConfig {
    /// Checks `[feedback]`.
    pub fn validate(&self) -> Result<(), Invalid> {
        let f = self;
        in_range("feedback.efficiency", f.efficiency, super::EFFICIENCY_RANGE)?;
        number_in("feedback.cooling_off_myr", f.cooling_off_myr, 0.0, 1e4)?;
        number_in("feedback.decoupled_max_myr", f.decoupled_max_myr, 0.0, 1e4)?;
        number_in("feedback.recouple_nh_cm3", f.recouple_nh_cm3, 0.0, 1e6)?;
        int_in("feedback.neighbours", f.neighbours as usize, 0, 1000)?;
        number_in(
            "feedback.dense_boost_nh_cm3",
            f.dense_boost_nh_cm3,
            0.0,
            1e8,
        )?;
        Ok(())
    }

    /// The core's parameters of this section (validated), the neighbour
    /// choice seeded by the run's `seed`.
    pub fn params(&self, seed: u64) -> FeedbackParams {
        let c = self;
        let model = match c.model {
            FeedbackKind::Thermal => FeedbackModel::Thermal {
                cooling_off: myr_to_internal(c.cooling_off_myr),
            },
            FeedbackKind::KineticDecoupled => FeedbackModel::KineticDecoupled {
                max_time: myr_to_internal(c.decoupled_max_myr),
                recouple_nh_cm3: c.recouple_nh_cm3,
            },
            FeedbackKind::KineticMomentum => FeedbackModel::KineticMomentum,
        };
        FeedbackParams {
            model,
            efficiency: c.efficiency,
            neighbours: (c.neighbours > 0).then_some(c.neighbours),
            dense_boost_nh_cm3: (c.dense_boost_nh_cm3 > 0.0).then_some(c.dense_boost_nh_cm3),
            seed,
        }
    }
}
