//! The molecular fraction at the start of a star-forming run is set by the
//! FUV of the stars the recipe would have formed before it
//! (`h2.initial_uv = "prior_star_formation"`): on the Sb galaxy (3 × 2000,
//! every module) the field at t_begin is the stellar mass c* m / t_ff × τ of
//! the eligible gas (t_ff written out here) times the FUV luminosity per
//! mass, to round-off; the field the run's own stars give at t_begin + τ
//! (stars younger than τ then: the whole stochastic star formation of the
//! first τ) is the same field within a factor 1.5 — the prior stands for
//! the star formation the run then realises, so f_H2 does not start at 1
//! and collapse at the first stars: the global fraction at the start is
//! below half of the "none" run's, which starts fully molecular (≥ 0.99 of
//! the gas below 1e4 K in H2). The factor allows for the Poisson noise of
//! ~50 star particles (14%) and the gas evolving over τ = 10 Myr.

use baryon::config::Config;
use baryon::core::h2::Prior;
use baryon::core::particles::Species;
use baryon::core::units::{n_h_cm3, temperature_k_h2, G, MASS_UNIT_MSUN, TIME_UNIT_MYR};

fn galaxy(initial_uv: &str) -> baryon::core::sim::Simulation {
    let sets = [
        "ic.n_per_type=6000".to_string(),
        "ic.relax_myr=0".to_string(),
        "gravity.softening_kpc=0.5".to_string(),
        format!("h2.initial_uv=\"{initial_uv}\""),
    ];
    let cfg = Config::load(std::path::Path::new("config/sb_galaxy.toml"), &sets).unwrap();
    baryon::setup::simulation(&cfg).expect("initial conditions")
}

#[test]
fn h2_starts_under_the_prior_star_formation() {
    let mut sim = galaxy("prior_star_formation");
    let h2 = sim.h2.clone().unwrap();
    let sf = sim.star_formation.unwrap();
    let t0 = sim.timeline.t_begin;
    let tau = h2.params.young_age_myr / TIME_UNIT_MYR;
    let l_per_mass = h2.params.fuv_luminosity_erg_s_msun * MASS_UNIT_MSUN;
    // Every source at time t: the run's young stars and the prior.
    let prior = |sim: &baryon::core::sim::Simulation| {
        let t = sim.time();
        h2.sources_over(
            &sim.particles,
            t,
            None,
            Some(Prior {
                star_formation: &sf,
                t_begin: t0,
            }),
        )
        .total()
    };
    // The expected field, from the rule written out.
    let p = &sim.particles;
    let gamma = h2.gamma;
    let mut rate = 0.0;
    for i in 0..p.count(Species::Gas) {
        let g = &p.gas;
        let u = baryon::core::hydro::eos::u_from_entropy(gamma, g.entropy[i], g.rho[i]);
        if n_h_cm3(g.rho[i]) > sf.threshold_nh_cm3
            && temperature_k_h2(u, gamma, g.h2_fraction[i]) < sf.t_max_k
            && g.div_v[i] < 0.0
        {
            let t_ff = (3.0 * std::f64::consts::PI / (32.0 * G * g.rho[i])).sqrt();
            rate += sf.efficiency * p.mass[i] / t_ff;
        }
    }
    let expected = rate * tau * l_per_mass;
    let start = prior(&sim);
    assert!(expected > 0.0);
    assert!(
        ((start - expected) / expected).abs() < 1e-12,
        "prior field {start:e} vs {expected:e} erg/s"
    );
    let f_start = baryon::core::h2::global_fraction(&sim.particles);
    // Run to t_begin + τ: the prior has faded out, the run's stars radiate.
    while sim.time() < t0 + tau {
        sim.step();
    }
    let without = h2.sources(&sim.particles, sim.time()).total();
    assert_eq!(
        prior(&sim),
        without,
        "the prior field ends at t_begin + tau"
    );
    let t = sim.time();
    let p = &sim.particles;
    let r = p.range(Species::NewStars);
    let own: f64 = p
        .star_ages(t)
        .enumerate()
        .filter(|(_, age)| *age < tau)
        .map(|(k, _)| p.mass[r.start + k] * l_per_mass)
        .sum();
    let ratio = own / start;
    assert!(
        (1.0 / 1.5..1.5).contains(&ratio),
        "the run's own stars at t_begin + tau give {own:e} erg/s, the prior at the start {start:e} (ratio {ratio:.3}, {} stars)",
        r.len()
    );
    // Without it the shielded gas starts fully molecular.
    let none = galaxy("none");
    let f_none = baryon::core::h2::global_fraction(&none.particles);
    assert!(f_none >= 0.99, "none: f_H2 {f_none}");
    assert!(
        f_start < 0.5 * f_none,
        "prior: f_H2 at the start {f_start} vs {f_none} without"
    );
    eprintln!("prior {start:e} erg/s, own at tau {own:e} (ratio {ratio:.3}, {} stars), f_H2 start {f_start:.3} vs {f_none:.3}", r.len());
}
