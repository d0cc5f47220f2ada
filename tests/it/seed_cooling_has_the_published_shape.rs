//! The seed's total cooling function (eq. 4.28) has the shape of seed figs. 4.8
//! and 4.14 at n_H = 1 cm⁻³: at solar metallicity the metal lines dominate H2
//! cooling at low temperature even with 10% of the hydrogen in H2 (by more
//! than 100× at 100 K and 2× at 500 K), while from ~10^3 K that small H2
//! fraction takes over (seed: it "can significantly increase the cooling
//! between 10^3 K and 10^4 K"): more than 10× at 10^3.5 K at solar metallicity
//! and more than 100× between 10^3 and 10^4 K at [Fe/H] = −3; the metal
//! lines scale with metallicity as the abundances of table 3.2 (10× per dex
//! for [Fe/H] ≤ −1, where only the scale changes); above 10^4 K the rate is the
//! SD93 one and H2 contributes nothing.

use baryon::core::cooling::seed::{abundances, SeedCooling};

#[test]
fn seed_cooling_has_the_published_shape() {
    let c = SeedCooling::new();
    let h2 = |t: f64| c.lambda_h2(t, 1.0, 0.1);
    let met = |t: f64, feh: f64, f: f64| c.lambda_metals(t, 1.0, f, feh);
    assert!(met(100.0, 0.0, 0.1) > 100.0 * h2(100.0));
    assert!(met(500.0, 0.0, 0.1) > 2.0 * h2(500.0));
    let t = 10f64.powf(3.5);
    assert!(c.lambda(t, 1.0, 0.1, 0.0) > 10.0 * c.lambda(t, 1.0, 0.0, 0.0));
    for lt in [3.0, 3.25, 3.5, 3.75, 3.95] {
        let t = 10f64.powf(lt);
        let with = c.lambda(t, 1.0, 0.1, -3.0);
        let without = c.lambda(t, 1.0, 0.0, -3.0);
        assert!(with > 100.0 * without, "log T {lt}: ×{}", with / without);
    }
    for t in [50.0, 300.0, 3000.0] {
        let r = met(t, -1.0, 0.0) / met(t, -2.0, 0.0);
        assert!((r / 10.0 - 1.0).abs() < 1e-9, "T {t}: ×{r} per dex");
    }
    // Table 3.2 itself: solar at 0, primordial ratios at −1.
    let a = abundances(0.0);
    assert_eq!(a, [-3.44, -3.07, -4.45, -4.33]);
    let p = abundances(-1.0);
    for (x, want) in p.iter().zip([-4.44, -3.57, -5.05, -5.33]) {
        assert!((x - want).abs() < 1e-12);
    }
    for t in [1e4, 1e5, 1e7] {
        assert_eq!(c.lambda_h2(t, 1.0, 0.5), 0.0);
        assert_eq!(
            c.lambda(t, 2.0, 0.0, 0.0),
            4.0 * c.sd93.lambda_over_nh2(t, 0.0)
        );
    }
}
