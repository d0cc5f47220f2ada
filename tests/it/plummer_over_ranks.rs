//! A Plummer sphere run over K = 2 and 3 ranks (the collective code paths on
//! thread ranks, `core::domain::testing`; the same code runs under `mpirun`
//! in `mpi_runs_match_one_process`) is the one-process run within the tree's
//! force error: every particle stays on exactly one rank, the energy is
//! conserved as well as on one process, and the same K gives the same bits.
//!
//! N = 4096, θ = 0.7, ε = 0.05 a, η = 0.0125, Δt_max = t_cr/32, 3 crossing
//! times, reordering (and the rebalance check) every 16 steps. The domains of
//! K ranks cut the one-process tree into K trees, so forces differ from the
//! one-process run by the multipole truncation (|δa|/a ~ 1e-3, the
//! distribution `tree::remote` tests); over 3 t_cr that shifts the energy by
//! far less than the integration error. Bounds: |ΔE/E| below 1e-3 on every K
//! (as `plummer_sphere_stays_in_equilibrium`), and the K-rank final energy
//! within 1e-3 of the one-process one.

use baryon::core::domain::testing::on_ranks;
use baryon::core::domain::Comm;
use baryon::core::gravity::Opening;
use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::scene::plummer::{plummer, PlummerParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use std::sync::Arc;

struct Outcome {
    e0: f64,
    e1: f64,
    steps: u64,
    /// (id, position bits) of every particle on this rank.
    particles: Vec<(u64, [u64; 3])>,
    n_global: usize,
    rebalances: u64,
}

fn run(comm: Option<Arc<dyn Comm>>) -> Outcome {
    let params = PlummerParams {
        n: 4096,
        mass: 1.0,
        scale_radius: 1.0,
        truncation: 30.0,
    };
    let t_cr = params.crossing_time();
    // Rank 0 holds the initial conditions, the others start empty.
    let rank = comm.as_ref().map_or(0, |c| c.rank());
    let ics = if rank == 0 {
        plummer(&params, 77)
    } else {
        Default::default()
    };
    let mut sim = Simulation::with_physics_on(
        ics,
        Physics::gravity_only(
            GravityModel::Tree,
            GravityParams {
                softening: 0.05,
                opening: Opening::Geometric { theta: 0.7 },
                ..Default::default()
            },
        ),
        TimeParams {
            eta: 0.0125,
            dt_max: t_cr / 32.0,
            reorder_every: 16,
        },
        0.0,
        comm,
    );
    let e0 = sim.energies().total();
    while sim.time() < 3.0 * t_cr * (1.0 - 1e-12) {
        sim.step();
    }
    let e1 = sim.energies().total();
    let p = &sim.particles;
    Outcome {
        e0,
        e1,
        steps: sim.step,
        particles: p
            .id
            .iter()
            .zip(&p.pos)
            .map(|(&id, x)| (id, x.to_array().map(f64::to_bits)))
            .collect(),
        n_global: sim.global_len(),
        rebalances: sim.rebalances,
    }
}

fn over(k: usize) -> Vec<Outcome> {
    on_ranks(k, |c| run(Some(c)))
}

#[test]
fn plummer_over_ranks_matches_one_process() {
    let one = run(None);
    let de1 = ((one.e1 - one.e0) / one.e0).abs();
    assert!(de1 < 1e-3, "one process: |dE/E| = {de1:e}");
    for k in [2, 3] {
        let ranks = over(k);
        let r0 = &ranks[0];
        assert!(
            ranks
                .iter()
                .all(|r| r.e0 == r0.e0 && r.e1 == r0.e1 && r.steps == r0.steps),
            "K = {k}: every rank reports the same energies and steps"
        );
        assert!(
            ranks.iter().all(|r| r.n_global == 4096),
            "K = {k}: particles lost or doubled"
        );
        let mut ids: Vec<u64> = ranks
            .iter()
            .flat_map(|r| r.particles.iter().map(|p| p.0))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(
            ids.len(),
            4096,
            "K = {k}: each particle on exactly one rank"
        );
        let dek = ((r0.e1 - r0.e0) / r0.e0).abs();
        assert!(
            dek < 1e-3,
            "K = {k}: |dE/E| = {dek:e} (one process {de1:e})"
        );
        let shift = ((r0.e1 - one.e1) / one.e1).abs();
        assert!(
            shift < 1e-3,
            "K = {k}: final energy {} against {} on one process",
            r0.e1,
            one.e1
        );
        eprintln!(
            "K = {k}: |dE/E| {dek:.2e} (one process {de1:.2e}), final energy shift {shift:.2e}, {} steps ({} on one), rebalances {}, per rank {:?}",
            r0.steps,
            one.steps,
            r0.rebalances,
            ranks.iter().map(|r| r.particles.len()).collect::<Vec<_>>()
        );
        if k == 2 {
            let again = over(k);
            for (a, b) in ranks.iter().zip(&again) {
                assert_eq!(a.particles, b.particles, "K = 2 twice: not the same bits");
                assert_eq!(a.e1.to_bits(), b.e1.to_bits());
            }
        }
    }
}
