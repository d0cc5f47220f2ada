//! Fine-structure level populations have the limits the theory gives:
//! - far above the critical densities (n_H = 1e14 cm⁻³) every ion's populations
//!   are the Boltzmann ones of eq. 4.12 (to 1e-6: the residual is A / (γ n));
//! - a two-level ion follows eq. 4.18 exactly, n₂/n₁ = (g₂/g₁) e^(−ΔE/kT) /
//!   (1 + A₂₁/(γ₂₁ n)), at densities across the critical one (eq. 4.19), where
//!   the ratio is half the Boltzmann one (to 1e-12, the solver's round-off);
//! - the cooling per ion grows as n at low density (Λ ∝ n², every excitation
//!   radiated: Λ/n equal to 1% at 1e-9 and 1e-6 of the lowest critical density)
//!   and saturates at high density (Λ ∝ n: Boltzmann populations times A ΔE,
//!   equal to 1% at 1e4 and 1e7 times the highest critical density).

use baryon::core::cooling::levels::{Ion, CII, FEII, OI, SIII};

const IONS: [&Ion; 4] = [&CII, &SIII, &OI, &FEII];

#[test]
fn level_populations_reach_boltzmann_at_high_density() {
    for ion in IONS {
        for t in [30.0, 100.0, 300.0, 1000.0, 8000.0] {
            let x = ion.populations(t, 1e14, 1e9);
            let b = ion.boltzmann(t);
            let sum: f64 = x.iter().sum();
            assert!(
                (sum - 1.0).abs() < 1e-12,
                "{}: populations sum to {sum}",
                ion.name
            );
            for i in 0..ion.g.len() {
                assert!(
                    (x[i] - b[i]).abs() < 1e-6 * b[0],
                    "{} T {t} level {i}: {} vs Boltzmann {}",
                    ion.name,
                    x[i],
                    b[i]
                );
            }
        }
    }
}

#[test]
fn two_level_populations_follow_the_critical_density_law() {
    for ion in [&CII, &SIII] {
        let tr = &ion.transitions[0];
        for t in [50.0, 500.0, 5000.0] {
            let n_crit = tr.a / tr.gamma_h.at(t);
            for f in [1e-3, 0.1, 1.0, 10.0, 1e3] {
                let n = f * n_crit;
                let x = ion.populations(t, n, 0.0);
                let de = ion.e_k[1] - ion.e_k[0];
                let expect =
                    ion.g[1] / ion.g[0] * (-de / t).exp() / (1.0 + tr.a / (tr.gamma_h.at(t) * n));
                let got = x[1] / x[0];
                assert!(
                    (got / expect - 1.0).abs() < 1e-12,
                    "{} T {t} n/n_crit {f}: {got} vs {expect}",
                    ion.name
                );
                if f == 1.0 {
                    let boltz = ion.g[1] / ion.g[0] * (-de / t).exp();
                    assert!((got / boltz - 0.5).abs() < 1e-12);
                }
            }
        }
    }
}

#[test]
fn cooling_scales_as_density_squared_then_density() {
    for ion in IONS {
        let t = 300.0;
        // The smallest critical density among the ion's radiative transitions.
        let n_crit = ion
            .transitions
            .iter()
            .filter(|tr| tr.a > 0.0)
            .map(|tr| tr.a / tr.gamma_h.at(t))
            .fold(f64::INFINITY, f64::min);
        let low = |n: f64| ion.cooling_per_ion(t, n, 0.0) / n;
        let (a, b) = (low(1e-6 * n_crit), low(1e-9 * n_crit));
        assert!(
            (a / b - 1.0).abs() < 0.01,
            "{}: Λ/n at low density {a} vs {b}",
            ion.name
        );
        let n_max = ion
            .transitions
            .iter()
            .filter(|tr| tr.a > 0.0)
            .map(|tr| tr.a / tr.gamma_h.at(t))
            .fold(0.0, f64::max);
        let hi = |n: f64| ion.cooling_per_ion(t, n, 0.0);
        let (c, d) = (hi(1e4 * n_max), hi(1e7 * n_max));
        assert!(
            (c / d - 1.0).abs() < 0.01,
            "{}: saturated Λ/ion {c} vs {d}",
            ion.name
        );
    }
}
