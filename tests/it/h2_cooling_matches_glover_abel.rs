//! The H2 cooling follows Glover & Abel (2008) and its LTE limit: the
//! low-density coefficients and the LTE rate at 1000 K equal the regression
//! values of `data/h2_glover_abel_2008.md` (log Λ = −24.3112 for H, −23.9621
//! for H2, −23.6892 for He, −20.5572 for LTE, to 1e-4 dex); the H fit's
//! branches join at 1000 K and differ by the fits' own 0.038 dex at 100 K; and
//! eq. 4.21 goes to n_H2 Σ n_X Λ_X at low density (Λ ∝ n²) and to n_H2 Λ_LTE
//! at high density (Λ ∝ n), each within 1%.

use baryon::core::cooling::h2::{lambda, low_density_coefficients, lte_per_molecule};

#[test]
fn h2_cooling_matches_glover_abel() {
    let (h, h2, he) = low_density_coefficients(1000.0);
    for (got, want, name) in [
        (h, -24.3112, "H"),
        (h2, -23.9621, "H2"),
        (he, -23.6892, "He"),
    ] {
        assert!((got.log10() - want).abs() < 1e-4, "{name}: {}", got.log10());
    }
    assert!(
        (lte_per_molecule(1000.0).log10() + 20.5572).abs() < 1e-4,
        "{}",
        lte_per_molecule(1000.0).log10()
    );
    let just = |t: f64| low_density_coefficients(t).0.log10();
    assert!(
        (just(999.999999) - just(1000.0)).abs() < 1e-5,
        "branches join at 1000 K"
    );
    assert!(
        ((just(99.9999999) - just(100.0)).abs() - 0.038).abs() < 0.002,
        "the fits' jump at 100 K"
    );
    for t in [200.0, 1000.0, 5000.0] {
        let low = |n: f64| lambda(t, n, 0.1 * n, 0.08 * n) / (n * n);
        assert!(
            (low(1e-6) / low(1e-4) - 1.0).abs() < 0.01,
            "T {t}: n² at low density"
        );
        let high = |n: f64| lambda(t, n, 0.1 * n, 0.08 * n) / n;
        assert!(
            (high(1e12) / (0.1 * lte_per_molecule(t)) - 1.0).abs() < 0.01,
            "T {t}: LTE at high density"
        );
    }
    assert_eq!(lambda(500.0, 1.0, 0.0, 0.1), 0.0);
}
