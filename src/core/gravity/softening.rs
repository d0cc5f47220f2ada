//! Cubic-spline gravitational softening (seed eq. 3.13), as in GADGET-2.
//!
//! The point mass is replaced by the density m·(8/π h³)·W(r/h) with W the spline of
//! eq. 3.13; the force and potential are exactly Newtonian beyond r = h. The
//! Plummer-equivalent softening is ε = h / 2.8 (seed ch. 3 §2.2.2).

/// Ratio h/ε between the spline support and the Plummer-equivalent softening.
pub const SPLINE_SUPPORT_PER_EPSILON: f64 = 2.8;

/// The spline support h [kpc] for a Plummer-equivalent softening ε [kpc].
#[inline]
pub fn support_for_epsilon(epsilon: f64) -> f64 {
    SPLINE_SUPPORT_PER_EPSILON * epsilon
}

/// Softened force and potential factors of a unit point mass at distance r:
/// returns `(g, p)` such that the acceleration is −G m g(r) **r** and the
/// potential −G m p(r); beyond h these are 1/r³ and 1/r.
#[inline]
pub fn spline_factors(r: f64, h: f64) -> (f64, f64) {
    if r >= h {
        let rinv = 1.0 / r;
        return (rinv * rinv * rinv, rinv);
    }
    let hinv = 1.0 / h;
    let h3inv = hinv * hinv * hinv;
    let u = r * hinv;
    let u2 = u * u;
    if u < 0.5 {
        let g = h3inv * (32.0 / 3.0 + u2 * (32.0 * u - 192.0 / 5.0));
        let p = -hinv * (-14.0 / 5.0 + u2 * (16.0 / 3.0 + u2 * (32.0 / 5.0 * u - 48.0 / 5.0)));
        (g, p)
    } else {
        let g = h3inv
            * (64.0 / 3.0 - 48.0 * u + 192.0 / 5.0 * u2
                - 32.0 / 3.0 * u2 * u
                - 1.0 / 15.0 / (u2 * u));
        let p = -hinv
            * (-16.0 / 5.0
                + 1.0 / 15.0 / u
                + u2 * (32.0 / 3.0 + u * (-16.0 + u * (48.0 / 5.0 - 32.0 / 15.0 * u))));
        (g, p)
    }
}

/// f32 version of [`spline_factors`] for the vectorised list kernels; written
/// branch-free (both pieces evaluated, one selected) so that loops vectorise.
#[inline(always)]
pub fn spline_factors_f32(r2: f32, h: f32, hinv: f32) -> (f32, f32) {
    let rinv = 1.0 / r2.sqrt();
    let r = r2 * rinv;
    let u = r * hinv;
    let u2 = u * u;
    let h3inv = hinv * hinv * hinv;
    let g_in = h3inv * (32.0 / 3.0 + u2 * (32.0 * u - 192.0 / 5.0));
    let p_in = -hinv * (-14.0 / 5.0 + u2 * (16.0 / 3.0 + u2 * (32.0 / 5.0 * u - 48.0 / 5.0)));
    let u3inv = rinv * rinv * rinv * h * h * h;
    let g_mid = h3inv
        * (64.0 / 3.0 - 48.0 * u + 192.0 / 5.0 * u2 - 32.0 / 3.0 * u2 * u - 1.0 / 15.0 * u3inv);
    let p_mid = -hinv
        * (-16.0 / 5.0
            + 1.0 / 15.0 * (rinv * h)
            + u2 * (32.0 / 3.0 + u * (-16.0 + u * (48.0 / 5.0 - 32.0 / 15.0 * u))));
    let g_out = rinv * rinv * rinv;
    let p_out = rinv;
    let g = if u < 0.5 {
        g_in
    } else if u < 1.0 {
        g_mid
    } else {
        g_out
    };
    let p = if u < 0.5 {
        p_in
    } else if u < 1.0 {
        p_mid
    } else {
        p_out
    };
    (g, p)
}

/// The softened potential's higher radial factors of a unit point mass at
/// distance r, for a softened multipole: returns `(p2, p3)` such that the
/// Hessian of the potential factor p (the potential is −G m p) is
/// ∂ᵢ∂ⱼp = −g δᵢⱼ + p2 xᵢxⱼ, with p2 = −g′/r and p3 = p2′/r (g the force
/// factor of [`spline_factors`]); beyond h these are 3/r⁵ and −15/r⁷.
#[inline]
pub fn spline_hessian_factors(r: f64, h: f64) -> (f64, f64) {
    if r >= h {
        let rinv = 1.0 / r;
        let rinv5 = rinv.powi(5);
        return (3.0 * rinv5, -15.0 * rinv5 * rinv * rinv);
    }
    let hinv = 1.0 / h;
    let h5inv = hinv.powi(5);
    let h7inv = h5inv * hinv * hinv;
    let u = r * hinv;
    if u < 0.5 {
        (h5inv * (384.0 / 5.0 - 96.0 * u), -96.0 * h7inv / u)
    } else {
        let ui = 1.0 / u;
        (
            h5inv * (48.0 * ui - 384.0 / 5.0 + 32.0 * u - 0.2 * ui.powi(5)),
            h7inv * (-48.0 * ui.powi(3) + 32.0 * ui + ui.powi(7)),
        )
    }
}

/// f32 version of [`spline_hessian_factors`] from r², 1/r and 1/h, branch-free
/// (every piece evaluated, one selected) so that the list loops vectorise.
#[inline(always)]
pub fn spline_hessian_factors_f32(r2: f32, rinv: f32, h: f32, hinv: f32) -> (f32, f32) {
    let u = r2 * rinv * hinv;
    let ui = h * rinv;
    let (ui2, hinv2) = (ui * ui, hinv * hinv);
    let ui3 = ui * ui2;
    let ui5 = ui3 * ui2;
    let h5inv = hinv2 * hinv2 * hinv;
    let h7inv = h5inv * hinv2;
    let p2_in = h5inv * (384.0 / 5.0 - 96.0 * u);
    let p3_in = -96.0 * h7inv * ui;
    let p2_mid = h5inv * (48.0 * ui - 384.0 / 5.0 + 32.0 * u - 0.2 * ui5);
    let p3_mid = h7inv * (-48.0 * ui3 + 32.0 * ui + ui5 * ui2);
    let rinv2 = rinv * rinv;
    let rinv5 = rinv2 * rinv2 * rinv;
    let (p2_out, p3_out) = (3.0 * rinv5, -15.0 * rinv5 * rinv2);
    if u < 0.5 {
        (p2_in, p3_in)
    } else if u < 1.0 {
        (p2_mid, p3_mid)
    } else {
        (p2_out, p3_out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// p2 = −g′/r and p3 = p2′/r against central differences of the force
    /// factor on every piece of the spline and beyond it; the f32 version
    /// matches the f64 one.
    #[test]
    fn hessian_factors_are_the_derivatives_of_the_force_factor() {
        let h = 0.6;
        let d = 1e-5;
        for k in 1..60 {
            let r = 0.025 * k as f64 * h;
            if ((r / h) - 0.5).abs() < 2.0 * d || ((r / h) - 1.0).abs() < 2.0 * d {
                continue;
            }
            let g = |r: f64| spline_factors(r, h).0;
            let p2 = |r: f64| spline_hessian_factors(r, h).0;
            let (a2, a3) = spline_hessian_factors(r, h);
            let n2 = -(g(r + d) - g(r - d)) / (2.0 * d) / r;
            let n3 = (p2(r + d) - p2(r - d)) / (2.0 * d) / r;
            assert!(
                (a2 - n2).abs() < 1e-6 * a2.abs().max(1.0),
                "r {r}: p2 {a2} vs {n2}"
            );
            assert!(
                (a3 - n3).abs() < 1e-5 * a3.abs().max(1.0),
                "r {r}: p3 {a3} vs {n3}"
            );
            let (f2, f3) = spline_hessian_factors_f32(
                (r * r) as f32,
                (1.0 / r) as f32,
                h as f32,
                (1.0 / h) as f32,
            );
            assert!(
                ((f2 as f64) - a2).abs() < 1e-4 * a2.abs(),
                "r {r}: {f2} vs {a2}"
            );
            assert!(
                ((f3 as f64) - a3).abs() < 1e-4 * a3.abs(),
                "r {r}: {f3} vs {a3}"
            );
        }
    }
}
