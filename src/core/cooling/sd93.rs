//! Sutherland & Dopita (1993) collisional-ionisation-equilibrium cooling above
//! 10^4 K (seed ch. 4 §3): the eight metallicity tables shipped in `data/sd93/`
//! (see its README for provenance), interpolated linearly in log T and in
//! [Fe/H] on log Λ. The rate per unit volume is Λ = n_e n_t Λ_N (SD93's
//! normalisation, column 6), with n_e/n_H and n_t/n_H from the same table, so
//! Λ / n_H² is what the tables give at n_H = 1.

/// The shipped files with their [Fe/H]; zero metals is placed at [Fe/H] = −5
/// (as SAGE and CS-GADGET do), below which the primordial table applies.
const FILES: [(f64, &str); 8] = [
    (-5.0, include_str!("../../../data/sd93/mzero.cie")),
    (-3.0, include_str!("../../../data/sd93/m-30.cie")),
    (-2.0, include_str!("../../../data/sd93/m-20.cie")),
    (-1.5, include_str!("../../../data/sd93/m-15.cie")),
    (-1.0, include_str!("../../../data/sd93/m-10.cie")),
    (-0.5, include_str!("../../../data/sd93/m-05.cie")),
    (0.0, include_str!("../../../data/sd93/m-00.cie")),
    (0.5, include_str!("../../../data/sd93/m+05.cie")),
];

/// log10 T of the first row [K].
pub const LOG_T_MIN: f64 = 4.0;
/// Row spacing in log10 T.
pub const LOG_T_STEP: f64 = 0.05;
/// Rows per table (log T = 4.00 … 8.50).
pub const ROWS: usize = 91;

/// The eight tables on a common grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Sd93 {
    /// [Fe/H] of each table.
    pub feh: [f64; 8],
    /// log10(n_e n_t Λ_N / n_H²) [erg cm³ s⁻¹], `[table][row]`.
    pub log_lambda: Vec<[f64; ROWS]>,
    /// Whether a row was in the file (the [Fe/H] = +0.5 table starts at 10^4.1 K).
    pub present: Vec<[bool; ROWS]>,
}

/// A table file that does not parse.
#[derive(Debug, thiserror::Error)]
#[error("SD93 table [Fe/H] = {feh}: line {line}: {what}")]
pub struct TableError {
    /// Which table.
    pub feh: f64,
    /// Line number (1-based).
    pub line: usize,
    /// What is wrong.
    pub what: String,
}

impl Sd93 {
    /// Parses the shipped tables.
    pub fn load() -> Result<Self, TableError> {
        let mut log_lambda = Vec::new();
        let mut present = Vec::new();
        let mut feh = [0.0; 8];
        for (k, (z, text)) in FILES.iter().enumerate() {
            feh[k] = *z;
            let mut ll = [f64::NAN; ROWS];
            let mut pr = [false; ROWS];
            for (n, line) in text.lines().enumerate() {
                let cols: Vec<&str> = line.split_whitespace().collect();
                let Some(Ok(log_t)) = cols.first().map(|c| c.parse::<f64>()) else {
                    continue; // title, column names, blank lines
                };
                let err = |what: String| TableError {
                    feh: *z,
                    line: n + 1,
                    what,
                };
                if cols.len() < 6 {
                    return Err(err(format!("{} columns, expected 12", cols.len())));
                }
                let num = |i: usize| {
                    cols[i]
                        .parse::<f64>()
                        .map_err(|e| err(format!("column {}: {e}", i + 1)))
                };
                let row = ((log_t - LOG_T_MIN) / LOG_T_STEP).round();
                if !(0.0..ROWS as f64).contains(&row)
                    || (LOG_T_MIN + row * LOG_T_STEP - log_t).abs() > 1e-6
                {
                    return Err(err(format!("log T = {log_t} is off the 0.05 dex grid")));
                }
                let (ne, nt, lnorm) = (num(1)?, num(3)?, num(5)?);
                ll[row as usize] = (ne * nt).log10() + lnorm;
                pr[row as usize] = true;
            }
            log_lambda.push(ll);
            present.push(pr);
        }
        // Below 10^4.1 K the supersolar table has no rows (SD93: charge-exchange
        // problems); the solar one stands in there.
        for r in 0..ROWS {
            if !present[7][r] {
                log_lambda[7][r] = log_lambda[6][r];
            }
        }
        for (k, ll) in log_lambda.iter().enumerate() {
            if let Some(r) = ll.iter().position(|v| !v.is_finite()) {
                return Err(TableError {
                    feh: feh[k],
                    line: 0,
                    what: format!(
                        "no row for log T = {:.2}",
                        LOG_T_MIN + r as f64 * LOG_T_STEP
                    ),
                });
            }
        }
        Ok(Self {
            feh,
            log_lambda,
            present,
        })
    }

    /// Λ / n_H² [erg cm³ s⁻¹] at temperature T [K] and [Fe/H]: bilinear in
    /// (log T, [Fe/H]) on log Λ, clamped to the tables' ranges (10^4–10^8.5 K,
    /// [Fe/H] from −5 to +0.5).
    pub fn lambda_over_nh2(&self, t: f64, feh: f64) -> f64 {
        let x = ((t.max(1.0).log10() - LOG_T_MIN) / LOG_T_STEP).clamp(0.0, (ROWS - 1) as f64);
        let r = (x as usize).min(ROWS - 2);
        let fx = x - r as f64;
        let z = feh.clamp(self.feh[0], self.feh[7]);
        let k = self.feh.partition_point(|&f| f <= z).clamp(1, 7) - 1;
        let fz = (z - self.feh[k]) / (self.feh[k + 1] - self.feh[k]);
        let at = |k: usize| {
            let l = &self.log_lambda[k];
            l[r] + fx * (l[r + 1] - l[r])
        };
        10f64.powf(at(k) + fz * (at(k + 1) - at(k)))
    }
}
