//! HD cooling (seed eq. 4.27): the rigid-rotor LTE limit baryon computes
//! (B/k = 64.26 K, A_10 = 5.12e-8 s⁻¹ — the seed's Abgrall data are not
//! public) against an independent source, the Lipovka et al. (2005) fit at
//! n = 1e8 cm⁻³ (the top of its range, where it is thermalised): within 25%
//! from 100 to 1000 K (measured 0.83 at 100 K to 1.23 at 1000 K: above ~500 K
//! the fit exceeds the rigid rotor); the combined rate is linear in n_H at low
//! density (seed: n_H Λ(n = 1) below 1 cm⁻³), never above n_HD Λ_LTE, and off
//! unless switched on.

use baryon::core::cooling::hd::{collisional_per_molecule, lambda, lte_per_molecule, HD_PER_H2};
use baryon::core::cooling::seed::SeedCooling;

#[test]
fn hd_cooling_reaches_lte_at_high_density() {
    for t in [100.0, 200.0, 400.0, 700.0, 1000.0] {
        let ratio = collisional_per_molecule(t, 1e8) / lte_per_molecule(t);
        println!("T = {t}: Lipovka(1e8) / LTE = {ratio:.3}");
        assert!((ratio - 1.0).abs() < 0.25, "T {t}: {ratio}");
    }
    // Low density: proportional to n_H.
    let (a, b) = (lambda(300.0, 1e-3, 1e-3), lambda(300.0, 1e-2, 1e-2));
    assert!((b / a / 100.0 - 1.0).abs() < 1e-3, "{}", b / a);
    // Never above LTE.
    for n in [1e-2, 1.0, 1e4, 1e8, 1e12] {
        let l = lambda(500.0, n, n);
        assert!(l <= HD_PER_H2 * n * lte_per_molecule(500.0) * (1.0 + 1e-12));
    }
    // Off by default, on when asked.
    let (off, on) = (SeedCooling::new(), SeedCooling::with_hd(true));
    assert_eq!(off.lambda_hd(300.0, 1e3, 0.5), 0.0);
    assert!(on.lambda_hd(300.0, 1e3, 0.5) > 0.0);
}
