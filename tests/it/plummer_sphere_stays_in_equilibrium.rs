//! A Plummer sphere in equilibrium stays in equilibrium, and the leapfrog with
//! individual time steps conserves its energy and momentum.
//!
//! One run, N = 8192, tree θ = 0.7, ε = 0.05 a (near Dehnen's 2001 optimum for this
//! N), η = 0.0125, Δt_max = t_cr/32, for 10 crossing times (t_cr = G M^{5/2} /
//! (2|E|)^{3/2}), far shorter than the two-body relaxation time (N / (8 ln N) t_cr
//! ≈ 110 t_cr), so the profile must not evolve. Measured with the CLI on this
//! sphere: η = 0.0125 gives |ΔE/E| = 6.5e-5, η = 0.025 gives 1.1e-3, all particles
//! in one 0.25 Myr bin 1.6e-5; ε = 0.02 a gives 1e-2 whatever the step, from
//! under-resolved close encounters (the acceleration criterion does not see them
//! coming). The bounds:
//! - the 10%, 50% and 90% Lagrangian radii stay within 5% of their start (the
//!   sampling noise of the 10% radius at this N is ~2%);
//! - |ΔE/E| < 1e-3 at the end (the bound; this seed measures 1.3e-4);
//! - the total momentum stays below 1e-3 of Σ m|v| (the tree force is not exactly
//!   antisymmetric: quadrupole-truncation errors of ~3e-3 average out over particles).

use baryon::core::diagnostics::lagrangian_radii;
use baryon::core::gravity::Opening;
use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::scene::plummer::{plummer, PlummerParams};
use baryon::core::sim::{Simulation, TimeParams};
use std::sync::OnceLock;

struct Run {
    radii0: Vec<f64>,
    radii1: Vec<f64>,
    e0: f64,
    e1: f64,
    p_scale: f64,
    p_max: f64,
    distinct_bins: usize,
}

fn run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let params = PlummerParams {
            n: 8192,
            mass: 1.0,
            scale_radius: 1.0,
            truncation: 30.0,
        };
        let t_cr = params.crossing_time();
        let mut sim = Simulation::new(
            plummer(&params, 2024),
            GravityModel::Tree,
            GravityParams {
                softening: 0.05,
                opening: Opening::Geometric { theta: 0.7 },
                ..Default::default()
            },
            TimeParams {
                eta: 0.0125,
                dt_max: t_cr / 32.0,
                reorder_every: 64,
            },
            0.0,
        );
        let fr = [0.1, 0.5, 0.9];
        let p = &sim.particles;
        let radii0 = lagrangian_radii(&p.pos, &p.mass, p.centre_of_mass(), &fr);
        let e = sim.energies();
        let e0 = e.total();
        let vel = sim.synchronous_velocities();
        let p = &sim.particles;
        let p_scale: f64 = vel.iter().zip(&p.mass).map(|(v, m)| v.length() * m).sum();
        let mut p_max: f64 = 0.0;
        let mut bins = std::collections::BTreeSet::new();
        let t_end = 10.0 * t_cr;
        while sim.time() < t_end * (1.0 - 1e-12) {
            let r = sim.step();
            bins.extend(sim.particles.time_bin.iter().copied());
            if r.synchronised {
                p_max = p_max.max(sim.energies().momentum.length());
            }
        }
        let e1 = sim.energies().total();
        let p = &sim.particles;
        let radii1 = lagrangian_radii(&p.pos, &p.mass, p.centre_of_mass(), &fr);
        Run {
            radii0,
            radii1,
            e0,
            e1,
            p_scale,
            p_max,
            distinct_bins: bins.len(),
        }
    })
}

#[test]
fn plummer_sphere_stays_in_equilibrium() {
    let r = run();
    for (a, b) in r.radii0.iter().zip(&r.radii1) {
        println!("Lagrangian radius {a:.4} -> {b:.4}");
        assert!((b / a - 1.0).abs() < 0.05, "radius drifted {a} -> {b}");
    }
}

#[test]
fn energy_is_conserved_by_leapfrog() {
    let r = run();
    let rel = ((r.e1 - r.e0) / r.e0).abs();
    println!(
        "|dE/E| = {rel:.3e} with {} distinct time bins",
        r.distinct_bins
    );
    assert!(
        r.distinct_bins >= 3,
        "the run must exercise individual time steps"
    );
    assert!(rel < 1e-3, "|dE/E| = {rel}");
}

#[test]
fn momentum_is_conserved() {
    let r = run();
    println!("max |P| / sum m|v| = {:.3e}", r.p_max / r.p_scale);
    assert!(r.p_max < 1e-3 * r.p_scale);
}
