//! The molecular fraction in the step, end to end, on the `h2_slab` scene:
//! every gas particle's f_H2 equals the KMT closed form evaluated
//! independently — the analytic column of the sech² sheet,
//! Σ = ρ z0 / (2 |tanh(z/z0)|), the dust of its metallicity, and χ from the
//! flux of the clusters younger than 10 Myr by direct summation. The tree flux
//! is within 2% of the direct one (see `uv_flux_tree_matches_direct_sum`),
//! which moves f_H2 by less than 0.02. As the clusters age past 10 Myr the gas
//! around them turns molecular: the global fraction rises, to the no-UV value
//! once all are old. Both softenings of the flux: h/2 (baryon's default) and
//! the gravitational ε (the seed's).

use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::h2::{global_fraction, kmt, H2Params, UvSoftening};
use baryon::core::particles::Species;
use baryon::core::scene::slab::{h2_slab, SlabParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use baryon::core::units::{myr_to_internal, KPC_CM, MASS_UNIT_G, TIME_UNIT_MYR};

fn slab() -> SlabParams {
    SlabParams {
        n_side: 16,
        n_layers: 12,
        size_kpc: 4.0,
        scale_height_kpc: 0.1,
        n_h_mid_cm3: 10.0,
        temperature_k: 100.0,
        metallicity_feh: 0.0,
        metallicity_gradient_dex_per_kpc: -0.1,
        clusters: 60,
        cluster_mass_msun: 2e4,
        age_spread_myr: 10.0,
        gamma: 5.0 / 3.0,
        seed: 5,
    }
}

/// The closed-form f_H2 of every gas particle at time t [internal], the
/// flux softened by h/2 or by `eps` [kpc] (`UvSoftening::Gravity`).
fn reference(sim: &Simulation, s: &SlabParams, h2: &H2Params, eps: f64) -> Vec<f64> {
    let p = &sim.particles;
    let t = sim.time();
    let stars = p.range(Species::NewStars);
    let young: Vec<usize> = stars
        .clone()
        .filter(|&i| {
            let age = (t - p.stars.birth_time[i - stars.start]) * TIME_UNIT_MYR;
            (0.0..h2.young_age_myr).contains(&age)
        })
        .collect();
    (0..p.count(Species::Gas))
        .map(|i| {
            let z = p.pos[i].z / s.scale_height_kpc;
            let rho = p.gas.rho[i];
            let sigma =
                rho * s.scale_height_kpc / (2.0 * z.tanh().abs()) * MASS_UNIT_G / (KPC_CM * KPC_CM);
            let eps2 = match h2.uv_softening {
                UvSoftening::Smoothing => (0.5 * p.gas.h[i]).powi(2),
                UvSoftening::Gravity => eps * eps,
            };
            let flux: f64 = young
                .iter()
                .map(|&k| {
                    let l = p.mass[k] * 1e10 * h2.fuv_luminosity_erg_s_msun;
                    l / (4.0
                        * std::f64::consts::PI
                        * ((p.pos[k] - p.pos[i]).length_squared() + eps2))
                })
                .sum::<f64>()
                / (KPC_CM * KPC_CM);
            let n_h = baryon::core::units::n_h_cm3(rho);
            let tau = kmt::tau_c(sigma, kmt::z_prime(p.gas.metallicity[i]));
            kmt::fraction(kmt::chi(flux, n_h, h2.uv_scale), tau)
        })
        .collect()
}

#[test]
fn h2_slab_follows_kmt_with_the_young_stars_uv() {
    slab_follows_kmt(UvSoftening::Smoothing);
    // The seed's softening: the gravitational one (0.3 kpc, larger than
    // the slab's h/2, so the clusters' own gas sees a weaker flux).
    slab_follows_kmt(UvSoftening::Gravity);
}

fn slab_follows_kmt(uv_softening: UvSoftening) {
    let s = slab();
    let h2 = H2Params {
        uv_softening,
        ..Default::default()
    };
    let eps = 0.3;
    let gravity = GravityParams {
        softening: eps,
        ..Default::default()
    };
    let physics = Physics {
        h2: Some(h2),
        ..Physics::gravity_only(GravityModel::None, gravity)
    };
    let time = TimeParams {
        dt_max: myr_to_internal(0.5),
        ..Default::default()
    };
    let mut sim = Simulation::with_physics(h2_slab(&s), physics, time, 0.0);
    let mut fractions = vec![global_fraction(&sim.particles)];
    let mut worst = 0.0f64;
    let mut shielded_range = (1.0f64, 0.0f64);
    for step in 0..24 {
        if step % 4 == 0 {
            let want = reference(&sim, &s, &h2, eps);
            for (i, w) in want.iter().enumerate() {
                let f = sim.particles.gas.h2_fraction[i];
                worst = worst.max((f - w).abs());
                shielded_range = (shielded_range.0.min(f), shielded_range.1.max(f));
            }
        }
        sim.step();
        fractions.push(global_fraction(&sim.particles));
    }
    println!(
        "{uv_softening:?}: worst |f − f_KMT| {worst:.2e}; f_H2 from {:.3} to {:.3}; global {:.3} → {:.3}",
        shielded_range.0,
        shielded_range.1,
        fractions[0],
        fractions.last().unwrap()
    );
    assert!(worst < 0.02, "worst deviation {worst}");
    // The UV matters: some gas is atomic, some molecular.
    assert!(shielded_range.0 < 0.05 && shielded_range.1 > 0.8);
    // Clusters only age: the global fraction never falls, and rises overall.
    for w in fractions.windows(2) {
        assert!(w[1] >= w[0] - 1e-12, "{fractions:?}");
    }
    assert!(
        fractions.last().unwrap() > &(fractions[0] + 0.05),
        "{fractions:?}"
    );
    // After 12 Myr every cluster is older than 10 Myr: the no-UV fraction, 1 for
    // dusty gas below t_max.
    let t_myr = sim.time() * TIME_UNIT_MYR;
    assert!(t_myr >= 11.9, "{t_myr}");
    assert!((fractions.last().unwrap() - 1.0).abs() < 1e-12);
    // The slab's gas has a thermal state (100 K, below the seed's 1000 K cold
    // limit) though the scene has neither hydro nor cooling: all of it is cold.
    assert_eq!(sim.cold_gas_fraction(), 1.0);
}
