//! A two-body orbit closes after one period, with an error that falls as dt².
//!
//! Reference: the analytic Kepler orbit (Kepler's equation solved to 1e-15). KDK
//! leapfrog is second order, so halving a fixed step must divide the position
//! error after a period by 4 (accepted 3.5–4.5, the asymptotic regime being
//! reached at 400+ steps per orbit for e = 0.5). With individual steps
//! (η = 0.025) the orbit must still close to 1e-3 of the semi-major axis.

use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::scene::kepler::{kepler, KeplerParams};
use baryon::core::sim::{Simulation, TimeParams};

fn orbit_error(params: &KeplerParams, steps: u64, eta: f64) -> f64 {
    let period = params.period();
    let mut sim = Simulation::new(
        kepler(params),
        GravityModel::Direct,
        GravityParams {
            softening: 1e-4,
            ..Default::default()
        },
        TimeParams {
            eta,
            dt_max: period / steps as f64,
            reorder_every: 0,
        },
        0.0,
    );
    while sim.time() < period * (1.0 - 1e-12) {
        sim.step();
    }
    let p = &sim.particles;
    let (i1, i2) = if p.id[0] == 1 { (1, 0) } else { (0, 1) };
    let sep = p.pos[i2] - p.pos[i1];
    (sep - params.separation_at(sim.time())).length() / params.semi_major_axis
}

#[test]
fn kepler_orbit_closes() {
    let params = KeplerParams {
        mass_1: 0.75,
        mass_2: 0.25,
        semi_major_axis: 1.0,
        eccentricity: 0.5,
    };
    // Fixed steps: η so large that every particle stays in the longest bin.
    let errs: Vec<f64> = [400, 800, 1600]
        .iter()
        .map(|&n| orbit_error(&params, n, 1e9))
        .collect();
    println!("errors after one period: {errs:?}");
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (3.5..4.5).contains(&ratio),
            "error ratio {ratio} for halved dt"
        );
    }
    assert!(errs[2] < 1e-3);
    let individual = orbit_error(&params, 10, 0.025);
    println!("individual steps: {individual:.3e}");
    assert!(
        individual < 1e-3,
        "individual-step orbit error {individual}"
    );
}
