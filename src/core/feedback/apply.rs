//! Feedback in a step (seed ch. 4 §6): the engine's feedback phase — each
//! new star's plan on the gas tree, the shares for other ranks' gas sent to
//! their owners, the injection, the wake-ups of the gas it reached; and the
//! recoupling of decoupled gas.

use crate::core::domain;
use crate::core::feedback::Birth;
use crate::core::hydro::halo::GROWTH;
use crate::core::sim::Simulation;
use glam::DVec3;
use rayon::prelude::*;

impl Simulation {
    /// Feedback of this step's new stars (seed ch. 4 §6) on the gas tree of this
    /// step's forces; raises the signal velocity of the gas it affects (the
    /// seed's feedback time-step limiter) and returns the wake-ups of inactive
    /// gas whose step is now too long.
    pub(crate) fn apply_feedback(&mut self, births: &[Birth], ti: u64) -> Vec<(usize, u64)> {
        let (Some(fb), Some(hydro)) = (self.feedback, self.hydro.as_ref()) else {
            return Vec::new();
        };
        let comm = self.comm.clone();
        let plans: Vec<Vec<crate::core::feedback::Share>> = match hydro.gas_tree() {
            Some(tree) if !births.is_empty() => {
                let mut tree_pos = vec![0usize; tree.len()];
                for (k, &i) in tree.order.iter().enumerate() {
                    tree_pos[i as usize] = k;
                }
                let dp = hydro.density_params();
                let boundary = self.boundary;
                births
                    .par_iter()
                    .map(|b| {
                        let b = Birth {
                            remnant: b.remnant.map(|i| tree_pos[i]),
                            ..*b
                        };
                        let (h0, shares) = fb.plan(&b, tree, &boundary, &dp);
                        // Over ranks the ghosts reach GROWTH h of the star's
                        // parent (see compute_forces): a sphere beyond that
                        // may miss another rank's gas.
                        if comm.is_some() && h0 > GROWTH * b.h {
                            tracing::warn!(
                                "feedback of star {} reaches {h0:.4} kpc, past the {:.4} kpc its ghosts cover: its weights may miss gas of other ranks",
                                b.id,
                                GROWTH * b.h
                            );
                        }
                        shares
                    })
                    .collect()
            }
            _ => Vec::new(),
        };
        if plans.is_empty() && comm.is_none() {
            return Vec::new();
        }
        let order: Vec<usize> = hydro
            .gas_tree()
            .map_or_else(Vec::new, |t| t.order.iter().map(|&i| i as usize).collect());
        let gamma = hydro.params.gamma;
        let t = self.timeline.time(ti);
        // Shares for other ranks' gas (ghosts here), to their owners:
        // (place in the owner's list, direction, energy, weight).
        type Remote = (u32, [f64; 3], f64, f64);
        let k = comm.as_ref().map_or(1, |c| c.size());
        let mut remote: Vec<Vec<Remote>> = vec![Vec::new(); k];
        let mut mine: Vec<(usize, crate::core::feedback::Share)> = Vec::new();
        for shares in &plans {
            for s in shares {
                let j = order[s.k];
                self.star_totals.feedback_energy += s.energy;
                self.star_totals.feedback_shares += 1;
                match hydro.ghost_of(j) {
                    Some((r, pos)) => remote[r].push((pos, s.dir.to_array(), s.energy, s.weight)),
                    None => mine.push((j, *s)),
                }
            }
        }
        if let Some(c) = &comm {
            for (r, v) in domain::exchange(&**c, &remote).into_iter().enumerate() {
                for (pos, dir, energy, weight) in v {
                    let s = crate::core::feedback::Share {
                        k: usize::MAX,
                        dir: DVec3::from_array(dir),
                        energy,
                        weight,
                    };
                    mine.push((hydro.sent_to(r, pos), s));
                }
            }
        }
        let p = &mut self.particles;
        let mut touched = Vec::new();
        // The kicks of this step's stars, summed per particle, for the limiter.
        let mut kick_sum: std::collections::BTreeMap<usize, DVec3> = Default::default();
        for (j, s) in &mine {
            fb.inject(s, *j, p, gamma, t, &mut kick_sum);
            touched.push(*j);
        }
        touched.sort_unstable();
        touched.dedup();
        let tl = self.timeline;
        let p = &self.particles;
        touched
            .into_iter()
            .filter(|&j| !self.active[j])
            .filter_map(|j| {
                let b = tl.bin_for(hydro.courant_dt(p, j));
                let ti_w = ((ti >> b) + 1) << b;
                (ti_w < p.ti_end[j]).then_some((j, ti_w))
            })
            .collect()
    }
}
