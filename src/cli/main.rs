//! The `baryon` command line: one file per subcommand (`run`, `ic`, `replay`,
//! `bench`, `interfaces`); the only place that uses anyhow.

mod bench;
mod ic;
mod interfaces;
#[cfg(feature = "mpi")]
mod ranks;
mod replay;
mod run;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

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
    Run(run::Args),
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
    Bench(bench::BenchCommand),
    /// The ROS 2 message types baryon publishes: hashes, schemas, sample encodings.
    #[command(subcommand)]
    Interfaces(interfaces::InterfacesCommand),
}

fn main() {
    baryon::heap::keep_freed_memory();
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,baryon=info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    baryon::io::cooling_cache::install();
    if let Some(t) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .expect("thread pool");
    }
    let result = match cli.command {
        Command::Run(args) => run::run(args),
        Command::Bench(c) => bench::bench(c),
        Command::Interfaces(c) => interfaces::interfaces(c),
        Command::Ic {
            config,
            mut set,
            n,
            out,
        } => {
            if let Some(n) = n {
                set.push(format!("ic.n_per_type={n}"));
            }
            ic::make_ic(config, set, out)
        }
        Command::Replay {
            mcap,
            rate,
            looping,
            listen,
            delay,
        } => replay::replay(mcap, rate, looping, listen, delay),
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
