//! Cooling by molecular hydrogen (seed ch. 4 §3.4, eq. 4.21): the Glover & Abel
//! (2008) low-density rates for collisions with H, H2 and He (their Table 8,
//! ortho:para = 3:1), combined with the Hollenbach & McKee (1979) LTE rate as
//! Λ = n_H2 Λ_LTE / (1 + Λ_LTE / Λ_{n→0}). Coefficients as listed in
//! `data/h2_glover_abel_2008.md` (Grackle's digits; the disputed 7th digits
//! change log Λ by < 1e-6 dex).

/// A polynomial in x = log10(T/1000 K) (the fits give log10 Λ).
fn poly(a: &[f64], x: f64) -> f64 {
    a.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// 10^x, as exp(x ln 10): no `pow` in the cooling's inner loop.
#[inline]
pub(crate) fn exp10(x: f64) -> f64 {
    (x * std::f64::consts::LN_10).exp()
}

const H_A: [f64; 6] = [
    -16.818342, 37.383713, 58.145166, 48.656103, 20.159831, 3.8479610,
];
const H_B: [f64; 6] = [
    -24.311209, 3.5692468, -11.332860, -27.850082, -21.328264, -4.2519023,
];
const H_C: [f64; 6] = [
    -24.311209, 4.6450521, -3.7209846, 5.9369081, -5.5108047, 1.5538288,
];
const H2: [f64; 6] = [
    -23.962112,
    2.09433740,
    -0.77151436,
    0.43693353,
    -0.14913216,
    -0.033638326,
];
const HE: [f64; 6] = [
    -23.689237,
    2.1892372,
    -0.81520438,
    0.29036281,
    -0.16596184,
    0.19191375,
];

/// The fits' range [K]; outside it the temperature is clamped (as Grackle does).
pub const T_RANGE: (f64, f64) = (10.0, 6000.0);

/// Low-density rate coefficients Λ_X(T) [erg cm³ s⁻¹] for X = H, H2, He.
pub fn low_density_coefficients(t: f64) -> (f64, f64, f64) {
    let t = t.clamp(T_RANGE.0, T_RANGE.1);
    let x = (t / 1000.0).log10();
    let h = if t < 100.0 {
        poly(&H_A, x)
    } else if t < 1000.0 {
        poly(&H_B, x)
    } else {
        poly(&H_C, x)
    };
    // The H2–H2 fit starts at 100 K; below it the 100 K value falls with the
    // Boltzmann factor of the lowest para transition, J = 2 → 0 (509.85 K).
    let h2 = if t < 100.0 {
        poly(&H2, -1.0) - 509.85 * (1.0 / t - 0.01) * std::f64::consts::LOG10_E
    } else {
        poly(&H2, x)
    };
    (exp10(h), exp10(h2), exp10(poly(&HE, x)))
}

/// The LTE cooling per H2 molecule [erg s⁻¹] (HM79 as written by Galli & Palla 1998).
pub fn lte_per_molecule(t: f64) -> f64 {
    let t3 = t.clamp(13.0, 1e5) / 1000.0;
    // t3^3.76 and t3^2.1 from one logarithm.
    let l = t3.ln();
    let rot = 9.5e-22 * (3.76 * l).exp() / (1.0 + 0.12 * (2.1 * l).exp())
        * (-(0.13 / t3).powi(3)).exp()
        + 3.0e-24 * (-0.51 / t3).exp();
    let vib = 6.7e-19 * (-5.86 / t3).exp() + 1.6e-18 * (-11.7 / t3).exp();
    rot + vib
}

/// Volume cooling rate of H2 [erg cm⁻³ s⁻¹] at T [K] with number densities
/// [cm⁻³] of atomic H, H2 and He (eq. 4.21).
pub fn lambda(t: f64, n_h: f64, n_h2: f64, n_he: f64) -> f64 {
    if n_h2 <= 0.0 {
        return 0.0;
    }
    let (a_h, a_h2, a_he) = low_density_coefficients(t);
    let low = n_h * a_h + n_h2 * a_h2 + n_he * a_he;
    let lte = lte_per_molecule(t);
    if low <= 0.0 {
        return 0.0;
    }
    n_h2 * lte / (1.0 + lte / low)
}
