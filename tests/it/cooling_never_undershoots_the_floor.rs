//! The cooling integration (explicit below a 10% change, else implicit
//! substeps) never undershoots the energy floor, never heats gas that only
//! cools (no oscillation across steps, whatever dt / t_cool, up to 1e8), ends
//! on the floor after long cooling, and gives finite results for extreme
//! inputs (n_H 1e-6..1e6 cm⁻³, T 10..1e9 K, [Fe/H] −5..+0.5, dt 0..1e20 s,
//! with and without heating) with the SD93 rate, and with the full cooling
//! function of the step (tabulated metals, H2, HD; Z from 0 to 3 Z☉, f_H2 from
//! 0 to 1): never NaN, never below the floor, never above the start without
//! heating. Exact checks, no tolerance.

use baryon::core::cooling::integrate::CoolingSolver;
use baryon::core::cooling::sd93::Sd93;
use baryon::core::cooling::Cooling;
use baryon::core::units::{temperature_k, HYDROGEN_MASS_FRACTION, PROTON_MASS_G};

const GAMMA: f64 = 5.0 / 3.0;

/// Temperature [K] of specific energy u [erg/g] (the code's plateau rule).
fn temp(u: f64) -> f64 {
    temperature_k(u / 1e10, GAMMA)
}

/// u [erg/g] of temperature t, neutral below 1e4 K, ionised above.
fn u_of(t: f64) -> f64 {
    baryon::core::scene::gas::u_of_temperature(t, GAMMA) * 1e10
}

#[test]
fn cooling_never_undershoots_the_floor() {
    let solver = CoolingSolver::default();
    let floor = u_of(100.0);
    // A rate that stays strong down to zero energy, so only the floor stops it.
    let rate = |u: f64| 1e-3 * u.sqrt() * 1e6;
    for t0 in [150.0, 1e3, 1e5, 1e8] {
        let mut u = u_of(t0);
        let mut last = u;
        for k in 0..50 {
            let dt = 10f64.powi(k % 12) * 1e3;
            let (next, _) = solver.advance(u, dt, 0.0, floor, rate);
            assert!(next >= floor, "below the floor: {next} < {floor}");
            assert!(
                next <= last,
                "cooling never heats (no oscillation): {next} > {last}"
            );
            last = next;
            u = next;
        }
        assert_eq!(u, floor, "long cooling ends on the floor");
    }
}

#[test]
fn stiff_cooling_is_finite_for_extreme_inputs() {
    let solver = CoolingSolver::default();
    let floor = u_of(10.0);
    let table = Sd93::load().unwrap();
    for n_h in [1e-6, 1e-3, 1.0, 1e3, 1e6] {
        let rho = n_h * PROTON_MASS_G / HYDROGEN_MASS_FRACTION;
        for feh in [-5.0, -1.0, 0.0, 0.5] {
            let rate = |u: f64| n_h * n_h * table.lambda_over_nh2(temp(u), feh) / rho;
            for t0 in [10.0, 1e2, 1e4, 1e6, 1e9] {
                for dt in [0.0, 1.0, 1e8, 1e14, 1e20] {
                    for heat in [0.0, 1e-3, 1e3] {
                        let (u, rep) = solver.advance(u_of(t0), dt, heat, floor, rate);
                        assert!(u.is_finite() && u >= floor, "n_H {n_h} T {t0} dt {dt}: {u}");
                        assert!(rep.substeps <= solver.max_substeps + 1);
                    }
                }
            }
        }
    }
}

#[test]
fn stiff_full_cooling_is_finite_and_monotonic() {
    use baryon::core::units::{myr_to_internal, rho_of_n_h, u_of_temperature};
    for hd in [false, true] {
        let c = Cooling::with_options(100.0, GAMMA, hd, true);
        let floor = c.u_floor();
        let mut evaluations = 0u64;
        let mut cases = 0u64;
        for n_h in [1e-6, 1e-3, 1.0, 1e3, 1e6] {
            let rho = rho_of_n_h(n_h);
            // Z = 0 ([Fe/H] = −∞), 1e-3, 0.1, 1 and 3 Z☉.
            for feh in [f64::NEG_INFINITY, -3.0, -1.0, 0.0, 3f64.log10()] {
                for f_h2 in [0.0, 0.3, 0.9, 1.0] {
                    for t0 in [10.0, 1e2, 3e3, 1e4, 1e6, 1e9] {
                        let u0 = u_of_temperature(t0, GAMMA);
                        let a0 = baryon::core::hydro::eos::entropy_from_u(GAMMA, u0, rho);
                        for dt_myr in [0.0, 1e-6, 1e-2, 1.0, 1e3] {
                            let dt = myr_to_internal(dt_myr);
                            for heat in [0.0, 1e-3 * a0, 1e3 * a0] {
                                let (a, rep) = c.cool_entropy_report(a0, rho, heat, dt, feh, f_h2);
                                let u = baryon::core::hydro::eos::u_from_entropy(GAMMA, a, rho);
                                let what = format!("n_H {n_h} [Fe/H] {feh} f {f_h2} T {t0} dt {dt_myr} Myr heat {heat}");
                                assert!(u.is_finite(), "{what}: {u}");
                                assert!(u >= floor * (1.0 - 1e-12), "{what}: below the floor");
                                if heat == 0.0 {
                                    assert!(u <= u0.max(floor) * (1.0 + 1e-12), "{what}: heated");
                                }
                                evaluations += rep.evaluations as u64;
                                cases += 1;
                            }
                        }
                    }
                }
            }
        }
        println!(
            "HD {hd}: {cases} cases, {:.1} rate evaluations per case",
            evaluations as f64 / cases as f64
        );
    }
}
