//! Supernova feedback (seed ch. 4 §6) on the `feedback_blast` scene (one star
//! of 1e6 M☉ born at t = 0 in uniform gas at rest) and on the share plan:
//! - the kinetic (or thermal) energy given to the neighbours equals
//!   α_fb ε_SN m_* = 1e54 erg to 1e-10 relative, the kernel weights sum to one,
//!   and a remnant at the star's position is left out;
//! - kicks point away from the star (cosine 1 to 1e-12);
//! - decoupled particles feel and exert no hydro force until recoupled;
//! - heated particles do not cool while cooling is off, and cool after;
//! - the feedback limiter: after every step no gas particle's remaining step
//!   exceeds C h / max(v_sig, |v| − 1 km/s) — in a box of cold gas whose only
//!   motion is a 1 km/s wave a kicked particle's speed is its kicks, so a kick
//!   the step did not see fails this (it does with the limiter removed: 2e-3
//!   against a Courant 2.5e-4).

use baryon::config::Config;
use baryon::core::feedback::{Birth, FeedbackParams};
use baryon::core::hydro::density::DensityParams;
use baryon::core::particles::Species;
use baryon::core::sim::Simulation;
use baryon::core::space::Boundary;
use baryon::core::tree::{Tree, TreeShape};
use baryon::core::units::{myr_to_internal, ENERGY_UNIT_ERG};
use glam::DVec3;

fn blast(sets: &[&str]) -> Simulation {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::load(std::path::Path::new("config/feedback_blast.toml"), &sets).unwrap();
    baryon::setup::simulation(&cfg).expect("initial conditions")
}

fn star_pos(sim: &Simulation) -> DVec3 {
    sim.particles.pos[sim.particles.range(Species::NewStars).start]
}

#[test]
fn feedback_injects_its_energy_budget() {
    let budget = 0.1 * 1e49 * 1e6;
    // Kinetic: the gas was at rest, so its kinetic energy at t = 0 is the feedback's.
    let mut sim = blast(&[]);
    let e = sim.energies();
    let injected = sim.star_totals.feedback_energy * ENERGY_UNIT_ERG;
    assert!((injected / budget - 1.0).abs() < 1e-10, "{injected}");
    assert!(
        (e.kinetic * ENERGY_UNIT_ERG / budget - 1.0).abs() < 1e-10,
        "kinetic {}",
        e.kinetic
    );
    // Thermal: the thermal energy rises by the budget.
    let cold = blast(&["scene.modules=[\"hydro\"]"]).energies().thermal;
    let mut hot = blast(&["feedback.model=\"thermal\""]);
    let de = (hot.energies().thermal - cold) * ENERGY_UNIT_ERG;
    assert!((de / budget - 1.0).abs() < 1e-10, "thermal {de}");
    // Weights sum to one; a remnant on the star is left out of the shares and the h.
    let (p, _) = baryon::core::scene::star_forming::UniformGas {
        n_side: 12,
        size_kpc: 1.0,
        n_h_cm3: 1.0,
        temperature_k: 1e4,
        gamma: 5.0 / 3.0,
    }
    .particles();
    let tree = Tree::build(&p.pos, &p.mass, TreeShape::default());
    let boundary = Boundary::Periodic { size: DVec3::ONE };
    let dp = DensityParams {
        kernel_mass: 50.0 * p.mass[0],
        tolerance: 1e-8,
        h_max: 0.49,
    };
    let on = tree.order.iter().position(|&i| i == 100).unwrap();
    let x = tree.pos[on];
    let fb = FeedbackParams::default();
    let b = |remnant| Birth {
        id: 9999,
        pos: x,
        mass: 1e-4,
        h: 0.1,
        n_h: 1.0,
        remnant,
    };
    let (h_with, with) = fb.plan(&b(None), &tree, &boundary, &dp);
    let (h_without, without) = fb.plan(&b(Some(on)), &tree, &boundary, &dp);
    for shares in [&with, &without] {
        let w: f64 = shares.iter().map(|s| s.weight).sum();
        let en: f64 = shares.iter().map(|s| s.energy).sum();
        assert!((w - 1.0).abs() < 1e-12 && (en / fb.energy(1e-4, 1.0) - 1.0).abs() < 1e-12);
    }
    assert!(with.iter().any(|s| s.k == on) && !without.iter().any(|s| s.k == on));
    assert!(
        h_without > h_with,
        "the remnant's mass is not counted in the star's kernel"
    );
    let _ = sim.step();
}

#[test]
fn kicks_point_away_from_the_star() {
    let sim = blast(&[]);
    let x0 = star_pos(&sim);
    let p = &sim.particles;
    let mut kicked = 0;
    for i in 0..p.count(Species::Gas) {
        // Velocity at t = 0: before the opening half kick.
        let v = sim.synchronous_velocities()[i];
        if v.length() > 0.0 {
            let d = p.pos[i] - x0;
            let cos = v.dot(d) / (v.length() * d.length());
            assert!((cos - 1.0).abs() < 1e-12, "particle {i}: cos {cos}");
            kicked += 1;
        }
    }
    assert!((30..80).contains(&kicked), "{kicked} neighbours kicked");
}

#[test]
fn decoupled_particles_feel_no_hydro_force_until_recoupled() {
    let mut sim = blast(&[
        "feedback.model=\"kinetic_decoupled\"",
        "feedback.decoupled_max_myr=1.0",
        "feedback.recouple_nh_cm3=0.0",
    ]);
    let ng = sim.particles.count(Species::Gas);
    let v0 = sim.synchronous_velocities();
    let kicked: Vec<usize> = (0..ng).filter(|&i| v0[i].length() > 0.0).collect();
    let ids: Vec<u64> = kicked.iter().map(|&i| sim.particles.id[i]).collect();
    let t_end = myr_to_internal(1.0);
    let mut recoupled_changed = false;
    while sim.time() < 2.0 * t_end {
        sim.step();
        let v = sim.synchronous_velocities();
        let p = &sim.particles;
        for (&id, &v_kick) in ids
            .iter()
            .zip(kicked.iter().map(|&i| v0[i]).collect::<Vec<_>>().iter())
        {
            let i = p.id.iter().position(|&x| x == id).unwrap();
            let dv = (v[i] - v_kick).length() / v_kick.length();
            if sim.time() < t_end * (1.0 - 1e-9) {
                // No gravity and no hydro force: ballistic, velocity unchanged.
                assert!(
                    dv < 1e-12,
                    "decoupled particle {id} changed velocity by {dv}"
                );
            } else if dv > 1e-3 {
                recoupled_changed = true;
            }
        }
    }
    assert!(
        recoupled_changed,
        "after recoupling the hydro forces brake the kicked gas"
    );
}

#[test]
fn thermal_feedback_particles_do_not_cool_while_switched_off() {
    let mut sim = blast(&[
        "scene.modules=[\"hydro\", \"feedback\", \"cooling\"]",
        "feedback.model=\"thermal\"",
        "feedback.cooling_off_myr=2.0",
        "ic.n_h_cm3=10.0",
        "time.end_myr=6.0",
    ]);
    let ng = sim.particles.count(Species::Gas);
    let off = myr_to_internal(2.0);
    let heated: Vec<u64> = (0..ng)
        .filter(|&i| sim.particles.gas.cooling_off_until[i] > 0.0)
        .map(|i| sim.particles.id[i])
        .collect();
    assert!(!heated.is_empty());
    let entropy_of = |sim: &Simulation, id: u64| {
        let i = sim.particles.id.iter().position(|&x| x == id).unwrap();
        sim.particles.gas.entropy[i]
    };
    let mut last: Vec<f64> = heated.iter().map(|&id| entropy_of(&sim, id)).collect();
    let mut cooled_after = false;
    while sim.time() < 3.0 * off {
        sim.step();
        for (k, &id) in heated.iter().enumerate() {
            let a = entropy_of(&sim, id);
            if sim.time() < off {
                // Only viscous heating can change it while cooling is off.
                assert!(
                    a >= last[k] * (1.0 - 1e-12),
                    "heated particle {id} cooled at t = {}",
                    sim.time()
                );
            } else if a < last[k] * 0.999 {
                cooled_after = true;
            }
            last[k] = a;
        }
    }
    assert!(cooled_after, "cooling resumes after cooling_off_myr");
}

#[test]
fn feedback_limiter_shortens_kicked_particle_step() {
    // Stars form and kick gas throughout the box; kicked particles may be inactive.
    let cfg = Config::load(
        std::path::Path::new("config/sf_box.toml"),
        &[
            "scene.modules=[\"hydro\", \"star_formation\", \"feedback\"]".into(),
            "ic.n_side=12".into(),
            "ic.n_h_cm3=100.0".into(),
            // Kicks of ~70 km/s on 50 pc kernels: Courant steps ~0.2 Myr, far
            // below the 2 Myr steps of the cold gas around.
            "ic.size_kpc=0.25".into(),
            "feedback.efficiency=1.0".into(),
            "time.max_dt_myr=2.0".into(),
        ],
    )
    .unwrap();
    let mut sim = baryon::setup::simulation(&cfg).expect("initial conditions");
    let courant = cfg.hydro.courant;
    let (mut woken, mut formed) = (0, 0);
    for _ in 0..40 {
        let r = sim.step();
        woken += r.woken;
        formed += r.stars_formed;
        let p = &sim.particles;
        let tl = sim.timeline;
        for i in 0..p.count(Species::Gas) {
            let remaining = tl.time(p.ti_end[i]) - sim.time();
            let dt_c = courant * p.gas.h[i] / p.gas.v_sig_max[i].max(p.vel[i].length() - 1.0);
            assert!(
                remaining <= dt_c * (1.0 + 1e-9),
                "particle {i}: {remaining} > Courant {dt_c}"
            );
        }
    }
    println!("{formed} stars, {woken} wake-ups");
    assert!(formed > 10 && woken > 0);
}
