//! Domain decomposition of a multi-process run (seed ch. 4 §1.1, GADGET-2's
//! scheme): every rank owns one contiguous segment of the Morton curve over the
//! cube holding every particle, the segments cut so that each holds an equal
//! share of the work; particles migrate with every field when the cuts move.
//!
//! The core knows the processes only through [`Comm`], a handful of collective
//! operations on bytes: the `mpi` feature implements it over MPI
//! (the `ranks` module), [`OneRank`] is the single process. Every function here is
//! collective (all ranks call it, in the same order) and deterministic: sums
//! over ranks are taken in rank order, so the same process count gives the same
//! bits.

use crate::core::particles::Particles;
use crate::core::tree::morton;
use glam::DVec3;
use serde::{de::DeserializeOwned, Serialize};

/// The collective operations a multi-process run needs, over the processes
/// (ranks) of one run. Each call is collective: every rank makes it, in the
/// same order, from the thread that steps the simulation.
pub trait Comm: Send + Sync + std::fmt::Debug {
    /// This process's rank, in 0..size.
    fn rank(&self) -> usize;
    /// Number of processes.
    fn size(&self) -> usize;
    /// Every rank's bytes, in rank order.
    fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>>;
    /// Sends `out[r]` to rank r; returns what each rank sent to this one, in rank order.
    fn all_to_all(&self, out: &[Vec<u8>]) -> Vec<Vec<u8>>;
    /// Ends every process of the run at once with `code` after `message`
    /// (a rank that cannot go on must not leave the others waiting).
    fn abort(&self, message: &str, code: i32) -> !;
    /// What this rank's collectives cost so far (zero where not measured).
    fn traffic(&self) -> Traffic {
        Traffic::default()
    }
    /// Every rank's bytes on rank 0 (`None` on the others).
    fn gather_root(&self, mine: &[u8]) -> Option<Vec<Vec<u8>>> {
        let mut out = vec![Vec::new(); self.size()];
        out[0] = mine.to_vec();
        let got = self.all_to_all(&out);
        (self.rank() == 0).then_some(got)
    }
    /// Rank 0's `parts[r]` on each rank r (`parts` is read on rank 0 only).
    fn scatter_root(&self, parts: Option<Vec<Vec<u8>>>) -> Vec<u8> {
        let out = match parts {
            Some(p) if self.rank() == 0 => p,
            _ => vec![Vec::new(); self.size()],
        };
        self.all_to_all(&out).swap_remove(0)
    }
}

/// The cost of a rank's collectives since the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct Traffic {
    /// Collective calls.
    pub calls: u64,
    /// Bytes this rank sent to others (its own block excluded).
    pub bytes_sent: u64,
    /// Wall time inside the collectives [s]: the transfer and the wait for
    /// the slowest rank.
    pub seconds: f64,
}

/// The single process: every collective is the identity.
#[derive(Debug, Default, Clone, Copy)]
pub struct OneRank;

impl Comm for OneRank {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        vec![mine.to_vec()]
    }
    fn all_to_all(&self, out: &[Vec<u8>]) -> Vec<Vec<u8>> {
        out.to_vec()
    }
    fn abort(&self, message: &str, code: i32) -> ! {
        eprintln!("{message}");
        std::process::exit(code)
    }
}

/// Encodes a value for a collective (bincode; infallible for the types sent).
pub fn encode<T: Serialize + ?Sized>(v: &T) -> Vec<u8> {
    bincode::serialize(v).expect("bincode encodes the run's types")
}

/// Decodes what [`encode`] wrote on another rank.
pub fn decode<T: DeserializeOwned>(b: &[u8]) -> T {
    bincode::deserialize(b).expect("a rank sent what this build encodes")
}

/// Every rank's value, in rank order.
pub fn gather_all<T: Serialize + DeserializeOwned>(c: &dyn Comm, mine: &T) -> Vec<T> {
    c.all_gather(&encode(mine))
        .iter()
        .map(|b| decode(b))
        .collect()
}

/// `out[r]` to rank r, what each rank sent here back, in rank order.
pub fn exchange<T: Serialize + DeserializeOwned>(c: &dyn Comm, out: &[T]) -> Vec<T> {
    let bytes: Vec<Vec<u8>> = out.iter().map(|v| encode(v)).collect();
    c.all_to_all(&bytes).iter().map(|b| decode(b)).collect()
}

/// Rank 0's `v` on every rank (the others' `v` is not read).
pub fn broadcast<T: Serialize + DeserializeOwned>(c: &dyn Comm, v: &T) -> T {
    let parts = (c.rank() == 0).then(|| vec![encode(v); c.size()]);
    decode(&c.scatter_root(parts))
}

/// Element-wise sums over ranks, added in rank order (the same bits on every rank).
pub fn sum_all(c: &dyn Comm, mine: &[f64]) -> Vec<f64> {
    let all: Vec<Vec<f64>> = gather_all(c, &mine.to_vec());
    let mut out = vec![0.0; mine.len()];
    for v in &all {
        for (o, x) in out.iter_mut().zip(v) {
            *o += x;
        }
    }
    out
}

/// The smallest value over ranks.
pub fn min_all(c: &dyn Comm, mine: u64) -> u64 {
    gather_all(c, &mine).into_iter().min().unwrap_or(mine)
}

/// The sum of a count over ranks.
pub fn count_all(c: &dyn Comm, mine: u64) -> u64 {
    gather_all(c, &mine).into_iter().sum()
}

/// Where the Morton curve is cut between ranks: rank r owns the keys in
/// `cuts[r - 1] .. cuts[r]` (from 0, to the end of the curve), keys taken on
/// the cube (`lo`, `side`) that holds every rank's particles.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Decomposition {
    /// Corner of the cube of the keys [kpc].
    pub lo: DVec3,
    /// Its side [kpc].
    pub side: f64,
    /// The K − 1 cuts, ascending (Morton keys).
    pub cuts: Vec<u64>,
}

impl Decomposition {
    /// The rank owning key `k`.
    pub fn owner(&self, k: u64) -> usize {
        self.cuts.partition_point(|&c| c <= k)
    }

    /// The Morton key of position `x` on this decomposition's cube.
    pub fn key(&self, x: DVec3) -> u64 {
        morton::key(x, self.lo, self.side)
    }
}

/// The cube holding every rank's particles (collective).
pub fn global_cube(c: &dyn Comm, pos: &[DVec3]) -> (DVec3, f64) {
    let (lo, hi) = pos.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let boxes: Vec<[f64; 6]> = gather_all(c, &[lo.x, lo.y, lo.z, hi.x, hi.y, hi.z]);
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for b in boxes {
        lo = lo.min(DVec3::new(b[0], b[1], b[2]));
        hi = hi.max(DVec3::new(b[3], b[4], b[5]));
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return morton::bounding_cube(&[]);
    }
    morton::cube_around(lo, hi)
}

/// The cuts that give each of the K ranks an equal share of the total `work`
/// (one weight per local particle, any positive unit): for each cut the
/// smallest key below which the ranks together hold at least r/K of the work,
/// found by bisection on the key (64 rounds of one small collective each,
/// exact, deterministic).
pub fn decompose(c: &dyn Comm, pos: &[DVec3], work: &[f64]) -> Decomposition {
    assert_eq!(pos.len(), work.len());
    let (lo, side) = global_cube(c, pos);
    let k = c.size();
    let mut keyed: Vec<(u64, f64)> = pos
        .iter()
        .zip(work)
        .map(|(x, &w)| (morton::key(*x, lo, side), w))
        .collect();
    keyed.sort_unstable_by_key(|&(key, _)| key);
    // below[i]: the local work of the i first keys.
    let mut below = Vec::with_capacity(keyed.len() + 1);
    below.push(0.0);
    for &(_, w) in &keyed {
        below.push(below.last().copied().unwrap_or(0.0) + w);
    }
    let local_below = |cut: u64| below[keyed.partition_point(|&(key, _)| key < cut)];
    let total = sum_all(c, &[below.last().copied().unwrap_or(0.0)])[0];
    let targets: Vec<f64> = (1..k).map(|r| total * r as f64 / k as f64).collect();
    // Invariant: global work below lo_j < target_j ≤ global work below hi_j.
    let end = 1u64 << (3 * morton::BITS);
    let mut lo_k = vec![0u64; k - 1];
    let mut hi_k = vec![end; k - 1];
    while lo_k.iter().zip(&hi_k).any(|(l, h)| l + 1 < *h) {
        let mids: Vec<u64> = lo_k
            .iter()
            .zip(&hi_k)
            .map(|(l, h)| l + (h - l) / 2)
            .collect();
        let mine: Vec<f64> = mids.iter().map(|&m| local_below(m)).collect();
        let global = sum_all(c, &mine);
        for j in 0..k - 1 {
            if lo_k[j] + 1 >= hi_k[j] {
                continue;
            }
            if global[j] >= targets[j] {
                hi_k[j] = mids[j];
            } else {
                lo_k[j] = mids[j];
            }
        }
    }
    Decomposition {
        lo,
        side,
        cuts: hi_k,
    }
}

/// The particles of every rank cut again along the curve and migrated
/// (collective): weighted by `work` (one per local particle), or for equal
/// counts with `None`. This rank's particles after the cut.
pub fn redistribute(c: &dyn Comm, p: &Particles, work: Option<&[f64]>) -> Particles {
    let ones;
    let work = match work {
        Some(w) => w,
        None => {
            ones = vec![1.0; p.len()];
            &ones
        }
    };
    migrate(c, p, &decompose(c, &p.pos, work))
}

/// Sends every particle to the rank owning its key and returns this rank's
/// particles: species block by species block, each block what rank 0 sent,
/// then rank 1, … (the order within each sender kept), so the result depends
/// on the process count only.
pub fn migrate(c: &dyn Comm, p: &Particles, d: &Decomposition) -> Particles {
    let k = c.size();
    let mut to: Vec<Vec<usize>> = vec![Vec::new(); k];
    for (i, x) in p.pos.iter().enumerate() {
        to[d.owner(d.key(*x))].push(i);
    }
    let out: Vec<Vec<u8>> = to.iter().map(|idx| encode(&p.select(idx))).collect();
    let parts: Vec<Particles> = c.all_to_all(&out).iter().map(|b| decode(b)).collect();
    Particles::concat(&parts)
}

/// Ranks as threads of one process, for tests of the collective code paths
/// without `mpirun` (channels between K threads; no run uses them).
#[doc(hidden)]
pub mod testing {
    use super::Comm;

    /// Ranks simulated in one process: K threads, each with its own end of
    /// channels to the others, so every collective here runs as it would
    /// under MPI.
    #[derive(Debug)]
    pub struct ThreadRank {
        rank: usize,
        size: usize,
        tx: Vec<std::sync::mpsc::Sender<Vec<u8>>>,
        rx: Vec<std::sync::Mutex<std::sync::mpsc::Receiver<Vec<u8>>>>,
    }

    impl Comm for ThreadRank {
        fn rank(&self) -> usize {
            self.rank
        }
        fn size(&self) -> usize {
            self.size
        }
        fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
            self.all_to_all(&vec![mine.to_vec(); self.size])
        }
        fn all_to_all(&self, out: &[Vec<u8>]) -> Vec<Vec<u8>> {
            for (r, b) in out.iter().enumerate() {
                self.tx[r].send(b.clone()).expect("rank alive");
            }
            self.rx
                .iter()
                .map(|r| r.lock().expect("one user").recv().expect("rank alive"))
                .collect()
        }
        fn abort(&self, message: &str, _code: i32) -> ! {
            panic!("{message}")
        }
    }

    /// K connected thread ranks (give one to each of K threads).
    pub fn ranks(k: usize) -> Vec<ThreadRank> {
        // chan[from][to]
        let mut senders = vec![vec![]; k];
        let mut receivers: Vec<Vec<_>> = (0..k).map(|_| Vec::new()).collect();
        for s in senders.iter_mut() {
            for r in receivers.iter_mut() {
                let (tx, rx) = std::sync::mpsc::channel();
                s.push(tx);
                r.push(std::sync::Mutex::new(rx));
            }
        }
        senders
            .into_iter()
            .zip(receivers)
            .enumerate()
            .map(|(rank, (tx, rx))| ThreadRank {
                rank,
                size: k,
                tx,
                rx,
            })
            .collect()
    }

    /// Runs `f` on K thread ranks and returns each rank's result, in rank order.
    pub fn on_ranks<T: Send>(k: usize, f: impl Fn(std::sync::Arc<dyn Comm>) -> T + Sync) -> Vec<T> {
        std::thread::scope(|sc| {
            let f = &f;
            let handles: Vec<_> = ranks(k)
                .into_iter()
                .map(|c| sc.spawn(move || f(std::sync::Arc::new(c))))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("rank thread"))
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::testing::on_ranks;
    use super::*;
    use crate::core::particles::Species;

    fn cloud(n: usize, seed: u64) -> Particles {
        let mut p = Particles::new();
        let mut s = seed;
        let mut u = || {
            s = crate::core::mix::mix64(s.wrapping_add(0x9E37_79B9_7F4A_7C15));
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for i in 0..n {
            let x = DVec3::new(u(), u() * u(), u().powi(3)) * 10.0;
            if i % 3 == 0 {
                p.push_gas(i as u64, 1.0, x, DVec3::X, 2.0 + i as f64, 0.1);
            } else {
                p.push(Species::DarkMatter, i as u64, 0.5 + u(), x, DVec3::Y);
            }
        }
        p
    }

    /// Cuts balance the work to within one particle's weight; migration keeps
    /// every particle once with all its fields, and each rank ends with the
    /// keys of its own segment only.
    #[test]
    fn decomposition_balances_work_and_migration_keeps_every_particle() {
        let k = 3;
        let whole = cloud(3000, 7);
        let results: Vec<(Decomposition, Particles)> = on_ranks(k, |c| {
            // Each rank starts with an arbitrary third (interleaved).
            let idx: Vec<usize> = (c.rank()..whole.len()).step_by(k).collect();
            let mine = whole.select(&idx);
            let d = decompose(&*c, &mine.pos, &mine.mass);
            let after = migrate(&*c, &mine, &d);
            (d, after)
        });
        let d = &results[0].0;
        assert!(
            results.iter().all(|(e, _)| e == d),
            "every rank has the same cuts"
        );
        let total: f64 = whole.mass.iter().sum();
        let wmax = whole.mass.iter().cloned().fold(0.0, f64::max);
        let mut at = vec![0; whole.len()];
        for (i, &id) in whole.id.iter().enumerate() {
            at[id as usize] = i;
        }
        let mut seen = vec![false; whole.len()];
        for (r, (_, p)) in results.iter().enumerate() {
            let w: f64 = p.mass.iter().sum();
            assert!(
                (w - total / k as f64).abs() <= 2.0 * wmax,
                "rank {r} holds work {w} of {total}"
            );
            for i in 0..p.len() {
                assert_eq!(d.owner(d.key(p.pos[i])), r, "particle on the wrong rank");
                let id = p.id[i] as usize;
                assert!(!seen[id], "particle {id} twice");
                seen[id] = true;
                let j = at[id];
                assert_eq!(p.pos[i], whole.pos[j]);
                assert_eq!(p.mass[i], whole.mass[j]);
                assert_eq!(p.species_of(i), whole.species_of(j));
                if p.species_of(i) == Species::Gas {
                    assert_eq!(p.gas.entropy[i], whole.gas.entropy[j]);
                }
            }
        }
        assert!(seen.iter().all(|&s| s), "a particle was lost");
    }
}
