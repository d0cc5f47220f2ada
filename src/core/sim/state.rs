//! What a checkpoint holds: the one definition of a run's state, its merge
//! over ranks and its split back.

use super::*;
use crate::core::feedback::FeedbackParams;
use crate::core::gravity::{GravityModel, GravityParams};
use crate::core::h2::H2Params;
use crate::core::hydro::sph::HydroParams;
use crate::core::integrator::TimeLine;
use crate::core::particles::{Particles, Species};
use crate::core::space::Boundary;
use crate::core::star_formation::SfParams;
use crate::core::tree::TreeLayout;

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

impl Simulation {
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
}
