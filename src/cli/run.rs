//! `baryon run`: a scene from its file, or a run resumed from its checkpoint,
//! with every output its configuration asks for and a progress bar.

use anyhow::Context;
use baryon::config::Config;
use baryon::core::units::{internal_to_myr, myr_to_internal};
use baryon::runner::Runner;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

pub fn run(
    path: Option<PathBuf>,
    resume: Option<PathBuf>,
    set: Vec<String>,
    out: Option<PathBuf>,
    quiet: bool,
    rerun_connect: Option<String>,
) -> anyhow::Result<()> {
    if let Some(d) = &resume {
        // Say what is missing before reading anything, and how to start again.
        let cp = d.join("checkpoint.bin");
        anyhow::ensure!(
            cp.exists(),
            "--resume {}: no checkpoint.bin there yet (one is written every output.checkpoint_every_minutes of wall time, on Ctrl-C and at the end of a run); start the run again with `baryon run SCENE.toml --out {}`{}",
            d.display(),
            d.display(),
            if d.join("config.toml").exists() {
                format!(" (its configuration is {})", d.join("config.toml").display())
            } else {
                String::new()
            }
        );
    }
    let config_path = match (&path, &resume) {
        (Some(p), _) => p.clone(),
        (None, Some(d)) => d.join("config.toml"),
        (None, None) => anyhow::bail!("a scene file or --resume DIR is needed"),
    };
    let cfg = Config::load(&config_path, &set)?;
    let dir = out.unwrap_or_else(|| match &resume {
        Some(d) => d.clone(),
        None => cfg.output_dir(),
    });
    let t_end = myr_to_internal(cfg.time.end_myr);
    let mut runner = match &resume {
        Some(d) => {
            let cp = baryon::io::checkpoint::load(&d.join("checkpoint.bin"))?;
            eprintln!(
                "resume: step {} at t = {:.3} Myr from {}",
                cp.state.step,
                internal_to_myr(cp.state.timeline.time(cp.state.ti_current)),
                d.join("checkpoint.bin").display()
            );
            let mut r = Runner::new(
                baryon::core::sim::Simulation::from_state(cp.state),
                cfg.output.stats_every,
            );
            r.parameters = cp.parameters;
            r
        }
        None => Runner::new(baryon::setup::simulation(&cfg)?, cfg.output.stats_every)
            .with_parameters_of(&cfg),
    };
    let opts = baryon::outputs::Options {
        resume: resume.is_some(),
        rerun_connect,
        ..baryon::outputs::Options::run()
    };
    for note in baryon::outputs::attach(&cfg, &dir, &mut runner, &opts)? {
        eprintln!("{note}");
    }
    if resume.is_none() {
        runner.start()?;
    }
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {msg} ETA {eta}")
            .expect("template")
            .progress_chars("=> "),
    );
    let started = Instant::now();
    let end_myr = cfg.time.end_myr;
    // Off a terminal (a batch job, a pipe, a launch file) the bar hides itself:
    // a progress line every 10 s of wall time instead.
    let lines = !quiet && !std::io::stderr().is_terminal();
    let mut last_line = Instant::now();
    // SIGINT / SIGTERM end the run between steps; the recordings are then closed
    // properly (MCAP summary, flushed .rrd) and the exit code is 0.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, std::sync::atomic::Ordering::Relaxed))
            .context("installing the SIGINT/SIGTERM handler")?;
    }
    runner.run_until(t_end, &stop, |r| {
        let t = internal_to_myr(r.time);
        bar.set_position((1000.0 * t / end_myr).min(1000.0) as u64);
        let rate = r.step as f64 / started.elapsed().as_secs_f64();
        let msg = format!(
            "t = {t:.3} / {end_myr} Myr, step {}, {rate:.1} steps/s, {} active",
            r.step, r.n_active
        );
        if lines && last_line.elapsed().as_secs_f64() >= 10.0 {
            eprintln!("progress: {msg}");
            last_line = Instant::now();
        }
        bar.set_message(msg);
    })?;
    bar.finish();
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!(
            "interrupted: recordings closed, checkpoint in {} (continue with baryon run --resume {})",
            dir.join("checkpoint.bin").display(),
            dir.display()
        );
    }
    eprintln!(
        "done: {} steps to t = {:.3} Myr in {:.2} s; output in {}",
        runner.sim.step,
        internal_to_myr(runner.sim.time()),
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(())
}
