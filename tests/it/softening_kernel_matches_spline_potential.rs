//! The softened force and potential are those of the spline density of eq. 3.13.
//!
//! Reference: the mass profile M(<r) = ∫ 4π s² (8/π h³) W(s/h) ds and the potential
//! φ(r) = −[M(<r)/r + 4π ∫_r^h ρ s ds] of that density, integrated numerically by
//! Simpson's rule on 20 000 intervals (error ~1e-12, far below the 1e-9 tolerance).
//! Beyond h both must be exactly Newtonian (to rounding, 1e-14). The f32 kernel used
//! by the tree walk must agree with the f64 one to 2e-5: its outer piece sums terms
//! of ~20/h³ into results down to ~1/h³ near u = 1, so f32 rounding (6e-8) is
//! amplified up to ~100×.

use baryon::core::gravity::softening::{spline_factors, spline_factors_f32};
use std::f64::consts::PI;

fn w(u: f64) -> f64 {
    if u < 0.5 {
        1.0 - 6.0 * u * u + 6.0 * u * u * u
    } else if u < 1.0 {
        2.0 * (1.0 - u).powi(3)
    } else {
        0.0
    }
}

fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let hs = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        let x = a + i as f64 * hs;
        s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(x);
    }
    s * hs / 3.0
}

#[test]
fn softening_kernel_matches_spline_potential() {
    let h = 0.7;
    let rho = |s: f64| 8.0 / (PI * h * h * h) * w(s / h);
    // The kernel W of eq. 3.13 is written with W(1/2) continuous; its 3D form as
    // used by GADGET is 2(1-u)^3 on [1/2, 1): check that the normalisation is 1.
    let total = simpson(|s| 4.0 * PI * s * s * rho(s), 0.0, h, 20_000);
    assert!((total - 1.0).abs() < 1e-10, "kernel mass {total}");
    let mut worst: f64 = 0.0;
    for k in 1..200 {
        let r = k as f64 * 0.006;
        let (g, p) = spline_factors(r, h);
        let m_in = simpson(|s| 4.0 * PI * s * s * rho(s), 0.0, r.min(h), 20_000);
        let outer = if r < h {
            simpson(|s| 4.0 * PI * s * rho(s), r, h, 20_000)
        } else {
            0.0
        };
        let force = m_in / (r * r);
        let pot = m_in / r + outer;
        assert!(
            ((g * r) / force - 1.0).abs() < 1e-9,
            "force at r = {r}: {} vs {force}",
            g * r
        );
        assert!(
            (p / pot - 1.0).abs() < 1e-9,
            "potential at r = {r}: {p} vs {pot}"
        );
        if r >= h {
            assert!((g * r * r * r - 1.0).abs() < 1e-14 && (p * r - 1.0).abs() < 1e-14);
        }
        let (g32, p32) = spline_factors_f32((r * r) as f32, h as f32, 1.0 / h as f32);
        worst = worst
            .max((g32 as f64 / g - 1.0).abs())
            .max((p32 as f64 / p - 1.0).abs());
        assert!(
            (g32 as f64 / g - 1.0).abs() < 2e-5,
            "f32 force at {r}: {g32} vs {g}"
        );
        assert!(
            (p32 as f64 / p - 1.0).abs() < 2e-5,
            "f32 potential at {r}: {p32} vs {p}"
        );
    }
    println!("largest f32/f64 kernel difference: {worst:.2e}");
    // At the centre the potential is finite: 2.8/h (GADGET's -2.8 m/h).
    assert!((spline_factors(0.0, h).1 - 2.8 / h).abs() < 1e-12);
}
