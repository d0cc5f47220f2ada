//! The fiducial galaxy's cost (`baryon bench galaxy`): wall time per simulated
//! Myr with all the physics, how it grows with N, and the share of each part
//! of the step and of the output (stats, diagnostics tables, snapshots).

use crate::config::Config;
use crate::core::units::internal_to_myr;
use crate::runner::Runner;
use std::path::Path;
use std::time::Instant;

/// Header of `galaxy.csv`.
pub const GALAXY_HEADER: &str = "n_per_type,particles,steps,sim_myr,wall_s,wall_s_per_myr,gravity,hydro,h2_cooling_kick,star_formation_feedback,other_step,output";

/// One row: shares are fractions of the wall time.
#[derive(Clone, Debug, PartialEq)]
pub struct GalaxyRow {
    /// Particles per type.
    pub n_per_type: usize,
    /// All particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time covered [Myr].
    pub sim_myr: f64,
    /// Wall time [s].
    pub wall_s: f64,
    /// Shares of the wall time: gravity, hydro, h2 + cooling + kicks,
    /// star formation + feedback, rest of the step, output.
    pub shares: [f64; 6],
}

impl GalaxyRow {
    /// The CSV line.
    pub fn csv(&self) -> String {
        let s: Vec<String> = self.shares.iter().map(|x| format!("{x:.4}")).collect();
        format!(
            "{},{},{},{:.3},{:.2},{:.3},{}",
            self.n_per_type,
            self.particles,
            self.steps,
            self.sim_myr,
            self.wall_s,
            self.wall_s / self.sim_myr,
            s.join(",")
        )
    }
}

/// Runs `cfg` (the galaxy, initial conditions already made) for `myr` of
/// simulated time with stats.csv, the diagnostics tables and snapshots
/// written to `out`, timing each part.
pub fn measure(cfg: &Config, myr: f64, out: &Path) -> std::io::Result<GalaxyRow> {
    std::fs::create_dir_all(out)?;
    let sim = crate::setup::simulation(cfg).map_err(|e| std::io::Error::other(e.to_string()))?;
    let particles = sim.particles.len();
    let mut runner = Runner::new(sim, cfg.output.stats_every);
    runner.observers = crate::outputs::file_outputs(cfg, out, None)?;
    runner.start()?;
    // One step first, untimed: it builds the cooling table (once per process).
    runner.tick()?;
    let t0 = runner.sim.time();
    let t_end = t0 + crate::core::units::myr_to_internal(myr);
    let started = Instant::now();
    let mut parts = [0.0f64; 6];
    let mut steps = 0;
    while runner.sim.time() < t_end {
        let clock = Instant::now();
        let Some(r) = runner.tick()? else { continue };
        let wall = clock.elapsed().as_secs_f64();
        let t = r.timings;
        parts[0] += t.gravity;
        parts[1] += t.hydro;
        parts[2] += t.h2_cooling_kick;
        parts[3] += t.star_formation_feedback;
        parts[4] += t.total - t.gravity - t.hydro - t.h2_cooling_kick - t.star_formation_feedback;
        parts[5] += wall - t.total;
        steps += 1;
    }
    for o in &mut runner.observers {
        o.finish()?;
    }
    let wall_s = started.elapsed().as_secs_f64();
    Ok(GalaxyRow {
        n_per_type: particles / 3,
        particles,
        steps,
        sim_myr: internal_to_myr(runner.sim.time() - t0),
        wall_s,
        shares: parts.map(|x| x / wall_s),
    })
}

/// `baryon bench galaxy`: [`measure`] for each N of `ns` (default 10 000 …
/// 160 000 per type) after `relax_myr` of relaxation, into `out/galaxy.csv`
/// and the summary `out/galaxy.txt`.
pub fn run(ns: Vec<usize>, myr: f64, relax_myr: f64, out: &Path) -> std::io::Result<()> {
    let ns = if ns.is_empty() {
        vec![10_000, 20_000, 40_000, 80_000, 160_000]
    } else {
        ns
    };
    let scene = super::scene("sb_galaxy.toml");
    let stats_every = Config::load(&scene, &[])
        .map_err(super::config_error)?
        .output
        .stats_every;
    let mut table = super::Table::create(out, "galaxy.csv", GALAXY_HEADER, true)?;
    let mut txt = format!(
        "config/sb_galaxy.toml, all modules, {myr} Myr per N after {relax_myr} Myr of relaxation, {} threads\n\
         output: a stats.csv row every {stats_every} steps and at synchronised ones, diagnostics tables (m = 2 modes every Myr), a snapshot every 5 Myr\n\
         {:>8} {:>9} {:>6} {:>9} {:>7} {:>7} {:>7} {:>9} {:>7} {:>7} {:>7}\n",
        rayon::current_num_threads(),
        "n/type", "particles", "steps", "s/Myr", "gravity", "sph", "h2+cool", "sf+fb", "other", "output", "vs first"
    );
    let mut base = None;
    for n in ns {
        let eps = crate::core::scene::galaxy::softening_for(3 * n);
        let sets = vec![
            format!("ic.n_per_type={n}"),
            format!("ic.relax_myr={relax_myr}"),
            format!("gravity.softening_kpc={eps:.4}"),
            "output.snapshot_every_myr=5".to_string(),
        ];
        let cfg = Config::load(&scene, &sets).map_err(super::config_error)?;
        let scratch = out.join(format!("galaxy-scratch-{n}"));
        let row = measure(&cfg, myr, &scratch)?;
        let per_myr = row.wall_s / row.sim_myr;
        let b = *base.get_or_insert(per_myr);
        table.row(&row.csv())?;
        let s = row.shares;
        txt.push_str(&format!(
            "{:>8} {:>9} {:>6} {:>9.2} {:>6.1}% {:>6.1}% {:>6.1}% {:>8.1}% {:>6.1}% {:>6.1}% {:>6.2}x\n",
            row.n_per_type, row.particles, row.steps, per_myr,
            100.0 * s[0], 100.0 * s[1], 100.0 * s[2], 100.0 * s[3], 100.0 * s[4], 100.0 * s[5],
            per_myr / b
        ));
        std::fs::remove_dir_all(&scratch)?;
    }
    let path = table.close()?;
    std::fs::write(out.join("galaxy.txt"), &txt)?;
    print!("{txt}");
    println!("wrote {} and galaxy.txt", path.display());
    Ok(())
}
