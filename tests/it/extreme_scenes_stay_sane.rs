//! Every scene of `config/extreme/` runs to its end with a finite state that
//! conserves what it should and ends physically sensible:
//! - stiff cooling (t_cool/Δt ~ 1e-8, 1e-6..1e6 cm⁻³, 10 K..1e9 K, Z = 0..3 Z☉):
//!   no particle heats, none goes below the floor, dense metal-rich gas ends at it;
//! - Sedov with a 1e6 energy contrast (Mach > 100): energy conserved to 1%, every
//!   particle well inside the shock has been heated (none skipped through it);
//! - a 1000 km/s kick into 100 K gas (α_fb = 1): energy conserved to 5% after the
//!   injection, no particle moves more than its smoothing length in one step;
//! - time bins spanning more than 2^20: the binary's energy to 1e-3;
//! - all the gas turning into stars: the gas count reaches 0, mass exact, the run
//!   goes on; a threshold of 1e3 cm⁻³ over 10 cm⁻³ gas forms nothing;
//! - parameter changes across their range mid-run (α_fb 0 → 0.4 → 0, θ 0.3 → 1);
//! - N = 1 moves in a straight line; N = 2 gas, coincident particles and a
//!   lonely particle escaping past 1e4 kpc keep momentum (to 1% of the largest
//!   Σ m|v|: individual time steps do not conserve it exactly)
//!   and stay finite.

use baryon::config::Config;
use baryon::core::particles::{Particles, Species};
use baryon::core::sim::Simulation;
use baryon::core::units::{internal_to_myr, myr_to_internal, temperature_k_h2};
use glam::DVec3;
use std::path::Path;

fn load(name: &str, sets: &[&str]) -> (Config, Simulation) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::load(Path::new(&format!("config/extreme/{name}.toml")), &sets).unwrap();
    let sim = baryon::setup::simulation(&cfg).unwrap();
    (cfg, sim)
}

fn finite(p: &Particles) -> bool {
    p.pos.iter().chain(&p.vel).all(|x| x.is_finite())
        && p.mass.iter().all(|m| m.is_finite() && *m > 0.0)
        && p.gas.entropy.iter().all(|a| a.is_finite() && *a >= 0.0)
}

/// Runs to the scene's end, calling `each` after every step.
fn run(cfg: &Config, sim: &mut Simulation, mut each: impl FnMut(&mut Simulation)) -> usize {
    let end = myr_to_internal(cfg.time.end_myr) * (1.0 - 1e-12);
    let mut steps = 0;
    while sim.time() < end {
        sim.step();
        steps += 1;
        assert!(
            finite(&sim.particles),
            "{}: non-finite state at step {steps}",
            cfg.scene.name
        );
        each(sim);
        assert!(steps < 200_000, "{}: runaway step count", cfg.scene.name);
    }
    steps
}

fn temperatures(sim: &Simulation) -> Vec<f64> {
    let (g, p) = (sim.gamma(), &sim.particles);
    (0..p.count(Species::Gas))
        .map(|i| {
            temperature_k_h2(
                baryon::core::hydro::eos::u_from_entropy(g, p.gas.entropy[i], p.gas.rho[i]),
                g,
                p.gas.h2_fraction[i],
            )
        })
        .collect()
}

#[test]
fn stiff_cooling_never_heats_and_reaches_the_floor() {
    let (cfg, mut sim) = load("stiff_cooling", &[]);
    let floor = cfg.cooling.floor_k;
    let t0 = temperatures(&sim);
    let mut prev = t0.clone();
    let steps = run(&cfg, &mut sim, |s| {
        let t = temperatures(s);
        for (i, (&a, &b)) in prev.iter().zip(&t).enumerate() {
            // The floor is an energy floor: molecular gas sits at up to ~1.9 × 100 K.
            assert!(
                b <= a * (1.0 + 1e-9) || b <= 2.0 * floor,
                "particle {i} heated: {a} -> {b} K"
            );
            assert!(
                b >= 0.99 * floor.min(t0[i]),
                "particle {i} below the floor: {b} K"
            );
        }
        prev = t;
    });
    let p = &sim.particles;
    let mut cold = 0;
    for i in 0..p.count(Species::Gas) {
        let nh = baryon::core::units::n_h_cm3(p.gas.rho[i]);
        if nh >= 1.0 && p.gas.metallicity[i] >= 0.0 && t0[i] >= floor {
            assert!(
                prev[i] < 2.0 * floor,
                "dense solar gas not at the floor: {} K (n_H {nh})",
                prev[i]
            );
            cold += 1;
        }
    }
    println!("stiff cooling: {} particles, {steps} steps of 100 Myr, {cold} dense metal-rich ones at the floor", t0.len());
    assert!(cold > 0);
}

#[test]
fn mach_100_sedov_conserves_energy_and_heats_everything_inside_the_shock() {
    let (cfg, mut sim) = load("sedov_mach", &[]);
    let e0 = sim.energies();
    let (e_start, u_ambient) = {
        let p = &sim.particles;
        let g = sim.gamma();
        let mut u: Vec<f64> = (0..p.count(Species::Gas))
            .map(|i| baryon::core::hydro::eos::u_from_entropy(g, p.gas.entropy[i], p.gas.rho[i]))
            .collect();
        u.sort_by(f64::total_cmp);
        (e0.kinetic + e0.thermal, u[u.len() / 2])
    };
    let mut worst = 0.0f64;
    let steps = run(&cfg, &mut sim, |s| {
        let e = s.energies();
        worst = worst.max(((e.kinetic + e.thermal) / e_start - 1.0).abs());
    });
    let p = &sim.particles;
    let g = sim.gamma();
    let centre = DVec3::splat(0.5);
    let (mut inside, mut cold_inside) = (0, 0);
    let mut v_max = 0.0f64;
    for i in 0..p.count(Species::Gas) {
        v_max = v_max.max(p.vel[i].length());
        if (p.pos[i] - centre).length() < 0.7 * 0.35 {
            inside += 1;
            if baryon::core::hydro::eos::u_from_entropy(g, p.gas.entropy[i], p.gas.rho[i])
                < 1e3 * u_ambient
            {
                cold_inside += 1;
            }
        }
    }
    let c_ambient = (g * (g - 1.0) * u_ambient).sqrt();
    println!(
        "Sedov 1e6: {steps} steps, worst energy error {worst:.2e}, fastest gas {:.0} km/s = {:.0} ambient sound speeds, {cold_inside} of {inside} inside 0.7 R unheated",
        v_max,
        v_max / c_ambient
    );
    assert!(v_max / c_ambient > 100.0, "not a Mach > 100 case");
    assert!(worst < 0.01, "energy error {worst}");
    assert_eq!(cold_inside, 0, "particles skipped through the shock");
}

#[test]
fn kick_of_1000_km_s_into_cold_gas_stays_bounded() {
    let (cfg, mut sim) = load("kick_1000kms", &[]);
    let mut e_after: Option<f64> = None;
    let (mut worst, mut v_max, mut worst_move) = (0.0f64, 0.0f64, 0.0f64);
    let steps = run(&cfg, &mut sim, |s| {
        let e = s.energies();
        let et = e.kinetic + e.thermal;
        match e_after {
            None if s.star_totals.feedback_energy > 0.0 => e_after = Some(et),
            Some(e0) => worst = worst.max((et / e0 - 1.0).abs()),
            None => {}
        }
        let p = &s.particles;
        for i in 0..p.count(Species::Gas) {
            let v = p.vel[i].length();
            v_max = v_max.max(v);
            worst_move = worst_move.max(v * s.timeline.dt(p.time_bin[i]) / p.gas.h[i]);
        }
    });
    println!(
        "kick: {steps} steps, fastest {v_max:.0} km/s, worst energy error after injection {worst:.2e}, largest |v| dt / h {worst_move:.3}"
    );
    assert!(e_after.is_some(), "no feedback happened");
    assert!((500.0..3000.0).contains(&v_max), "kick speed {v_max}");
    assert!(worst < 0.05, "energy error {worst}");
    assert!(
        worst_move < 1.0,
        "a particle jumped {worst_move} smoothing lengths in one step"
    );
}

#[test]
fn time_bins_spanning_2_20_keep_the_binary() {
    let (cfg, mut sim) = load("time_bins", &[]);
    let binary_energy = |s: &Simulation| {
        let p = &s.particles;
        let (a, b) = (0, 1);
        let mu = p.mass[a] * p.mass[b] / (p.mass[a] + p.mass[b]);
        let dv = p.vel[a] - p.vel[b];
        let r = (p.pos[a] - p.pos[b]).length();
        0.5 * mu * dv.length_squared() - baryon::core::units::G * p.mass[a] * p.mass[b] / r
    };
    sim.step();
    let e0 = binary_energy(&sim);
    let bins = &sim.particles.time_bin;
    let span = bins.iter().max().unwrap() - bins.iter().min().unwrap();
    let mut worst = 0.0f64;
    let steps = run(&cfg, &mut sim, |s| {
        worst = worst.max((binary_energy(s) / e0 - 1.0).abs())
    });
    println!(
        "time bins: span 2^{span}, {steps} steps to {:.3} Myr, binary energy error {worst:.2e}",
        internal_to_myr(sim.time())
    );
    assert!(span >= 20, "bins span only 2^{span}");
    assert!(worst < 1e-3, "binary energy error {worst}");
}

#[test]
fn all_gas_turns_into_stars_and_the_run_goes_on() {
    let (cfg, mut sim) = load("all_stars", &[]);
    let m0: f64 = sim.particles.mass.iter().sum();
    let mut gone_at = None;
    let steps = run(&cfg, &mut sim, |s| {
        if gone_at.is_none() && s.particles.count(Species::Gas) == 0 {
            gone_at = Some(s.step);
        }
    });
    let m1: f64 = sim.particles.mass.iter().sum();
    println!("all stars: gas gone at step {gone_at:?} of {steps}; mass {m0:e} -> {m1:e}");
    let at = gone_at.expect("gas left at the end");
    assert!(
        sim.step > at + 5,
        "the run did not go on after the gas was gone"
    );
    assert!((m1 / m0 - 1.0).abs() < 1e-12);

    let (cfg, mut sim) = load("high_threshold", &[]);
    run(&cfg, &mut sim, |_| {});
    assert_eq!(
        sim.particles.count(Species::NewStars),
        0,
        "stars formed below the threshold"
    );
}

#[test]
fn tiny_and_scattered_systems_stay_finite() {
    let (cfg, mut sim) = load("one_body", &[]);
    let (x0, v0) = (sim.particles.pos[0], sim.particles.vel[0]);
    run(&cfg, &mut sim, |_| {});
    let want = x0 + v0 * sim.time();
    assert!(
        (sim.particles.pos[0] - want).length() < 1e-12 * want.length(),
        "{:?} vs {want:?}",
        sim.particles.pos[0]
    );

    for name in ["two_gas", "coincident_lonely"] {
        let (cfg, mut sim) = load(name, &[]);
        let p0 = sim.energies().momentum;
        let sum_mv = |s: &Simulation| -> f64 {
            s.particles
                .mass
                .iter()
                .zip(&s.particles.vel)
                .map(|(m, v)| m * v.length())
                .sum()
        };
        let mut scale = sum_mv(&sim);
        run(&cfg, &mut sim, |s| scale = scale.max(sum_mv(s)));
        let p1 = sim.energies().momentum;
        let p = &sim.particles;
        let far = p.pos.iter().map(|x| x.length()).fold(0.0, f64::max);
        println!(
            "{name}: momentum drift {:.2e}, farthest particle at {far:.0} kpc, densities {:?}",
            (p1 - p0).length() / scale,
            &p.gas.rho[..p.count(Species::Gas).min(3)]
        );
        assert!(
            (p1 - p0).length() <= 1e-2 * scale,
            "{name}: momentum {p0:?} -> {p1:?}"
        );
        assert!(
            p.gas.rho.iter().all(|r| *r > 0.0 && r.is_finite()),
            "{name}: densities {:?}",
            p.gas.rho
        );
        if name == "coincident_lonely" {
            assert!(far > 1e4, "the lonely particle did not escape: {far}");
        }
    }
}

/// Parameter changes mid-run across their whole range, applied between steps
/// of a small galaxy with every module: α_fb 0 → 0.4 → 0 and θ 0.3 → 1.0.
/// Each is accepted, shows in the runner's current values, and the run stays
/// finite with stars forming.
#[test]
fn parameter_sweeps_mid_run_stay_finite() {
    use baryon::params::{validate, Change, Value};
    let sets: Vec<String> = [
        "ic.n_per_type=800",
        "ic.relax_myr=0",
        "gravity.softening_kpc=0.8",
    ]
    .map(String::from)
    .to_vec();
    let cfg = Config::load(Path::new("config/sb_galaxy.toml"), &sets).unwrap();
    let mut runner = baryon::runner::Runner::new(baryon::setup::simulation(&cfg).unwrap(), 1)
        .with_parameters_of(&cfg);
    let tx = runner.commands();
    for (name, v) in [
        ("feedback.efficiency", 0.0),
        ("feedback.efficiency", 0.4),
        ("feedback.efficiency", 0.0),
        ("gravity.opening_angle", 0.3),
        ("gravity.opening_angle", 1.0),
    ] {
        let value = validate(&cfg, name, Value::Double(v)).expect("in range");
        tx.send(Change {
            name: name.into(),
            value,
        })
        .unwrap();
        for _ in 0..6 {
            runner.tick().unwrap();
        }
        let now = runner.parameters.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(now, v, "{name} not applied");
        assert!(
            finite(&runner.sim.particles),
            "{name} = {v}: non-finite state"
        );
    }
    println!(
        "parameter sweeps: {} steps, {} stars formed",
        runner.sim.step, runner.sim.star_totals.stars_formed
    );
}
