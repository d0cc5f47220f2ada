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

/// A collisional de-excitation rate coefficient γ_ul(T) [cm³ s⁻¹].
pub type Rate = fn(f64) -> f64;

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

fn t2(t: f64) -> f64 {
    t / 100.0
}

/// CII ²P₁/₂–²P₃/₂ (157.7 µm).
pub const CII: Ion = Ion {
    name: "CII",
    g: &[2.0, 4.0],
    e_k: &[0.0, 91.26],
    transitions: &[Transition {
        upper: 1,
        lower: 0,
        a: 2.29e-6,
        gamma_h: |t| 8e-10 * t2(t).powf(0.07),
        gamma_e: |t| 2.8e-7 * t2(t).powf(-0.5),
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
        gamma_h: |t| 8e-10 * t2(t).powf(-0.07),
        gamma_e: |t| 1.7e-6 * t2(t).powf(-0.5),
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
            gamma_h: |t| 9.2e-11 * t2(t).powf(0.67),
            gamma_e: |t| 5.12e-10 * t.powf(-0.075),
        },
        Transition {
            upper: 2,
            lower: 0,
            a: 1.34e-10,
            gamma_h: |t| 4.3e-11 * t2(t).powf(0.80),
            gamma_e: |t| 4.86e-10 * t.powf(-0.026),
        },
        Transition {
            upper: 2,
            lower: 1,
            a: 1.75e-5,
            gamma_h: |t| 1.1e-10 * t2(t).powf(0.44),
            gamma_e: |t| 1.08e-14 * t.powf(0.926),
        },
    ],
};

const FE_H: Rate = |_| 5e-10;
const FE_E: Rate = |t| 1e-5 * t.powf(-0.5);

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
            gamma_h: |_| 9.5e-10,
            gamma_e: |t| 1.8e-6 * t2(t).powf(-0.5),
        },
        Transition {
            upper: 2,
            lower: 1,
            a: 1.57e-3,
            gamma_h: |_| 4.7e-10,
            gamma_e: |t| 8.7e-7 * t2(t).powf(-0.5),
        },
        Transition {
            upper: 2,
            lower: 0,
            a: 1.50e-9,
            gamma_h: |_| 5.7e-10,
            gamma_e: |t| 1.8e-6 * t2(t).powf(-0.5),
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
        // rate[i][j]: probability per unit time of i → j.
        let mut rate = [[0.0f64; MAX_LEVELS]; MAX_LEVELS];
        for tr in self.transitions {
            let (u, l) = (tr.upper, tr.lower);
            let down = n_h * (tr.gamma_h)(t) + n_e * (tr.gamma_e)(t);
            let de = self.e_k[u] - self.e_k[l];
            rate[u][l] += down + tr.a;
            rate[l][u] += down * self.g[u] / self.g[l] * (-de / t).exp();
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
