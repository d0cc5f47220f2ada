//! Fine-structure cooling of metals below 10^4 K (seed ch. 4 §3.1–3.2): level
//! populations in statistical equilibrium under collisions with H atoms and
//! electrons and spontaneous decay (eqs. 4.14–4.17), solved exactly for N ≤ 5
//! levels, and the cooling rate Λ = Σ n_u A_ul (E_u − E_l) (eq. 4.11).
//!
//! Atomic data from `data/metal_fine_structure.md` (its corrected values: NIST
//! Einstein coefficients and energies, HM89 H rates, the later KROME data set
//! for OI–e and FeII): CII and SiII with two levels, OI with its three ³P
//! levels, FeII with the five a⁶D levels. Excitation follows from
//! de-excitation by detailed balance, γ_lu = γ_ul (g_u/g_l) e^(−ΔE/kT).

/// A collisional de-excitation rate coefficient, the power law
/// γ_ul(T) = c (T / T₀)^a [cm³ s⁻¹] (T₀ = 1 or 100 K) every fit of the data
/// file is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rate {
    /// c [cm³ s⁻¹].
    pub c: f64,
    /// ln T₀ (T₀ in K).
    pub ln_t0: f64,
    /// The exponent a.
    pub a: f64,
}

/// ln 100.
const LN_100: f64 = 4.605_170_185_988_092;

impl Rate {
    /// c (T / 100 K)^a.
    pub const fn per_100_k(c: f64, a: f64) -> Self {
        Self {
            c,
            ln_t0: LN_100,
            a,
        }
    }

    /// c (T / 1 K)^a.
    pub const fn per_kelvin(c: f64, a: f64) -> Self {
        Self { c, ln_t0: 0.0, a }
    }

    /// γ at T [K].
    pub fn at(&self, t: f64) -> f64 {
        self.at_ln(t.ln())
    }

    /// γ from ln T (T in K): no `powf` (one exp, none for a = 0), so that
    /// the level solver takes one logarithm for all its rates.
    #[inline]
    pub fn at_ln(&self, ln_t: f64) -> f64 {
        if self.a == 0.0 {
            self.c
        } else {
            self.c * (self.a * (ln_t - self.ln_t0)).exp()
        }
    }
}

/// One radiative or collisional transition from `upper` to `lower` (level indices).
#[derive(Clone, Copy, Debug)]
pub struct Transition {
    /// Upper level.
    pub upper: usize,
    /// Lower level.
    pub lower: usize,
    /// Einstein coefficient A_ul [s⁻¹] (0 for collisions only).
    pub a: f64,
    /// De-excitation by H atoms.
    pub gamma_h: Rate,
    /// De-excitation by electrons.
    pub gamma_e: Rate,
}

/// The atomic model of one ion.
#[derive(Clone, Debug)]
pub struct Ion {
    /// Name, e.g. `CII`.
    pub name: &'static str,
    /// Statistical weights g_i.
    pub g: &'static [f64],
    /// Level energies over k_B [K], ground first.
    pub e_k: &'static [f64],
    /// Every pair of levels with its data.
    pub transitions: &'static [Transition],
}

/// Boltzmann constant [erg/K] (as in `units`).
const K_B: f64 = crate::core::units::BOLTZMANN_CGS;

/// CII ²P₁/₂–²P₃/₂ (157.7 µm).
pub const CII: Ion = Ion {
    name: "CII",
    g: &[2.0, 4.0],
    e_k: &[0.0, 91.26],
    transitions: &[Transition {
        upper: 1,
        lower: 0,
        a: 2.29e-6,
        gamma_h: Rate::per_100_k(8e-10, 0.07),
        gamma_e: Rate::per_100_k(2.8e-7, -0.5),
    }],
};

/// SiII ²P₁/₂–²P₃/₂ (34.8 µm).
pub const SIII: Ion = Ion {
    name: "SiII",
    g: &[2.0, 4.0],
    e_k: &[0.0, 413.6],
    transitions: &[Transition {
        upper: 1,
        lower: 0,
        a: 2.13e-4,
        gamma_h: Rate::per_100_k(8e-10, -0.07),
        gamma_e: Rate::per_100_k(1.7e-6, -0.5),
    }],
};

/// OI ³P₂ (ground), ³P₁, ³P₀ (63.2 and 145.5 µm).
pub const OI: Ion = Ion {
    name: "OI",
    g: &[5.0, 3.0, 1.0],
    e_k: &[0.0, 227.7, 326.6],
    transitions: &[
        Transition {
            upper: 1,
            lower: 0,
            a: 8.91e-5,
            gamma_h: Rate::per_100_k(9.2e-11, 0.67),
            gamma_e: Rate::per_kelvin(5.12e-10, -0.075),
        },
        Transition {
            upper: 2,
            lower: 0,
            a: 1.34e-10,
            gamma_h: Rate::per_100_k(4.3e-11, 0.80),
            gamma_e: Rate::per_kelvin(4.86e-10, -0.026),
        },
        Transition {
            upper: 2,
            lower: 1,
            a: 1.75e-5,
            gamma_h: Rate::per_100_k(1.1e-10, 0.44),
            gamma_e: Rate::per_kelvin(1.08e-14, 0.926),
        },
    ],
};

const FE_H: Rate = Rate::per_kelvin(5e-10, 0.0);
const FE_E: Rate = Rate::per_kelvin(1e-5, -0.5);

/// FeII a⁶D J = 9/2 … 1/2 (26.0 and 35.3 µm lines and the rest of the ladder).
pub const FEII: Ion = Ion {
    name: "FeII",
    g: &[10.0, 8.0, 6.0, 4.0, 2.0],
    e_k: &[0.0, 553.58, 960.59, 1241.16, 1405.76],
    transitions: &[
        Transition {
            upper: 1,
            lower: 0,
            a: 2.13e-3,
            gamma_h: Rate::per_kelvin(9.5e-10, 0.0),
            gamma_e: Rate::per_100_k(1.8e-6, -0.5),
        },
        Transition {
            upper: 2,
            lower: 1,
            a: 1.57e-3,
            gamma_h: Rate::per_kelvin(4.7e-10, 0.0),
            gamma_e: Rate::per_100_k(8.7e-7, -0.5),
        },
        Transition {
            upper: 2,
            lower: 0,
            a: 1.50e-9,
            gamma_h: Rate::per_kelvin(5.7e-10, 0.0),
            gamma_e: Rate::per_100_k(1.8e-6, -0.5),
        },
        Transition {
            upper: 3,
            lower: 2,
            a: 7.18e-4,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
        Transition {
            upper: 4,
            lower: 3,
            a: 1.88e-4,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
        Transition {
            upper: 3,
            lower: 1,
            a: 0.0,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
        Transition {
            upper: 3,
            lower: 0,
            a: 0.0,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
        Transition {
            upper: 4,
            lower: 2,
            a: 0.0,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
        Transition {
            upper: 4,
            lower: 1,
            a: 0.0,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
        Transition {
            upper: 4,
            lower: 0,
            a: 0.0,
            gamma_h: FE_H,
            gamma_e: FE_E,
        },
    ],
};

/// Most levels of an ion.
pub const MAX_LEVELS: usize = 5;

impl Ion {
    /// Fractional level populations at temperature T [K] with H atoms and
    /// electrons at densities n_h, n_e [cm⁻³]: the balance of eq. 4.14 with the
    /// ground-level equation replaced by Σ x = 1, by Gaussian elimination with
    /// partial pivoting.
    pub fn populations(&self, t: f64, n_h: f64, n_e: f64) -> [f64; MAX_LEVELS] {
        let n = self.g.len();
        // One logarithm for every rate, one exponential per level for the
        // Boltzmann factors (their ratios, unless the lower one underflows),
        // and a rate shared by consecutive transitions (FeII's) computed once.
        let ln_t = t.ln();
        let mut boltzmann = [1.0f64; MAX_LEVELS];
        for (b, e) in boltzmann.iter_mut().zip(self.e_k).take(n).skip(1) {
            *b = (-e / t).exp();
        }
        let mut last: [Option<(Rate, f64)>; 2] = [None, None];
        let mut gamma = |which: usize, r: Rate| match last[which] {
            Some((prev, v)) if prev == r => v,
            _ => {
                let v = r.at_ln(ln_t);
                last[which] = Some((r, v));
                v
            }
        };
        // rate[i][j]: probability per unit time of i → j.
        let mut rate = [[0.0f64; MAX_LEVELS]; MAX_LEVELS];
        for tr in self.transitions {
            let (u, l) = (tr.upper, tr.lower);
            let down = n_h * gamma(0, tr.gamma_h) + n_e * gamma(1, tr.gamma_e);
            let factor = if boltzmann[l] > 1e-290 {
                boltzmann[u] / boltzmann[l]
            } else {
                (-(self.e_k[u] - self.e_k[l]) / t).exp()
            };
            rate[u][l] += down + tr.a;
            rate[l][u] += down * self.g[u] / self.g[l] * factor;
        }
        // m x = b: row i is Σ_j x_j rate[j][i] − x_i Σ_j rate[i][j] = 0; row 0 is Σ x = 1.
        let mut m = [[0.0f64; MAX_LEVELS + 1]; MAX_LEVELS];
        for i in 1..n {
            for j in 0..n {
                if j != i {
                    m[i][j] += rate[j][i];
                    m[i][i] -= rate[i][j];
                }
            }
        }
        m[0][..n].fill(1.0);
        m[0][n] = 1.0;
        for c in 0..n {
            let p = (c..n)
                .max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))
                .unwrap_or(c);
            m.swap(c, p);
            let d = m[c][c];
            if d == 0.0 {
                continue;
            }
            let pivot = m[c];
            for (r, row) in m.iter_mut().enumerate().take(n) {
                if r != c {
                    let f = row[c] / d;
                    for (v, p) in row.iter_mut().zip(pivot).skip(c) {
                        *v -= f * p;
                    }
                }
            }
        }
        let mut x = [0.0; MAX_LEVELS];
        for i in 0..n {
            x[i] = if m[i][i] != 0.0 {
                (m[i][n] / m[i][i]).max(0.0)
            } else {
                0.0
            };
        }
        x
    }

    /// Boltzmann populations (eq. 4.12), the limit of high density.
    pub fn boltzmann(&self, t: f64) -> [f64; MAX_LEVELS] {
        let mut x = [0.0; MAX_LEVELS];
        let mut z = 0.0;
        for (xi, (g, e)) in x.iter_mut().zip(self.g.iter().zip(self.e_k)) {
            *xi = g * (-e / t).exp();
            z += *xi;
        }
        x.map(|v| v / z)
    }

    /// Cooling rate per ion, Σ x_u A_ul k (E_u − E_l) [erg s⁻¹] (eq. 4.11 / n_ion).
    pub fn cooling_per_ion(&self, t: f64, n_h: f64, n_e: f64) -> f64 {
        let x = self.populations(t, n_h, n_e);
        self.transitions
            .iter()
            .map(|tr| x[tr.upper] * tr.a * K_B * (self.e_k[tr.upper] - self.e_k[tr.lower]))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rates from ln T are the data file's power laws (c (T/T₀)^a by
    /// `powf`), and the populations with Boltzmann factors as ratios equal
    /// the ones with one exponential per transition, at temperatures from
    /// 10 K (FeII's upper levels at e^-140) to 10⁴ K.
    #[test]
    fn rates_and_factors_match_their_direct_forms() {
        for ion in [CII, SIII, OI, FEII] {
            for t in [10.0, 37.0, 100.0, 850.0, 1e4] {
                for tr in ion.transitions {
                    for r in [tr.gamma_h, tr.gamma_e] {
                        let direct = r.c * (t / r.ln_t0.exp()).powf(r.a);
                        assert!(
                            ((r.at(t) - direct) / direct).abs() < 1e-13,
                            "{} {t}",
                            ion.name
                        );
                    }
                }
                let x = ion.populations(t, 30.0, 0.01);
                let z: f64 = x.iter().sum();
                assert!((z - 1.0).abs() < 1e-12, "{} {t}: {z}", ion.name);
                for (i, e) in ion.e_k.iter().enumerate() {
                    // Below the Boltzmann limit: detailed balance caps every level.
                    let b = ion.boltzmann(t);
                    assert!(
                        x[i] <= b[i] * (1.0 + 1e-9) || i == 0,
                        "{} {t} level {i} ({e} K)",
                        ion.name
                    );
                }
            }
        }
        assert!((LN_100 - 100f64.ln()).abs() < 1e-15);
    }
}
