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
