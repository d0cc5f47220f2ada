//! Tree gravity over ranks (GADGET-2's scheme, seed ch. 4 §1.1): each rank
//! walks its own tree and the *summaries* of the others' — the top cells of
//! each rank's tree, with their multipoles, known to every rank after one
//! all-gather per force computation. A summary cell a group accepts acts on it
//! as any cell; one it must open is *exported*: the group's box, its smallest
//! old acceleration and its targets go to the cell's owner, which walks its
//! subtree for them with the same criterion and sends the partial forces back.
//! Every interaction is thus decided by the opening criterion of the one-rank
//! walk, so the force error does not depend on the number of ranks; partial
//! forces are added in rank order, so a given number of ranks gives the same
//! bits whatever the thread count.

use super::criterion::{Criterion, Opening};
use super::kernels::{eval_target, FlushDenormals};
use super::lists::{walk_cells, Lists};
use super::summary::Summary;
use super::types::{Export, Forces, OldAcc, WalkStats};
use super::walk::gravity_at_with;
use crate::core::domain::{self, Comm};
use crate::core::tree::Tree;
use crate::core::units::G;
use glam::DVec3;
use rayon::prelude::*;

/// What an owner sends back for one export: the partial force on each
/// target, and the interactions per target it took.
pub(crate) type Answer = (Vec<[f64; 4]>, u32);

/// The partial forces of this rank's particles on the targets of `imports`
/// ([a_x, a_y, a_z, φ] per target, in order), each walked from its roots with
/// the criterion of its group.
pub(crate) fn serve(
    tree: &Tree,
    (opening, h, potential): (Opening, f64, bool),
    imports: &[Export],
) -> (Vec<Answer>, WalkStats) {
    let done: Vec<(Answer, WalkStats)> = imports
        .par_iter()
        .map_init(Lists::default, |lists, e| {
            let crit = Criterion::new(opening, e.amin, h);
            let (centre, lo, hi) = (
                DVec3::from_array(e.centre),
                DVec3::from_array(e.lo),
                DVec3::from_array(e.hi),
            );
            lists.clear();
            for &root in &e.roots {
                walk_cells(tree, root as usize, &crit, lo, hi, centre, lists);
            }
            // The targets are counted by their own rank.
            let stats = WalkStats {
                targets: 0,
                ..lists.stats(e.targets.len() as u64)
            };
            let cost = lists.stats(1).interactions() as u32;
            lists.pad();
            let _ftz = FlushDenormals::new();
            let out = e
                .targets
                .iter()
                .map(|t| {
                    let r = DVec3::from_array(*t) - centre;
                    let t = [r.x as f32, r.y as f32, r.z as f32];
                    let f = eval_target(t, &[lists], h as f32, potential);
                    [f[0] * G, f[1] * G, f[2] * G, f[3] * G]
                })
                .collect();
            ((out, cost), stats)
        })
        .collect();
    let mut stats = WalkStats::default();
    let out = done
        .into_iter()
        .map(|(o, s)| {
            stats += s;
            o
        })
        .collect();
    (out, stats)
}

/// What the exchange of one force computation cost this rank.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExchangeStats {
    /// Groups sent to other ranks.
    pub exported: u64,
    /// Groups walked for other ranks.
    pub imported: u64,
    /// Bytes of this rank's summary (sent to each other rank).
    pub summary_bytes: u64,
    /// Bytes of exports and answers sent.
    pub export_bytes: u64,
    /// Force computations counted.
    pub computations: u64,
}

impl std::ops::AddAssign for ExchangeStats {
    fn add_assign(&mut self, o: Self) {
        self.exported += o.exported;
        self.imported += o.imported;
        self.summary_bytes += o.summary_bytes;
        self.export_bytes += o.export_bytes;
        self.computations += o.computations;
    }
}

/// Tree gravity at this rank's active particles with every rank's particles
/// as sources (collective: every rank calls it for the same step). As
/// [`super::walk::gravity_at`]: (particle index, [a_x, a_y, a_z, φ]) in tree
/// order with each one's local interactions, and the interactions this rank
/// evaluated (its targets' and other ranks'); φ is 0 without `potential`
/// (every rank passes the same).
pub fn gravity_over_ranks(
    comm: &dyn Comm,
    tree: &Tree,
    opening: Opening,
    support_h: f64,
    active: Option<&[bool]>,
    old_acc: Option<&OldAcc<'_>>,
    potential: bool,
) -> (Forces, WalkStats, ExchangeStats) {
    let k = comm.size();
    let me = comm.rank();
    let mine = Summary::of(tree, me);
    let summary_bytes = domain::encode(&mine);
    let others: Vec<Summary> = comm
        .all_gather(&summary_bytes)
        .iter()
        .map(|b| domain::decode::<Summary>(b))
        .filter(|s| s.rank != me && !s.nodes.is_empty())
        .collect();
    let (mut res, mut stats, pending) = gravity_at_with(
        tree, opening, support_h, active, old_acc, &others, potential,
    );
    // Exports per destination, in the order the walk made them.
    let mut outgoing: Vec<Vec<Export>> = vec![Vec::new(); k];
    let mut back: Vec<Vec<u32>> = vec![Vec::new(); k];
    for p in pending {
        back[p.rank].push(p.first);
        outgoing[p.rank].push(p.export);
    }
    let mut xs = ExchangeStats {
        exported: outgoing.iter().map(|v| v.len() as u64).sum(),
        summary_bytes: summary_bytes.len() as u64,
        computations: 1,
        ..ExchangeStats::default()
    };
    let out_bytes: Vec<Vec<u8>> = outgoing.iter().map(domain::encode).collect();
    xs.export_bytes += out_bytes.iter().map(|b| b.len() as u64).sum::<u64>();
    let incoming: Vec<Vec<Export>> = comm
        .all_to_all(&out_bytes)
        .iter()
        .map(|b| domain::decode(b))
        .collect();
    xs.imported = incoming.iter().map(|v| v.len() as u64).sum();
    // Serve every rank's imports at once (one parallel loop), then split back.
    let flat: Vec<Export> = incoming.iter().flatten().cloned().collect();
    let (results, served) = serve(tree, (opening, support_h, potential), &flat);
    stats += served;
    let mut results = results.into_iter();
    let replies: Vec<Vec<u8>> = incoming
        .iter()
        .map(|v| {
            let r: Vec<Answer> = results.by_ref().take(v.len()).collect();
            domain::encode(&r)
        })
        .collect();
    xs.export_bytes += replies.iter().map(|b| b.len() as u64).sum::<u64>();
    let answers = comm.all_to_all(&replies);
    // Partial forces added rank after rank; the owners' interactions count
    // in the targets' costs (the work their domain cut balances).
    for (rank, bytes) in answers.iter().enumerate() {
        let answer: Vec<Answer> = domain::decode(bytes);
        assert_eq!(
            answer.len(),
            back[rank].len(),
            "rank {rank} answered other exports"
        );
        for (first, (forces, cost)) in back[rank].iter().zip(answer) {
            for (j, f) in forces.iter().enumerate() {
                let at = *first as usize + j;
                let r = &mut res.forces[at].1;
                for c in 0..4 {
                    r[c] += f[c];
                }
                res.costs[at] = res.costs[at].saturating_add(cost);
            }
        }
    }
    (res, stats, xs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::domain::{redistribute, testing::on_ranks, OneRank};
    use crate::core::gravity::direct::direct_at;
    use crate::core::gravity::walk::gravity_at;
    use crate::core::particles::Particles;
    use crate::core::scene::plummer::{plummer, PlummerParams};
    use crate::core::tree::TreeShape;

    /// Relative force errors against the direct sum, sorted, for forces by id.
    fn errors(whole: &Particles, forces: &[(u64, [f64; 4])], h: f64) -> Vec<f64> {
        let mut e: Vec<f64> = forces
            .iter()
            .map(|(id, f)| {
                let i = whole.id.iter().position(|x| x == id).expect("id");
                let (a, _) = direct_at(&whole.pos, &whole.mass, whole.pos[i], h);
                (DVec3::new(f[0], f[1], f[2]) - a).length() / a.length()
            })
            .collect();
        e.sort_by(f64::total_cmp);
        e
    }

    /// The forces of K = 2 and 3 ranks, each on its own segment of the curve,
    /// against the direct sum: every particle gets one force, and the error
    /// distribution (median, 99th percentile) is the one-rank walk's, for
    /// both opening criteria; on one rank the exchange is the plain walk, bit
    /// for bit.
    #[test]
    fn forces_over_ranks_have_the_one_rank_error() {
        let whole = plummer(
            &PlummerParams {
                n: 4000,
                mass: 1.0,
                scale_radius: 1.0,
                truncation: 10.0,
            },
            3,
        );
        let h = 0.02;
        let shape = TreeShape::GRAVITY;
        for opening in [
            Opening::Geometric { theta: 0.7 },
            Opening::Relative {
                alpha: 0.005,
                theta_fallback: 0.7,
            },
        ] {
            let old: Vec<f64> = (0..whole.len())
                .map(|i| {
                    direct_at(&whole.pos, &whole.mass, whole.pos[i], h)
                        .0
                        .length()
                })
                .collect();
            let run = |c: &dyn Comm, p: &Particles| -> Vec<(u64, [f64; 4])> {
                let tree = Tree::build(&p.pos, &p.mass, shape);
                let ids = &p.id;
                let old_of = |i: usize| {
                    let id = ids[i];
                    old[whole.id.iter().position(|&x| x == id).expect("id")]
                };
                let (res, _, _) =
                    gravity_over_ranks(c, &tree, opening, h, None, Some(&old_of), true);
                res.forces
                    .into_iter()
                    .map(|(i, f)| (p.id[i as usize], f))
                    .collect()
            };
            let one = run(&OneRank, &whole);
            let tree = Tree::build(&whole.pos, &whole.mass, shape);
            let old_whole = |i: usize| old[i];
            let (plain, _) = gravity_at(&tree, opening, h, None, Some(&old_whole));
            let plain: Vec<(u64, [f64; 4])> = plain
                .into_iter()
                .map(|(i, f)| (whole.id[i as usize], f))
                .collect();
            assert_eq!(one, plain, "one rank is the plain walk");
            let e1 = errors(&whole, &one, h);
            for k in [2, 3] {
                let per_rank = on_ranks(k, |c| {
                    let idx: Vec<usize> = (c.rank()..whole.len()).step_by(k).collect();
                    let mine = whole.select(&idx);
                    let mine = redistribute(&*c, &mine, None);
                    assert!(
                        mine.len() > whole.len() / (2 * k),
                        "rank {} too light",
                        c.rank()
                    );
                    run(&*c, &mine)
                });
                let all: Vec<(u64, [f64; 4])> = per_rank.into_iter().flatten().collect();
                let mut ids: Vec<u64> = all.iter().map(|(id, _)| *id).collect();
                ids.sort_unstable();
                ids.dedup();
                assert_eq!(ids.len(), whole.len(), "K = {k}: one force per particle");
                let ek = errors(&whole, &all, h);
                let q = |e: &[f64], f: f64| e[((e.len() - 1) as f64 * f) as usize];
                for f in [0.5, 0.99] {
                    assert!(
                        q(&ek, f) < 1.3 * q(&e1, f) && q(&ek, f) > 0.5 * q(&e1, f),
                        "{opening:?}, K = {k}: error quantile {f} {} against {} on one rank",
                        q(&ek, f),
                        q(&e1, f)
                    );
                }
            }
        }
    }
}
