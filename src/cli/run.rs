//! `baryon run`: a scene from its file, or a run resumed from its checkpoint,
//! with every output its configuration asks for and a progress bar; branched
//! into variants at `--branch-at-myr`, or continued with one variant's
//! overrides (`--resume DIR --variant ...`).

use anyhow::Context;
use baryon::branch::{Family, Forked, Manifest, Variant};
use baryon::config::Config;
use baryon::core::units::{internal_to_myr, myr_to_internal};
use baryon::runner::Runner;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// What `baryon run` was asked.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file, e.g. config/sb_galaxy.toml (not with --resume).
    #[arg(required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Continue the run in DIR from its checkpoint.bin (its config.toml,
    /// with --set overrides such as a later time.end_myr).
    #[arg(long, value_name = "DIR", conflicts_with = "config")]
    resume: Option<PathBuf>,
    /// Override a key, e.g. --set gravity.opening_angle=0.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Output folder (default: output.dir, or out/<scene name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Also publish over DDS (same as --set live.dds=true).
    #[arg(long)]
    dds: bool,
    /// A standard Zenoh JSON5 configuration for the live session (same as
    /// --set live.zenoh_config=FILE; ZENOH_SESSION_CONFIG_URI otherwise).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Also stream the Rerun recording to a viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL", conflicts_with = "rerun_serve")]
    rerun_connect: Option<String>,
    /// Also serve the Rerun recording (--rerun-serve, or --rerun-serve=IP:PORT; default 127.0.0.1:9876) for
    /// viewers to connect to: `rerun --connect rerun+http://127.0.0.1:9876/proxy`
    /// (late viewers get the last 512 MiB of history).
    #[arg(long, value_name = "IP:PORT", num_args = 0..=1, require_equals = true, default_missing_value = "127.0.0.1:9876")]
    rerun_serve: Option<String>,
    /// Fork the run at this simulated time [Myr] into `base` (the run as
    /// it is) and each --variant, side by side in OUT/<variant>/.
    #[arg(long, value_name = "MYR")]
    branch_at_myr: Option<f64>,
    /// A variant: [NAME:]KEY=VALUE[,KEY=VALUE...], KEY a run-time physics
    /// parameter (feedback.efficiency=0.1) or a module switch (h2=off);
    /// repeatable. Without --branch-at-myr, with --resume: continue that
    /// run with one variant's overrides.
    #[arg(long = "variant", value_name = "SPEC")]
    variants: Vec<String>,
    /// Run one variant of the scene's fork at the start (`[branch]` with
    /// at_myr = 0, e.g. the seed's grid) alone, as its own run in
    /// OUT/NAME/ (`base`: the scene unforked) — the grid as separate jobs,
    /// one `mpirun` each.
    #[arg(long, value_name = "NAME", requires = "config", conflicts_with_all = ["branch_at_myr", "variants"])]
    only: Option<String>,
    /// ROS 2 arguments, last on the line as for any ROS node (`ros2 launch`
    /// passes them): `--ros-args -r __ns:=/NS -r __node:=NAME`.
    #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true, value_name = "ARG")]
    ros_args: Vec<String>,
}

/// The `--set` overrides of ROS 2 arguments: `-r`/`--remap` of `__ns` and
/// `__node` (`__name`); anything else is refused naming it.
fn ros_remaps(args: &[String]) -> anyhow::Result<Vec<String>> {
    let mut sets = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--" => break,
            "--ros-args" => {}
            "-r" | "--remap" => {
                let rule = it.next().ok_or_else(|| anyhow::anyhow!("--ros-args {a}: a remap FROM:=TO is missing"))?;
                let (from, to) = rule
                    .split_once(":=")
                    .ok_or_else(|| anyhow::anyhow!("--ros-args {a} {rule}: expected FROM:=TO"))?;
                let key = match from {
                    "__ns" => "live.namespace",
                    "__node" | "__name" => "live.node_name",
                    _ => anyhow::bail!(
                        "--ros-args {a} {rule}: baryon takes the remaps of __ns and __node; its topics move with them (live.topic_prefix sets them apart)"
                    ),
                };
                sets.push(format!("{key}={to:?}"));
            }
            other => anyhow::bail!(
                "--ros-args {other}: baryon takes -r __ns:=/NS and -r __node:=NAME (parameters are set with --set or over set_parameters)"
            ),
        }
    }
    Ok(sets)
}

/// The progress bar on a terminal; off one (a batch job, a pipe, a launch
/// file) the bar hides itself and a line is written every 10 s of wall time.
struct Progress {
    bar: ProgressBar,
    lines: bool,
    last_line: Instant,
}

impl Progress {
    fn new(quiet: bool) -> Self {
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
        Self {
            bar,
            lines: !quiet && !std::io::stderr().is_terminal(),
            last_line: Instant::now(),
        }
    }

    /// Shows `msg` with the bar at `fraction` of the run.
    fn show(&mut self, fraction: f64, msg: String) {
        self.bar
            .set_position((1000.0 * fraction).clamp(0.0, 1000.0) as u64);
        if self.lines && self.last_line.elapsed().as_secs_f64() >= 10.0 {
            eprintln!("progress: {msg}");
            self.last_line = Instant::now();
        }
        self.bar.set_message(msg);
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let Args {
        config: path,
        resume,
        mut set,
        out,
        quiet,
        dds,
        zenoh_config,
        rerun_connect,
        rerun_serve,
        branch_at_myr,
        variants,
        only,
        ros_args,
    } = args;
    let rerun_viewer = match (rerun_connect, rerun_serve) {
        (Some(url), _) => baryon::adapters::Viewer::Connect(url),
        (None, Some(addr)) => baryon::adapters::Viewer::Serve(addr),
        (None, None) => baryon::adapters::Viewer::None,
    };
    set.extend(ros_remaps(&ros_args)?);
    if dds {
        set.push("live.dds=true".into());
    }
    if let Some(f) = zenoh_config {
        let f = f
            .canonicalize()
            .with_context(|| format!("--zenoh-config {}", f.display()))?;
        set.push(format!("live.zenoh_config={:?}", f.display().to_string()));
    }
    // Under mpirun (feature `mpi`): MPI starts here and ends when run()
    // returns; one process runs as without it.
    #[cfg(feature = "mpi")]
    let _mpi = if baryon::ranks::under_mpirun() {
        use baryon::core::domain::Comm;
        let comm = baryon::ranks::MpiComm::init().context("starting MPI under mpirun")?;
        if comm.size() > 1 {
            let branching = branch_at_myr.is_some() || !variants.is_empty();
            if let Some(why) = baryon::over_ranks::refused(branching, comm.size()) {
                anyhow::bail!(why);
            }
            let config = config_path(path.as_deref(), resume.as_deref())?;
            let (cfg, out) = scene_of(&config, &set, only.as_deref(), out)?;
            let scene = baryon::over_ranks::Scene {
                path: config,
                cfg,
                options: baryon::outputs::Options {
                    resume: resume.is_some(),
                    rerun_viewer,
                    ..baryon::outputs::Options::run()
                },
                resume,
                out,
            };
            return crate::ranks::run(std::sync::Arc::new(comm), scene, quiet);
        }
        Some(comm)
    } else {
        None
    };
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
    if let Some(d) = &resume {
        if let Some(manifest) = Manifest::read(d)? {
            anyhow::ensure!(
                branch_at_myr.is_none() && variants.is_empty(),
                "--resume {}: this run was branched at step {} ({:.3} Myr) into {}; it resumes as it is (no --branch-at-myr or --variant)",
                d.display(),
                manifest.step,
                manifest.time_myr,
                names(&manifest)
            );
            let opts = baryon::outputs::Options {
                resume: true,
                rerun_viewer: rerun_viewer.clone(),
                ..baryon::outputs::Options::run()
            };
            let listed = names(&manifest);
            let (family, notes) =
                Family::resume(d, manifest, &set, &opts).map_err(|e| anyhow::anyhow!("{e}"))?;
            eprintln!(
                "resume: the variants {listed} of {} from their checkpoints",
                d.display()
            );
            for n in notes {
                eprintln!("{n}");
            }
            return run_family(family, None, quiet, &*stop_on_signal()?);
        }
    }
    let config_path = config_path(path.as_deref(), resume.as_deref())?;
    let (mut cfg, out) = scene_of(&config_path, &set, only.as_deref(), out)?;
    // The command line's fork, or else the scene's [branch].
    let (branch_at_myr, variants) = if branch_at_myr.is_none() && variants.is_empty() {
        (cfg.branch.at_myr, cfg.branch.variants.clone())
    } else {
        (branch_at_myr, variants)
    };
    anyhow::ensure!(
        branch_at_myr.is_none() || !variants.is_empty(),
        "--branch-at-myr needs at least one --variant"
    );
    // A refused variant is said and left out; the others go on.
    let given = variants.len();
    let variants: Vec<Variant> = variants
        .iter()
        .filter_map(|t| match Variant::parse(t) {
            Ok(v) => Some(v),
            Err(e) => {
                eprintln!("variant {t} refused: {e}");
                None
            }
        })
        .collect();
    let in_place = branch_at_myr.is_none() && given > 0;
    anyhow::ensure!(
        !in_place || (resume.is_some() && given == 1),
        "--variant without --branch-at-myr continues a resumed run with one variant's overrides (--resume DIR --variant ...); a fresh run takes its values from --set, and several variants need --branch-at-myr"
    );
    // Variants the scene cannot take (a range, a module rule) are refused now,
    // not after the stretch before the branch.
    let variants: Vec<Variant> = variants
        .into_iter()
        .filter(|v| match v.config(&cfg) {
            Ok(_) => true,
            Err(e) => {
                eprintln!("variant {} ({}) refused: {e}", v.name, v.text);
                false
            }
        })
        .collect();
    anyhow::ensure!(
        !in_place || !variants.is_empty(),
        "the run is not resumed: its one --variant was refused (above)"
    );
    let dir = out.unwrap_or_else(|| match &resume {
        Some(d) => d.clone(),
        None => cfg.output_dir(),
    });
    let t_end = myr_to_internal(cfg.time.end_myr);
    let texts: Vec<String> = variants.iter().map(|v| v.text.clone()).collect();
    // A fork at (or before) the start: every variant a fresh run of its own
    // configuration from the initial conditions (loaded once, then cached).
    if let (None, Some(at)) = (&resume, branch_at_myr.filter(|_| !variants.is_empty())) {
        let (_, t_begin) = baryon::setup::initial_state(&cfg)?;
        if myr_to_internal(at) <= t_begin {
            let opts = baryon::outputs::Options {
                rerun_viewer: rerun_viewer.clone(),
                ..baryon::outputs::Options::run()
            };
            let (family, forked) = Family::fork_at_start(&cfg, &dir, &texts, &opts)?;
            say_fork(
                &forked,
                &dir,
                " (the start)",
                ", each a fresh run of its own configuration",
            );
            return run_family(family, None, quiet, &*stop_on_signal()?);
        }
    }
    let mut runner = match &resume {
        Some(d) => {
            let cp = baryon::io::checkpoint::load(&d.join("checkpoint.bin"))?;
            eprintln!(
                "resume: step {} at t = {:.3} Myr from {}",
                cp.state.step,
                internal_to_myr(cp.state.timeline.time(cp.state.ti_current)),
                d.join("checkpoint.bin").display()
            );
            let (sim, parameters) = match variants.first().filter(|_| in_place) {
                Some(v) => {
                    let (sim, parameters, vcfg) = v
                        .apply(cp.state, &cp.parameters, &cfg)
                        .map_err(|e| anyhow::anyhow!("variant {} refused: {e}", v.text))?;
                    eprintln!("resume: with the variant {} ({})", v.name, v.text);
                    cfg = vcfg;
                    (sim, parameters)
                }
                None => (
                    baryon::core::sim::Simulation::from_state(cp.state),
                    cp.parameters,
                ),
            };
            Runner::resumed(sim, parameters, cfg.output.stats_every)
        }
        None => Runner::new(baryon::setup::simulation(&cfg)?, cfg.output.stats_every)
            .with_parameters_of(&cfg),
    };
    let opts = baryon::outputs::Options {
        resume: resume.is_some(),
        rerun_viewer,
        ..baryon::outputs::Options::run()
    };
    let (shared, notes) = baryon::outputs::attach_run(&cfg, &dir, &mut runner, &opts)?;
    for note in notes {
        eprintln!("{note}");
    }
    if resume.is_none() {
        // A fresh run in the folder of an older branched one is not branched
        // (until it forks itself): `--resume` must not find the old variants.
        let stale = dir.join(baryon::branch::MANIFEST);
        if stale.exists() {
            std::fs::remove_file(&stale)
                .with_context(|| format!("removing the old {}", stale.display()))?;
        }
        runner.start()?;
    }
    if given > 0 && variants.is_empty() && branch_at_myr.is_some() {
        eprintln!("branch: every variant was refused; the run goes on unbranched");
    }
    // The run goes to the branch (or the end), then forks.
    let branch_at = branch_at_myr
        .filter(|_| !variants.is_empty())
        .map(myr_to_internal)
        .filter(|&t| t < t_end);
    if branch_at_myr.is_some() && branch_at.is_none() && !variants.is_empty() {
        eprintln!(
            "branch: --branch-at-myr is at or after time.end_myr = {} Myr; the run is not branched",
            cfg.time.end_myr
        );
    }
    let family = Family::new(runner, shared, &cfg, &dir, &opts);
    run_family(
        family,
        branch_at.map(|t| (t, texts)),
        quiet,
        &*stop_on_signal()?,
    )
}

/// The scene file of a run: `path`, or the `config.toml` of the folder it
/// resumes.
fn config_path(
    path: Option<&std::path::Path>,
    resume: Option<&std::path::Path>,
) -> anyhow::Result<PathBuf> {
    match (path, resume) {
        (Some(p), _) => Ok(p.to_path_buf()),
        (None, Some(d)) => Ok(d.join("config.toml")),
        (None, None) => anyhow::bail!("a scene file or --resume DIR is needed"),
    }
}

/// The scene file `path` with the `set` overrides (a refused value stays a
/// `ConfigError`, exit code 2), and the output folder: with `only`, that
/// variant of the scene's fork at the start, in OUT/NAME (OUT: `out`, else
/// the scene's folder).
pub(crate) fn scene_of(
    path: &std::path::Path,
    set: &[String],
    only: Option<&str>,
    out: Option<PathBuf>,
) -> anyhow::Result<(Config, Option<PathBuf>)> {
    let cfg = Config::load(path, set)?;
    match only {
        Some(name) => {
            let dir = out.unwrap_or_else(|| cfg.output_dir()).join(name);
            let v = baryon::branch::alone(&cfg, name)
                .map_err(|e| anyhow::anyhow!("--only {name}: {}: {e}", path.display()))?;
            Ok((v, Some(dir)))
        }
        None => Ok((cfg, out)),
    }
}

/// Says what a fork made and refused.
fn say_fork(f: &Forked, dir: &std::path::Path, when: &str, how: &str) {
    for r in &f.refused {
        eprintln!("variant {r} (refused)");
    }
    if !f.accepted.is_empty() {
        eprintln!(
            "branch: at step {}, t = {:.3} Myr{when}, into {}{how}; in {}/<variant>/",
            f.step,
            f.time_myr,
            f.accepted.join(", "),
            dir.display()
        );
    }
    for n in &f.notes {
        eprintln!("{n}");
    }
}

/// SIGINT / SIGTERM end the run between steps; the recordings are then closed
/// properly (MCAP summary, flushed .rrd) and the exit code is 0.
fn stop_on_signal() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed))
        .context("installing the SIGINT/SIGTERM handler")?;
    Ok(stop)
}

/// The variants' names, for messages.
fn names(m: &Manifest) -> String {
    m.variant
        .iter()
        .map(|v| v.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs the run (forked at `scheduled`, and wherever the live service asks)
/// with one progress bar (the branch furthest behind), then says how each
/// branch ended; an error names the branches that failed.
fn run_family(
    mut family: Family,
    scheduled: Option<(f64, Vec<String>)>,
    quiet: bool,
    stop: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut progress = Progress::new(quiet);
    let requests = family.shared.branch_requests();
    let dir = family.dir.clone();
    let step0 = family
        .branches
        .iter()
        .map(|b| b.runner.sim.step)
        .min()
        .unwrap_or(0);
    let bar = progress.bar.clone();
    family.run(
        stop,
        scheduled,
        requests.as_ref(),
        |f| {
            bar.suspend(|| say_fork(f, &dir, "", ""));
        },
        |branches, _, r| {
            let end = branches.iter().map(|b| b.t_end).fold(0.0, f64::max);
            let t = branches
                .iter()
                .filter(|b| b.outcome.is_none())
                .map(|b| b.runner.sim.time())
                .fold(f64::INFINITY, f64::min)
                .min(r.time);
            let msg = if branches.len() == 1 {
                let rate = (r.step - step0) as f64 / started.elapsed().as_secs_f64();
                format!(
                    "t = {:.3} / {} Myr, step {}, {rate:.1} steps/s, {} active",
                    internal_to_myr(t),
                    internal_to_myr(end),
                    r.step,
                    r.n_active
                )
            } else {
                format!(
                    "{} variants at t >= {:.3} / {:.1} Myr",
                    branches.len(),
                    internal_to_myr(t),
                    internal_to_myr(end)
                )
            };
            progress.show(t / end, msg);
        },
    )?;
    progress.bar.finish();
    let interrupted = stop.load(std::sync::atomic::Ordering::Relaxed);
    let mut failed = Vec::new();
    if !family.forked {
        let b = &mut family.branches[0];
        let outcome = b.outcome.take().unwrap_or(Ok(()));
        outcome?;
        if interrupted {
            eprintln!(
                "interrupted: recordings closed, checkpoint in {} (continue with baryon run --resume {})",
                b.dir.join("checkpoint.bin").display(),
                b.dir.display()
            );
        }
        eprintln!(
            "done: {} steps to t = {:.3} Myr in {:.2} s; output in {}",
            b.runner.sim.step,
            internal_to_myr(b.runner.sim.time()),
            started.elapsed().as_secs_f64(),
            b.dir.display()
        );
        return Ok(());
    }
    for b in &mut family.branches {
        match b.outcome.take().unwrap_or(Ok(())) {
            Ok(()) => eprintln!(
                "done [{}]: {} steps to t = {:.3} Myr; output in {}",
                b.name,
                b.runner.sim.step,
                internal_to_myr(b.runner.sim.time()),
                b.dir.display()
            ),
            Err(e) => {
                eprintln!("failed [{}]: {e}", b.name);
                failed.push(b.name.clone());
            }
        }
    }
    if interrupted {
        eprintln!("interrupted: every variant's recordings closed and checkpoint written (continue with baryon run --resume on the branched run's folder)");
    }
    eprintln!("branches done in {:.2} s", started.elapsed().as_secs_f64());
    anyhow::ensure!(
        failed.is_empty(),
        "the variant(s) {} stopped on an error (above); the others ran to their end",
        failed.join(", ")
    );
    Ok(())
}
