//! Where an SPH step spends its time: a Sedov blast at 32³, all particles
//! active for the first steps (synchronised), with the shares of the phases.

use baryon::core::gravity::{GravityModel, GravityParams};
use baryon::core::hydro::sph::HydroParams;
use baryon::core::scene::gas::{gas_box, GasBoxParams};
use baryon::core::sim::{Physics, Simulation, TimeParams};
use glam::DVec3;
use std::time::Instant;

fn main() {
    let (p, boundary) = gas_box(&GasBoxParams {
        n_side: 32,
        size: 1.0,
        density: 1.0,
        pressure: 1.0,
        velocity: DVec3::ZERO,
        gamma: 5.0 / 3.0,
    });
    let physics = Physics {
        gravity_model: GravityModel::None,
        gravity: GravityParams::default(),
        hydro: Some(HydroParams {
            shape: baryon::core::tree::TreeShape {
                leaf_size: std::env::var("LEAF")
                    .map(|s| s.parse().unwrap())
                    .unwrap_or(8),
                group_size: 64,
                ..Default::default()
            },
            ..Default::default()
        }),
        boundary,
        ..Physics::gravity_only(GravityModel::None, GravityParams::default())
    };
    let time = TimeParams {
        eta: 0.025,
        dt_max: 1e-3,
        reorder_every: 64,
    };
    let mut sim = Simulation::with_physics(p, physics, time, 0.0);
    let mut sums = [0.0; 3];
    let clock = Instant::now();
    let steps = 10;
    for _ in 0..steps {
        sim.step();
        let s = sim.hydro.as_ref().unwrap().stats;
        for (sum, x) in sums.iter_mut().zip(s.seconds) {
            *sum += x;
        }
    }
    let total = clock.elapsed().as_secs_f64();
    let n = sim.particles.len() as f64 * steps as f64;
    println!(
        "{} threads: {:.2} us per particle-step; tree+predict {:.2}, density {:.2}, forces {:.2}, rest {:.2} us",
        rayon::current_num_threads(),
        1e6 * total / n,
        1e6 * sums[0] / n,
        1e6 * sums[1] / n,
        1e6 * sums[2] / n,
        1e6 * (total - sums.iter().sum::<f64>()) / n
    );
}
