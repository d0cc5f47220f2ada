//! Star formation as a measurement: in the `sf_box`, the scatter of the SFR
//! measured step by step around the Schmidt rate Σ c* m / t_ff of the eligible
//! gas, against the number of stars per gas particle N_g→* and the particle
//! number, with the wall time (the seed's compromise, ch. 5 §1.3).

use crate::core::particles::Species;
use crate::core::sim::Simulation;
use crate::core::star_formation::{free_fall_time, GasState};
use std::time::Instant;

/// One setting.
#[derive(Clone, Debug, PartialEq)]
pub struct SfRow {
    /// Gas particles at the start.
    pub n_gas: usize,
    /// N_g→*.
    pub stars_per_gas: u32,
    /// Steps measured.
    pub steps: usize,
    /// Stars formed.
    pub stars: u64,
    /// Mean measured SFR over the mean Schmidt rate.
    pub mean_ratio: f64,
    /// rms of (SFR − Schmidt)/Schmidt over the steps.
    pub scatter: f64,
    /// Wall time [s].
    pub wall_s: f64,
    /// Particles at the end.
    pub n_end: usize,
}

/// CSV header of [`SfRow`].
pub const SF_HEADER: &str = "n_gas,stars_per_gas,steps,stars,mean_ratio,scatter,wall_s,n_end";

impl SfRow {
    /// The row as CSV.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{:.4},{:.4},{:.3},{}",
            self.n_gas,
            self.stars_per_gas,
            self.steps,
            self.stars,
            self.mean_ratio,
            self.scatter,
            self.wall_s,
            self.n_end
        )
    }
}

/// Schmidt rate of the eligible active gas [1e10 M☉ per internal time].
fn schmidt_rate(sim: &Simulation) -> f64 {
    let Some(sf) = sim.star_formation else {
        return 0.0;
    };
    let gamma = sim.gamma();
    let p = &sim.particles;
    let g = &p.gas;
    (0..p.count(Species::Gas))
        .filter(|&i| sf.eligible(&GasState::of(p, i, gamma), gamma))
        .map(|i| sf.efficiency * p.mass[i] / free_fall_time(g.rho[i]))
        .sum()
}

/// Runs `sim` (every gas particle on the same step: the box is uniform) for
/// `steps` steps and compares each step's formed mass with the Schmidt rate.
pub fn measure(mut sim: Simulation, steps: usize) -> SfRow {
    let n_gas = sim.particles.count(Species::Gas);
    let stars_per_gas = sim.star_formation.map_or(0, |s| s.stars_per_gas);
    let (mut sum_sfr, mut sum_s, mut sum_d2) = (0.0, 0.0, 0.0);
    let clock = Instant::now();
    let mut wall = 0.0;
    for _ in 0..steps {
        let expect = schmidt_rate(&sim);
        let t0 = clock.elapsed().as_secs_f64();
        let r = sim.step();
        wall += clock.elapsed().as_secs_f64() - t0;
        let sfr = r.mass_formed / r.dt_step;
        if expect > 0.0 {
            sum_d2 += ((sfr - expect) / expect).powi(2);
        }
        sum_sfr += sfr;
        sum_s += expect;
    }
    SfRow {
        n_gas,
        stars_per_gas,
        steps,
        stars: sim.star_totals.stars_formed,
        mean_ratio: sum_sfr / sum_s,
        scatter: (sum_d2 / steps as f64).sqrt(),
        wall_s: wall,
        n_end: sim.particles.len(),
    }
}

/// `baryon bench starformation`: N_g→* = 1, 2, 4, 8 at 16³ and N at 8³ and
/// 24³, into `out/starformation.csv`.
pub fn run(out: &std::path::Path) -> std::io::Result<()> {
    println!(
        "sf_box (n_H = 10 cm^-3, T = 100 K), 60 steps of 0.5 Myr, {} threads",
        rayon::current_num_threads()
    );
    let mut table = super::Table::create(out, "starformation.csv", SF_HEADER, true)?;
    let mut cases: Vec<(usize, u32)> = [1, 2, 4, 8].iter().map(|&n| (16, n)).collect();
    cases.extend([(8, 4), (24, 4)]);
    for (n_side, n) in cases {
        let sets = vec![
            format!("ic.n_side={n_side}"),
            format!("star_formation.stars_per_gas={n}"),
        ];
        let cfg = crate::config::Config::load(&super::scene("sf_box.toml"), &sets)
            .map_err(super::config_error)?;
        let sim = crate::setup::simulation(&cfg).map_err(super::config_error)?;
        table.row(&measure(sim, 60).csv())?;
    }
    println!("wrote {}", table.close()?.display());
    Ok(())
}
