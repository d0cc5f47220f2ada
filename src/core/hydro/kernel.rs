//! The cubic-spline SPH kernel (seed eq. 3.13 normalised in 3D), GADGET-2's
//! convention: support radius h, W(r, h) = 8/(π h³) w(r/h) with
//! w(u) = 1 − 6u² + 6u³ for u < ½, 2(1 − u)³ for ½ ≤ u < 1, 0 beyond.

use std::f64::consts::PI;

/// Kernel normalisation 8/π (so that ∫ W dV = 1).
pub const NORM: f64 = 8.0 / PI;

/// W(r, h) [1/kpc³ for h in kpc].
#[inline]
pub fn w(r: f64, h: f64) -> f64 {
    let u = r / h;
    let h3 = h * h * h;
    if u < 0.5 {
        NORM / h3 * (1.0 - 6.0 * u * u + 6.0 * u * u * u)
    } else if u < 1.0 {
        let v = 1.0 - u;
        NORM / h3 * 2.0 * v * v * v
    } else {
        0.0
    }
}

/// ∂W/∂r at (r, h) [1/kpc⁴].
#[inline]
pub fn dw_dr(r: f64, h: f64) -> f64 {
    let u = r / h;
    let h4 = h * h * h * h;
    if u < 0.5 {
        NORM / h4 * (-12.0 * u + 18.0 * u * u)
    } else if u < 1.0 {
        let v = 1.0 - u;
        NORM / h4 * (-6.0 * v * v)
    } else {
        0.0
    }
}

/// ∂W/∂h at (r, h) [1/kpc⁴]: −(3 W + r ∂W/∂r) / h, from W = h⁻³ f(r/h).
#[inline]
pub fn dw_dh(r: f64, h: f64) -> f64 {
    -(3.0 * w(r, h) + r * dw_dr(r, h)) / h
}

/// The kernel's shape w(u) and its derivative w′(u) at u = r/h (W = 8/(π h³) w),
/// so that sums over neighbours multiply by the h-dependent factors once.
/// Both pieces are computed and one selected (no branch: in a neighbour sum
/// u < ½ is a coin toss the branch predictor loses).
#[inline]
pub fn shape(u: f64) -> (f64, f64) {
    let inner = (
        1.0 - 6.0 * u * u + 6.0 * u * u * u,
        -12.0 * u + 18.0 * u * u,
    );
    let v = (1.0 - u).max(0.0);
    let outer = (2.0 * v * v * v, -6.0 * v * v);
    if u < 0.5 {
        inner
    } else {
        outer
    }
}

/// ∂W/∂r / r at separation r [1/kpc⁵] (the factor of the separation vector in
/// ∇W), from r, 1/r and 1/h, so that pair loops need no division per kernel.
/// Branch-free, as [`shape`].
#[inline]
pub fn dw_dr_over_r(r: f64, inv_r: f64, inv_h: f64) -> f64 {
    let u = r * inv_h;
    let h2 = inv_h * inv_h;
    let h4 = h2 * h2;
    let v = (1.0 - u).max(0.0);
    let inner = NORM * h4 * inv_h * (-12.0 + 18.0 * u);
    let outer = NORM * h4 * (-6.0 * v * v) * inv_r;
    if u < 0.5 {
        inner
    } else {
        outer
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shape and its derivative give W, ∂W/∂r and ∂W/∂h with the factors
    /// of h taken out: W = N h⁻³ w(u), ∂W/∂r = N h⁻⁴ w′(u),
    /// ∂W/∂h = −N h⁻⁴ (3 w + u w′).
    #[test]
    fn shape_gives_w_and_its_derivatives() {
        let h: f64 = 0.7;
        for k in 0..300 {
            let r = k as f64 * 0.0025;
            let (s, ds) = shape(r / h);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
            assert!(close(NORM / h.powi(3) * s, w(r, h)), "{r}");
            assert!(close(NORM / h.powi(4) * ds, dw_dr(r, h)), "{r}");
            let dh = -NORM / h.powi(4) * (3.0 * s + r / h * ds);
            assert!(close(dh, dw_dh(r, h)), "{r}");
        }
    }

    /// The division-free form equals ∂W/∂r divided by r.
    #[test]
    fn dw_dr_over_r_matches_dw_dr() {
        for k in 1..200 {
            let r = k as f64 * 0.006;
            let h = 0.9;
            let a = dw_dr(r, h) / r;
            let b = dw_dr_over_r(r, 1.0 / r, 1.0 / h);
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1e-300), "{r}: {a} {b}");
        }
    }
}
