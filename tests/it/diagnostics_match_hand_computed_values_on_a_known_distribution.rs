//! The galaxy diagnostics on distributions whose answers are known by hand:
//! - a disc with Σ(θ) ∝ 1 + ε cos(2(θ − θ0)), sampled deterministically (angles
//!   from the exact inverse CDF on a regular grid), has C_2 = ε and, with the
//!   seed's φ_2 = arctan(a_2/b_2), φ_2 = π/2 − 2θ0, in every annulus, and
//!   C_4 = 0 — to 1e-3 (the grid's discreteness);
//! - a uniform disc of mass M and radius R has Σ = M/(πR²) in every annulus
//!   (the same grid, to 1e-3);
//! - on the 40 × 20 KS polar grid, a uniform gas disc (one particle per cell
//!   with the cell's share) gives Σ_gas = M/(πR²) in every cell and young stars
//!   of total mass m_* over a 10 Myr window Σ_SFR = m_*/(10 Myr · πR²), to
//!   1e-12; the Kennicutt (1998) relation at 10 M☉ pc⁻² is 2.5e-4 · 10^1.4.

use baryon::core::diagnostics::galaxy::{fourier_modes, kennicutt_1998, ks_grid, surface_density};
use glam::DVec3;
use std::f64::consts::PI;

/// A disc of n_r × n_t particles of equal mass: radii uniform in area, angles
/// with density ∝ 1 + ε cos(2(θ − θ0)).
fn disc(n_r: usize, n_t: usize, radius: f64, eps: f64, theta0: f64) -> (Vec<DVec3>, Vec<f64>) {
    let cdf =
        |t: f64| (t + 0.5 * eps * ((2.0 * (t - theta0)).sin() + (2.0 * theta0).sin())) / (2.0 * PI);
    let mut pos = Vec::new();
    for i in 0..n_r {
        let r = radius * ((i as f64 + 0.5) / n_r as f64).sqrt();
        for j in 0..n_t {
            let u = (j as f64 + 0.5) / n_t as f64;
            // Invert the CDF by bisection.
            let (mut lo, mut hi) = (0.0, 2.0 * PI);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if cdf(mid) < u {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let t = 0.5 * (lo + hi);
            pos.push(DVec3::new(r * t.cos(), r * t.sin(), 0.0));
        }
    }
    let n = pos.len();
    (pos, vec![1.0 / n as f64; n])
}

#[test]
fn diagnostics_match_hand_computed_values_on_a_known_distribution() {
    let (eps, theta0) = (0.3, 0.4);
    let (pos, mass) = disc(200, 2000, 10.0, eps, theta0);
    let edges: Vec<f64> = (0..=5).map(|k| 2.0 * k as f64).collect();
    for m2 in fourier_modes(&pos, &mass, DVec3::ZERO, &edges, 2) {
        assert!((m2.amplitude - eps).abs() < 1e-3, "C_2 {}", m2.amplitude);
        assert!(
            (m2.phase - (PI / 2.0 - 2.0 * theta0)).abs() < 1e-3,
            "phase {}",
            m2.phase
        );
    }
    for m4 in fourier_modes(&pos, &mass, DVec3::ZERO, &edges, 4) {
        assert!(m4.amplitude < 1e-3, "C_4 {}", m4.amplitude);
    }
    let (upos, umass) = disc(200, 500, 10.0, 0.0, 0.0);
    let want = 1.0 / (PI * 100.0);
    for s in surface_density(&upos, &umass, DVec3::ZERO, &edges) {
        assert!((s / want - 1.0).abs() < 1e-3, "Σ {s} vs {want}");
    }
    // KS grid: a uniform disc of gas (1e10 M☉ over 10 kpc) and of young stars
    // (1e6 M☉), one particle at the middle of each of the 40 × 20 cells carrying
    // the cell's share of the mass.
    let (mut kpos, mut kgas, mut kstar) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..40 {
        let (r0, r1) = (i as f64 * 0.25, (i + 1) as f64 * 0.25);
        let share = (r1 * r1 - r0 * r0) / 100.0 / 20.0;
        let r = (0.5 * (r0 * r0 + r1 * r1)).sqrt();
        for j in 0..20 {
            let t = -PI + (j as f64 + 0.5) * 2.0 * PI / 20.0;
            kpos.push(DVec3::new(r * t.cos(), r * t.sin(), 0.0));
            kgas.push(share);
            kstar.push(1e-4 * share);
        }
    }
    let cells = ks_grid(
        (&kpos, &kgas),
        (&kpos, &kstar),
        DVec3::ZERO,
        40,
        20,
        10.0,
        10.0,
    );
    assert_eq!(cells.len(), 800);
    let sigma_gas = 1e10 / (PI * 100.0 * 1e6);
    let sigma_sfr = 1e6 / 1e7 / (PI * 100.0);
    for c in &cells {
        assert!((c.sigma_gas / sigma_gas - 1.0).abs() < 1e-12, "{c:?}");
        assert!((c.sigma_sfr / sigma_sfr - 1.0).abs() < 1e-12, "{c:?}");
    }
    assert!((kennicutt_1998(10.0) - 2.5e-4 * 10f64.powf(1.4)).abs() < 1e-15);
}

/// z_1/2, the height where the density falls to half its mid-plane value, on
/// layers sampled exactly (|z| at the quantiles (k + ½)/n of the analytic
/// cumulative mass): sech²(z/z0) gives z0 arccosh(√2), exp(−z/h) gives h ln 2.
#[test]
fn half_density_height_matches_analytic_layers() {
    use baryon::core::diagnostics::galaxy::half_density_height;
    let n = 20_000;
    let q = |k: usize| (k as f64 + 0.5) / n as f64;
    let m = vec![1.0; n];
    let z0 = 0.3;
    let sech2: Vec<f64> = (0..n).map(|k| z0 * q(k).atanh()).collect();
    let want = z0 * 2f64.sqrt().acosh();
    let got = half_density_height(&sech2, &m).unwrap();
    println!("sech²: z_1/2 = {got:.5} vs {want:.5}");
    assert!((got / want - 1.0).abs() < 0.02, "sech²: {got} vs {want}");
    let h = 0.2;
    let expo: Vec<f64> = (0..n).map(|k| -h * (1.0 - q(k)).ln()).collect();
    let want = h * 2f64.ln();
    let got = half_density_height(&expo, &m).unwrap();
    println!("exponential: z_1/2 = {got:.5} vs {want:.5}");
    assert!((got / want - 1.0).abs() < 0.05, "exp: {got} vs {want}");
    assert_eq!(half_density_height(&expo[..19], &m[..19]), None);
}
