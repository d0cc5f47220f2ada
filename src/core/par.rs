//! Parallel sums over fixed chunks, added in chunk order: the same bits
//! whatever the thread count. A core leaf: the diagnostics, the census, SPH
//! and H2 all sum through it.

/// Σ over i in 0..n of `term(i)` (K components), in parallel over fixed
/// chunks added in chunk order: the same bits whatever the thread count.
pub fn chunked_sum<const K: usize>(n: usize, term: impl Fn(usize) -> [f64; K] + Sync) -> [f64; K] {
    let add = |mut a: [f64; K], b: [f64; K]| {
        for k in 0..K {
            a[k] += b[k];
        }
        a
    };
    chunked(n, |r| r.fold([0.0; K], |a, i| add(a, term(i))))
        .into_iter()
        .fold([0.0; K], add)
}

/// `part` of each fixed chunk of 0..n, computed in parallel and returned in
/// chunk order (for sums added in that order: the same bits whatever the
/// thread count).
pub fn chunked<T: Send>(n: usize, part: impl Fn(std::ops::Range<usize>) -> T + Sync) -> Vec<T> {
    use rayon::prelude::*;
    const CHUNK: usize = 4096;
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| part(c * CHUNK..(c * CHUNK + CHUNK).min(n)))
        .collect()
}
