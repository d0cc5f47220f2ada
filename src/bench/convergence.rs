//! Convergence of the galaxy at small N (`baryon bench convergence`): the
//! error of each accuracy knob — opening angle θ, time-step parameter η,
//! particle number — against its run time, measured on the fiducial galaxy
//! with all the physics over a short run, against a run with the knob tight.

use crate::config::Config;
use crate::core::diagnostics::galaxy::surface_density;
use crate::core::particles::Species;
use crate::core::sim::Simulation;
use crate::core::units::myr_to_internal;
use std::time::Instant;

/// Header of `convergence.csv`.
pub const CONVERGENCE_HEADER: &str =
    "knob,value,n_per_type,wall_s,steps,profile_l1,stellar_mass_formed_msun,mass_formed_rel_diff";

/// What a run ends with: the disc's surface density (stars and gas, 1 kpc
/// annuli to 15 kpc) and the stellar mass formed.
struct Outcome {
    profile: Vec<f64>,
    formed: f64,
    wall_s: f64,
    steps: u64,
}

fn run(n: usize, sets: &[String], myr: f64) -> std::io::Result<Outcome> {
    let eps = crate::core::scene::galaxy::softening_for(3 * n);
    let mut all = vec![
        format!("ic.n_per_type={n}"),
        "ic.relax_myr=0".to_string(),
        format!("gravity.softening_kpc={eps:.4}"),
    ];
    all.extend_from_slice(sets);
    let cfg = Config::load(&super::scene("sb_galaxy.toml"), &all).map_err(super::config_error)?;
    let mut sim: Simulation = crate::setup::simulation(&cfg).map_err(super::config_error)?;
    let end = myr_to_internal(myr);
    let started = Instant::now();
    while sim.time() < end * (1.0 - 1e-12) {
        sim.step();
    }
    let wall_s = started.elapsed().as_secs_f64();
    let p = &sim.particles;
    let edges: Vec<f64> = (0..=15).map(|k| k as f64).collect();
    let (pos, m) =
        p.positions_and_masses(p.indices_of(&[Species::Gas, Species::Disc, Species::NewStars]));
    Ok(Outcome {
        profile: surface_density(
            &pos,
            &m,
            crate::core::diagnostics::galaxy::centre(p),
            &edges,
        ),
        formed: sim.star_totals.mass_formed * crate::core::units::MASS_UNIT_MSUN,
        wall_s,
        steps: sim.step,
    })
}

/// Σ |a − b| / Σ b over the annuli.
fn l1(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum();
    d / b.iter().sum::<f64>().max(1e-300)
}

/// `baryon bench convergence`: the three knob scans into `out/convergence.csv`.
pub fn run_scan(n: usize, myr: f64, out: &std::path::Path) -> std::io::Result<()> {
    let mut table = super::Table::create(out, "convergence.csv", CONVERGENCE_HEADER, true)?;
    for row in scan(n, myr)? {
        table.write(&row)?;
    }
    println!("wrote {}", table.close()?.display());
    Ok(())
}

/// Runs the three knob scans and returns CSV rows (header [`CONVERGENCE_HEADER`]).
pub fn scan(n: usize, myr: f64) -> std::io::Result<Vec<String>> {
    let mut rows = Vec::new();
    let mut scan_knob = |knob: &str,
                         values: &[f64],
                         key: &str,
                         n_of: &dyn Fn(f64) -> usize|
     -> std::io::Result<()> {
        // The first value is the reference (tightest).
        let mut reference: Option<Outcome> = None;
        for &v in values {
            let sets = if key.is_empty() {
                vec![]
            } else {
                vec![format!("{key}={v}")]
            };
            let o = run(n_of(v), &sets, myr)?;
            let (e, dm) = match &reference {
                None => (0.0, 0.0),
                Some(r) => (
                    l1(&o.profile, &r.profile),
                    (o.formed - r.formed).abs() / r.formed.max(1e-300),
                ),
            };
            rows.push(format!(
                "{knob},{v},{},{:.3},{},{:.5},{:.4e},{:.4}",
                n_of(v),
                o.wall_s,
                o.steps,
                e,
                o.formed,
                dm
            ));
            println!("{}", rows.last().unwrap());
            if reference.is_none() {
                reference = Some(o);
            }
        }
        Ok(())
    };
    scan_knob(
        "opening_angle",
        &[0.3, 0.5, 0.7, 1.0],
        "gravity.opening_angle",
        &|_| n,
    )?;
    scan_knob("eta", &[0.00625, 0.0125, 0.025, 0.05], "time.eta", &|_| n)?;
    scan_knob("n_per_type", &[4.0, 2.0, 1.0, 0.5], "", &|f| {
        (n as f64 * f) as usize
    })?;
    Ok(rows)
}
