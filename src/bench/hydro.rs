//! The hydro test problems as measurements: each runs a scene to its reference
//! time and returns the error against the exact solution with the work done,
//! for the tests (which bound the error) and `baryon bench hydro` (which tabulates
//! error against run time for each SPH accuracy knob).

use crate::core::hydro::sph::HydroParams;
use crate::core::particles::Species;
use crate::core::scene::gas::{sedov, sod, SedovParams, SodParams};
use crate::core::sim::{Physics, Simulation, TimeParams};
use crate::reference::riemann::{Riemann, State};
use glam::DVec3;
use std::time::Instant;

/// Work and wall time of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// Particles.
    pub n: usize,
    /// Steps taken.
    pub steps: u64,
    /// Gas-particle force computations (active gas summed over steps).
    pub updates: u64,
    /// Wake-ups by the time-step limiter.
    pub woken: u64,
    /// Wall time of the run, initial conditions excluded [s].
    pub wall_s: f64,
}

impl Work {
    /// Wall time per gas-particle update [µs].
    pub fn us_per_update(&self) -> f64 {
        1e6 * self.wall_s / self.updates.max(1) as f64
    }
}

/// Steps until the first synchronised step at or after `t` (all densities fresh).
fn run_to(sim: &mut Simulation, t: f64, work: &mut Work) {
    loop {
        let r = sim.step();
        work.steps += 1;
        work.updates += r.n_active_gas as u64;
        work.woken += r.woken as u64;
        assert!(work.steps < 1_000_000, "runaway step count");
        if r.synchronised && sim.time() >= t * (1.0 - 1e-12) {
            return;
        }
    }
}

/// End time of the Sod runs (internal units).
pub const SOD_T_END: f64 = 0.2;

/// Runs the Sod tube to t = 0.2 and returns the L1 density error per particle
/// over 0.6 < x < 1.5 (the region reached by the waves from x = 1).
pub fn sod_error(params: &SodParams, hydro: HydroParams) -> (f64, Work) {
    let (particles, boundary) = sod(params);
    let time = TimeParams {
        eta: 0.025,
        dt_max: SOD_T_END / 64.0,
        reorder_every: 32,
    };
    let clock = Instant::now();
    let mut sim =
        Simulation::with_physics(particles, Physics::gas_only(boundary, hydro), time, 0.0);
    let mut work = Work {
        n: sim.particles.len(),
        ..Default::default()
    };
    run_to(&mut sim, SOD_T_END, &mut work);
    work.wall_s = clock.elapsed().as_secs_f64();
    let exact = Riemann::new(
        State {
            rho: params.left.0,
            u: 0.0,
            p: params.left.1,
        },
        State {
            rho: params.right.0,
            u: 0.0,
            p: params.right.1,
        },
        params.gamma,
    );
    let p = &sim.particles;
    let t = sim.time();
    let (mut sum, mut n) = (0.0, 0usize);
    for i in p.range(Species::Gas) {
        let x = p.pos[i].x;
        if x > 0.6 && x < 1.5 {
            sum += (p.gas.rho[i] - exact.sample((x - 1.0) / t).rho).abs();
            n += 1;
        }
    }
    (sum / n.max(1) as f64, work)
}

/// The Sedov–Taylor constant ξ₀ for γ = 5/3.
pub const SEDOV_XI0: f64 = 1.15167;

/// One measurement of a Sedov blast.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SedovPoint {
    /// Time [internal].
    pub t: f64,
    /// Measured shock radius over ξ₀ (E t²/ρ)^(1/5), minus one.
    pub radius_error: f64,
    /// |ΔE / E| since the start.
    pub energy_error: f64,
    /// Peak of the radially binned density.
    pub peak_density: f64,
    /// Wake-ups by the limiter so far.
    pub woken: u64,
}

/// The shock radius of a blast centred in the box: where the radially binned
/// density, coming in from outside, first reaches half-way between the ambient
/// density and the peak (SPH spreads the front over ~h); and the peak.
pub fn shock_radius(sim: &Simulation, centre: DVec3, rho0: f64, dr: f64, r_max: f64) -> (f64, f64) {
    let p = &sim.particles;
    let nb = (r_max / dr) as usize;
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for i in p.range(Species::Gas) {
        let b = ((p.pos[i] - centre).length() / dr) as usize;
        if b < nb {
            sum[b] += p.gas.rho[i];
            cnt[b] += 1;
        }
    }
    // Over ranks every rank's particles count (the bins are sums).
    let (sum, cnt) = if sim.comm().is_some() {
        let cnt_f: Vec<f64> = cnt.iter().map(|&c| c as f64).collect();
        let both = sim.sum_over_ranks(&[sum.clone(), cnt_f].concat());
        let (s, c) = both.split_at(nb);
        (
            s.to_vec(),
            c.iter().map(|&c| c as usize).collect::<Vec<_>>(),
        )
    } else {
        (sum, cnt)
    };
    let mean: Vec<f64> = (0..nb)
        .map(|b| {
            if cnt[b] > 0 {
                sum[b] / cnt[b] as f64
            } else {
                0.0
            }
        })
        .collect();
    let (peak_bin, peak) =
        mean.iter().enumerate().fold(
            (0, 0.0),
            |acc, (b, &m)| if m > acc.1 { (b, m) } else { acc },
        );
    let half = 0.5 * (rho0 + peak);
    for b in (peak_bin..nb).rev() {
        if mean[b] >= half {
            let (m0, m1) = (mean[b], mean[(b + 1).min(nb - 1)]);
            let f = if m0 > m1 {
                (m0 - half) / (m0 - m1)
            } else {
                0.0
            };
            return ((b as f64 + 0.5 + f) * dr, peak);
        }
    }
    ((peak_bin as f64 + 0.5) * dr, peak)
}

/// Runs a Sedov blast and measures it at the first synchronised steps after the
/// times when the exact radius is each of `radii` (box units); `dt_max_fraction`
/// of the last time is the longest step.
pub fn sedov_run(
    params: &SedovParams,
    hydro: HydroParams,
    radii: &[f64],
    dt_max_fraction: f64,
) -> (Vec<SedovPoint>, Work) {
    sedov_run_on(params, hydro, radii, dt_max_fraction, None)
}

/// [`sedov_run`] over the ranks of `comm` (collective; rank 0 makes the
/// initial conditions), or on one process with `None`.
pub fn sedov_run_on(
    params: &SedovParams,
    hydro: HydroParams,
    radii: &[f64],
    dt_max_fraction: f64,
    comm: Option<std::sync::Arc<dyn crate::core::domain::Comm>>,
) -> (Vec<SedovPoint>, Work) {
    let (mut particles, boundary) = sedov(params);
    if comm.as_ref().is_some_and(|c| c.rank() > 0) {
        particles = Default::default();
    }
    let time_of = |r: f64| (r / SEDOV_XI0).powf(2.5) * (params.density / params.energy).sqrt();
    let last = time_of(radii.last().copied().unwrap_or(0.3) * params.size);
    let time = TimeParams {
        eta: 0.025,
        dt_max: last * dt_max_fraction,
        reorder_every: 32,
    };
    let clock = Instant::now();
    let mut sim = Simulation::with_physics_on(
        particles,
        Physics::gas_only(boundary, hydro),
        time,
        0.0,
        comm,
    );
    let e0 = sim.energies().total();
    let mut work = Work {
        n: sim.global_len(),
        ..Default::default()
    };
    let mut out = Vec::new();
    for &r in radii {
        run_to(&mut sim, time_of(r * params.size), &mut work);
        let t = sim.time();
        let exact = SEDOV_XI0 * (params.energy * t * t / params.density).powf(0.2);
        let dr = 0.5 * params.size / params.n_side as f64;
        let (r_measured, peak) = shock_radius(
            &sim,
            DVec3::splat(0.5 * params.size),
            params.density,
            dr,
            0.5 * params.size,
        );
        let e = sim.energies().total();
        out.push(SedovPoint {
            t,
            radius_error: r_measured / exact - 1.0,
            energy_error: ((e - e0) / e0).abs(),
            peak_density: peak,
            woken: work.woken,
        });
    }
    work.wall_s = clock.elapsed().as_secs_f64();
    (out, work)
}

/// One row of the hydro benchmark.
#[derive(Clone, Debug, PartialEq)]
pub struct HydroRow {
    /// Problem (`sod`, `sedov`).
    pub case: &'static str,
    /// The knob varied.
    pub knob: &'static str,
    /// Its value.
    pub value: String,
    /// What the error measures.
    pub error_name: &'static str,
    /// The error.
    pub error: f64,
    /// A second error where the problem has one (Sedov: energy), else NaN.
    pub error2: f64,
    /// Work done.
    pub work: Work,
}

/// CSV header of [`HydroRow`].
pub const HYDRO_HEADER: &str =
    "case,knob,value,error_name,error,energy_error,n,steps,updates,wall_s,us_per_update";

impl HydroRow {
    /// The row as CSV.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{:.5e},{:.3e},{},{},{},{:.3},{:.2}",
            self.case,
            self.knob,
            self.value,
            self.error_name,
            self.error,
            self.error2,
            self.work.n,
            self.work.steps,
            self.work.updates,
            self.work.wall_s,
            self.work.us_per_update()
        )
    }
}

/// The suite: Sod L1 error against resolution, Courant factor and neighbour
/// number; Sedov radius and energy errors with and without the limiter. Calls
/// `each` after every row.
pub fn hydro_bench(mut each: impl FnMut(&HydroRow)) -> Vec<HydroRow> {
    let mut rows = Vec::new();
    let base = HydroParams::default();
    let mut push = |row: HydroRow| {
        each(&row);
        rows.push(row);
    };
    let sod_case = |tiles: usize, hydro: HydroParams, knob: &'static str, value: String| {
        let (l1, work) = sod_error(
            &SodParams {
                tiles_per_length: tiles,
                ..Default::default()
            },
            hydro,
        );
        HydroRow {
            case: "sod",
            knob,
            value,
            error_name: "L1_density",
            error: l1,
            error2: f64::NAN,
            work,
        }
    };
    for tiles in [3, 6, 9] {
        push(sod_case(tiles, base, "tiles_per_length", tiles.to_string()));
    }
    for courant in [0.15, 0.6] {
        let h = HydroParams { courant, ..base };
        push(sod_case(6, h, "courant", courant.to_string()));
    }
    for n_ngb in [32.0, 64.0] {
        let h = HydroParams { n_ngb, ..base };
        push(sod_case(6, h, "neighbours", n_ngb.to_string()));
    }
    for (value, limiter) in [("2", Some(2)), ("off", None)] {
        let h = HydroParams {
            limiter_bins: limiter,
            ..base
        };
        let (pts, work) = sedov_run(&SedovParams::default(), h, &[0.25], 0.25);
        push(HydroRow {
            case: "sedov",
            knob: "limiter_bins",
            value: value.into(),
            error_name: "shock_radius",
            error: pts[0].radius_error,
            error2: pts[0].energy_error,
            work,
        });
    }
    rows
}

/// `baryon bench hydro`: every row into `out/hydro.csv`.
pub fn run(out: &std::path::Path) -> std::io::Result<()> {
    println!("threads: {}", rayon::current_num_threads());
    let mut table = super::Table::create(out, "hydro.csv", HYDRO_HEADER, true)?;
    let mut sink = table.sink();
    hydro_bench(|r| sink.row(&r.csv()));
    sink.result()?;
    println!("wrote {}", table.close()?.display());
    Ok(())
}
