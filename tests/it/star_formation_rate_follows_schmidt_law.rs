//! Stochastic star formation in the `sf_box` (uniform cold gas, half of it
//! converging) at n_H = 1, 10 and 100 cm⁻³: the stellar mass formed in each
//! step equals, within 3σ of the Bernoulli (Poisson) expectation summed over
//! the run, Σ m_* p over the eligible active gas with
//! p = (m_g/m_*)(1 − exp(−c* Δt/t_ff)) computed here from the analytic
//! t_ff = sqrt(3π/(32 G ρ)) — so the rate is the Schmidt law c* ρ / t_ff —
//! and no star forms from gas below the threshold, above T_max or in a
//! diverging flow. Mass is conserved to round-off through spawns and whole
//! conversions, with N_g→* = 4 and 1: the totals, summed with compensation,
//! agree to 1e-15 relative (each spawn rounds m_g − m_* once).

use baryon::config::Config;
use baryon::core::particles::Species;
use baryon::core::units::{n_h_cm3, temperature_k_h2, G};
use std::collections::HashMap;

/// Σ x with Neumaier's compensation (order-independent to round-off).
fn exact_sum(xs: &[f64]) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for &x in xs {
        let t = s + x;
        c += if s.abs() >= x.abs() {
            (s - t) + x
        } else {
            (x - t) + s
        };
        s = t;
    }
    s + c
}

struct Outcome {
    expected: f64,
    variance: f64,
    formed: f64,
    spawns: usize,
    bad: usize,
    mass_drift: f64,
    converted: usize,
}

fn run(n_h: f64, stars_per_gas: u32, steps: usize) -> Outcome {
    let sets = [
        format!("ic.n_h_cm3={n_h}"),
        "ic.n_side=12".to_string(),
        format!("star_formation.stars_per_gas={stars_per_gas}"),
        // A coarse step makes p large enough to test the saturation (1 − e^−x).
        "time.max_dt_myr=1.0".to_string(),
    ];
    let cfg = Config::load(std::path::Path::new("config/sf_box.toml"), &sets).unwrap();
    let sf = &cfg.star_formation;
    let gamma = cfg.hydro.gamma;
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    let m0 = exact_sum(&sim.particles.mass);
    let mut out = Outcome {
        expected: 0.0,
        variance: 0.0,
        formed: 0.0,
        spawns: 0,
        bad: 0,
        mass_drift: 0.0,
        converted: 0,
    };
    for _ in 0..steps {
        let ti = sim.ti_next_kick();
        let tl = sim.timeline;
        let p = &sim.particles;
        // The rule and the probability, written out independently.
        let mut before: HashMap<u64, (f64, bool)> = HashMap::new();
        for i in 0..p.count(Species::Gas) {
            let g = &p.gas;
            let u = baryon::core::hydro::eos::u_from_entropy(gamma, g.entropy[i], g.rho[i]);
            let ok = n_h_cm3(g.rho[i]) > sf.threshold_nh_cm3
                && temperature_k_h2(u, gamma, g.h2_fraction[i]) < sf.t_max_k
                && g.div_v[i] < 0.0;
            before.insert(p.id[i], (p.mass[i], ok));
            if p.ti_end[i] != ti || !ok {
                continue;
            }
            let dt = tl.time(ti) - tl.time(p.ti_begin[i]);
            let t_ff = (3.0 * std::f64::consts::PI / (32.0 * G * g.rho[i])).sqrt();
            let m_star = g.initial_mass[i] / stars_per_gas as f64;
            let prob = (p.mass[i] / m_star * (1.0 - (-sf.efficiency * dt / t_ff).exp())).min(1.0);
            let m_formed = if p.mass[i] < 1.5 * m_star {
                p.mass[i]
            } else {
                m_star
            };
            out.expected += prob * m_formed;
            out.variance += prob * (1.0 - prob) * m_formed * m_formed;
        }
        let r = sim.step();
        let p = &sim.particles;
        let gas_now: HashMap<u64, f64> = (0..p.count(Species::Gas))
            .map(|i| (p.id[i], p.mass[i]))
            .collect();
        for (id, (m, ok)) in &before {
            let now = gas_now.get(id).copied().unwrap_or(0.0);
            if now < *m {
                out.spawns += 1;
                out.bad += (!ok) as usize;
                out.converted += (now == 0.0) as usize;
            }
        }
        out.formed += r.mass_formed;
        out.mass_drift = out
            .mass_drift
            .max((exact_sum(&sim.particles.mass) / m0 - 1.0).abs());
    }
    assert_eq!(
        sim.star_totals.stars_formed as usize,
        sim.particles.count(Species::NewStars)
    );
    out
}

#[test]
fn star_formation_rate_follows_schmidt_law() {
    for n_h in [1.0, 10.0, 100.0] {
        let o = run(n_h, 4, 30);
        let sigma = o.variance.sqrt();
        println!(
            "n_H {n_h}: formed {:.4e}, expected {:.4e} ± {:.2e} (1σ), {} spawns, {} conversions",
            o.formed, o.expected, sigma, o.spawns, o.converted
        );
        assert!(o.spawns > 20, "enough stars to test: {}", o.spawns);
        assert!(
            (o.formed - o.expected).abs() < 3.0 * sigma,
            "n_H {n_h}: off by {:.1}σ",
            (o.formed - o.expected) / sigma
        );
        assert_eq!(o.bad, 0, "stars from ineligible gas");
        assert!(o.mass_drift < 1e-15, "mass drift {}", o.mass_drift);
    }
}

#[test]
fn mass_is_conserved_exactly_through_star_formation() {
    // N_g→* = 1 converts whole particles; 4 spawns and converts the last quarter.
    for n in [1, 4] {
        let o = run(100.0, n, 20);
        println!(
            "N = {n}: {} spawns, {} conversions, mass drift {:.1e}",
            o.spawns, o.converted, o.mass_drift
        );
        assert!(o.converted > 0);
        assert!(o.mass_drift < 1e-15, "mass drift {}", o.mass_drift);
    }
}

#[test]
fn nothing_forms_below_the_threshold() {
    let sets = ["star_formation.threshold_nh_cm3=20".to_string()];
    let cfg = Config::load(std::path::Path::new("config/sf_box.toml"), &sets).unwrap();
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    for _ in 0..20 {
        assert_eq!(sim.step().stars_formed, 0);
    }
}

/// Gas particles of unequal mass (spawning leaves 3/4, 1/2, 1/4 of the initial
/// mass) keep the SPH mass constraint (4π/3) h³ ρ = N_ngb m_g,initial: ρ summed
/// here directly over every gas particle (no tree) at the solved h agrees
/// with the constraint to the solver's tolerance (1e-4) for every active gas
/// particle after star formation.
#[test]
fn unequal_masses_keep_the_kernel_mass() {
    use baryon::core::hydro::kernel::w;
    let sets = ["ic.n_h_cm3=100.0".to_string(), "ic.n_side=10".to_string()];
    let cfg = Config::load(std::path::Path::new("config/sf_box.toml"), &sets).unwrap();
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    for _ in 0..30 {
        sim.step();
    }
    // One more step: the active gas has a fresh h and ρ on these masses.
    let r = sim.step();
    assert!(r.n_active_gas > 0);
    let p = &sim.particles;
    let ng = p.count(Species::Gas);
    let m0 = p.gas.initial_mass[0];
    assert!(
        p.mass[..ng].iter().any(|&m| m < 0.99 * m0),
        "some gas lost mass to stars"
    );
    let target = cfg.hydro.neighbours * m0;
    let boundary = cfg.ic.boundary();
    let mut worst = 0.0f64;
    for i in (0..ng).filter(|&i| sim.active()[i]) {
        let h = p.gas.h[i];
        let rho: f64 = (0..ng)
            .map(|j| p.mass[j] * w(boundary.separation(p.pos[i], p.pos[j]).length(), h))
            .sum();
        let enclosed = 4.0 / 3.0 * std::f64::consts::PI * h.powi(3) * rho;
        worst = worst.max((enclosed / target - 1.0).abs());
    }
    println!("worst |(4π/3) h³ ρ / M_kernel − 1| = {worst:.2e}");
    assert!(worst < 2e-4, "{worst}");
}
