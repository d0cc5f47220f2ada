//! The 3D Sod shock tube follows the exact Riemann solution: the L1 norm of the
//! density error, per particle over the region the waves from the interface
//! reach by t = 0.2 (0.6 < x < 1.5), stays below a bound at two resolutions and
//! falls as the resolution doubles. SPH spreads the shock and the contact over
//! ~2 smoothing lengths, so the error falls roughly as the particle spacing:
//! measured 0.0218 (≈ 32 particles per unit length, N = 4104) and 0.0129 (≈ 64,
//! N = 8208); the bounds leave ~30% head-room. The initial conditions are glass
//! tiles: on a lattice the 1D rarefaction leaves ~3 particle planes per kernel
//! and the error stalls at 0.026 whatever the resolution. Reference: an exact
//! Riemann solver (Toro 2009, ch. 4), itself checked on Toro's test 1.

use baryon::bench::hydro::sod_error;
use baryon::core::hydro::sph::HydroParams;
use baryon::core::scene::gas::SodParams;
use baryon::reference::riemann::{Riemann, State};

/// L1 density error at t = 0.2 with `tiles` glass tiles per unit length.
fn run(tiles: usize) -> f64 {
    let params = SodParams {
        tiles_per_length: tiles,
        ..Default::default()
    };
    let (l1, work) = sod_error(&params, HydroParams::default());
    eprintln!(
        "sod tiles={tiles}: N={} steps={} L1(rho)={l1:.4} in {:.1} s",
        work.n, work.steps, work.wall_s
    );
    l1
}

/// The reference solver reproduces Toro's test 1 (γ = 1.4): p* = 0.30313, u* = 0.92745.
#[test]
fn riemann_reference_matches_toro() {
    let r = Riemann::new(
        State {
            rho: 1.0,
            u: 0.0,
            p: 1.0,
        },
        State {
            rho: 0.125,
            u: 0.0,
            p: 0.1,
        },
        1.4,
    );
    assert!((r.p_star - 0.30313).abs() < 1e-5, "{}", r.p_star);
    assert!((r.u_star - 0.92745).abs() < 1e-5, "{}", r.u_star);
    // Star-region densities of Toro's table 4.3: 0.42632 (left), 0.26557 (right).
    assert!((r.sample(0.5).rho - 0.42632).abs() < 1e-4);
    assert!((r.sample(1.5).rho - 0.26557).abs() < 1e-4);
}

#[test]
fn sod_shock_matches_riemann_solution() {
    let coarse = run(3);
    let fine = run(6);
    assert!(coarse < 0.028, "L1 at 3 tiles per length: {coarse}");
    assert!(fine < 0.017, "L1 at 6 tiles per length: {fine}");
    assert!(
        fine < 0.75 * coarse,
        "error falls with resolution: {coarse} -> {fine}"
    );
}
