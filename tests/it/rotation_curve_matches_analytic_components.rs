//! The Sb galaxy's initial conditions (seed ch. 5 §1): each component has
//! table 5.1's mass (gas 0.9, stellar disc 4.5, bulge 1.1, halo 17 × 1e10 M☉)
//! to round-off; the circular velocity from the particles' gravity (direct
//! summation at 16 azimuths in the plane) matches the analytic
//! v_c² = R ∂Φ/∂R of the four components as sampled (table 5.1's profiles,
//! each scaled by its mass beyond the truncation: discs beyond 40 kpc,
//! spheroids beyond 10 scale radii) within 3% from 2 to 20 kpc — sampling
//! noise at 3 × 20 000 particles is about 1%, and the truncated tails, absent
//! from the particles, pull less than 1% there —
//! and 5% at 1 kpc, where the 0.27 kpc softening weakens the bulge's pull;
//! and the discs start at Toomre Q = 1 (eq. 5.4): σ_R of the stellar disc
//! measured in annuli, with the analytic κ and the particles' total disc
//! surface density, gives Q within 10% from 2 to 14 kpc.

use baryon::core::gravity::direct::direct_at;
use baryon::core::gravity::softening::support_for_epsilon;
use baryon::core::particles::Species;
use baryon::core::scene::galaxy::{
    mass_inside_truncation, sampled_model, sb_galaxy, softening_for, ComponentMasses, GalaxyParams,
};
use baryon::core::units::G;
use glam::DVec3;
use std::f64::consts::PI;

fn galaxy() -> (baryon::core::particles::Particles, GalaxyParams) {
    let gp = GalaxyParams {
        n_per_type: 20_000,
        softening: softening_for(60_000),
        seed: 3,
        ..Default::default()
    };
    (sb_galaxy(&gp), gp)
}

#[test]
fn components_have_the_masses_of_table_5_1() {
    let (p, gp) = galaxy();
    let sum = |s: &[Species]| -> f64 {
        s.iter()
            .map(|&k| p.range(k).map(|i| p.mass[i]).sum::<f64>())
            .sum()
    };
    for (species, table) in [
        (vec![Species::Gas], 0.9),
        (vec![Species::Disc, Species::Bulge], 4.5 + 1.1),
        (vec![Species::DarkMatter], 17.0),
    ] {
        let m = sum(&species);
        assert!(
            (m / table - 1.0).abs() < 1e-9,
            "{species:?}: {m} vs table {table}"
        );
    }
    // "truncated" keeps the profiles' own mass inside: 72% of the gas disc.
    let truncated = GalaxyParams {
        masses: ComponentMasses::Truncated,
        n_per_type: 2000,
        ..gp
    };
    let q = sb_galaxy(&truncated);
    let gas: f64 = q.range(Species::Gas).map(|i| q.mass[i]).sum();
    let inside = mass_inside_truncation(&truncated);
    assert!((gas / (0.9 * inside[0]) - 1.0).abs() < 1e-9);
    assert!(
        (0.70..0.74).contains(&inside[0]),
        "gas inside 40 kpc: {}",
        inside[0]
    );
}

#[test]
fn rotation_curve_matches_analytic_components() {
    let (p, gp) = galaxy();
    let model = sampled_model(&gp);
    let h = support_for_epsilon(gp.softening);
    let mut worst = 0.0f64;
    for r in [1.0, 2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0] {
        let mut ar = 0.0;
        for k in 0..16 {
            let phi = 2.0 * PI * k as f64 / 16.0;
            let x = DVec3::new(r * phi.cos(), r * phi.sin(), 0.0);
            let (a, _) = direct_at(&p.pos, &p.mass, x, h);
            ar += -a.dot(x / r) / 16.0;
        }
        let v = (r * ar).sqrt();
        let want = model.rotation_curve(r)[4];
        let err = v / want - 1.0;
        println!("R = {r:4} kpc: v_c {v:.1} km/s, analytic {want:.1} ({err:+.3})");
        let tol = if r < 2.0 { 0.05 } else { 0.03 };
        assert!(err.abs() < tol, "R = {r}: {err}");
        worst = worst.max(err.abs());
    }
    println!("worst {worst:.3}");
}

#[test]
fn initial_disc_has_toomre_q_one() {
    let (p, gp) = galaxy();
    let model = sampled_model(&gp);
    let discs: Vec<usize> = p
        .range(Species::Gas)
        .chain(p.range(Species::Disc))
        .collect();
    let mut worst = 0.0f64;
    for r0 in [2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0] {
        let (lo, hi) = (r0 - 0.5, r0 + 0.5);
        let area = PI * (hi * hi - lo * lo);
        let in_ring = |i: &usize| (lo..hi).contains(&p.pos[*i].truncate().length());
        let sigma: f64 = discs
            .iter()
            .filter(|i| in_ring(i))
            .map(|&i| p.mass[i])
            .sum::<f64>()
            / area;
        let vr: Vec<f64> = p
            .range(Species::Disc)
            .filter(|i| in_ring(i))
            .map(|i| {
                let x = p.pos[i].truncate();
                p.vel[i].truncate().dot(x / x.length())
            })
            .collect();
        let mean = vr.iter().sum::<f64>() / vr.len() as f64;
        let s_r = (vr.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vr.len() as f64).sqrt();
        let (_, k2) = model.omega2_kappa2(r0);
        let q = s_r * k2.sqrt() / (3.36 * G * sigma);
        println!(
            "R = {r0:4} kpc: σ_R {s_r:.1} km/s, Σ {:.3e} M☉/pc², Q {q:.3} ({} stars)",
            sigma * 1e4,
            vr.len()
        );
        worst = worst.max((q / gp.toomre_q - 1.0).abs());
    }
    assert!(worst < 0.10, "worst |Q − 1| {worst}");
}
