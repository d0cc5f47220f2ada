//! SPH over ranks: each rank runs the one-process SPH loops on its own gas
//! plus *ghosts*, copies of the other ranks' gas near its active particles.
//!
//! Each rank sends the boxes of its active gas (one per tree group with
//! active particles) with their reach — the largest predicted smoothing
//! length there, times [`GROWTH`] for the h the density loop may still find.
//! Each owner answers with every gas particle closer to a box than the box's
//! reach or its own (its predicted h, times `GROWTH` when active): exactly the
//! particles the pair sums max(h_i, h_j) can meet. After the density loop the
//! owners send the new h, ρ, f, ∇·v, |∇×v| of the ghosts they just updated,
//! so that the force loop sees what one process would. A density loop that
//! found an h beyond its reach anywhere redoes the exchange with twice the
//! growth. Wake-ups of the limiter that reach a ghost go to its owner, which
//! applies the ones its particle's current step calls for.

use super::density::DensityResult;
use super::halo::*;
use super::sph::{earliest, predicted, Hydro, LIMIT_ROUNDS};
use crate::core::domain::{self, Comm};
use crate::core::integrator::TimeLine;
use crate::core::particles::{Particles, Species};
use crate::core::tree::cell_h_max;
use crate::core::tree::Tree;
use glam::DVec3;
use rayon::prelude::*;

impl Hydro {
    /// Over ranks: the owner of particle `j` of the last force computation's
    /// gas (own gas then ghosts) and its place in the owner's list for this
    /// rank; `None` for this rank's own gas.
    pub fn ghost_of(&self, j: usize) -> Option<(usize, u32)> {
        let halo = self.halo.as_ref()?;
        (j >= halo.n_own).then(|| {
            let r = halo.first.partition_point(|&f| f <= j) - 1;
            (r, (j - halo.first[r]) as u32)
        })
    }

    /// Over ranks: this rank's gas index that it sent to `rank` as the
    /// ghost at `pos` in the last force computation.
    pub fn sent_to(&self, rank: usize, pos: u32) -> usize {
        self.halo
            .as_ref()
            .expect("a force computation over ranks")
            .sent[rank][pos as usize]
    }

    /// [`Hydro::forces`] over the ranks of `comm` (collective): this rank's
    /// active gas gets the density, gradients and forces one process would
    /// give it, with the other ranks' gas as ghosts. `extra` (position,
    /// reach [kpc]) are more spheres whose gas this rank needs (its new
    /// stars' feedback).
    pub fn forces_over_ranks(
        &mut self,
        comm: &dyn Comm,
        p: &mut Particles,
        tl: &TimeLine,
        ti: u64,
        active: &[bool],
        extra: &[(DVec3, f64)],
    ) -> (Vec<DVec3>, Vec<u8>) {
        let ng = p.count(Species::Gas);
        let (k, me) = (comm.size(), comm.rank());
        let t = tl.time(ti);
        let n_active = active[..ng].iter().filter(|&&a| a).count();
        let mut growth = GROWTH;
        for _ in 0..MAX_TRIES {
            let hq: Vec<f64> = (0..ng)
                .into_par_iter()
                .map(|i| {
                    let h = predicted(p, tl, t, i).3;
                    if active[i] {
                        growth * h
                    } else {
                        h
                    }
                })
                .collect();
            self.local
                .update(&p.pos[..ng], &p.mass[..ng], self.params.shape, n_active);
            let tree = self.local.tree.as_ref().expect("local gas tree");
            let hq_tree: Vec<f64> = tree.order.iter().map(|&i| hq[i as usize]).collect();
            let hmax = cell_h_max(tree, &hq_tree);
            let mut mine = if tree.nodes.is_empty() {
                Vec::new()
            } else {
                requests(tree, &hq_tree, active)
            };
            mine.extend(extra.iter().map(|&(x, h)| Reach {
                lo: x.to_array(),
                hi: x.to_array(),
                h: h * growth / GROWTH,
            }));
            let boxes: Vec<Vec<Reach>> = domain::gather_all(comm, &mine);
            let sent: Vec<Vec<usize>> = (0..k)
                .map(|r| {
                    if r == me {
                        Vec::new()
                    } else {
                        query(tree, &hq_tree, &hmax, &self.boundary, &boxes[r])
                    }
                })
                .collect();
            let out: Vec<Vec<u8>> = sent
                .iter()
                .map(|idx| domain::encode(&p.select(idx)))
                .collect();
            let ghosts: Vec<Particles> = comm
                .all_to_all(&out)
                .iter()
                .map(|b| domain::decode(b))
                .collect();
            let own: Vec<usize> = (0..ng).collect();
            let mut parts = vec![p.select(&own)];
            let mut first = Vec::with_capacity(k);
            let mut at = ng;
            for g in &ghosts {
                first.push(at);
                at += g.len();
            }
            parts.extend(ghosts);
            let mut ext = Particles::concat(&parts);
            let mut active_ext = active[..ng].to_vec();
            active_ext.resize(ext.len(), false);
            let (sent_r, first_r) = (&sent, &first);
            let refresh = move |tree: &Tree, targets: &[usize], dens: &[DensityResult]| {
                // Own active particles that are ghosts elsewhere: their new values.
                let msgs: Vec<Vec<(u32, [f64; 5])>> = sent_r
                    .iter()
                    .map(|idx| {
                        idx.iter()
                            .enumerate()
                            .filter(|(_, &i)| active[i])
                            .map(|(pos, &i)| {
                                let at = targets
                                    .binary_search(&(tree.slot[i] as usize))
                                    .expect("an active particle is a target");
                                let d = &dens[at];
                                (
                                    pos as u32,
                                    [d.h, d.rho, d.f_grad, d.div_v, d.curl_v.length()],
                                )
                            })
                            .collect()
                    })
                    .collect();
                let got: Vec<Vec<(u32, [f64; 5])>> = domain::exchange(comm, &msgs);
                got.iter()
                    .enumerate()
                    .flat_map(|(r, v)| {
                        v.iter().map(move |&(pos, val)| {
                            (tree.slot[first_r[r] + pos as usize] as usize, val)
                        })
                    })
                    .collect()
            };
            // The ghosts differ from step to step: a fresh tree over them.
            self.kept.invalidate();
            let (acc, min_bin) = self.forces_with(&mut ext, tl, ti, &active_ext, Some(&refresh));
            let beyond = (0..ng).any(|i| active[i] && ext.gas.h[i] > hq[i]);
            if domain::count_all(comm, beyond as u64) > 0 {
                growth *= 2.0;
                continue;
            }
            let (g, e) = (&mut p.gas, &ext.gas);
            for i in (0..ng).filter(|&i| active[i]) {
                g.rho[i] = e.rho[i];
                g.h[i] = e.h[i];
                g.f_grad[i] = e.f_grad[i];
                g.n_ngb[i] = e.n_ngb[i];
                g.div_v[i] = e.div_v[i];
                g.curl_v[i] = e.curl_v[i];
                g.grad_rho[i] = e.grad_rho[i];
                g.balsara[i] = e.balsara[i];
                g.v_sig_max[i] = e.v_sig_max[i];
                g.da_dt[i] = e.da_dt[i];
            }
            self.halo = Some(Halo {
                ext,
                n_own: ng,
                sent,
                first,
            });
            return (acc[..ng].to_vec(), min_bin[..ng].to_vec());
        }
        comm.abort(
            "SPH over ranks: a smoothing length grew past every reach tried in one step",
            3,
        )
    }

    /// [`Hydro::wake_ups`] over ranks (collective, after
    /// [`Hydro::forces_over_ranks`]): wake-ups of own particles, asked here
    /// or by another rank's active gas, each checked against the particle's
    /// current step.
    pub fn wake_ups_over_ranks(
        &mut self,
        comm: &dyn Comm,
        p: &Particles,
        active: &[bool],
        ti: u64,
    ) -> Vec<(usize, u64)> {
        let k = comm.size();
        let Some(halo) = self.halo.as_mut() else {
            // Still a collective: the other ranks wait for this one's asks.
            let none: Vec<Vec<(u32, u64)>> = vec![Vec::new(); k];
            let _ = domain::exchange(comm, &none);
            return Vec::new();
        };
        let ng = halo.n_own;
        // The own gas as it is after the kicks; ghosts always ask (their
        // owner knows their current step).
        halo.ext.time_bin[..ng].copy_from_slice(&p.time_bin[..ng]);
        halo.ext.ti_end[..ng].copy_from_slice(&p.ti_end[..ng]);
        halo.ext.ti_end[ng..].fill(u64::MAX);
        let mut active_ext = active[..ng].to_vec();
        active_ext.resize(halo.ext.len(), false);
        let halo = self.halo.as_ref().expect("halo");
        let asks = self.asks(&halo.ext, &active_ext, ti);
        let mut own = Vec::new();
        let mut out: Vec<Vec<(u32, u64)>> = vec![Vec::new(); k];
        for (j, t) in asks {
            if j < ng {
                own.push((j, t));
            } else {
                let (r, pos) = self.ghost_of(j).expect("a ghost");
                out[r].push((pos, t));
            }
        }
        let got = domain::exchange(comm, &out);
        for (r, v) in got.iter().enumerate() {
            for &(pos, t) in v {
                let i = halo.sent[r][pos as usize];
                if p.ti_end[i] > t {
                    own.push((i, t));
                }
            }
        }
        earliest(own)
    }

    /// [`Hydro::limit_bins`] over ranks (collective, after the first
    /// [`Hydro::forces_over_ranks`]): rounds until no rank lowers a bin,
    /// the ghosts' bins sent by their owners before each.
    pub fn limit_bins_over_ranks(&self, comm: &dyn Comm, bins: &mut [u8]) {
        let none = Halo {
            n_own: bins.len(),
            sent: vec![Vec::new(); comm.size()],
            ..Halo::default()
        };
        let halo = self.halo.as_ref().unwrap_or(&none);
        for _ in 0..LIMIT_ROUNDS {
            let msgs: Vec<Vec<u8>> = halo
                .sent
                .iter()
                .map(|idx| idx.iter().map(|&i| bins[i]).collect())
                .collect();
            let mut ext_bins = bins[..halo.n_own].to_vec();
            for v in domain::exchange(comm, &msgs) {
                ext_bins.extend(v);
            }
            let lowered = self.lowered(&ext_bins, halo.n_own);
            let any = domain::count_all(comm, !lowered.is_empty() as u64) > 0;
            for (i, b) in lowered {
                bins[i] = b;
            }
            if !any {
                return;
            }
        }
    }
}
