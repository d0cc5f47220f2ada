//! The Evrard (1988) collapse of a cold gas sphere conserves total energy
//! (kinetic + gravitational + thermal) through the bounce: |ΔE|/|E₀| < 0.5% up to
//! t = 1.2 √(R³/GM) with gravity on (the bound of the issue; SWIFT and GADGET-4
//! stay within 0.3% and 0.1% at N = 20 000 to t = 0.8). The bounce itself is
//! checked too: the thermal energy rises from 0.05 to the ≈ 1.5 G M²/R of the
//! published curves (between 15× and 45× its initial value here) and the kinetic
//! energy peaks before t = 1.15. Measured at N = 8217, ε = 0.01 R, θ = 0.5:
//! |ΔE|/|E₀| = 1.65e-3, U_max/U₀ = 30.3, kinetic peak at t = 0.88.

use baryon::core::gravity::Opening;
use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::hydro::sph::HydroParams;
use baryon::core::scene::gas::{evrard, EvrardParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use baryon::core::space::Boundary;

#[test]
fn evrard_collapse_conserves_energy() {
    let params = EvrardParams {
        n: 8000,
        mass: 1.0,
        radius: 1.0,
        u_over_gm_r: 0.05,
        gamma: 5.0 / 3.0,
    };
    let particles = evrard(&params);
    let n = particles.len();
    let tu = params.time_unit();
    let physics = Physics {
        gravity_model: GravityModel::Tree,
        gravity: GravityParams {
            softening: 0.01,
            opening: Opening::Geometric { theta: 0.5 },
            ..Default::default()
        },
        hydro: Some(HydroParams::default()),
        boundary: Boundary::Open,
        ..Physics::gravity_only(GravityModel::None, GravityParams::default())
    };
    let time = TimeParams {
        eta: 0.025,
        dt_max: tu / 64.0,
        reorder_every: 32,
    };
    let mut sim = Simulation::with_physics(particles, physics, time, 0.0);
    let e0 = sim.energies();
    let (mut worst, mut u_max, mut k_max, mut t_kmax) = (0.0f64, 0.0f64, 0.0f64, 0.0);
    let mut steps = 0;
    while sim.time() < 1.2 * tu * (1.0 - 1e-12) {
        let r = sim.step();
        steps += 1;
        assert!(steps < 200_000);
        if r.synchronised {
            let e = sim.energies();
            worst = worst.max(((e.total() - e0.total()) / e0.total()).abs());
            u_max = u_max.max(e.thermal);
            if e.kinetic > k_max {
                k_max = e.kinetic;
                t_kmax = sim.time() / tu;
            }
        }
    }
    eprintln!(
        "evrard N={n}: steps {steps}, max |dE/E0| = {worst:.2e}, U_max/U0 = {:.2}, K peaks at t = {t_kmax:.2}",
        u_max / e0.thermal
    );
    assert!(worst < 5e-3, "energy error {worst}");
    let ratio = u_max / e0.thermal;
    assert!(
        ratio > 15.0 && ratio < 45.0,
        "bounce heats the gas: U_max/U0 = {ratio}"
    );
    assert!(t_kmax < 1.15, "infall peaks before the end: {t_kmax}");
}
