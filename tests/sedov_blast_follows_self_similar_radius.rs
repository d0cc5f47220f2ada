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

use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::hydro::sph::HydroParams;
use baryon::core::particles::Species;
use baryon::core::scene::gas::{sedov, SedovParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use glam::DVec3;

const XI0: f64 = 1.15167;

fn shock_radius(sim: &Simulation, dr: f64) -> (f64, f64) {
    let p = &sim.particles;
    let centre = DVec3::splat(0.5);
    let nb = (0.5 / dr) as usize;
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for i in p.range(Species::Gas) {
        let b = ((p.pos[i] - centre).length() / dr) as usize;
        if b < nb {
            sum[b] += p.gas.rho[i];
            cnt[b] += 1;
        }
    }
    let mean: Vec<f64> = (0..nb).map(|b| if cnt[b] > 0 { sum[b] / cnt[b] as f64 } else { 0.0 }).collect();
    let (peak_bin, peak) = mean
        .iter()
        .enumerate()
        .fold((0, 0.0), |acc, (b, &m)| if m > acc.1 { (b, m) } else { acc });
    let half = 0.5 * (1.0 + peak);
    let mut r = (peak_bin as f64 + 0.5) * dr;
    for b in (peak_bin..nb).rev() {
        if mean[b] >= half {
            // Interpolate between this bin and the next one out.
            let (m0, m1) = (mean[b], mean[(b + 1).min(nb - 1)]);
            let f = if m0 > m1 { (m0 - half) / (m0 - m1) } else { 0.0 };
            r = (b as f64 + 0.5 + f) * dr;
            break;
        }
    }
    (r, peak)
}

/// Runs the blast to the two times; returns (R / R_exact − 1, |ΔE/E|, peak density) at each.
fn run(limiter_bins: Option<u8>) -> Vec<(f64, f64, f64)> {
    let params = SedovParams::default();
    let (particles, boundary) = sedov(&params);
    let physics = Physics {
        gravity_model: GravityModel::None,
        gravity: GravityParams::default(),
        hydro: Some(HydroParams {
            limiter_bins,
            ..Default::default()
        }),
        boundary,
    };
    let radius_time = |r: f64| (r / XI0).powf(2.5) * (params.density / params.energy).sqrt();
    let times = [radius_time(0.25), radius_time(0.35)];
    let time = TimeParams {
        eta: 0.025,
        dt_max: times[1] / 4.0,
        reorder_every: 32,
    };
    let mut sim = Simulation::with_physics(particles, physics, time, 0.0);
    let e0 = sim.energies().total();
    let mut steps = 0;
    let mut woken = 0;
    let mut out = Vec::new();
    for &t in &times {
        // Measure at the first synchronised step at or after t (densities all fresh).
        loop {
            let r = sim.step();
            steps += 1;
            woken += r.woken;
            assert!(steps < 200_000);
            if r.synchronised && sim.time() >= t * (1.0 - 1e-12) {
                break;
            }
        }
        let t = sim.time();
        let exact = XI0 * (params.energy * t * t / params.density).powf(0.2);
        let (r, peak) = shock_radius(&sim, 0.5 / params.n_side as f64);
        let e = sim.energies().total();
        eprintln!(
            "sedov t={t:.4}: R={r:.4} exact {exact:.4} ({:+.1}%), peak density {peak:.2}, steps {steps}, woken {woken}, |dE/E| {:.1e}",
            100.0 * (r / exact - 1.0),
            ((e - e0) / e0).abs()
        );
        out.push((r / exact - 1.0, ((e - e0) / e0).abs(), peak));
    }
    out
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
