//! The density gradient of seed eq. 4.39, ∇ρ_i = Σ_j m_j (ρ_j − ρ_i) ∇_i W_ij / ρ_i,
//! vanishes for a uniform density (to round-off on a periodic lattice) and
//! recovers a smooth profile: on a periodic lattice whose particle masses vary
//! as 1 + 0.1 sin(2πx), the x component matches the derivative of the SPH
//! densities' sine fit to 3.5% of its amplitude (measured 2.6% at 24³) and the
//! transverse components vanish. (The SPH density itself is smooth to second order, so
//! the reference derivative is that of the measured sine.)

use baryon::core::hydro::sph::HydroParams;
use baryon::core::particles::Species;
use baryon::core::scene::gas::{gas_box, GasBoxParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use glam::DVec3;
use std::f64::consts::PI;

fn run(delta: f64) -> Simulation {
    let (mut p, boundary) = gas_box(&GasBoxParams {
        n_side: 24,
        size: 1.0,
        density: 1.0,
        pressure: 1.0,
        velocity: DVec3::ZERO,
        gamma: 5.0 / 3.0,
    });
    for i in p.range(Species::Gas) {
        p.mass[i] *= 1.0 + delta * (2.0 * PI * p.pos[i].x).sin();
    }
    let physics = Physics::gas_only(boundary, HydroParams::default());
    Simulation::with_physics(p, physics, TimeParams::default(), 0.0)
}

#[test]
fn density_gradient_matches_linear_profile() {
    let flat = run(0.0);
    let g0 = flat
        .particles
        .gas
        .grad_rho
        .iter()
        .map(|g| g.length())
        .fold(0.0, f64::max);
    assert!(g0 < 1e-10, "uniform lattice: |grad rho| = {g0}");

    let sim = run(0.1);
    let p = &sim.particles;
    let k = 2.0 * PI;
    // Least-squares amplitude of the SPH density's sine: ρ ≈ ρ̄ (1 + a sin kx).
    let (mut num, mut den, mut mean) = (0.0, 0.0, 0.0);
    let ng = p.count(Species::Gas);
    for i in 0..ng {
        mean += p.gas.rho[i] / ng as f64;
    }
    for i in 0..ng {
        let s = (k * p.pos[i].x).sin();
        num += (p.gas.rho[i] - mean) * s;
        den += s * s;
    }
    let amp = num / den;
    let (mut worst, mut worst_t) = (0.0f64, 0.0f64);
    for i in 0..ng {
        let expect = amp * k * (k * p.pos[i].x).cos();
        let g = p.gas.grad_rho[i];
        worst = worst.max((g.x - expect).abs() / (amp * k));
        worst_t = worst_t.max(g.y.abs().max(g.z.abs()) / (amp * k));
    }
    eprintln!("amplitude {amp:.4}; max error {worst:.2e}, transverse {worst_t:.2e}");
    assert!(worst < 0.035, "{worst}");
    assert!(worst_t < 1e-8, "{worst_t}");
}
