//! The start-up table of the cooling function below 10^4 K (log T × log n_H ×
//! f_H2, metallicity exact through the abundances) against the direct
//! level-population solution, at random points over its whole range: 10 K to
//! 10^4 K, n_H from 1e-6 to 1e7 cm⁻³, f_H2 from 0 to 1, [Fe/H] from −3 to +0.5,
//! with and without HD. The issue asks for 1% everywhere the table is used.

use baryon::core::cooling::seed::SeedCooling;
use baryon::core::cooling::table::CoolingTable;
use rand::{Rng, SeedableRng};

fn worst_error(hd: bool) -> ((f64, [f64; 4]), f64) {
    let model = SeedCooling::with_hd(hd);
    let table = CoolingTable::shared();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(7);
    let mut worst = (0.0, [0.0; 4]);
    let mut worst_above_floor = 0.0f64;
    for k in 0..20_000 {
        let t = 10f64.powf(rng.random_range(1.0..4.0));
        let n_h = 10f64.powf(rng.random_range(-6.0..7.0));
        // Nodes of f_H2 (0 and 1 above all) are where the seed's runs sit.
        let f = match k % 5 {
            0 => 0.0,
            1 => 1.0,
            2 => 1.0 - 10f64.powf(rng.random_range(-9.0..-1.0)),
            _ => rng.random_range(0.0..1.0),
        };
        let feh = rng.random_range(-3.0..0.5);
        let direct = model.lambda(t, n_h, f, feh);
        let tab = table.at_density(&model, n_h, f, feh)(t);
        let err = (tab / direct - 1.0).abs();
        assert!(direct > 0.0 && tab.is_finite());
        if t >= 100.0 {
            worst_above_floor = worst_above_floor.max(err);
        }
        if err > worst.0 {
            worst = (err, [t, n_h, f, feh]);
        }
    }
    (worst, worst_above_floor)
}

#[test]
fn cooling_table_agrees_with_direct_solution() {
    for hd in [false, true] {
        let ((err, at), above) = worst_error(hd);
        println!("HD {hd}: worst |table/direct − 1| = {err:.2e} at T, n_H, f_H2, [Fe/H] = {at:?}; {above:.2e} above the 100 K floor");
        assert!(err < 0.01, "table error {err} at {at:?} (HD {hd})");
    }
}
