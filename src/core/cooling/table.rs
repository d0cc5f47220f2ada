//! The metal fine-structure cooling tabulated at start-up: the direct
//! level-population solutions cost microseconds per evaluation and the implicit
//! integration evaluates Λ tens of times per particle and step.
//!
//! Below 10^4 K the metal part of the seed's Λ is
//! Λ_met = n_H² Σ_ion 10^x_ion([Fe/H]) q_ion(T, n_H, x_HI), with q_ion the cooling
//! per ion over n_H under collisions with H atoms (n_HI = x_HI n_H, x_HI =
//! 1 − f_H2) and electrons (n_e = 1e-5 n_H). The metallicity enters only
//! through the abundances, exactly, so each ion has a table on three axes:
//! log T (10–10^4 K, 0.01 dex), log n_H (1e-6–1e7 cm⁻³, 0.1 dex) and log x_HI
//! (1e-6–1, 0.2 dex, plus x_HI = 0, reached linearly in x_HI below 1e-6 where the
//! electrons dominate), interpolated in log q. H2 and HD are cheap closed forms
//! and are evaluated directly; so is everything outside the table.

use super::h2::exp10;
use super::seed::{abundances, SeedCooling, ABUNDANCE_IONS, ELECTRON_FRACTION};
use rayon::prelude::*;
use std::sync::{Arc, OnceLock};

const LOG_T0: f64 = 1.0;
const LOG_T1: f64 = 4.0;
const DT: f64 = 0.01;
const LOG_N0: f64 = -6.0;
const LOG_N1: f64 = 7.0;
const DN: f64 = 0.1;
const LOG_X0: f64 = -6.0;
const DX: f64 = 0.2;
/// Slices in x_HI: slice 0 is x_HI = 0, slice s ≥ 1 is x_HI = 10^(LOG_X0 + (s−1) DX).
const NX: usize = 32;
const IONS: usize = 4;
/// log10 stored for a rate that is exactly zero.
const LOG_ZERO: f32 = -300.0;

/// The tabulated metal cooling below 10^4 K.
#[derive(Debug)]
pub struct CoolingTable {
    nt: usize,
    nn: usize,
    /// log10 q, indexed [((x * nn + n) * nt + t) * IONS + ion].
    log_q: Vec<f32>,
}

static TABLE: OnceLock<Arc<CoolingTable>> = OnceLock::new();

fn x_of_slice(s: usize) -> f64 {
    if s == 0 {
        0.0
    } else {
        10f64.powf(LOG_X0 + (s - 1) as f64 * DX)
    }
}

impl CoolingTable {
    /// The table, built once per process and shared.
    pub fn shared() -> Arc<CoolingTable> {
        TABLE.get_or_init(|| Arc::new(Self::build())).clone()
    }

    /// Tabulates the metal lines (in parallel; about a second on two cores).
    pub fn build() -> CoolingTable {
        let nt = ((LOG_T1 - LOG_T0) / DT).round() as usize + 1;
        let nn = ((LOG_N1 - LOG_N0) / DN).round() as usize + 1;
        debug_assert!((x_of_slice(NX - 1) - 1.0).abs() < 1e-9);
        let cells: Vec<[f32; IONS]> = (0..NX * nn * nt)
            .into_par_iter()
            .map(|k| {
                let t = 10f64.powf(LOG_T0 + (k % nt) as f64 * DT);
                let n_h = 10f64.powf(LOG_N0 + ((k / nt) % nn) as f64 * DN);
                let x = x_of_slice(k / (nt * nn));
                let n_e = ELECTRON_FRACTION * n_h;
                ABUNDANCE_IONS.map(|ion| {
                    let q = ion.cooling_per_ion(t, x * n_h, n_e) / n_h;
                    if q > 0.0 {
                        q.log10() as f32
                    } else {
                        LOG_ZERO
                    }
                })
            })
            .collect();
        CoolingTable {
            nt,
            nn,
            log_q: cells.into_iter().flatten().collect(),
        }
    }

    /// True when (T, n_H) is inside the table (which is below 10^4 K).
    pub fn covers(t: f64, n_h: f64) -> bool {
        (10f64.powf(LOG_T0)..1e4).contains(&t)
            && (10f64.powf(LOG_N0)..=10f64.powf(LOG_N1)).contains(&n_h)
    }

    /// Λ [erg cm⁻³ s⁻¹] at fixed (n_H [cm⁻³], f_H2, [Fe/H]) as a function of T
    /// [K]: the metal lines from the table where it covers, H2 and HD directly,
    /// and everything from `model` directly elsewhere.
    pub fn at_density<'a>(
        &'a self,
        model: &'a SeedCooling,
        n_h: f64,
        f_h2: f64,
        feh: f64,
    ) -> impl Fn(f64) -> f64 + 'a {
        let f_h2 = f_h2.clamp(0.0, 1.0);
        let xn = ((n_h.max(1e-300).log10() - LOG_N0) / DN).clamp(0.0, (self.nn - 1) as f64);
        let jn = (xn as usize).min(self.nn - 2);
        let wn = (xn - jn as f64) as f32;
        // The two x_HI slices and how they mix: in log q between tabulated
        // fractions, linearly in q between x_HI = 0 and the first of them.
        let x = 1.0 - f_h2;
        let x_min = x_of_slice(1);
        let (sx, wx, log_mix) = if x >= x_min {
            let v = ((x.log10() - LOG_X0) / DX).clamp(0.0, (NX - 2) as f64);
            let j = (v as usize).min(NX - 3);
            (j + 1, v - j as f64, true)
        } else {
            (0, x / x_min, false)
        };
        let ab = abundances(feh).map(exp10);
        let (nt, nn) = (self.nt, self.nn);
        let covered = (exp10(LOG_N0)..=exp10(LOG_N1)).contains(&n_h);
        let t_min = exp10(LOG_T0);
        move |t: f64| {
            if !covered || !(t_min..1e4).contains(&t) {
                return model.lambda(t, n_h, f_h2, feh);
            }
            let xt = (t.ln() * std::f64::consts::LOG10_E - LOG_T0) / DT;
            let it = (xt as usize).min(nt - 2);
            let wt = (xt - it as f64) as f32;
            let q = &self.log_q;
            let plane = |s: usize, c: usize| {
                let a = ((s * nn + jn) * nt + it) * IONS + c;
                let b = a + nt * IONS;
                let lo = q[a] + wt * (q[a + IONS] - q[a]);
                let hi = q[b] + wt * (q[b + IONS] - q[b]);
                (lo + wn * (hi - lo)) as f64
            };
            let mut metals = 0.0;
            for (c, abundance) in ab.iter().enumerate() {
                let (l0, l1) = (plane(sx, c), plane(sx + 1, c));
                let v = if log_mix {
                    exp10(l0 + wx * (l1 - l0))
                } else {
                    (1.0 - wx) * exp10(l0) + wx * exp10(l1)
                };
                metals += abundance * v;
            }
            metals * n_h * n_h + model.lambda_molecules(t, n_h, f_h2)
        }
    }
}
