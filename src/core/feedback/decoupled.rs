//! Kinetic feedback with hydrodynamic decoupling (Springel & Hernquist
//! 2003): the kicked gas feels no hydro forces until its time runs out or its
//! density falls below the recoupling threshold.

use super::{FeedbackModel, FeedbackParams};
use crate::core::particles::Particles;
use crate::core::sim::Simulation;

/// Decouples gas particle `j`, kicked at time `t`, for `max_time` [internal time].
pub(super) fn decouple(j: usize, p: &mut Particles, t: f64, max_time: f64) {
    p.gas.decoupled_until[j] = t + max_time;
}

impl Simulation {
    /// Ends the decoupling of gas whose density fell below the recoupling threshold.
    pub(crate) fn recouple(&mut self) {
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
}
