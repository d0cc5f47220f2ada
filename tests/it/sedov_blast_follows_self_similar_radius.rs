//! A point explosion in a cold uniform medium follows the Sedov–Taylor solution:
//! the shock radius R(t) = ξ₀ (E t² / ρ)^(1/5) with ξ₀ = 1.15167 for γ = 5/3, at
//! two times (R ≈ 0.25 and 0.35 of the box), within 5%. The SPH shock is spread
//! over ~h, so its radius is taken where the radially binned density, coming in
//! from outside, first reaches half-way between the ambient density and the
//! peak. The explosion (10⁶ times the ambient thermal energy, Mach ~ 1000) is
//! carried through by the time-step limiter: the cold particles sit in a bin
//! 2^6 longer than the hot ones until the blast's neighbours wake them. Measured
//! (32³ lattice): +3.0% and +2.6% in radius, |ΔE/E| = 7.8e-3 and 9.0e-3, with
//! ~15 000 wake-ups; with the limiter off the first radius is +13% and the energy
//! error 21%, which the test also checks (the limiter is what keeps the blast).

use baryon::bench::hydro::sedov_run;
use baryon::core::hydro::sph::HydroParams;
use baryon::core::scene::gas::SedovParams;

/// Runs the blast to R = 0.25 and 0.35; returns (R / R_exact − 1, |ΔE/E|, peak density) at each.
fn run(limiter_bins: Option<u8>) -> Vec<(f64, f64, f64)> {
    let hydro = HydroParams {
        limiter_bins,
        ..Default::default()
    };
    let (points, work) = sedov_run(&SedovParams::default(), hydro, &[0.25, 0.35], 0.25);
    points
        .iter()
        .map(|p| {
            eprintln!(
                "sedov limiter {limiter_bins:?} t={:.4}: R {:+.1}%, peak density {:.2}, |dE/E| {:.1e}, woken {}, steps {}",
                p.t,
                100.0 * p.radius_error,
                p.peak_density,
                p.energy_error,
                p.woken,
                work.steps
            );
            (p.radius_error, p.energy_error, p.peak_density)
        })
        .collect()
}

#[test]
fn sedov_blast_follows_self_similar_radius() {
    for (dr, de, peak) in run(Some(2)) {
        assert!(dr.abs() < 0.05, "shock radius off by {:.1}%", 100.0 * dr);
        assert!(de < 0.02, "energy error {de}");
        assert!(peak > 1.5, "a shock compresses (peak density {peak})");
    }
    // Without the limiter the cold gas ahead of the shock sits in long steps and
    // is overrun: measured +13% in radius and 21% in energy at the first time.
    let (_, de, _) = run(None)[0];
    assert!(de > 0.05, "without the limiter the energy error is {de}");
}
