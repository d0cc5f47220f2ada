//! The Sedov blast over K = 2 and 3 ranks (thread ranks, the code paths of
//! `mpirun`) is the one-process blast: SPH with ghosts from the other ranks
//! gives every particle the neighbours one process would, so the shock radius
//! and the energy error match the one-process run's, and both the exact
//! self-similar radius.
//!
//! 32³ lattice (32 768 particles) to R = 0.25 of the box, limiter on.
//! Reference: the Sedov–Taylor radius (as `sedov_blast_follows_self_similar_radius`,
//! within 5%) and the one-process run of the same set-up. The ranks differ
//! from one process only in the order of the pair sums (round-off, which
//! may move a particle across a bin boundary); measured here (24³ and 32³):
//! the same radius, energy error, step count and wake-ups as one process to
//! the printed digits. Bounds: 1% in
//! radius, 2e-3 in |ΔE/E| (the blast's own error is ~8e-3), steps within 5%.

use baryon::bench::hydro::sedov_run_on;
use baryon::core::domain::testing::on_ranks;
use baryon::core::domain::Comm;
use baryon::core::hydro::sph::HydroParams;
use baryon::core::scene::gas::SedovParams;
use std::sync::Arc;

fn run(comm: Option<Arc<dyn Comm>>) -> (f64, f64, u64, u64) {
    let params = SedovParams {
        n_side: 32,
        ..SedovParams::default()
    };
    let (points, work) = sedov_run_on(&params, HydroParams::default(), &[0.25], 0.25, comm);
    (
        points[0].radius_error,
        points[0].energy_error,
        work.steps,
        work.woken,
    )
}

#[test]
fn sedov_over_ranks_matches_one_process() {
    let (r1, e1, s1, w1) = run(None);
    eprintln!(
        "one process: R {:+.2}%, |dE/E| {e1:.2e}, {s1} steps, {w1} woken",
        100.0 * r1
    );
    assert!(r1.abs() < 0.05 && e1 < 0.02, "the one-process blast itself");
    for k in [2, 3] {
        let ranks = on_ranks(k, |c| run(Some(c)));
        let (rk, ek, sk, wk) = ranks[0];
        assert!(
            ranks.iter().all(|r| *r == ranks[0]),
            "K = {k}: ranks disagree {ranks:?}"
        );
        eprintln!(
            "K = {k}: R {:+.2}%, |dE/E| {ek:.2e}, {sk} steps, {wk} woken",
            100.0 * rk
        );
        assert!(
            ((1.0 + rk) / (1.0 + r1) - 1.0).abs() < 0.01,
            "K = {k}: radius {rk} against {r1}"
        );
        assert!(
            (ek - e1).abs() < 2e-3,
            "K = {k}: energy error {ek} against {e1}"
        );
        assert!(
            (sk as f64 / s1 as f64 - 1.0).abs() < 0.05,
            "K = {k}: {sk} steps against {s1}"
        );
    }
}
