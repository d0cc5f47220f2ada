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
#[derive(Debug, PartialEq)]
pub struct CoolingTable {
    nt: usize,
    nn: usize,
    /// log10 q, indexed [((x * nn + n) * nt + t) * IONS + ion].
    log_q: Vec<f32>,
}

static TABLE: OnceLock<Arc<CoolingTable>> = OnceLock::new();
static STORE: OnceLock<Box<dyn TableStore>> = OnceLock::new();

/// Where tables are kept between processes, so that a run, a resume or a
/// test does not spend a second tabulating the same function again. The I/O
/// layer provides one ([`set_store`]); without it every process builds its own.
pub trait TableStore: Send + Sync {
    /// The cells kept under `fingerprint`, if there are any.
    fn load(&self, fingerprint: u64) -> Option<Vec<f32>>;
    /// Keeps `cells` under `fingerprint` (failures are the store's to report).
    fn save(&self, fingerprint: u64, cells: &[f32]);
}

/// Sets the process's table store; false when one was already set.
pub fn set_store(store: Box<dyn TableStore>) -> bool {
    STORE.set(store).is_ok()
}

/// Layout version of the stored cells; bump it when their order changes.
const FORMAT: u64 = 1;
/// Cells computed at every start and compared bit for bit with a stored
/// table (about a millisecond).
const PROBES: usize = 1024;
/// The sources the cells depend on: an edit to any of them is a new table.
const SOURCES: [&str; 4] = [
    include_str!("table.rs"),
    include_str!("levels.rs"),
    include_str!("seed.rs"),
    include_str!("../units.rs"),
];

fn x_of_slice(s: usize) -> f64 {
    if s == 0 {
        0.0
    } else {
        10f64.powf(LOG_X0 + (s - 1) as f64 * DX)
    }
}

impl CoolingTable {
    /// The table, made once per process and shared: from the store when it
    /// holds this table ([`set_store`]), else built (and then stored).
    pub fn shared() -> Arc<CoolingTable> {
        TABLE
            .get_or_init(|| {
                Arc::new(match STORE.get() {
                    Some(store) => Self::from_store(&**store),
                    None => Self::build(),
                })
            })
            .clone()
    }

    /// Points in log T and log n_H.
    fn dims() -> (usize, usize) {
        let nt = ((LOG_T1 - LOG_T0) / DT).round() as usize + 1;
        let nn = ((LOG_N1 - LOG_N0) / DN).round() as usize + 1;
        (nt, nn)
    }

    /// log10 q of each ion at cell `k` (the index of [`CoolingTable::log_q`] over `IONS`).
    fn cell(k: usize, nt: usize, nn: usize) -> [f32; IONS] {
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
    }

    /// Tabulates the metal lines (in parallel; about a second on two cores).
    pub fn build() -> CoolingTable {
        let (nt, nn) = Self::dims();
        debug_assert!((x_of_slice(NX - 1) - 1.0).abs() < 1e-9);
        let cells: Vec<[f32; IONS]> = (0..NX * nn * nt)
            .into_par_iter()
            .map(|k| Self::cell(k, nt, nn))
            .collect();
        CoolingTable {
            nt,
            nn,
            log_q: cells.into_iter().flatten().collect(),
        }
    }

    /// The cells checked against a stored table: spread over the whole
    /// table by a fixed hash, with their values.
    fn probes() -> Vec<(usize, [f32; IONS])> {
        let (nt, nn) = Self::dims();
        let n = NX * nn * nt;
        (0..PROBES as u64)
            .map(|i| {
                let k = (crate::core::mix::mix64(i ^ 0x636f_6f6c) % n as u64) as usize;
                (k, Self::cell(k, nt, nn))
            })
            .collect()
    }

    /// The key of this build's table in a store: its layout, the text of the
    /// sources it is computed from, and the values of the probe cells.
    pub fn fingerprint() -> u64 {
        Self::fingerprint_of(&Self::probes())
    }

    fn fingerprint_of(probes: &[(usize, [f32; IONS])]) -> u64 {
        use crate::core::mix::mix64;
        let (nt, nn) = Self::dims();
        let mut h = mix64(FORMAT ^ ((nt as u64) << 16) ^ ((nn as u64) << 32) ^ ((NX as u64) << 48));
        for src in SOURCES {
            h = mix64(h ^ crate::core::mix::fnv1a(src.bytes()));
        }
        for (k, v) in probes {
            h = mix64(h ^ *k as u64);
            for q in v {
                h = mix64(h ^ q.to_bits() as u64);
            }
        }
        h
    }

    /// The table from `store` when it holds one with this build's fingerprint,
    /// the right size, finite values and the probe cells equal bit for bit;
    /// else built and handed to the store.
    pub fn from_store(store: &dyn TableStore) -> CoolingTable {
        let probes = Self::probes();
        let fp = Self::fingerprint_of(&probes);
        let (nt, nn) = Self::dims();
        let len = NX * nn * nt * IONS;
        let agrees = |q: &[f32]| {
            q.len() == len
                && q.iter().all(|v| v.is_finite())
                && probes
                    .iter()
                    .all(|(k, v)| (0..IONS).all(|c| q[k * IONS + c].to_bits() == v[c].to_bits()))
        };
        if let Some(log_q) = store.load(fp).filter(|q| agrees(q)) {
            return CoolingTable { nt, nn, log_q };
        }
        tracing::info!("tabulating the metal-line cooling (once: about a second)");
        let table = Self::build();
        store.save(fp, &table.log_q);
        table
    }

    /// The stored values, log10 q per cell and ion (the layout a store keeps).
    pub fn cells(&self) -> &[f32] {
        &self.log_q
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
        let log_n = n_h.max(1e-300).log10();
        // The table covers n_H on [10^LOG_N0, 10^LOG_N1]; elsewhere the direct solution.
        let covered = (LOG_N0..=LOG_N1).contains(&log_n);
        let xn = ((log_n - LOG_N0) / DN).clamp(0.0, (self.nn - 1) as f64);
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
        let ab = abundances(feh).map(exp10_of_table);
        let (nt, nn) = (self.nt, self.nn);
        let t_min = exp10_of_table(LOG_T0);
        move |t: f64| {
            if !covered || !(t_min..1e4).contains(&t) {
                return model.lambda(t, n_h, f_h2, feh);
            }
            let ln_t = t.ln();
            let xt = (ln_t * std::f64::consts::LOG10_E - LOG_T0) / DT;
            let it = (xt as usize).min(nt - 2);
            let wt = (xt - it as f64) as f32;
            // The slice's four ions at (T, n_H): the corners' blocks of four
            // contiguous values, each read with one bounds check.
            let plane = |s: usize| -> [f64; IONS] {
                let a = ((s * nn + jn) * nt + it) * IONS;
                let b = a + nt * IONS;
                let q = |k: usize| -> &[f32; IONS] {
                    self.log_q[k..k + IONS].try_into().expect("a block of IONS")
                };
                let (qa, qa1, qb, qb1) = (q(a), q(a + IONS), q(b), q(b + IONS));
                std::array::from_fn(|c| {
                    let lo = qa[c] + wt * (qa1[c] - qa[c]);
                    let hi = qb[c] + wt * (qb1[c] - qb[c]);
                    (lo + wn * (hi - lo)) as f64
                })
            };
            let (p0, p1) = (plane(sx), plane(sx + 1));
            let mut metals = 0.0;
            for (c, abundance) in ab.iter().enumerate() {
                let (l0, l1) = (p0[c], p1[c]);
                let v = if log_mix {
                    exp10_of_table(l0 + wx * (l1 - l0))
                } else {
                    (1.0 - wx) * exp10_of_table(l0) + wx * exp10_of_table(l1)
                };
                metals += abundance * v;
            }
            metals * n_h * n_h + model.lambda_molecules_at(t, ln_t, n_h, f_h2)
        }
    }
}

/// 10^x for the table's interpolated logarithms, to ~1e-11 relative
/// (0 below 10^-307): 2^n · 2^f with n the nearest integer to x log2 10 and
/// |f| ≤ 1/2, 2^f = e^g (|g| ≤ 0.35) by its series to g^9 (remainder
/// g^10/10! < 1e-11). The logarithms are f32, whose rounding alone moves
/// 10^x by ~4e-6 at log q ≈ −25, and libm's `exp` cost 2–3× as much in
/// the cooling's innermost loop.
#[inline(always)]
fn exp10_of_table(x: f64) -> f64 {
    let y = x * std::f64::consts::LOG2_10;
    // Below 2^-1020 (and for NaN) the rate is zero.
    if y.is_nan() || y <= -1020.0 {
        return 0.0;
    }
    let y = y.min(1020.0);
    // Round to nearest through the 2^52 · 1.5 shift (no SSE4.1 `round` on
    // the baseline x86-64 target).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let n = (y + SHIFT) - SHIFT;
    let g = (y - n) * std::f64::consts::LN_2;
    // 1/k! for k = 9 down to 0.
    const C: [f64; 10] = [
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let mut p = C[0];
    for c in &C[1..] {
        p = p * g + c;
    }
    p * f64::from_bits(((n as i64 + 1023) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series against libm's 10^x over the table's whole range of
    /// logarithms (and the rate stored as zero): relative 1e-10 at most.
    #[test]
    fn exp10_of_table_is_libms_to_1e10() {
        let mut worst = 0.0f64;
        for k in 0..=200_000 {
            let x = -306.0 + 316.0 * k as f64 / 200_000.0;
            let (a, b) = (exp10_of_table(x), 10f64.powf(x));
            worst = worst.max((a - b).abs() / b);
        }
        assert!(worst < 1e-10, "worst relative difference {worst:e}");
        assert_eq!(exp10_of_table(LOG_ZERO as f64 - 20.0), 0.0);
        assert!(exp10_of_table(LOG_ZERO as f64) > 0.0);
    }
}
