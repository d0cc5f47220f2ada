//! The SPH pressure force reproduces −∇P/ρ: on a periodic lattice of uniform
//! density whose entropy varies as A₀(1 + δ sin 2πx/L), the acceleration of each
//! particle matches the analytic −(∂P/∂x)/ρ to 1% of its amplitude (the spline's
//! second-order smoothing error for a wave resolved by 32 particles is
//! ≈ (2π h/L)² / 40 ≈ 0.5%), and the transverse components vanish.

use baryon::core::hydro::sph::HydroParams;
use baryon::core::particles::Species;
use baryon::core::scene::gas::{gas_box, GasBoxParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use glam::DVec3;
use std::f64::consts::PI;

#[test]
fn sph_pressure_force_matches_gradient() {
    let gamma = 5.0 / 3.0;
    let (mut p, boundary) = gas_box(&GasBoxParams {
        n_side: 32,
        size: 1.0,
        density: 1.0,
        pressure: 1.0,
        velocity: DVec3::ZERO,
        gamma,
    });
    let delta = 0.01;
    let k = 2.0 * PI;
    for i in p.range(Species::Gas) {
        p.gas.entropy[i] *= 1.0 + delta * (k * p.pos[i].x).sin();
    }
    let physics = Physics::gas_only(
        boundary,
        HydroParams {
            alpha: 0.0,
            ..Default::default()
        },
    );
    let sim = Simulation::with_physics(p, physics, TimeParams::default(), 0.0);
    let p = &sim.particles;
    let (mut worst, mut worst_t) = (0.0f64, 0.0f64);
    let amp = delta * k; // A₀ ρ^(γ−1) ∂(sin)/∂x with A₀ = ρ = 1
    for i in p.range(Species::Gas) {
        let x = p.pos[i].x;
        let expected = -amp * (k * x).cos();
        worst = worst.max((p.acc[i].x - expected).abs() / amp);
        worst_t = worst_t.max(p.acc[i].y.abs().max(p.acc[i].z.abs()) / amp);
    }
    eprintln!("max |a_x − a_exact| / amplitude = {worst:.2e}, transverse {worst_t:.2e}");
    assert!(worst < 0.01, "{worst}");
    assert!(worst_t < 1e-8, "{worst_t}");
}
