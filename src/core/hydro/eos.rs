//! The equation of state of the ideal gas in entropy form (seed eq. 3.31):
//! P = A ρ^γ, u = A ρ^(γ−1) / (γ − 1), with ρ^(γ−1) for γ = 5/3 by a hand cube
//! root. A leaf: the SPH solver, the cooling, the modules and the outputs all
//! convert through it.

/// ρ^(γ−1) (ρ in any unit): for γ = 5/3 the square of a cube root
/// ([`cube_root`], 2.4× faster than `powf` here: every gas particle's
/// pressure needs one each step), else `powf`.
#[inline]
pub fn rho_gamma_minus_one(gamma: f64, rho: f64) -> f64 {
    if gamma == 5.0 / 3.0 {
        let c = cube_root(rho);
        c * c
    } else {
        rho.powf(gamma - 1.0)
    }
}

/// Specific internal energy u = A ρ^(γ−1) / (γ − 1) [(km/s)²] of gas of entropy A at density ρ.
#[inline]
pub fn u_from_entropy(gamma: f64, entropy: f64, rho: f64) -> f64 {
    entropy * rho_gamma_minus_one(gamma, rho) / (gamma - 1.0)
}

/// Entropy A [internal units] of gas at density ρ with specific internal energy u.
#[inline]
pub fn entropy_from_u(gamma: f64, u: f64, rho: f64) -> f64 {
    (gamma - 1.0) * u / rho_gamma_minus_one(gamma, rho)
}

/// x^(1/3) to within 2 ulp for x in [1e-290, 1e290] (else `f64::cbrt`): an
/// exponent-thirding first guess and three Halley steps, each tripling the
/// correct digits; the same bits on every thread and machine.
#[inline]
pub fn cube_root(x: f64) -> f64 {
    if !(x > 1e-290 && x < 1e290) {
        return x.cbrt();
    }
    let mut y = f64::from_bits(x.to_bits() / 3 + 0x2A9F_7893_782D_A1CE);
    for _ in 0..3 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * x) / (2.0 * y3 + x);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand cube root against libm's over the whole range it serves
    /// (log-uniform samples), at the edges (libm's own result there), and
    /// ρ^(γ−1) against libm's cube root squared for γ = 5/3 (`powf` with the
    /// exponent 5/3 − 1 rounded to f64 is itself 2e-15 off at ρ = 1e-12) and
    /// `powf` for another γ.
    #[test]
    fn cube_root_matches_libm() {
        let mut worst: f64 = 0.0;
        for k in 0..200_001 {
            let x =
                10f64.powf(-290.0 + 580.0 * k as f64 / 200_000.0) * (1.0 + 0.37 * (k % 7) as f64);
            let (a, b) = (cube_root(x), x.cbrt());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst <= 4.5e-16, "worst relative difference {worst:e}");
        for x in [0.0, 1e-300, 5e-324, 1e300, f64::INFINITY] {
            assert_eq!(cube_root(x), x.cbrt());
        }
        assert!(cube_root(f64::NAN).is_nan());
        for rho in [1e-12, 3.7e-5, 0.02, 1.0, 41.0, 6e7] {
            let fast = rho_gamma_minus_one(5.0 / 3.0, rho);
            let slow = rho.cbrt() * rho.cbrt();
            assert!(
                ((fast - slow) / slow).abs() < 1e-15,
                "{rho}: {fast} vs {slow}"
            );
            assert_eq!(rho_gamma_minus_one(1.4, rho), rho.powf(1.4 - 1.0));
        }
    }
}
