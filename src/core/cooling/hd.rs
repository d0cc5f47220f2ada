//! HD cooling (seed ch. 4 §3.5, eq. 4.27): Λ_HD = n_HD Λ_LTE / (1 + Λ_LTE / Λ_n→0)
//! per unit volume, with the collisional rate per molecule Λ_n→0 of Lipovka et
//! al. (2005) (H collisions, dipole transitions; proportional to n_H below
//! 1 cm⁻³ as in the seed) and the LTE limit of the rigid-rotor dipole ladder
//! (`data/hd/README.md`: the seed's Abgrall level data are not public).

use crate::core::units::BOLTZMANN_CGS;

/// Lipovka et al. (2005) eq. 5: c[i][j] multiplies (log T)^i (log n)^j.
const LIPOVKA: [[f64; 5]; 5] = [
    [-42.57688, 0.92433, 0.54962, -0.07676, 0.00275],
    [21.93385, 0.77952, -1.06447, 0.11864, -0.00366],
    [-10.19097, -0.54263, 0.62343, -0.07366, 0.002514],
    [2.19906, 0.11711, -0.13768, 0.01759, -0.000666317],
    [-0.17334, -0.00835, 0.0106, -0.001482, 0.000061926],
];

/// Rotational constant of HD over k_B [K] (E_J = B J(J+1)).
const B_K: f64 = 64.26;
/// Einstein coefficient of J = 1 → 0 [s⁻¹] (Abgrall et al. 1982).
const A_10: f64 = 5.12e-8;
/// HD abundance relative to H2 (seed: x_HD = 1e-5 x_H2).
pub const HD_PER_H2: f64 = 1e-5;

/// Lipovka's collisional cooling per HD molecule [erg s⁻¹] at T [K] and H density
/// n_H [cm⁻³]: the fit inside its range (T clamped to 100–2000 K, n to ≤ 1e8),
/// n_H Λ(T, 1) below n_H = 1.
pub fn collisional_per_molecule(t: f64, n_h: f64) -> f64 {
    if n_h <= 0.0 {
        return 0.0;
    }
    let lt = t.clamp(100.0, 2000.0).log10();
    let ln = n_h.clamp(1.0, 1e8).log10();
    let mut log_l = 0.0;
    let mut ti = 1.0;
    for row in &LIPOVKA {
        let poly = row.iter().rev().fold(0.0, |acc, &c| acc * ln + c);
        log_l += ti * poly;
        ti *= lt;
    }
    let l = 10f64.powf(log_l);
    if n_h < 1.0 {
        n_h * l
    } else {
        l
    }
}

/// LTE cooling per HD molecule [erg s⁻¹] at T [K]: Σ_J f_J A_J,J−1 ΔE_J over a
/// Boltzmann population of the rigid-rotor levels.
pub fn lte_per_molecule(t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let (mut z, mut sum) = (1.0, 0.0);
    for j in 1..40u32 {
        let jf = j as f64;
        let e = B_K * jf * (jf + 1.0);
        let w = (2.0 * jf + 1.0) * (-e / t).exp();
        if w < 1e-30 * z {
            break;
        }
        z += w;
        let a = A_10 * 3.0 * jf.powi(4) / (2.0 * jf + 1.0);
        sum += w * a * 2.0 * B_K * jf * BOLTZMANN_CGS;
    }
    sum / z
}

/// HD volume cooling rate [erg cm⁻³ s⁻¹] (eq. 4.27) for H atoms at n_HI and
/// H2 molecules at n_H2 [cm⁻³], with n_HD = [`HD_PER_H2`] n_H2.
pub fn lambda(t: f64, n_hi: f64, n_h2: f64) -> f64 {
    let n_hd = HD_PER_H2 * n_h2;
    if n_hd <= 0.0 || t <= 0.0 {
        return 0.0;
    }
    let lte = lte_per_molecule(t);
    let low = collisional_per_molecule(t, n_hi);
    if low <= 0.0 {
        return 0.0;
    }
    n_hd * lte / (1.0 + lte / low)
}
