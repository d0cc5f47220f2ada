//! The KMT equilibrium molecular fraction (seed ch. 4 §4, eqs. 4.36–4.41;
//! Krumholz, McKee & Tumlinson 2008, 2009; McKee & Krumholz 2010):
//! f_H2 = 1 − (3/4) s / (1 + s/4) for s < 2 and 0 beyond, with
//! s = ln(1 + 0.6 χ + 0.01 χ²) / (0.6 τ_c) and the dust optical depth
//! τ_c = Σ σ_d / μ_H of the column Σ, σ_d = Z′ 1e-21 cm².

use crate::core::units::{HYDROGEN_MASS_FRACTION, PROTON_MASS_G};

/// Dust cross-section per H nucleus at solar metallicity [cm²] (eq. 4.40).
pub const SIGMA_D_SOLAR_CM2: f64 = 1e-21;

/// χ per unit of G0′/n_H in KMT08 (their eq. 9, with σ_d,−21 / R_−16.5 = 1 as
/// both scale with Z′): χ = 71 G0′ / (n_H / cm⁻³), G0′ the FUV field in units of
/// the Draine (1978) field.
pub const CHI_PER_G0_OVER_NH: f64 = 71.0;

/// The Draine (1978) interstellar FUV field, 6–13.6 eV [erg cm⁻² s⁻¹] (1.7 Habing).
pub const DRAINE_FIELD_ERG_CM2_S: f64 = 1.7 * 1.6e-3;

/// Mean mass per H nucleus μ_H [g].
pub fn mu_h_g() -> f64 {
    PROTON_MASS_G / HYDROGEN_MASS_FRACTION
}

/// The KMT parameter s for the scaled field χ and the dust optical depth τ_c
/// (eq. 4.37); infinite without dust.
pub fn s_parameter(chi: f64, tau_c: f64) -> f64 {
    let num = (1.0 + 0.6 * chi + 0.01 * chi * chi).ln();
    if tau_c > 0.0 {
        num / (0.6 * tau_c)
    } else {
        f64::INFINITY
    }
}

/// The molecular mass fraction of hydrogen (eq. 4.36), zero for s ≥ 2.
pub fn fraction_of_s(s: f64) -> f64 {
    if s < 2.0 {
        (1.0 - 0.75 * s / (1.0 + 0.25 * s)).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// f_H2 for the field χ and the dust optical depth τ_c.
pub fn fraction(chi: f64, tau_c: f64) -> f64 {
    fraction_of_s(s_parameter(chi, tau_c))
}

/// Dust optical depth of a gas column Σ [g cm⁻²] at metallicity Z′ (eq. 4.38).
pub fn tau_c(sigma_g_cm2: f64, z_prime: f64) -> f64 {
    sigma_g_cm2 * z_prime * SIGMA_D_SOLAR_CM2 / mu_h_g()
}

/// Z′ = (n_Fe/n_H) / (n_Fe/n_H)☉ of gas at [Fe/H] (eq. 4.41).
pub fn z_prime(feh: f64) -> f64 {
    10f64.powf(feh)
}

/// χ of gas at n_H [cm⁻³] in the FUV flux F [erg cm⁻² s⁻¹], times `scale`.
pub fn chi(flux_erg_cm2_s: f64, n_h: f64, scale: f64) -> f64 {
    if n_h <= 0.0 {
        return f64::INFINITY;
    }
    scale * CHI_PER_G0_OVER_NH * (flux_erg_cm2_s / DRAINE_FIELD_ERG_CM2_S) / n_h
}
