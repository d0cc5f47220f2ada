//! `mpirun -np K baryon run SCENE.toml`: the run over K processes
//! ([`baryon::over_ranks::run`]) with its notes and a progress line every
//! 10 s on rank 0, and Ctrl-C (SIGINT/SIGTERM) as a clean stop.

use anyhow::Context;
use baryon::core::domain::Comm;
use baryon::over_ranks::Scene;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Runs `scene` over the ranks of `comm`, saying on rank 0 what it does
/// (without `quiet`, a progress line every 10 s of wall time).
pub fn run(comm: Arc<dyn Comm>, scene: Scene, quiet: bool) -> anyhow::Result<()> {
    let lead = comm.rank() == 0;
    let end_myr = scene.cfg.time.end_myr;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the SIGINT/SIGTERM handler")?;
    let mut last = std::time::Instant::now();
    baryon::over_ranks::run(comm, scene, &stop, &mut |n| eprintln!("{n}"), &mut |r| {
        if lead && !quiet && last.elapsed().as_secs_f64() >= 10.0 {
            eprintln!(
                "progress: t = {:.3} / {end_myr} Myr, step {}, {} active",
                baryon::core::units::internal_to_myr(r.time),
                r.step,
                r.n_active
            );
            last = std::time::Instant::now();
        }
    })
    .map_err(|e| match e.downcast::<baryon::config::ConfigError>() {
        // A refused configuration stays one (exit code 2).
        Ok(ce) => anyhow::Error::from(*ce),
        Err(e) => anyhow::anyhow!("{e}"),
    })?;
    Ok(())
}
