//! The cooling integration (Heun explicit below a 10% change, else trapezoidal
//! implicit substeps of ~5%) follows the exact cooling history: one hydro step
//! of dt = 1e-3 … 1e3 initial cooling times, for solar-metallicity atomic gas
//! at n_H = 1 cm⁻³ starting at 10^6, 10^5 and 5000 K with the seed's cooling
//! function (SD93 above 10^4 K, fine-structure lines below, floor 100 K), ends
//! at a temperature within 1% of an RK4 integration of du/dt = −Λ/ρ with steps
//! of 1e-4 of the local cooling time (its own error far below 1e-6). Measured
//! worst case 4.9e-3 (from 10^6 K over one cooling time, ending on the steep
//! fall of the SD93 rate just above 10^4 K); 1–198 substeps.

use baryon::core::cooling::integrate::CoolingSolver;
use baryon::core::cooling::seed::SeedCooling;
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

struct Gas {
    cooling: SeedCooling,
    n_h: f64,
    rho: f64,
}

impl Gas {
    fn new(n_h: f64) -> Self {
        Self {
            cooling: SeedCooling::new(),
            n_h,
            rho: n_h * PROTON_MASS_G / HYDROGEN_MASS_FRACTION,
        }
    }
    /// Λ/ρ [erg/g/s] of solar-metallicity atomic gas.
    fn rate(&self, u: f64) -> f64 {
        self.cooling.lambda(temp(u), self.n_h, 0.0, 0.0) / self.rho
    }
}

fn reference(gas: &Gas, u0: f64, dt: f64, floor: f64) -> f64 {
    baryon::reference::cooling::rk4(u0, dt, 0.0, floor, |u| gas.rate(u))
}

#[test]
fn semi_implicit_cooling_matches_reference_integration() {
    let gas = Gas::new(1.0);
    let solver = CoolingSolver::default();
    let floor = u_of(100.0);
    let mut worst: f64 = 0.0;
    for t0 in [1e6, 1e5, 5e3] {
        let u0 = u_of(t0);
        let t_cool = u0 / gas.rate(u0);
        for ratio in [1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0, 1e3] {
            let dt = ratio * t_cool;
            let (u, rep) = solver.advance(u0, dt, 0.0, floor, |u| gas.rate(u));
            let u_ref = reference(&gas, u0, dt, floor);
            let err = (temp(u) / temp(u_ref) - 1.0).abs();
            eprintln!(
                "T0 {t0:.0e} dt/t_cool {ratio:.0e}: T {:.4e} vs {:.4e} ({err:.1e}), {} substeps",
                temp(u),
                temp(u_ref),
                rep.substeps
            );
            worst = worst.max(err);
            assert!(err < 0.01, "T0 {t0} ratio {ratio}: {err}");
        }
    }
    eprintln!("worst relative error in T: {worst:.2e}");
}
