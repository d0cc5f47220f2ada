//! The cooling box run from its config file (internal units, the step's
//! entropy kicks, the unit conversions) cools every particle as a direct
//! reference integration of du/dt = −Λ(T, n_H, [Fe/H], f_H2)/ρ in cgs does:
//! after 100 Myr in 1 Myr steps (the entropy after the last kick compared at
//! the middle of the new step, where the kick integrated it to), for n_H
//! 1e-2…1e4 cm⁻³, T₀ 300 K…1e7 K,
//! [Fe/H] −3…0 and f_H2 0 and 0.1 (96 particles), the temperature is within
//! 4% of the reference (whose own error is < 1e-6), never below the floor;
//! and gas that cools for many cooling times ends on the 100 K floor (71 of
//! the 96 here). Measured worst 2.7%, for primordial-like gas ([Fe/H] = −3)
//! that ends at 8000 K after crawling through the 10^4 K ionisation plateau,
//! where each 1 Myr kick restarts the substepping (one integration over the
//! whole run is within 0.5%: semi_implicit_cooling_matches_reference_integration).

use baryon::config::Config;
use baryon::core::cooling::seed::SeedCooling;
use baryon::core::particles::Species;
use baryon::core::scene::gas::u_of_temperature;
use baryon::core::units::{
    myr_to_internal, temperature_k_h2, DENSITY_UNIT_CGS, HYDROGEN_MASS_FRACTION, PROTON_MASS_G,
    TIME_UNIT_S,
};

#[test]
fn cooling_box_follows_reference_integration() {
    let cfg = Config::load(std::path::Path::new("config/cooling_box.toml"), &[]).unwrap();
    let gamma = cfg.hydro.gamma;
    let initial = baryon::setup::initial_conditions(&cfg).expect("initial conditions");
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    let t_end = myr_to_internal(cfg.time.end_myr);
    while sim.time() < t_end * (1.0 - 1e-12) {
        sim.step();
    }
    let model = SeedCooling::new();
    let floor = u_of_temperature(100.0, gamma) * 1e10;
    let p = &sim.particles;
    let (mut worst, mut on_floor) = (0.0f64, 0);
    for i in p.range(Species::Gas) {
        let j = initial.id.iter().position(|&id| id == p.id[i]).unwrap();
        let g0 = &initial.gas;
        let rho = g0.rho[j] * DENSITY_UNIT_CGS;
        let n_h = HYDROGEN_MASS_FRACTION * rho / PROTON_MASS_G;
        let (feh, f) = (g0.metallicity[j], g0.h2_fraction[j]);
        let u0 = g0.entropy[j] * g0.rho[j].powf(gamma - 1.0) / (gamma - 1.0) * 1e10;
        let rate = |u: f64| model.lambda(temperature_k_h2(u / 1e10, gamma, f), n_h, f, feh) / rho;
        // The entropy after the last kick is integrated to the middle of the new step.
        let t_mid = 0.5 * (sim.timeline.time(p.ti_begin[i]) + sim.timeline.time(p.ti_end[i]));
        let u_ref = baryon::reference::cooling::rk4(u0, t_mid * TIME_UNIT_S, 0.0, floor, rate);
        let u = p.gas.entropy[i] * p.gas.rho[i].powf(gamma - 1.0) / (gamma - 1.0) * 1e10;
        assert!(u >= floor * (1.0 - 1e-12), "particle {j} below the floor");
        let (t, t_ref) = (
            temperature_k_h2(u / 1e10, gamma, f),
            temperature_k_h2(u_ref / 1e10, gamma, f),
        );
        let err = (t / t_ref - 1.0).abs();
        worst = worst.max(err);
        on_floor += (u_ref <= floor * (1.0 + 1e-9)) as usize;
    }
    eprintln!(
        "worst relative T error {worst:.2e}; {on_floor} of {} on the floor",
        p.len()
    );
    assert!(worst < 0.04, "{worst}");
    assert!(on_floor > 10, "some gas reaches the floor: {on_floor}");
}
