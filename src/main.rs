//! The `baryon` command line: run a scene, run benchmarks.

use anyhow::Context;
use baryon::bench;
use baryon::config::Config;
use baryon::core::tree::TreeShape;
use baryon::core::units::{internal_to_myr, myr_to_internal};
use baryon::runner::Runner;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "baryon",
    version,
    about = "A live simulation node for isolated disc galaxies"
)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene file.
    Run {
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
        /// Also stream the Rerun recording to a viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
        #[arg(long, value_name = "URL")]
        rerun_connect: Option<String>,
    },
    /// Make a scene's initial conditions (for the galaxy: sample, relax and
    /// store them in ic.cache_dir, so that runs start at once).
    Ic {
        /// Scene file, e.g. config/sb_galaxy.toml.
        config: PathBuf,
        /// Override a key, e.g. --set ic.n_per_type=100000 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Particles per type of the galaxy (shorthand for --set ic.n_per_type=N).
        #[arg(long)]
        n: Option<usize>,
        /// Also write the initial conditions to this HDF5 file (GADGET/SWIFT
        /// layout), for `[ic] kind = "file"`.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Republish a recorded run.mcap over Zenoh with its recorded timing.
    Replay {
        /// The recording.
        mcap: PathBuf,
        /// Playback speed: recorded intervals are divided by this.
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Start again from the beginning when the end is reached.
        #[arg(long = "loop")]
        looping: bool,
        /// Peer endpoint to listen on.
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: String,
        /// Seconds to wait before the first message, so subscribers can connect.
        #[arg(long, default_value_t = 1.0)]
        delay: f64,
    },
    /// Report error against run time for an accuracy knob.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The ROS 2 message types baryon publishes: hashes, schemas, sample encodings.
    #[command(subcommand)]
    Interfaces(InterfacesCommand),
}

#[derive(Subcommand)]
enum InterfacesCommand {
    /// `TYPE RIHS01_…` for every message type.
    Hashes,
    /// `TYPE HEX` of a sample CDR encoding of every published type.
    Samples,
    /// The rosbag2 `ros2msg` schema text of one type, e.g. sensor_msgs/msg/PointCloud2.
    Schema {
        /// Full type name.
        name: String,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Tree gravity: force error against direct summation and time, per opening criterion.
    Gravity {
        /// Particle numbers (repeatable; default 1e4, 1e5, 1e6).
        #[arg(long = "n")]
        n: Vec<usize>,
        /// Particles in the direct-summation error sample.
        #[arg(long, default_value_t = 1000)]
        sample: usize,
        /// Output folder for gravity.csv and the plot.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
        /// Tree leaf size (particles per leaf at most).
        #[arg(long, default_value_t = TreeShape::default().leaf_size)]
        leaf_size: usize,
        /// Tree group size (particles sharing one walk at most).
        #[arg(long, default_value_t = TreeShape::default().group_size)]
        group_size: usize,
    },
    /// SPH: Sod L1 error and Sedov radius/energy errors against run time, per
    /// accuracy knob (resolution, Courant factor, neighbours, limiter).
    Hydro {
        /// Output folder for hydro.csv.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
    /// Cooling: error in T against kick length and substep size over 100 Myr
    /// of the cooling box, table against direct solution, and the cost of the
    /// H2 + cooling step per active gas particle.
    Cooling {
        /// Output folder for cooling.csv.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
    /// Star formation in the sf_box: scatter of the step-by-step SFR around the
    /// Schmidt rate against N_g→* (1, 2, 4, 8) and particle number, with wall time.
    Starformation {
        /// Output folder for starformation.csv.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
    /// The fiducial galaxy with all the physics: wall time per simulated Myr
    /// against N, and the share of gravity, SPH, H2/cooling, star formation and
    /// feedback, and output.
    Galaxy {
        /// Particles per type (repeatable; default 10 000, 20 000, 40 000, 80 000, 160 000).
        #[arg(long = "n")]
        n: Vec<usize>,
        /// Simulated time per configuration [Myr].
        #[arg(long, default_value_t = 5.0)]
        myr: f64,
        /// Relaxation before timing [Myr] (0: time the unrelaxed initial conditions).
        #[arg(long, default_value_t = 0.0)]
        relax_myr: f64,
        /// Output folder for galaxy.csv and galaxy.txt.
        #[arg(long, default_value = "reports/bench")]
        out: PathBuf,
    },
    /// The galaxy's accuracy knobs at small N (θ, η, N): error of the
    /// surface-density profile and of the stellar mass formed against run time.
    Convergence {
        /// Particles per type.
        #[arg(long, default_value_t = 3000)]
        n: usize,
        /// Simulated time per run [Myr].
        #[arg(long, default_value_t = 20.0)]
        myr: f64,
        /// Output folder for convergence.csv.
        #[arg(long, default_value = "reports/bench")]
        out: PathBuf,
    },
    /// Every suite at a size that takes about 20 minutes on 2 cores, then
    /// out/report/accuracy.md with the tables and the work-precision plots.
    All {
        /// Output folder of the suites' tables.
        #[arg(long, default_value = "out/report/bench")]
        out: PathBuf,
    },
    /// Cost of publishing and recording per step (needs the ros2, mcap and rerun features).
    Live {
        /// Particles per species (gas, stars, dark matter).
        #[arg(long, default_value_t = 40_000)]
        n: usize,
        /// Steps per configuration.
        #[arg(long, default_value_t = 40)]
        steps: u64,
        /// Most points per published cloud.
        #[arg(long, default_value_t = 50_000)]
        points: usize,
        /// Zenoh endpoint of the benchmark node.
        #[arg(long, default_value = "tcp/127.0.0.1:7450")]
        endpoint: String,
        /// Output folder for live.csv and the scratch recordings.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Some(t) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .expect("thread pool");
    }
    let result = match cli.command {
        Command::Run {
            config,
            resume,
            set,
            out,
            quiet,
            dds,
            rerun_connect,
        } => {
            let mut set = set;
            if dds {
                set.push("live.dds=true".into());
            }
            run(config, resume, set, out, quiet, rerun_connect)
        }
        Command::Bench(BenchCommand::Gravity {
            n,
            sample,
            out,
            leaf_size,
            group_size,
        }) => bench_gravity(
            n,
            sample,
            out,
            TreeShape {
                leaf_size,
                group_size,
            },
        ),
        Command::Bench(BenchCommand::Hydro { out }) => bench_hydro(out),
        Command::Bench(BenchCommand::Convergence { n, myr, out }) => bench_convergence(n, myr, out),
        Command::Bench(BenchCommand::All { out }) => bench_all(out),
        Command::Bench(BenchCommand::Galaxy {
            n,
            myr,
            relax_myr,
            out,
        }) => bench_galaxy(n, myr, relax_myr, out),
        Command::Bench(BenchCommand::Cooling { out }) => bench_cooling(out),
        Command::Bench(BenchCommand::Starformation { out }) => bench_starformation(out),
        Command::Bench(BenchCommand::Live {
            n,
            steps,
            points,
            endpoint,
            out,
        }) => bench_live(n, steps, points, &endpoint, out),
        Command::Interfaces(c) => interfaces(c),
        Command::Ic {
            config,
            mut set,
            n,
            out,
        } => {
            if let Some(n) = n {
                set.push(format!("ic.n_per_type={n}"));
            }
            make_ic(config, set, out)
        }
        Command::Replay {
            mcap,
            rate,
            looping,
            listen,
            delay,
        } => replay(mcap, rate, looping, listen, delay),
    };
    if let Err(e) = result {
        match e.downcast_ref::<baryon::config::ConfigError>() {
            Some(ce) => {
                eprintln!("error: configuration: {ce}");
                std::process::exit(2);
            }
            None => {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
        }
    }
}

fn run(
    path: Option<PathBuf>,
    resume: Option<PathBuf>,
    set: Vec<String>,
    out: Option<PathBuf>,
    quiet: bool,
    rerun_connect: Option<String>,
) -> anyhow::Result<()> {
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
            let cp = baryon::checkpoint::load(&d.join("checkpoint.bin"))?;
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
        None => Runner::new(cfg.simulation()?, cfg.output.stats_every).with_parameters_of(&cfg),
    };
    let every = cfg.output.checkpoint_every_minutes;
    runner.checkpoint = Some((
        dir.join("checkpoint.bin"),
        (every > 0.0).then(|| std::time::Duration::from_secs_f64(every * 60.0)),
    ));
    // A resumed run appends to stats.csv and starts new recordings beside the old.
    let suffix = match &resume {
        Some(_) => format!("-from-step-{}", runner.sim.step),
        None => String::new(),
    };
    // The live node first: a taken port is refused before any file is written.
    if cfg.live.enabled {
        #[cfg(feature = "ros2")]
        {
            let node = baryon::adapters::zenoh_node::start(&cfg, runner.commands())?;
            eprintln!(
                "live: node /{} publishing {}/{{gas,stars,dark_matter,sfr,h2_fraction,stats}} and /clock over zenoh ({} {})",
                cfg.live.node_name,
                cfg.live.topic_prefix,
                cfg.live.zenoh_mode,
                if cfg.live.zenoh_mode == "peer" {
                    cfg.live.zenoh_listen.join(", ")
                } else {
                    cfg.live.zenoh_connect.join(", ")
                }
            );
            runner.observers.push(Box::new(node));
            if cfg.live.dds {
                let node = baryon::adapters::dds_node::start(&cfg, runner.commands())?;
                eprintln!("live: also on DDS, domain {}", cfg.live.domain_id);
                runner.observers.push(Box::new(node));
            }
        }
        #[cfg(not(feature = "ros2"))]
        eprintln!("live: this build has no `ros2` feature; nothing is published");
    }
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("creating output folder {}", dir.display()))?;
    std::fs::write(dir.join("config.toml"), toml::to_string(&cfg)?)
        .with_context(|| format!("writing {}", dir.join("config.toml").display()))?;
    runner.observers.extend(baryon::runner::file_outputs(
        &cfg,
        &dir,
        resume.is_some().then_some(runner.sim.step),
    )?);
    if cfg.output.mcap {
        #[cfg(feature = "mcap")]
        runner.observers.push(Box::new(
            baryon::adapters::mcap_rec::McapRecorder::create(
                &dir.join(format!("run{suffix}.mcap")),
                cfg.output.record_every,
                &cfg.live,
            )
            .with_context(|| format!("creating {}/run.mcap", dir.display()))?,
        ));
        #[cfg(not(feature = "mcap"))]
        eprintln!("output: this build has no `mcap` feature; no run.mcap is written");
    }
    if cfg.output.rerun {
        #[cfg(feature = "rerun")]
        runner.observers.push(Box::new(
            baryon::adapters::rerun_log::RerunLogger::create(
                &dir.join(format!("run{suffix}.rrd")),
                rerun_connect.as_deref(),
                cfg.output.record_every,
                &cfg.live,
            )
            .with_context(|| format!("creating {}/run.rrd", dir.display()))?,
        ));
        #[cfg(not(feature = "rerun"))]
        eprintln!("output: this build has no `rerun` feature; no run.rrd is written");
    }
    #[cfg(not(feature = "rerun"))]
    let _ = rerun_connect;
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
        bar.set_message(format!(
            "t = {t:.3} / {end_myr} Myr, step {}, {rate:.1} steps/s, {} active",
            r.step, r.n_active
        ));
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

fn bench_live(
    n: usize,
    steps: u64,
    points: usize,
    endpoint: &str,
    out: PathBuf,
) -> anyhow::Result<()> {
    #[cfg(all(feature = "ros2", feature = "mcap", feature = "rerun"))]
    {
        std::fs::create_dir_all(&out)?;
        println!(
            "threads: {}; {n} particles per species ({} in all), clouds of at most {points} points, {steps} steps per row",
            rayon::current_num_threads(),
            3 * n
        );
        let rows = baryon::adapters::bench_live::live_bench(n, steps, points, endpoint, &out);
        let mut csv = std::fs::File::create(out.join("live.csv"))?;
        writeln!(csv, "configuration,step_s,overhead,bytes_received")?;
        for r in &rows {
            println!(
                "{:55} {:.4} s/step  overhead {:+.1}%{}",
                r.name,
                r.step_s,
                100.0 * r.overhead,
                if r.bytes_received > 0 {
                    format!("  ({:.1} MB received)", r.bytes_received as f64 / 1e6)
                } else {
                    String::new()
                }
            );
            writeln!(
                csv,
                "\"{}\",{},{},{}",
                r.name, r.step_s, r.overhead, r.bytes_received
            )?;
        }
        println!(
            "target: zenoh overhead < 5% -> {}",
            if rows[1].overhead < 0.05 {
                "met"
            } else {
                "NOT met"
            }
        );
        for f in ["bench.mcap", "bench.rrd"] {
            let _ = std::fs::remove_file(out.join(f));
        }
        Ok(())
    }
    #[cfg(not(all(feature = "ros2", feature = "mcap", feature = "rerun")))]
    {
        let _ = (n, steps, points, endpoint, out);
        anyhow::bail!("bench live needs the ros2, mcap and rerun features")
    }
}

fn replay(
    path: PathBuf,
    rate: f64,
    looping: bool,
    listen: String,
    delay: f64,
) -> anyhow::Result<()> {
    #[cfg(all(feature = "ros2", feature = "mcap"))]
    {
        anyhow::ensure!(
            rate.is_finite() && rate > 0.0,
            "--rate {rate}: expected a number > 0"
        );
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let cfg = baryon::config::LiveConfig {
            zenoh_listen: vec![listen.clone()],
            ..Default::default()
        };
        let mut publisher = baryon::adapters::zenoh_node::RawPublisher::open(&cfg)?;
        eprintln!(
            "replay: {} on {listen} at {rate}x{}",
            path.display(),
            if looping { ", looping" } else { "" }
        );
        std::thread::sleep(std::time::Duration::from_secs_f64(delay.max(0.0)));
        loop {
            let start = Instant::now();
            let mut t0 = None;
            let mut count = 0u64;
            for m in mcap::MessageStream::new(&bytes)
                .with_context(|| format!("reading {}", path.display()))?
            {
                let m = m.with_context(|| format!("reading {}", path.display()))?;
                let first = *t0.get_or_insert(m.log_time);
                let due = (m.log_time.saturating_sub(first)) as f64 * 1e-9 / rate;
                let wait = due - start.elapsed().as_secs_f64();
                if wait > 0.0 {
                    std::thread::sleep(std::time::Duration::from_secs_f64(wait));
                }
                let ty = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .with_context(|| format!("channel {} has no schema", m.channel.topic))?;
                publisher.publish(&m.channel.topic, &ty, m.data.into_owned())?;
                count += 1;
            }
            eprintln!(
                "replay: {count} messages in {:.2} s",
                start.elapsed().as_secs_f64()
            );
            if !looping {
                break;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        Ok(())
    }
    #[cfg(not(all(feature = "ros2", feature = "mcap")))]
    {
        let _ = (path, rate, looping, listen, delay);
        anyhow::bail!("replay needs the ros2 and mcap features")
    }
}

fn interfaces(c: InterfacesCommand) -> anyhow::Result<()> {
    use baryon::interfaces;
    match c {
        InterfacesCommand::Hashes => {
            for d in interfaces::DEFINITIONS {
                println!(
                    "{} {}",
                    d.name,
                    interfaces::type_hash(d.name).map_err(anyhow::Error::msg)?
                );
            }
        }
        InterfacesCommand::Samples => {
            for (ty, bytes) in interfaces::messages::samples() {
                let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
                println!("{ty} {hex}");
            }
        }
        InterfacesCommand::Schema { name } => {
            print!(
                "{}",
                interfaces::mcap_schema(&name).map_err(anyhow::Error::msg)?
            );
        }
    }
    Ok(())
}

fn make_ic(path: PathBuf, set: Vec<String>, out: Option<PathBuf>) -> anyhow::Result<()> {
    let cfg = Config::load(&path, &set)?;
    let started = Instant::now();
    let mut p = cfg.initial_conditions()?;
    let counts: Vec<String> = baryon::core::particles::Species::ALL
        .iter()
        .map(|&s| format!("{} {}", s.name(), p.count(s)))
        .collect();
    println!(
        "{}: {} particles ({}), {:.1e} M☉, in {:.1} s",
        cfg.scene.name,
        p.len(),
        counts.join(", "),
        p.total_mass() * 1e10,
        started.elapsed().as_secs_f64()
    );
    if let baryon::config::IcConfig::SbGalaxy {
        relax_myr,
        cache_dir,
        ..
    } = &cfg.ic
    {
        if *relax_myr > 0.0 {
            println!(
                "relaxed {relax_myr} Myr; cached in {}",
                cache_dir.join(cfg.ic_cache_name()).display()
            );
        }
    }
    if let Some(out) = out {
        #[cfg(feature = "hdf5")]
        {
            baryon::core::scene::gas::fill_densities(&mut p, &cfg.boundary());
            let header = baryon::hdf5_io::Header {
                time: 0.0,
                step: 0,
                gamma: cfg.hydro.gamma,
                star_formation: cfg.has(baryon::core::scene::Module::StarFormation),
                cooling: cfg.has(baryon::core::scene::Module::Cooling),
                feedback: cfg.has(baryon::core::scene::Module::Feedback),
            };
            baryon::hdf5_io::write(&out, &p, &header)?;
            println!(
                "written to {} (use [ic] kind = \"file\", path = \"{}\")",
                out.display(),
                out.display()
            );
        }
        #[cfg(not(feature = "hdf5"))]
        anyhow::bail!("--out {}: this build has no `hdf5` feature", out.display());
    }
    #[cfg(not(feature = "hdf5"))]
    let _ = &mut p;
    Ok(())
}

fn bench_convergence(n: usize, myr: f64, out: PathBuf) -> anyhow::Result<()> {
    use baryon::bench::convergence::{scan, CONVERGENCE_HEADER};
    std::fs::create_dir_all(&out)?;
    println!("{CONVERGENCE_HEADER}");
    let rows = scan(n, myr)?;
    let path = out.join("convergence.csv");
    std::fs::write(
        &path,
        format!("{CONVERGENCE_HEADER}\n{}\n", rows.join("\n")),
    )?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Every suite, then the accuracy report (tables; plots through scripts/accuracy_report.py
/// when the project's .venv is there).
fn bench_all(out: PathBuf) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut times = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |name: &str, times: &mut Vec<(String, f64)>| {
        times.push((name.to_string(), clock.elapsed().as_secs_f64()));
        eprintln!(
            "bench all: {name} done in {:.0} s",
            clock.elapsed().as_secs_f64()
        );
        clock = Instant::now();
    };
    bench_gravity(
        vec![10_000, 100_000],
        2000,
        out.clone(),
        TreeShape::default(),
    )?;
    lap("gravity", &mut times);
    bench_hydro(out.clone())?;
    lap("hydro", &mut times);
    bench_cooling(out.clone())?;
    lap("cooling", &mut times);
    bench_starformation(out.clone())?;
    lap("star formation", &mut times);
    bench_convergence(3000, 20.0, out.clone())?;
    lap("galaxy convergence", &mut times);
    let report = PathBuf::from("out/report");
    std::fs::create_dir_all(&report)?;
    let py = PathBuf::from(".venv/bin/python");
    let python = if py.exists() {
        py
    } else {
        PathBuf::from("python3")
    };
    let status = std::process::Command::new(&python)
        .args(["scripts/accuracy_report.py"])
        .arg(&out)
        .arg(report.join("accuracy.md"))
        .status();
    match status {
        Ok(s) if s.success() => {}
        other => anyhow::bail!(
            "scripts/accuracy_report.py failed ({other:?}); the tables are in {}",
            out.display()
        ),
    }
    let summary: Vec<String> = times.iter().map(|(n, t)| format!("{n} {t:.0} s")).collect();
    println!(
        "bench all: {} in {:.1} min; out/report/accuracy.md",
        summary.join(", "),
        started.elapsed().as_secs_f64() / 60.0
    );
    Ok(())
}

fn bench_galaxy(n: Vec<usize>, myr: f64, relax_myr: f64, out: PathBuf) -> anyhow::Result<()> {
    use baryon::bench::galaxy::{measure, GALAXY_HEADER};
    let ns = if n.is_empty() {
        vec![10_000, 20_000, 40_000, 80_000, 160_000]
    } else {
        n
    };
    std::fs::create_dir_all(&out)?;
    let path = out.join("galaxy.csv");
    let mut csv = std::fs::File::create(&path)?;
    writeln!(csv, "{GALAXY_HEADER}")?;
    let stats_every = Config::load(std::path::Path::new("config/sb_galaxy.toml"), &[])?
        .output
        .stats_every;
    let mut txt = format!(
        "config/sb_galaxy.toml, all modules, {myr} Myr per N after {relax_myr} Myr of relaxation, {} threads\n\
         output: a stats.csv row every {stats_every} steps and at synchronised ones, diagnostics tables (m = 2 modes every Myr), a snapshot every 5 Myr\n\
         {:>8} {:>9} {:>6} {:>9} {:>7} {:>7} {:>7} {:>9} {:>7} {:>7} {:>7}\n",
        rayon::current_num_threads(),
        "n/type", "particles", "steps", "s/Myr", "gravity", "sph", "h2+cool", "sf+fb", "other", "output", "vs first"
    );
    println!("{GALAXY_HEADER}");
    let mut base = None;
    for n in ns {
        let eps = baryon::core::scene::galaxy::softening_for(3 * n);
        let sets = vec![
            format!("ic.n_per_type={n}"),
            format!("ic.relax_myr={relax_myr}"),
            format!("gravity.softening_kpc={eps:.4}"),
            "output.snapshot_every_myr=5".to_string(),
        ];
        let cfg = Config::load(std::path::Path::new("config/sb_galaxy.toml"), &sets)?;
        let row = measure(&cfg, myr, &out.join(format!("galaxy-scratch-{n}")))?;
        let per_myr = row.wall_s / row.sim_myr;
        let b = *base.get_or_insert(per_myr);
        println!("{}", row.csv());
        writeln!(csv, "{}", row.csv())?;
        let s = row.shares;
        txt.push_str(&format!(
            "{:>8} {:>9} {:>6} {:>9.2} {:>6.1}% {:>6.1}% {:>6.1}% {:>8.1}% {:>6.1}% {:>6.1}% {:>6.2}x\n",
            row.n_per_type, row.particles, row.steps, per_myr,
            100.0 * s[0], 100.0 * s[1], 100.0 * s[2], 100.0 * s[3], 100.0 * s[4], 100.0 * s[5],
            per_myr / b
        ));
        std::fs::remove_dir_all(out.join(format!("galaxy-scratch-{n}")))?;
    }
    std::fs::write(out.join("galaxy.txt"), &txt)?;
    print!("{txt}");
    println!("wrote {} and galaxy.txt", path.display());
    Ok(())
}

fn bench_starformation(out: PathBuf) -> anyhow::Result<()> {
    use baryon::bench::starformation::{measure, SF_HEADER};
    std::fs::create_dir_all(&out)?;
    let path = out.join("starformation.csv");
    let mut csv = std::fs::File::create(&path)?;
    writeln!(csv, "{SF_HEADER}")?;
    println!(
        "sf_box (n_H = 10 cm^-3, T = 100 K), 60 steps of 0.5 Myr, {} threads",
        rayon::current_num_threads()
    );
    println!("{SF_HEADER}");
    let mut cases: Vec<(usize, u32)> = [1, 2, 4, 8].iter().map(|&n| (16, n)).collect();
    cases.extend([(8, 4), (24, 4)]);
    for (n_side, n) in cases {
        let sets = vec![
            format!("ic.n_side={n_side}"),
            format!("star_formation.stars_per_gas={n}"),
        ];
        let cfg = baryon::config::Config::load(std::path::Path::new("config/sf_box.toml"), &sets)?;
        let row = measure(cfg.simulation()?, 60);
        println!("{}", row.csv());
        writeln!(csv, "{}", row.csv())?;
    }
    println!("wrote {}", path.display());
    Ok(())
}

fn bench_cooling(out: PathBuf) -> anyhow::Result<()> {
    use baryon::bench::cooling::{cooling_bench, step_cost, COOLING_HEADER};
    std::fs::create_dir_all(&out)?;
    let csv_path = out.join("cooling.csv");
    let mut csv = std::fs::File::create(&csv_path)?;
    writeln!(csv, "{COOLING_HEADER}")?;
    println!("cooling box, 96 gas states, 100 Myr, one thread; error against RK4 at 1e-4 t_cool");
    println!("{COOLING_HEADER}");
    let mut failed = None;
    cooling_bench(|r| {
        println!("{}", r.csv());
        if let Err(e) = writeln!(csv, "{}", r.csv()) {
            failed = Some(e);
        }
    });
    if let Some(e) = failed {
        return Err(e.into());
    }
    let step_path = out.join("cooling_step.csv");
    let mut step_csv = std::fs::File::create(&step_path)?;
    let header = "n_gas,sources,h2_us_per_particle,cooling_us_per_particle,threads";
    writeln!(step_csv, "{header}")?;
    println!("h2_slab with cooling, 20 steps of 0.1 Myr\n{header}");
    for (n_side, clusters) in [(32, 100), (32, 1000), (48, 1000)] {
        let c = step_cost(n_side, clusters, 20);
        let line = format!(
            "{},{},{:.3},{:.3},{}",
            c.n_gas,
            c.sources,
            c.h2_us,
            c.cooling_us,
            rayon::current_num_threads()
        );
        println!("{line}");
        writeln!(step_csv, "{line}")?;
    }
    println!("wrote {} and {}", csv_path.display(), step_path.display());
    Ok(())
}

fn bench_hydro(out: PathBuf) -> anyhow::Result<()> {
    use baryon::bench::hydro::{hydro_bench, HYDRO_HEADER};
    std::fs::create_dir_all(&out)?;
    let csv_path = out.join("hydro.csv");
    let mut csv = std::fs::File::create(&csv_path)?;
    writeln!(csv, "{HYDRO_HEADER}")?;
    println!("threads: {}", rayon::current_num_threads());
    println!("{HYDRO_HEADER}");
    let mut failed = None;
    hydro_bench(|r| {
        println!("{}", r.csv());
        if let Err(e) = writeln!(csv, "{}", r.csv()) {
            failed = Some(e);
        }
    });
    if let Some(e) = failed {
        return Err(e.into());
    }
    println!("wrote {}", csv_path.display());
    Ok(())
}

fn bench_gravity(
    ns: Vec<usize>,
    sample: usize,
    out: PathBuf,
    shape: TreeShape,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        shape.leaf_size >= 1 && shape.group_size >= shape.leaf_size,
        "--leaf-size {} --group-size {}: expected 1 <= leaf size <= group size",
        shape.leaf_size,
        shape.group_size
    );
    let ns = if ns.is_empty() {
        vec![10_000, 100_000, 1_000_000]
    } else {
        ns
    };
    std::fs::create_dir_all(&out)?;
    let csv_path = out.join("gravity.csv");
    let mut csv = std::fs::File::create(&csv_path)?;
    writeln!(csv, "{}", bench::GRAVITY_HEADER)?;
    println!(
        "threads: {}, leaf size {}, group size {}",
        rayon::current_num_threads(),
        shape.leaf_size,
        shape.group_size
    );
    println!("{}", bench::GRAVITY_HEADER);
    let mut rows = Vec::new();
    for n in ns {
        for r in bench::gravity_bench(n, sample, &bench::standard_openings(), shape) {
            println!("{}", r.csv());
            writeln!(csv, "{}", r.csv())?;
            rows.push(r);
        }
    }
    for line in bench::verdict(&rows) {
        println!("{line}");
    }
    println!("wrote {}", csv_path.display());
    let png = out.join("gravity.png");
    let py = if std::path::Path::new(".venv/bin/python").exists() {
        ".venv/bin/python"
    } else {
        "python3"
    };
    match std::process::Command::new(py)
        .args(["scripts/plot_bench.py"])
        .arg(&csv_path)
        .arg(&png)
        .status()
    {
        Ok(s) if s.success() => println!("wrote {}", png.display()),
        _ => println!(
            "no plot: run `{py} scripts/plot_bench.py {} {}` with matplotlib installed",
            csv_path.display(),
            png.display()
        ),
    }
    Ok(())
}
