//! The ranks of a multi-process run as the engine sees them: the state
//! merged on rank 0 and joined back, the reductions the phases ask for, and
//! the rebalance of the domains by work.

use super::*;
use crate::core::domain::{self, Comm};
use std::sync::Arc;

/// work exceeds the mean by this factor (checked at the reordering steps,
/// `time.reorder_every`; see `Simulation::rebalance`).
pub const REBALANCE_AT: f64 = 1.1;

/// The weight of the particle count in the domain cut, against the work's
/// (so that no rank holds far more particles than the others).
pub const MEMORY_SHARE: f64 = 0.1;

impl Simulation {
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
    pub(crate) fn rebalance(&mut self) -> bool {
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
}
