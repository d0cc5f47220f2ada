//! Internal unit system and physical constants, in one place.
//!
//! Internal units are GADGET's galactic ones: length in kpc, mass in 1e10 M☉,
//! velocity in km/s. Time then comes out in kpc/(km/s) ≈ 0.978 Gyr, and
//! G = 43007.1 kpc (km/s)² / (1e10 M☉). Every quantity inside the core is in these
//! units unless its name says otherwise (`*_myr`, `*_cgs`, `*_msun`, ...).

/// Gravitational constant [kpc (km/s)² / 1e10 M☉] (GADGET-2's value).
pub const G: f64 = 43007.1;

/// One kiloparsec [cm].
pub const KPC_CM: f64 = 3.085678e21;
/// One kilometre per second [cm/s].
pub const KMS_CM_S: f64 = 1.0e5;
/// One solar mass [g].
pub const MSUN_G: f64 = 1.989e33;
/// Internal mass unit [M☉] (masses in the core are in 1e10 M☉).
pub const MASS_UNIT_MSUN: f64 = 1.0e10;
/// Internal mass unit, 1e10 M☉ [g].
pub const MASS_UNIT_G: f64 = MASS_UNIT_MSUN * MSUN_G;
/// Adiabatic index of a monatomic ideal gas: the default γ (dimensionless).
pub const GAMMA_MONATOMIC: f64 = 5.0 / 3.0;
/// Internal time unit, kpc/(km/s) [s].
pub const TIME_UNIT_S: f64 = KPC_CM / KMS_CM_S;
/// One year [s] (Julian).
pub const YEAR_S: f64 = 3.15576e7;
/// One megayear [s].
pub const MYR_S: f64 = 1.0e6 * YEAR_S;
/// Internal time unit [Myr] (≈ 977.8).
pub const TIME_UNIT_MYR: f64 = TIME_UNIT_S / MYR_S;
/// Internal density unit, 1e10 M☉/kpc³ [g/cm³].
pub const DENSITY_UNIT_CGS: f64 = MASS_UNIT_G / (KPC_CM * KPC_CM * KPC_CM);
/// Internal specific energy unit, (km/s)² [erg/g].
pub const ENERGY_PER_MASS_UNIT_CGS: f64 = KMS_CM_S * KMS_CM_S;
/// Internal energy unit, 1e10 M☉ (km/s)² [erg].
pub const ENERGY_UNIT_ERG: f64 = MASS_UNIT_G * ENERGY_PER_MASS_UNIT_CGS;

/// Boltzmann constant [erg/K].
pub const BOLTZMANN_CGS: f64 = 1.380_649e-16;
/// Proton mass [g].
pub const PROTON_MASS_G: f64 = 1.672_621_92e-24;
/// Gravitational constant [cm³ g⁻¹ s⁻²].
pub const G_CGS: f64 = 6.674_30e-8;

/// Hydrogen mass fraction X of primordial gas.
pub const HYDROGEN_MASS_FRACTION: f64 = 0.76;
/// Mean molecular weight of neutral atomic primordial gas, 4 / (1 + 3X).
pub const MU_NEUTRAL: f64 = 4.0 / (1.0 + 3.0 * HYDROGEN_MASS_FRACTION);
/// Mean molecular weight of fully ionised primordial gas, 4 / (3 + 5X).
pub const MU_IONISED: f64 = 4.0 / (3.0 + 5.0 * HYDROGEN_MASS_FRACTION);

/// Hydrogen number density [cm⁻³] of gas at internal density ρ.
#[inline]
pub fn n_h_cm3(rho: f64) -> f64 {
    HYDROGEN_MASS_FRACTION * rho * DENSITY_UNIT_CGS / PROTON_MASS_G
}

/// Mean molecular weight of quasi-neutral gas whose hydrogen has a mass
/// fraction f_H2 in H2 (seed eq. 4.34 with n_e ≈ 0): 4 / (1 + (3 − 2 f_H2) X).
#[inline]
pub fn mu_neutral(f_h2: f64) -> f64 {
    4.0 / (1.0 + (3.0 - 2.0 * f_h2.clamp(0.0, 1.0)) * HYDROGEN_MASS_FRACTION)
}

/// Temperature [K] of atomic gas with specific internal energy u [(km/s)²] and
/// index γ: neutral below 1e4 K, ionised above, and 1e4 K in between (the
/// energies for which neither weight gives a consistent temperature, where
/// hydrogen ionises; seed §3.7).
pub fn temperature_k(u: f64, gamma: f64) -> f64 {
    temperature_k_h2(u, gamma, 0.0)
}

/// [`temperature_k`] for gas with an H2 mass fraction f_H2 (eqs. 4.33–4.35): the
/// neutral weight includes the molecules; above 1e4 K the gas is ionised, no H2.
pub fn temperature_k_h2(u: f64, gamma: f64, f_h2: f64) -> f64 {
    let t =
        |mu: f64| (gamma - 1.0) * mu * PROTON_MASS_G * u * ENERGY_PER_MASS_UNIT_CGS / BOLTZMANN_CGS;
    let neutral = t(mu_neutral(f_h2));
    if neutral < 1e4 {
        return neutral;
    }
    t(MU_IONISED).max(1e4)
}

/// Internal density of gas with hydrogen number density n_H [cm⁻³] (inverse of [`n_h_cm3`]).
#[inline]
pub fn rho_of_n_h(n_h: f64) -> f64 {
    n_h * PROTON_MASS_G / HYDROGEN_MASS_FRACTION / DENSITY_UNIT_CGS
}

/// Specific energy [(km/s)²] of atomic gas at temperature T [K], neutral below
/// 10^4 K and ionised above (inverse of [`temperature_k`] off the plateau).
pub fn u_of_temperature(t: f64, gamma: f64) -> f64 {
    let mu = if t < 1e4 { MU_NEUTRAL } else { MU_IONISED };
    BOLTZMANN_CGS * t / ((gamma - 1.0) * mu * PROTON_MASS_G) / ENERGY_PER_MASS_UNIT_CGS
}

/// Converts a time in Myr to internal units.
#[inline]
pub fn myr_to_internal(t_myr: f64) -> f64 {
    t_myr / TIME_UNIT_MYR
}

/// Converts an internal time to Myr.
#[inline]
pub fn internal_to_myr(t: f64) -> f64 {
    t * TIME_UNIT_MYR
}

#[cfg(test)]
mod tests {
    use super::*;

    /// G in internal units is GADGET's: its G_cgs = 6.672e-8 converted to kpc, km/s,
    /// 1e10 M☉ to 1e-5; CODATA's 6.6743e-8 differs by 3.4e-4, below 5e-4.
    #[test]
    fn internal_g_matches_cgs_value() {
        let convert = |g_cgs: f64| g_cgs * MASS_UNIT_G / (KPC_CM * KMS_CM_S * KMS_CM_S);
        assert!(
            (convert(6.672e-8) / G - 1.0).abs() < 1e-5,
            "{}",
            convert(6.672e-8)
        );
        assert!(
            (convert(G_CGS) / G - 1.0).abs() < 5e-4,
            "{}",
            convert(G_CGS)
        );
    }

    /// 1e4 K is continuous from both sides of the ionisation plateau, and 100 K of
    /// neutral gas is u = 3 k T / (2 μ m_p) by hand.
    #[test]
    fn temperature_has_the_ionisation_plateau() {
        let g = 5.0 / 3.0;
        let u100 = 1.5 * BOLTZMANN_CGS * 100.0 / (MU_NEUTRAL * PROTON_MASS_G) / 1e10;
        assert!((temperature_k(u100, g) / 100.0 - 1.0).abs() < 1e-12);
        let u_n = 1.5 * BOLTZMANN_CGS * 1e4 / (MU_NEUTRAL * PROTON_MASS_G) / 1e10;
        let u_i = 1.5 * BOLTZMANN_CGS * 1e4 / (MU_IONISED * PROTON_MASS_G) / 1e10;
        assert!((temperature_k(0.999 * u_n, g) / 1e4 - 1.0).abs() < 2e-3);
        assert_eq!(temperature_k(0.5 * (u_n + u_i), g), 1e4);
        assert!((temperature_k(1.001 * u_i, g) / 1e4 - 1.0).abs() < 2e-3);
    }

    /// Eq. 4.34: μ is 4/(1 + 3X) for atomic and 4/(1 + X) for molecular gas, so
    /// the energy floor of 100 K atomic gas is 100 (1 + 3X)/(1 + X) = 186.4 K for
    /// fully molecular gas, the seed's ~186 K (ch. 5 §3).
    #[test]
    fn molecular_gas_is_heavier() {
        assert!((mu_neutral(0.0) - MU_NEUTRAL).abs() < 1e-15);
        assert!((mu_neutral(1.0) - 4.0 / (1.0 + HYDROGEN_MASS_FRACTION)).abs() < 1e-15);
        let g = 5.0 / 3.0;
        let u100 = 1.5 * BOLTZMANN_CGS * 100.0 / (MU_NEUTRAL * PROTON_MASS_G) / 1e10;
        let t_mol = temperature_k_h2(u100, g, 1.0);
        assert!((t_mol - 186.36).abs() < 0.01, "{t_mol}");
    }

    /// The time unit is 0.9778 Gyr to four figures.
    #[test]
    fn time_unit_is_about_978_myr() {
        assert!((TIME_UNIT_MYR - 977.8).abs() < 0.2, "{TIME_UNIT_MYR}");
        assert!((internal_to_myr(myr_to_internal(12.5)) - 12.5).abs() < 1e-12);
    }
}
