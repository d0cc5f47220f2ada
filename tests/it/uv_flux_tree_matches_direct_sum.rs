//! The FUV flux of young stars summed through their tree (monopoles of
//! luminosity, accepted when size/distance < θ) against the direct sum over
//! every star, at gas positions inside and around a clumpy population of
//! sources with a spread of luminosities. A monopole about the centre of light
//! has no dipole error; its quadrupole-order error goes as θ², measured at
//! θ = 0.5 as 1.6% rms and 8% worst: held below 2% and 10%. At the default
//! θ = 0.3 it must be below 0.6% rms and 3% worst, and shrink as θ²
//! (within a factor 1.5) from 0.5 to 0.25.

use baryon::core::h2::uv::Sources;
use glam::DVec3;
use rand::{Rng, SeedableRng};

fn errors(theta: f64) -> (f64, f64) {
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(11);
    // Sources in 20 clusters of 100 stars each, 50 pc across, in a 10 kpc disc.
    let mut pos = Vec::new();
    let mut lum = Vec::new();
    for _ in 0..20 {
        let c = DVec3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            0.0,
        );
        for _ in 0..100 {
            let d = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            pos.push(c + d * 0.05);
            lum.push(1e38 * 10f64.powf(rng.random_range(0.0..2.0)));
        }
    }
    let s = Sources::new(&pos, &lum, theta);
    assert_eq!(s.len(), 2000);
    assert!((s.total() / lum.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let (mut sum2, mut worst) = (0.0f64, 0.0f64);
    let n = 2000;
    for _ in 0..n {
        let x = DVec3::new(
            rng.random_range(-7.0..7.0),
            rng.random_range(-7.0..7.0),
            rng.random_range(-0.5..0.5),
        );
        let eps = 0.02;
        let e = s.flux_at(x, eps) / s.flux_direct(x, eps) - 1.0;
        sum2 += e * e;
        worst = worst.max(e.abs());
    }
    ((sum2 / n as f64).sqrt(), worst)
}

#[test]
fn uv_flux_tree_matches_direct_sum() {
    let (rms, worst) = errors(0.5);
    let (rms_def, worst_def) = errors(0.3);
    let (rms_fine, worst_fine) = errors(0.25);
    println!("θ = 0.5: rms {rms:.2e}, worst {worst:.2e}; 0.3: rms {rms_def:.2e}, worst {worst_def:.2e}; 0.25: rms {rms_fine:.2e}, worst {worst_fine:.2e}");
    assert!(rms < 2e-2 && worst < 0.1);
    assert!(rms_def < 6e-3 && worst_def < 3e-2);
    let ratio = rms / rms_fine;
    assert!(
        ratio > 4.0 / 1.5 && ratio < 4.0 * 1.5,
        "rms ratio {ratio} for θ halved"
    );
    // Exact when the tree is opened everywhere.
    let (rms0, _) = errors(1e-6);
    assert!(rms0 < 1e-12, "{rms0}");
}
