//! A uniform periodic gas box is an exact equilibrium of SPH: on a lattice every
//! particle's neighbour set is symmetric through the periodic images, so the
//! pressure forces cancel to round-off and nothing moves (|v| < 1e-10 c after two
//! sound crossings of the box), the density stays at its initial SPH value to
//! 1e-9 relative, and no entropy is made. The same box moving as a whole obeys
//! Galilean invariance: velocities stay at the bulk velocity to 1e-10 c while the
//! particles wrap around the box many times.

use baryon::core::hydro::sph::HydroParams;
use baryon::core::particles::Species;
use baryon::core::scene::gas::{gas_box, GasBoxParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use glam::DVec3;

fn run(velocity: DVec3) {
    let gamma = 5.0 / 3.0;
    let (p, boundary) = gas_box(&GasBoxParams {
        n_side: 12,
        size: 1.0,
        density: 1.0,
        pressure: 1.0,
        velocity,
        gamma,
    });
    let a0 = p.gas.entropy[0];
    let c = (gamma * 1.0f64).sqrt();
    let physics = Physics::gas_only(boundary, HydroParams::default());
    let t_end = 2.0 / c;
    let time = TimeParams {
        eta: 0.025,
        dt_max: t_end / 64.0,
        reorder_every: 16,
    };
    let mut sim = Simulation::with_physics(p, physics, time, 0.0);
    let rho0 = sim.particles.gas.rho[0];
    while sim.time() < t_end * (1.0 - 1e-12) {
        sim.step();
    }
    let p = &sim.particles;
    let mut dv: f64 = 0.0;
    let mut drho: f64 = 0.0;
    let mut da: f64 = 0.0;
    for i in p.range(Species::Gas) {
        dv = dv.max((p.vel[i] - velocity).length() / c);
        drho = drho.max((p.gas.rho[i] / rho0 - 1.0).abs());
        da = da.max((p.gas.entropy[i] / a0 - 1.0).abs());
        let x = p.pos[i];
        assert!(
            x.min_element() >= 0.0 && x.max_element() < 1.0,
            "wrapped: {x}"
        );
    }
    eprintln!("bulk {velocity}: max |Δv|/c = {dv:.1e}, |Δρ/ρ| = {drho:.1e}, |ΔA/A| = {da:.1e}");
    assert!(dv < 1e-10, "{dv}");
    assert!(drho < 1e-9, "{drho}");
    assert!(da < 1e-10, "{da}");
    assert!(
        (rho0 - 1.0).abs() < 0.01,
        "SPH density of the lattice {rho0}"
    );
}

#[test]
fn uniform_box_stays_at_rest() {
    run(DVec3::ZERO);
}

#[test]
fn moving_box_keeps_its_bulk_velocity() {
    run(DVec3::new(3.0, -1.5, 0.75));
}
