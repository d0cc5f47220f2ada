//! Cooling as measurements: the error in T after a fixed time against the
//! reference integration, against the kick length and the substep size, with
//! the cost per particle update; and the cost of the molecular fraction and
//! the cooling per active gas particle in a step.

use crate::core::cooling::integrate::CoolingSolver;
use crate::core::cooling::seed::SeedCooling;
use crate::core::cooling::Cooling;
use crate::core::gravity::{GravityModel, GravityParams};
use crate::core::h2::H2Params;
use crate::core::scene::slab::{h2_slab, SlabParams};
use crate::core::sim::{Physics, Simulation, TimeParams};
use crate::core::units::{
    myr_to_internal, rho_of_n_h, temperature_k_h2, u_of_temperature, ENERGY_PER_MASS_UNIT_CGS,
    MYR_S,
};
use std::time::Instant;

/// One gas state of the cooling-box grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxGas {
    /// Hydrogen density [cm⁻³].
    pub n_h: f64,
    /// Initial temperature [K].
    pub t0: f64,
    /// [Fe/H].
    pub feh: f64,
    /// H2 fraction.
    pub f_h2: f64,
}

/// The grid of `config/cooling_box.toml`: 4 densities × 4 temperatures × 3
/// metallicities × 2 H2 fractions.
pub fn box_grid() -> Vec<BoxGas> {
    let mut out = Vec::new();
    for n_h in [0.01, 1.0, 100.0, 1e4] {
        for t0 in [300.0, 3000.0, 1e5, 1e7] {
            for feh in [-3.0, -1.0, 0.0] {
                for f_h2 in [0.0, 0.1] {
                    out.push(BoxGas { n_h, t0, feh, f_h2 });
                }
            }
        }
    }
    out
}

const GAMMA: f64 = crate::core::units::GAMMA_MONATOMIC;
const FLOOR_K: f64 = 100.0;

/// T [K] after `t_myr` by the reference integration (RK4 at 1e-4 of the
/// cooling time, direct cooling function, cgs).
pub fn reference_temperature(g: &BoxGas, t_myr: f64, model: &SeedCooling) -> f64 {
    let rho_cgs = rho_of_n_h(g.n_h) * crate::core::units::DENSITY_UNIT_CGS;
    let to_k = |u: f64| temperature_k_h2(u / ENERGY_PER_MASS_UNIT_CGS, GAMMA, g.f_h2);
    let rate = |u: f64| model.lambda(to_k(u), g.n_h, g.f_h2, g.feh) / rho_cgs;
    let u0 = u_of_temperature(g.t0, GAMMA) * ENERGY_PER_MASS_UNIT_CGS;
    let floor = u_of_temperature(FLOOR_K, GAMMA) * ENERGY_PER_MASS_UNIT_CGS;
    to_k(crate::reference::cooling::rk4(
        u0,
        t_myr * MYR_S,
        0.0,
        floor,
        rate,
    ))
}

/// One setting of the cooling integration on the box.
#[derive(Clone, Debug, PartialEq)]
pub struct CoolingRow {
    /// Kick length [Myr].
    pub dt_myr: f64,
    /// Relative change of u per implicit substep.
    pub substep_change: f64,
    /// Tabulated metal lines (else the direct level populations).
    pub tabulated: bool,
    /// Largest relative error in T over the grid.
    pub worst: f64,
    /// Mean relative error in T.
    pub mean: f64,
    /// Mean substeps per particle update.
    pub substeps: f64,
    /// Mean cooling-rate evaluations per particle update.
    pub evaluations: f64,
    /// Wall time per particle update, one thread [µs].
    pub us_per_update: f64,
}

/// CSV header of [`CoolingRow`].
pub const COOLING_HEADER: &str =
    "dt_myr,substep_change,tabulated,worst_t_error,mean_t_error,substeps_per_update,evaluations_per_update,us_per_update";

impl CoolingRow {
    /// The row as CSV.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{:.3e},{:.3e},{:.2},{:.1},{:.3}",
            self.dt_myr,
            self.substep_change,
            self.tabulated,
            self.worst,
            self.mean,
            self.substeps,
            self.evaluations,
            self.us_per_update
        )
    }
}

/// Integrates every gas of `grid` over `t_myr` in kicks of `dt_myr` with
/// `cooling`, and compares with `reference` temperatures.
pub fn box_row(
    grid: &[BoxGas],
    reference: &[f64],
    t_myr: f64,
    dt_myr: f64,
    cooling: &Cooling,
) -> CoolingRow {
    let steps = (t_myr / dt_myr).round() as usize;
    let dt = myr_to_internal(dt_myr);
    let (mut substeps, mut evals) = (0u64, 0u64);
    let mut errors = Vec::new();
    let clock = Instant::now();
    for (g, &t_ref) in grid.iter().zip(reference) {
        let rho = rho_of_n_h(g.n_h);
        let mut a =
            crate::core::hydro::eos::entropy_from_u(GAMMA, u_of_temperature(g.t0, GAMMA), rho);
        for _ in 0..steps {
            let (next, rep) = cooling.cool_entropy_report(a, rho, 0.0, dt, g.feh, g.f_h2);
            a = next;
            substeps += rep.substeps as u64;
            evals += rep.evaluations as u64;
        }
        let t = temperature_k_h2(
            crate::core::hydro::eos::u_from_entropy(GAMMA, a, rho),
            GAMMA,
            g.f_h2,
        );
        errors.push((t / t_ref - 1.0).abs());
    }
    let wall = clock.elapsed().as_secs_f64();
    let updates = (grid.len() * steps) as f64;
    CoolingRow {
        dt_myr,
        substep_change: cooling.solver.substep_change,
        tabulated: cooling.table.is_some(),
        worst: errors.iter().copied().fold(0.0, f64::max),
        mean: errors.iter().sum::<f64>() / errors.len() as f64,
        substeps: substeps as f64 / updates,
        evaluations: evals as f64 / updates,
        us_per_update: 1e6 * wall / updates,
    }
}

/// Cost of the molecular fraction and of the cooling in a step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepCost {
    /// Gas particles.
    pub n_gas: usize,
    /// Young star clusters (sources of the UV field).
    pub sources: usize,
    /// H2 update per active gas particle [µs] (UV tree build and walk, KMT).
    pub h2_us: f64,
    /// The rest of the step per active gas particle [µs] (cooling kicks, drift).
    pub cooling_us: f64,
}

/// Runs the h2_slab scene with cooling on for `steps` steps on all threads.
pub fn step_cost(n_side: usize, clusters: usize, steps: usize) -> StepCost {
    let slab = SlabParams {
        n_side,
        n_layers: n_side,
        size_kpc: 4.0,
        scale_height_kpc: 0.1,
        n_h_mid_cm3: 10.0,
        temperature_k: 5000.0,
        metallicity_feh: 0.0,
        metallicity_gradient_dex_per_kpc: -0.1,
        clusters,
        cluster_mass_msun: 1e4,
        age_spread_myr: 10.0,
        gamma: GAMMA,
        seed: 1,
    };
    let physics = Physics {
        h2: Some(H2Params::default()),
        cooling_floor_k: Some(FLOOR_K),
        ..Physics::gravity_only(GravityModel::None, GravityParams::default())
    };
    let time = TimeParams {
        dt_max: myr_to_internal(0.1),
        ..Default::default()
    };
    let mut sim = Simulation::with_physics(h2_slab(&slab), physics, time, 0.0);
    let (mut h2_s, mut total_s, mut updates) = (0.0, 0.0, 0u64);
    for _ in 0..steps {
        let clock = Instant::now();
        let r = sim.step();
        total_s += clock.elapsed().as_secs_f64();
        h2_s += sim.h2.as_ref().map_or(0.0, |h| h.stats.seconds);
        updates += r.n_active_gas as u64;
    }
    let per = 1e6 / updates.max(1) as f64;
    StepCost {
        n_gas: n_side * n_side * n_side,
        sources: clusters,
        h2_us: h2_s * per,
        cooling_us: (total_s - h2_s) * per,
    }
}

/// The suite: kick length 0.1–100 Myr and substep size 0.01–0.2 at 1 Myr, with
/// the table and with the direct solution, over 100 Myr of the cooling box.
pub fn cooling_bench(mut each: impl FnMut(&CoolingRow)) -> Vec<CoolingRow> {
    let model = SeedCooling::new();
    let grid = box_grid();
    let t_myr = 100.0;
    let reference: Vec<f64> = grid
        .iter()
        .map(|g| reference_temperature(g, t_myr, &model))
        .collect();
    let mut rows = Vec::new();
    let tab = Cooling::new(FLOOR_K, GAMMA);
    let direct = Cooling::with_options(FLOOR_K, GAMMA, false, false);
    let mut run = |c: &Cooling, dt: f64| {
        let row = box_row(&grid, &reference, t_myr, dt, c);
        each(&row);
        rows.push(row);
    };
    for dt in [0.1, 1.0, 10.0, 100.0] {
        run(&tab, dt);
    }
    for change in [0.01, 0.2] {
        let c = Cooling {
            solver: CoolingSolver {
                substep_change: change,
                ..CoolingSolver::default()
            },
            ..tab.clone()
        };
        run(&c, 1.0);
    }
    run(&direct, 1.0);
    rows
}

/// `baryon bench cooling`: the cooling box into `out/cooling.csv`, the H2 +
/// cooling step cost into `out/cooling_step.csv`.
pub fn run(out: &std::path::Path) -> std::io::Result<()> {
    println!("cooling box, 96 gas states, 100 Myr, one thread; error against RK4 at 1e-4 t_cool");
    let mut table = super::Table::create(out, "cooling.csv", COOLING_HEADER, true)?;
    let mut sink = table.sink();
    cooling_bench(|r| sink.row(&r.csv()));
    sink.result()?;
    let csv_path = table.close()?;
    let header = "n_gas,sources,h2_us_per_particle,cooling_us_per_particle,threads";
    println!("h2_slab with cooling, 20 steps of 0.1 Myr");
    let mut step = super::Table::create(out, "cooling_step.csv", header, true)?;
    for (n_side, clusters) in [(32, 100), (32, 1000), (48, 1000)] {
        let c = step_cost(n_side, clusters, 20);
        step.row(&format!(
            "{},{},{:.3},{:.3},{}",
            c.n_gas,
            c.sources,
            c.h2_us,
            c.cooling_us,
            rayon::current_num_threads()
        ))?;
    }
    let step_path = step.close()?;
    println!("wrote {} and {}", csv_path.display(), step_path.display());
    Ok(())
}
