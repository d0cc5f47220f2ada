//! The SPH cubic-spline kernel integrates to one, decreases monotonically to
//! zero at its support, and its derivatives are those of W.
//!
//! References: Simpson's rule on 20 000 intervals for ∫ 4π r² W dr (error
//! ~1e-13, tolerance 1e-10); central finite differences (step 1e-6 h, error
//! ~1e-10 relative away from the kinks at u = ½ and 1) for ∂W/∂r and ∂W/∂h,
//! tolerance 1e-6.

use baryon::core::hydro::kernel::{dw_dh, dw_dr, w};
use std::f64::consts::PI;

#[test]
fn kernel_is_normalised_and_monotonic() {
    for h in [0.1, 1.0, 3.7] {
        let n = 20_000;
        let dr = h / n as f64;
        let mut s = 0.0;
        for i in 0..=n {
            let r = i as f64 * dr;
            let c = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += c * 4.0 * PI * r * r * w(r, h);
        }
        let integral = s * dr / 3.0;
        assert!(
            (integral - 1.0).abs() < 1e-10,
            "h = {h}: ∫W dV = {integral}"
        );
        let mut last = f64::INFINITY;
        for i in 0..=1000 {
            let r = h * i as f64 / 1000.0;
            let v = w(r, h);
            assert!(v <= last && v >= 0.0, "not monotonic at r = {r}");
            last = v;
        }
        assert_eq!(w(h, h), 0.0);
        assert_eq!(w(1.5 * h, h), 0.0);
        for u in [0.1, 0.3, 0.45, 0.6, 0.8, 0.95] {
            let r = u * h;
            let e = 1e-6 * h;
            let fd_r = (w(r + e, h) - w(r - e, h)) / (2.0 * e);
            let fd_h = (w(r, h + e) - w(r, h - e)) / (2.0 * e);
            assert!(
                (dw_dr(r, h) - fd_r).abs() < 1e-6 * fd_r.abs().max(w(0.0, h) / h),
                "dW/dr at u = {u}"
            );
            assert!(
                (dw_dh(r, h) - fd_h).abs() < 1e-6 * fd_h.abs().max(w(0.0, h) / h),
                "dW/dh at u = {u}"
            );
        }
    }
}
