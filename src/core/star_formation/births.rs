//! Births in a step (seed ch. 4 §5): the engine's star-formation phase —
//! the rule's decisions among the active gas, whole conversions and spawns,
//! the new stars' ids over ranks, and the stars of the initial conditions
//! born at the start.

use crate::core::domain;
use crate::core::feedback::Birth;
use crate::core::particles::{Particles, Species};
use crate::core::sim::Simulation;
use crate::core::star_formation::{GasState, Outcome};
use glam::DVec3;
use rayon::prelude::*;

impl Simulation {
    /// Star formation among the active gas (seed ch. 4 §5), before the forces so
    /// that the new stars get theirs: spawns and whole conversions, in gas order;
    /// each new star starts a step now (active). Returns the births, for feedback,
    /// and the stellar mass formed.
    pub(crate) fn form_stars(&mut self, ti: u64) -> (Vec<Birth>, f64) {
        let Some(sf) = self.star_formation else {
            return (Vec::new(), 0.0);
        };
        let gamma = self.gamma();
        let tl = self.timeline;
        let t = tl.time(ti);
        let step = self.step;
        let p = &self.particles;
        let ng = p.count(Species::Gas);
        let decisions: Vec<(usize, Outcome)> = (0..ng)
            .into_par_iter()
            .filter(|&i| self.active[i])
            .map(|i| {
                let state = GasState::of(p, i, gamma);
                let dt = t - tl.time(p.ti_begin[i]);
                (i, sf.decide(&state, gamma, dt, p.id[i], step))
            })
            .filter(|(_, o)| *o != Outcome::Nothing)
            .collect();
        // Over ranks the new stars' ids follow each other rank after rank:
        // every rank learns every rank's count of spawns (collective).
        let n_spawns = decisions
            .iter()
            .filter(|(_, o)| matches!(o, Outcome::Spawn(_)))
            .count() as u64;
        let mut first_id = self.next_id;
        if let Some(c) = self.comm() {
            let counts = domain::gather_all(c, &n_spawns);
            first_id += counts[..c.rank()].iter().sum::<u64>();
            let total: u64 = counts.iter().sum();
            self.next_id += total - n_spawns;
        }
        if decisions.is_empty() {
            return (Vec::new(), 0.0);
        }
        // Velocities at now (the kick closing the old step has not happened yet).
        let sync = |p: &Particles, i: usize| {
            let t_mid = tl.time(p.ti_begin[i] + (p.ti_end[i] - p.ti_begin[i]) / 2);
            p.vel[i] + p.acc[i] * (t - t_mid)
        };
        let n_h_of = |p: &Particles, i: usize| crate::core::units::n_h_cm3(p.gas.rho[i]);
        let mut births = Vec::new();
        let mut mass_formed = 0.0;
        // Whole conversions first (they move particles), then spawns (appended).
        let converted: Vec<usize> = decisions
            .iter()
            .filter(|(_, o)| *o == Outcome::Convert)
            .map(|&(i, _)| i)
            .collect();
        let conv_info: Vec<(DVec3, f64, f64, f64)> = converted
            .iter()
            .map(|&i| (sync(p, i), p.gas.h[i], n_h_of(p, i), p.mass[i]))
            .collect();
        let spawns: Vec<(usize, f64)> = decisions
            .iter()
            .filter_map(|&(i, o)| match o {
                Outcome::Spawn(m) => Some((i, m)),
                _ => None,
            })
            .collect();
        let p = &mut self.particles;
        if !converted.is_empty() {
            let perm = p.convert_gas_to_stars(&converted, t);
            self.active = perm.iter().map(|&k| self.active[k]).collect();
            // The gravity tree keeps its cells (same positions and masses); the
            // gas tree lost particles and is rebuilt.
            let mut new_of_old = vec![0; perm.len()];
            for (k, &old) in perm.iter().enumerate() {
                new_of_old[old] = k;
            }
            self.gravity.kept.renumber(&new_of_old);
            let first = p.len() - converted.len();
            for (k, &(v, h, n_h, m)) in conv_info.iter().enumerate() {
                let i = first + k;
                p.vel[i] = v;
                p.time_bin[i] = 0;
                p.ti_begin[i] = ti;
                p.ti_end[i] = ti;
                births.push(Birth {
                    id: p.id[i],
                    pos: p.pos[i],
                    mass: m,
                    h,
                    n_h,
                    remnant: None,
                });
                mass_formed += m;
            }
        }
        if !spawns.is_empty() {
            // The gravity tree takes the new stars beside their parents
            // (same position, the mass shared): no rebuild for a few births.
            let mut beside = Vec::with_capacity(spawns.len());
            for (parent, m) in spawns {
                // Kept gas keeps its order: the parent moved down by the
                // conversions before it (`converted` is ascending).
                let i = parent - converted.partition_point(|&c| c < parent);
                let v = sync(p, i);
                let (x, h, n_h, feh) = (p.pos[i], p.gas.h[i], n_h_of(p, i), p.gas.metallicity[i]);
                p.mass[i] -= m;
                let id = first_id;
                first_id += 1;
                self.next_id += 1;
                p.push_new_star(id, m, x, v, t, feh);
                let s = p.len() - 1;
                beside.push((s, i));
                // Born where its parent is: the parent's potential until its
                // own is computed (a step without potentials may follow).
                p.pot[s] = p.pot[i];
                p.time_bin[s] = 0;
                p.ti_begin[s] = ti;
                p.ti_end[s] = ti;
                self.active.push(true);
                births.push(Birth {
                    id,
                    pos: x,
                    mass: m,
                    h,
                    n_h,
                    // Resolved to a gas-tree position once the tree exists.
                    remnant: Some(i),
                });
                mass_formed += m;
            }
            self.gravity.kept.insert_beside(&beside);
        }
        self.star_totals.stars_formed += births.len() as u64;
        self.star_totals.mass_formed += mass_formed;
        (births, mass_formed)
    }

    /// The new stars of the initial conditions born at `t_begin` (a blast set by hand).
    pub(crate) fn births_in_initial_conditions(&self, t_begin: f64) -> Vec<Birth> {
        let p = &self.particles;
        let r = p.range(Species::NewStars);
        let ng = p.count(Species::Gas);
        let s = self.sum_over_ranks(&[p.gas.h[..ng].iter().sum::<f64>(), ng as f64]);
        let h = if s[1] > 0.0 { s[0] / s[1] } else { 0.0 };
        p.stars
            .birth_time
            .iter()
            .enumerate()
            .filter(|(_, &b)| b == t_begin)
            .map(|(k, _)| Birth {
                id: p.id[r.start + k],
                pos: p.pos[r.start + k],
                mass: p.mass[r.start + k],
                h,
                n_h: 0.0,
                remnant: None,
            })
            .collect()
    }
}
