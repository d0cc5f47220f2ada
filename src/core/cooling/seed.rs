//! The seed's total cooling function (ch. 4 §3, eq. 4.28): Λ = Λ_H2 + Λ_met,
//! with Λ_met from the SD93 CIE tables at T ≥ 10^4 K (no H2 there) and, below,
//! from the fine-structure lines of CII, SiII, OI and FeII excited by atomic H
//! and by electrons at n_e/n_H = 1e-5, with the abundances of seed table 3.2:
//! solar ratios for [Fe/H] ≥ 0, primordial ones for [Fe/H] ≤ −1, interpolated
//! (in log) between, each scaled by 10^[Fe/H].

use super::levels::{Ion, CII, FEII, OI, SIII};
use super::sd93::Sd93;
use super::{h2, hd};
use crate::core::units::HYDROGEN_MASS_FRACTION;

/// Electron fraction n_e / n_H of the cold, quasi-neutral gas.
pub const ELECTRON_FRACTION: f64 = 1e-5;

/// log10(n_X / n_H) of C, O, Si, Fe: (solar, primordial), seed table 3.2.
const ABUNDANCES: [(&Ion, f64, f64); 4] = [
    (&CII, -3.44, -3.44),
    (&OI, -3.07, -2.57),
    (&SIII, -4.45, -4.05),
    (&FEII, -4.33, -4.33),
];

/// The four coolant ions, in the order of [`abundances`].
pub const ABUNDANCE_IONS: [&Ion; 4] = [&CII, &OI, &SIII, &FEII];

/// log10(n_X / n_H) of the four coolants at [Fe/H] = `feh`, in the order C, O, Si, Fe.
pub fn abundances(feh: f64) -> [f64; 4] {
    let w = (-feh).clamp(0.0, 1.0); // 0: solar ratios, 1: primordial ratios
    ABUNDANCES.map(|(_, solar, prim)| feh + solar + w * (prim - solar))
}

/// The cooling function of the seed.
#[derive(Clone, Debug)]
pub struct SeedCooling {
    /// The SD93 tables.
    pub sd93: Sd93,
    /// Whether HD cooling (eq. 4.27, x_HD = 1e-5 x_H2) is included.
    pub hd: bool,
}

impl SeedCooling {
    /// Loads the tables (HD off, as in the seed's runs).
    pub fn new() -> Self {
        Self::with_hd(false)
    }

    /// Loads the tables, with HD cooling when `hd`.
    pub fn with_hd(hd: bool) -> Self {
        Self {
            sd93: Sd93::load().expect("the shipped SD93 tables parse"),
            hd,
        }
    }

    /// Metal (and, above 10^4 K, H and He) cooling [erg cm⁻³ s⁻¹] at T [K], H
    /// nuclei density n_H [cm⁻³], H2 mass fraction of hydrogen f_H2 and [Fe/H].
    pub fn lambda_metals(&self, t: f64, n_h: f64, f_h2: f64, feh: f64) -> f64 {
        if t >= 1e4 {
            return n_h * n_h * self.sd93.lambda_over_nh2(t, feh);
        }
        let n_hi = n_h * (1.0 - f_h2).max(0.0);
        let n_e = ELECTRON_FRACTION * n_h;
        abundances(feh)
            .iter()
            .zip(ABUNDANCES)
            .map(|(&log_x, (ion, _, _))| {
                n_h * 10f64.powf(log_x) * ion.cooling_per_ion(t, n_hi, n_e)
            })
            .sum()
    }

    /// H2 cooling [erg cm⁻³ s⁻¹] (none at or above 10^4 K, where the seed assumes no H2).
    pub fn lambda_h2(&self, t: f64, n_h: f64, f_h2: f64) -> f64 {
        self.lambda_h2_at(t, t.ln(), n_h, f_h2)
    }

    /// [`SeedCooling::lambda_h2`] with `ln_t` = ln T already taken.
    pub fn lambda_h2_at(&self, t: f64, ln_t: f64, n_h: f64, f_h2: f64) -> f64 {
        if t >= 1e4 || f_h2 <= 0.0 {
            return 0.0;
        }
        let n_h2 = 0.5 * f_h2 * n_h;
        let n_hi = (1.0 - f_h2).max(0.0) * n_h;
        let n_he = n_h * (1.0 - HYDROGEN_MASS_FRACTION) / (4.0 * HYDROGEN_MASS_FRACTION);
        h2::lambda_at(t, ln_t, n_hi, n_h2, n_he)
    }

    /// HD cooling [erg cm⁻³ s⁻¹] (zero unless switched on; none at or above 10^4 K).
    pub fn lambda_hd(&self, t: f64, n_h: f64, f_h2: f64) -> f64 {
        if !self.hd || t >= 1e4 || f_h2 <= 0.0 {
            return 0.0;
        }
        hd::lambda(t, (1.0 - f_h2).max(0.0) * n_h, 0.5 * f_h2 * n_h)
    }

    /// Molecular cooling, H2 plus HD when on [erg cm⁻³ s⁻¹].
    pub fn lambda_molecules(&self, t: f64, n_h: f64, f_h2: f64) -> f64 {
        self.lambda_molecules_at(t, t.ln(), n_h, f_h2)
    }

    /// [`SeedCooling::lambda_molecules`] with `ln_t` = ln T already taken.
    pub fn lambda_molecules_at(&self, t: f64, ln_t: f64, n_h: f64, f_h2: f64) -> f64 {
        self.lambda_h2_at(t, ln_t, n_h, f_h2) + self.lambda_hd(t, n_h, f_h2)
    }

    /// Total volume cooling rate Λ = Λ_H2 (+ Λ_HD) + Λ_met (eq. 4.28) [erg cm⁻³ s⁻¹].
    pub fn lambda(&self, t: f64, n_h: f64, f_h2: f64, feh: f64) -> f64 {
        self.lambda_metals(t, n_h, f_h2, feh) + self.lambda_molecules(t, n_h, f_h2)
    }
}

impl Default for SeedCooling {
    fn default() -> Self {
        Self::new()
    }
}
