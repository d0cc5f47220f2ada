//! The Sutherland & Dopita (1993) tables are read and interpolated faithfully:
//! at every node (log T, [Fe/H]) the interpolated Λ/n_H² equals
//! n_e n_t Λ_N / n_H² computed from that row of the file (columns 2, 4, 6) to
//! 1e-12 relative; between nodes it lies between its neighbours (linear in log);
//! and the curves have their published shape: the solar curve peaks in
//! 10^5.1–10^5.5 K at log Λ_N ≈ −21 (SD93 fig. 8: the O and C peak), the
//! primordial one only has the H peak near 10^4.2 K, and metals raise the
//! cooling at 10^5.3 K by more than 10× from [Fe/H] = −1 to +0.5 while
//! bremsstrahlung at 10^8.5 K changes by less than 2×.

use baryon::core::cooling::sd93::{Sd93, LOG_T_MIN, LOG_T_STEP, ROWS};

const FILES: [(f64, &str); 8] = [
    (-5.0, "mzero"),
    (-3.0, "m-30"),
    (-2.0, "m-20"),
    (-1.5, "m-15"),
    (-1.0, "m-10"),
    (-0.5, "m-05"),
    (0.0, "m-00"),
    (0.5, "m+05"),
];

#[test]
fn sd93_table_is_interpolated_exactly_at_nodes() {
    let t = Sd93::load().unwrap();
    let mut nodes = 0;
    for (feh, name) in FILES {
        let text = std::fs::read_to_string(format!("data/sd93/{name}.cie")).unwrap();
        for line in text.lines() {
            let c: Vec<f64> = line
                .split_whitespace()
                .map_while(|s| s.parse::<f64>().ok())
                .collect();
            if c.len() != 12 {
                continue;
            }
            let expect = c[1] * c[3] * 10f64.powf(c[5]);
            let got = t.lambda_over_nh2(10f64.powf(c[0]), feh);
            assert!(
                (got / expect - 1.0).abs() < 1e-12,
                "[Fe/H] {feh} log T {}: {got:e} vs {expect:e}",
                c[0]
            );
            nodes += 1;
        }
    }
    assert_eq!(nodes, 6 * ROWS + ROWS + ROWS - 2, "every row read");
    // Between nodes: between the two neighbours.
    for r in 0..ROWS - 1 {
        let lt = LOG_T_MIN + (r as f64 + 0.37) * LOG_T_STEP;
        let a = t.lambda_over_nh2(10f64.powf(LOG_T_MIN + r as f64 * LOG_T_STEP), -0.7);
        let b = t.lambda_over_nh2(10f64.powf(LOG_T_MIN + (r + 1) as f64 * LOG_T_STEP), -0.7);
        let m = t.lambda_over_nh2(10f64.powf(lt), -0.7);
        assert!(m >= a.min(b) * (1.0 - 1e-12) && m <= a.max(b) * (1.0 + 1e-12));
    }
}

#[test]
fn cooling_curve_matches_published_shape() {
    let t = Sd93::load().unwrap();
    let peak = |feh: f64, lo: f64, hi: f64| {
        let mut best = (0.0, 0.0);
        let mut lt = lo;
        while lt <= hi + 1e-9 {
            let l = t.lambda_over_nh2(10f64.powf(lt), feh);
            if l > best.1 {
                best = (lt, l);
            }
            lt += 0.01;
        }
        best
    };
    let (lt, l) = peak(0.0, 4.6, 6.0);
    assert!((5.1..=5.5).contains(&lt), "solar metal peak at log T {lt}");
    // n_e n_t / n_H² ≈ 1.2 × 1.1 at 10^5 K: log Λ_N = log Λ − 0.12 ≈ −20.96.
    assert!(
        (l.log10() - 0.12 + 20.96).abs() < 0.05,
        "log Λ = {}",
        l.log10()
    );
    let (lt0, _) = peak(-5.0, 4.0, 6.0);
    assert!(
        (4.1..=4.3).contains(&lt0),
        "primordial H peak at log T {lt0}"
    );
    let boost = t.lambda_over_nh2(10f64.powf(5.3), 0.5) / t.lambda_over_nh2(10f64.powf(5.3), -1.0);
    assert!(boost > 10.0, "metals at 10^5.3 K: ×{boost}");
    let brems = t.lambda_over_nh2(10f64.powf(8.5), 0.5) / t.lambda_over_nh2(10f64.powf(8.5), -5.0);
    assert!(brems < 2.0 && brems > 1.0, "bremsstrahlung: ×{brems}");
}
