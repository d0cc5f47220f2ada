//! Cooling and SPH together: a uniform periodic gas box at rest keeps its
//! density, so with the `hydro` and `cooling` modules every particle must cool
//! as the isochoric reference (RK4 of du/dt = −Λ/ρ in cgs) does, stay at rest
//! and stay identical to the others. Solar gas at n_H = 1e-3 cm⁻³ from 10^5 K
//! (cooling time ~ 1 Myr) for 20 Myr in steps of 1 Myr: after each kick the
//! entropy, integrated to the middle of the new step, gives T within 2% of the
//! reference at that time (measured 3.1e-3); the spread between particles
//! stays below 1e-9, |v| below 1e-9 of the sound speed, ρ constant to 1e-9.
//! (Hydro predicts entropies between kicks with at least half of A kept, as
//! GADGET-2 does; without that the strong cooling extrapolated a step ahead
//! made pressures negative.)

use baryon::core::cooling::seed::SeedCooling;
use baryon::core::hydro::sph::HydroParams;
use baryon::core::particles::Species;
use baryon::core::scene::gas::{gas_box, rho_of_n_h, u_of_temperature, GasBoxParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use baryon::core::units::{
    myr_to_internal, temperature_k, DENSITY_UNIT_CGS, HYDROGEN_MASS_FRACTION, PROTON_MASS_G,
};
use glam::DVec3;

#[test]
fn cooling_with_hydro_matches_isochoric_reference() {
    let gamma = 5.0 / 3.0;
    let n_h = 1e-3;
    let rho = rho_of_n_h(n_h);
    let u0 = u_of_temperature(1e5, gamma);
    let (p, boundary) = gas_box(&GasBoxParams {
        n_side: 10,
        size: 1.0,
        density: rho,
        pressure: (gamma - 1.0) * rho * u0,
        velocity: DVec3::ZERO,
        gamma,
    });
    let mut physics = Physics::gas_only(boundary, HydroParams::default());
    physics.cooling_floor_k = Some(100.0);
    let time = TimeParams {
        eta: 0.025,
        dt_max: myr_to_internal(1.0),
        reorder_every: 16,
    };
    let mut sim = Simulation::with_physics(p, physics, time, 0.0);
    let rho_sph = sim.particles.gas.rho[0];
    let rho_cgs = rho_sph * DENSITY_UNIT_CGS;
    let n_h_sph = HYDROGEN_MASS_FRACTION * rho_cgs / PROTON_MASS_G;
    let model = SeedCooling::new();
    let floor = u_of_temperature(100.0, gamma) * 1e10;
    let rate = |u: f64| model.lambda(temperature_k(u / 1e10, gamma), n_h_sph, 0.0, 0.0) / rho_cgs;
    // The initial entropy, before the opening half kick: from the IC pressure.
    let a0 = (gamma - 1.0) * rho * u0 / rho.powf(gamma);
    let u_init = a0 * rho_sph.powf(gamma - 1.0) / (gamma - 1.0) * 1e10;
    let c = (gamma * (gamma - 1.0) * u0).sqrt();
    let mut worst: f64 = 0.0;
    for myr in 1..=20 {
        while sim.time() < myr_to_internal(myr as f64) * (1.0 - 1e-12) {
            sim.step();
        }
        let p = &sim.particles;
        // After a kick the entropy is the one integrated to the middle of the
        // new step (the kick covers the closing and the opening half steps).
        let t_mid = 0.5 * (sim.timeline.time(p.ti_begin[0]) + sim.timeline.time(p.ti_end[0]));
        let u = p.gas.entropy[0] * p.gas.rho[0].powf(gamma - 1.0) / (gamma - 1.0) * 1e10;
        let t_mid_s = t_mid * baryon::core::units::TIME_UNIT_S;
        let u_ref = baryon::reference::cooling::rk4(u_init, t_mid_s, 0.0, floor, rate);
        let (t, t_ref) = (
            temperature_k(u / 1e10, gamma),
            temperature_k(u_ref / 1e10, gamma),
        );
        worst = worst.max((t / t_ref - 1.0).abs());
        let a: Vec<f64> = p.gas.entropy.clone();
        let spread = a.iter().map(|x| (x / a[0] - 1.0).abs()).fold(0.0, f64::max);
        assert!(spread < 1e-9, "particles differ by {spread}");
        for i in p.range(Species::Gas) {
            assert!(
                p.vel[i].length() < 1e-9 * c,
                "particle {i} moves: {}",
                p.vel[i]
            );
        }
        assert!(
            (p.gas.rho[0] / rho_sph - 1.0).abs() < 1e-9,
            "density changed"
        );
    }
    eprintln!("worst relative T error over 20 Myr: {worst:.2e}");
    assert!(worst < 0.02, "{worst}");
}
