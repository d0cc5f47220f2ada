//! The KMT molecular fraction (seed eqs. 4.36–4.38) against the reference
//! values of `../shared/data/kmt.md`, computed there from the published closed
//! form in the KMT09b convention (Z′ = 1, χ = 0.77 (1 + 3.1 Z′^0.365) = 3.157,
//! τ_c = 0.066 Σ / (M☉ pc⁻²)): zero at and below the threshold Σ = 13.85 M☉ pc⁻²
//! (s = 2), 0.2286 / 0.4375 / 0.6352 / 0.8058 at Σ = 20 / 30 / 50 / 100, 0.5 at
//! 34.61, and an atomic column saturating at 20.77 M☉ pc⁻². Those are 4-digit
//! values, so the tolerance is 2e-4 (5e-3 M☉ pc⁻² on the columns). The seed's own
//! τ_c = Σ σ_d / μ_H (σ_d = Z′ 1e-21 cm²) is checked against its definition.

use baryon::core::h2::kmt;
use baryon::core::units::{KPC_CM, MSUN_G};

fn f_kmt09(sigma: f64) -> f64 {
    let chi = 0.77 * (1.0 + 3.1f64);
    kmt::fraction(chi, 0.066 * sigma)
}

#[test]
fn kmt_fraction_vanishes_above_s_2_and_rises_with_column() {
    let chi: f64 = 0.77 * 4.1;
    assert!((chi - 3.157).abs() < 1e-3);
    // The threshold: s = 2 exactly at Σ = ln(1 + 0.6χ + 0.01χ²) / (0.6 · 0.066 · 2).
    let threshold = (1.0 + 0.6 * chi + 0.01 * chi * chi).ln() / (0.6 * 0.066 * 2.0);
    assert!((threshold - 13.85).abs() < 5e-3, "threshold {threshold}");
    assert_eq!(f_kmt09(threshold * 0.999), 0.0);
    assert_eq!(f_kmt09(1.0), 0.0);
    assert!(kmt::s_parameter(chi, 0.066 * threshold * 0.999) > 2.0);
    // Just above the threshold the closed form is continuous from 1 − 1.5/1.5 = 0.
    assert!(f_kmt09(threshold * 1.001) < 1e-3);
    for (sigma, want) in [
        (20.0, 0.2286),
        (30.0, 0.4375),
        (50.0, 0.6352),
        (100.0, 0.8058),
    ] {
        let f = f_kmt09(sigma);
        assert!(
            (f - want).abs() < 2e-4,
            "f_H2({sigma}) = {f}, reference {want}"
        );
    }
    assert!((f_kmt09(34.61) - 0.5).abs() < 2e-4);
    // Rises monotonically with the column, towards 1.
    let mut last = 0.0;
    for k in 0..400 {
        let sigma = 10f64.powf(1.0 + k as f64 * 0.01);
        let f = f_kmt09(sigma);
        assert!(f >= last, "not monotonic at Σ = {sigma}");
        last = f;
    }
    // The atomic column Σ (1 − f) saturates at 20.77 M☉ pc⁻².
    let hi = 1e7;
    assert!((hi * (1.0 - f_kmt09(hi)) - 20.77).abs() < 5e-3);
    // Falls with the field at a fixed column; no dust or no column: no H2.
    assert!(kmt::fraction(30.0, 0.066 * 50.0) < f_kmt09(50.0));
    assert_eq!(kmt::fraction(1.0, 0.0), 0.0);
    // No field: s = 0 and f = 1 whatever the (non-zero) column.
    assert_eq!(kmt::fraction(0.0, 1e-3), 1.0);
    // The seed's τ_c: Σ σ_d / μ_H with σ_d = Z′ 1e-21 cm², μ_H = m_p / X.
    let msun_pc2 = MSUN_G / (KPC_CM * 1e-3).powi(2);
    let tau_per_msun_pc2 = kmt::tau_c(msun_pc2, 1.0);
    let want = msun_pc2 * 1e-21 / kmt::mu_h_g();
    assert!((tau_per_msun_pc2 / want - 1.0).abs() < 1e-12);
    assert!((kmt::tau_c(msun_pc2, 0.1) / tau_per_msun_pc2 - 0.1).abs() < 1e-12);
    println!("seed convention: tau_c = {tau_per_msun_pc2:.4} Z' Σ/(M☉ pc⁻²) (KMT09: 0.066)");
}
