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

/// The tabulated range of log10 T [K] and its step [dex]. Below 100 K the
/// fits are evaluated directly (the galaxy's gas never gets there: its floor
/// is 100 K); above 1e5 K they are constant (clamped).
const LOG_T_RANGE: (f64, f64) = (2.0, 5.0);
const LOG_T_STEP: f64 = 5e-4;

/// The H2 rates as a table in log T, built once ([`rates`]).
struct Rates {
    /// Per cell, (Λ_H, Λ_H2, Λ_He, Λ_LTE) at its lower end and the ln of
    /// each one's ratio across the cell (upper end over lower).
    cells: Vec<[[f64; 4]; 2]>,
    /// The table's lowest T [K] (below it the fits are evaluated).
    t_min: f64,
    /// The cell holding the low-density fits' clamp, T_RANGE.1.
    corner: usize,
    /// The low-density coefficients at and above that clamp.
    above: (f64, f64, f64),
}

impl Rates {
    /// The cell of T (given as `ln_t` = ln T [K]) and the position in it, in [0, 1].
    fn cell(&self, ln_t: f64) -> (usize, f64) {
        let n = self.cells.len();
        let x =
            ((ln_t * std::f64::consts::LOG10_E - LOG_T_RANGE.0) / LOG_T_STEP).clamp(0.0, n as f64);
        let k = (x as usize).min(n - 1);
        (k, x - k as f64)
    }
}

/// (Λ_H, Λ_H2, Λ_He) and Λ_LTE at both ends of each cell `LOG_T_STEP`
/// wide in log T (the lower end and the log ratio), computed once: the four depend on T alone,
/// and log-log interpolation across a cell 0.12% wide in T is within 2e-6
/// of the fits (`tabulated_rates_match_the_fits`), where each fit costs
/// powers and exponentials in the cooling's innermost loop. The ends are
/// taken just inside the cell, so the H fits' break at 1000 K (a cell edge)
/// stays a break; the low-density fits' clamp at 6000 K is looked up as
/// such.
fn rates() -> &'static Rates {
    static TABLE: std::sync::OnceLock<Rates> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let n = ((LOG_T_RANGE.1 - LOG_T_RANGE.0) / LOG_T_STEP).round() as usize;
        let at = |t: f64| {
            let (a, b, c) = low_density_coefficients(t);
            [a.ln(), b.ln(), c.ln(), lte_per_molecule(t).ln()]
        };
        let cells = (0..n)
            .map(|k| {
                let lo = exp10(LOG_T_RANGE.0 + k as f64 * LOG_T_STEP);
                let hi = exp10(LOG_T_RANGE.0 + (k + 1) as f64 * LOG_T_STEP);
                let (a, b) = (at(lo * (1.0 + 1e-12)), at(hi * (1.0 - 1e-12)));
                [a.map(f64::exp), std::array::from_fn(|c| b[c] - a[c])]
            })
            .collect();
        let mut r = Rates {
            cells,
            t_min: exp10(LOG_T_RANGE.0),
            corner: 0,
            above: low_density_coefficients(T_RANGE.1),
        };
        r.corner = r.cell(T_RANGE.1.ln()).0;
        r
    })
}

/// (Λ_H, Λ_H2, Λ_He, Λ_LTE) at T [K]: the fits below 100 K, else
/// interpolated in the table of [`rates`].
pub fn tabulated_rates(t: f64) -> [f64; 4] {
    tabulated_rates_at(t, t.ln())
}

/// [`tabulated_rates`] at T [K] with `ln_t` = ln T already taken.
pub fn tabulated_rates_at(t: f64, ln_t: f64) -> [f64; 4] {
    let r = rates();
    if t < r.t_min {
        let (a, b, c) = low_density_coefficients(t);
        return [a, b, c, lte_per_molecule(t)];
    }
    // exp(ln a + w ln(b/a)) = a e^z with z = w ln(b/a): |z| < 0.02 on
    // cells 5e-4 dex wide (`no_rate_changes_steeply_within_a_cell`; Λ_LTE
    // changes by 0.9% across the one at 100 K), where e^z's series to z^5
    // is exact to 1e-11, so the log-log interpolation costs no exponential.
    let lerp = |(k, w): (usize, f64), c: usize| {
        let [a, d] = &r.cells[k];
        let z = w * d[c];
        a[c] * (1.0
            + z * (1.0 + z * 0.5 * (1.0 + z * (1.0 / 3.0) * (1.0 + z * 0.25 * (1.0 + z * 0.2)))))
    };
    let here = r.cell(ln_t);
    // The low-density fits stop at T_RANGE.1 (constant above); the cell
    // holding that corner is evaluated directly.
    let (a, b, c) = if t >= T_RANGE.1 {
        r.above
    } else if here.0 == r.corner {
        low_density_coefficients(t)
    } else {
        return [lerp(here, 0), lerp(here, 1), lerp(here, 2), lerp(here, 3)];
    };
    [a, b, c, lerp(here, 3)]
}

/// Volume cooling rate of H2 [erg cm⁻³ s⁻¹] at T [K] with number densities
/// [cm⁻³] of atomic H, H2 and He (eq. 4.21).
pub fn lambda(t: f64, n_h: f64, n_h2: f64, n_he: f64) -> f64 {
    lambda_at(t, t.ln(), n_h, n_h2, n_he)
}

/// [`lambda`] with `ln_t` = ln T already taken.
pub fn lambda_at(t: f64, ln_t: f64, n_h: f64, n_h2: f64, n_he: f64) -> f64 {
    if n_h2 <= 0.0 {
        return 0.0;
    }
    let [a_h, a_h2, a_he, lte] = tabulated_rates_at(t, ln_t);
    let low = n_h * a_h + n_h2 * a_h2 + n_he * a_he;
    if low <= 0.0 {
        return 0.0;
    }
    n_h2 * lte / (1.0 + lte / low)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table against the fits on 20 000 temperatures between the
    /// nodes, 5 to 2e5 K (beyond the clamps on both sides): measured 1.9e-6,
    /// bound 5e-5.
    #[test]
    fn tabulated_rates_match_the_fits() {
        let mut worst = 0.0f64;
        for k in 0..20_000 {
            let t = 5.0 * (4e4f64).powf(k as f64 / 19_999.0);
            let (a, b, c) = low_density_coefficients(t);
            let direct = [a, b, c, lte_per_molecule(t)];
            for (x, y) in tabulated_rates(t).iter().zip(direct) {
                worst = worst.max((x - y).abs() / y);
            }
        }
        assert!(worst < 5e-5, "worst relative difference {worst:e}");
    }

    /// No rate changes by more than 2% across a cell, so the series for
    /// e^z in [`tabulated_rates`] stays exact to ~1e-11 (its remainder is
    /// z^6/720).
    #[test]
    fn no_rate_changes_steeply_within_a_cell() {
        let steepest = rates()
            .cells
            .iter()
            .flat_map(|[_, d]| d.iter().map(|x| x.abs()))
            .fold(0.0, f64::max);
        assert!(
            steepest > 1e-4 && steepest < 0.02,
            "steepest ln ratio {steepest}"
        );
    }
}
