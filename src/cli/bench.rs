//! `baryon bench ...`: the suites' arguments.

use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Tree gravity: force error against direct summation and time, per opening criterion.
    Gravity {
        /// Particle numbers (repeatable; default 1e4, 1e5, 1e6).
        #[arg(long = "n")]
        n: Vec<usize>,
        /// Particles in the direct-summation error sample.
        #[arg(long, default_value_t = 1000)]
        sample: usize,
        /// Output folder for gravity.csv and the plot.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
        /// Tree leaf size (particles per leaf at most).
        #[arg(long, default_value_t = baryon::core::tree::TreeShape::GRAVITY.leaf_size)]
        leaf_size: usize,
        /// Tree group size (particles sharing one walk at most).
        #[arg(long, default_value_t = baryon::core::tree::TreeShape::GRAVITY.group_size)]
        group_size: usize,
    },
    /// SPH: Sod L1 error and Sedov radius/energy errors against run time, per
    /// accuracy knob (resolution, Courant factor, neighbours, limiter).
    Hydro {
        /// Output folder for hydro.csv.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
    },
    /// Cooling: error in T against kick length and substep size over 100 Myr
    /// of the cooling box, table against direct solution, and the cost of the
    /// H2 + cooling step per active gas particle.
    Cooling {
        /// Output folder for cooling.csv.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
    },
    /// Star formation in the sf_box: scatter of the step-by-step SFR around the
    /// Schmidt rate against N_g→* (1, 2, 4, 8) and particle number, with wall time.
    Starformation {
        /// Output folder for starformation.csv.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
    },
    /// One step's cost against its number of active particles (1 to all) on
    /// the relaxed fiducial galaxy, trees kept vs rebuilt every step.
    Steps {
        /// Particles per type.
        #[arg(long, default_value_t = 40_000)]
        n: usize,
        /// The state timed is the galaxy at this simulated time [Myr] (the one
        /// `bench galaxy` keeps).
        #[arg(long, default_value_t = 100.0)]
        from_myr: f64,
        /// Output folder for steps.csv and steps.txt.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: std::path::PathBuf,
    },
    /// Branching: base + 2 variants of the fiducial galaxy forked from one
    /// run against the same variants run separately (wall time, equal states).
    Branching {
        /// Particles per type.
        #[arg(long, default_value_t = 10_000)]
        n: usize,
        /// The shared stretch before the fork [Myr].
        #[arg(long, default_value_t = 20.0)]
        shared_myr: f64,
        /// Each variant's run after the fork [Myr].
        #[arg(long, default_value_t = 10.0)]
        after_myr: f64,
        /// Output folder for branching.txt.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
    },
    /// The fiducial galaxy as users run it: relaxed, then timed in a
    /// star-forming stretch with all the physics and the default outputs (s/Myr,
    /// Myr per wall minute, steps, active fraction, shares, memory).
    Galaxy {
        /// Particles per type (repeatable; default 10 000, 40 000, 160 000, 400 000).
        #[arg(long = "n")]
        n: Vec<usize>,
        /// Simulated time timed per configuration [Myr].
        #[arg(long, default_value_t = 20.0)]
        myr: f64,
        /// The timed stretch starts at this simulated time [Myr], after the
        /// scene's relaxation (the state there is kept for the next bench).
        #[arg(long, default_value_t = 100.0)]
        from_myr: f64,
        /// Then this much simulated time [Myr] from the same state in sixteen
        /// windows, each run with the outputs on and with them off: their overhead (0 skips).
        #[arg(long, default_value_t = 24.0)]
        overhead_myr: f64,
        /// Output folder for galaxy.csv and galaxy.txt (reports/bench for the committed report).
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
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
        /// Output folder for convergence.csv (reports/bench for the committed report).
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
    },
    /// Every suite at a size that takes about 20 minutes on 2 cores, then
    /// out/report/accuracy.md with the tables and the work-precision plots.
    All {
        /// Output folder of the suites' tables.
        #[arg(long, default_value = "out/report/bench")]
        out: PathBuf,
    },
    /// Strong scaling over MPI ranks (1 and 2 processes x 1 and 2 threads)
    /// of the relaxed fiducial galaxy, the communication per step, and the
    /// efficiency projected to 16-256 processes for 3 x 400 000 (needs the
    /// mpi feature and mpirun).
    Scaling {
        /// Particles per type.
        #[arg(long, default_value_t = 40_000)]
        n: usize,
        /// Simulated time of each run [Myr].
        #[arg(long, default_value_t = 20.0)]
        myr: f64,
        /// Runs of each configuration (alternating order).
        #[arg(long, default_value_t = 2)]
        repeats: usize,
        /// Gravity alone instead of every module.
        #[arg(long)]
        gravity_only: bool,
        /// Output folder for scaling.csv and scaling.txt.
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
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
        #[arg(long, default_value = baryon::bench::DEFAULT_OUT)]
        out: PathBuf,
    },
}

/// Runs one suite (the drivers live in `baryon::bench`).
pub fn bench(c: BenchCommand) -> anyhow::Result<()> {
    use baryon::bench as b;
    match c {
        BenchCommand::Gravity {
            n,
            sample,
            out,
            leaf_size,
            group_size,
        } => b::gravity::run(
            n,
            sample,
            &out,
            baryon::core::tree::TreeShape {
                leaf_size,
                group_size,
                ..Default::default()
            },
        )?,
        BenchCommand::Hydro { out } => b::hydro::run(&out)?,
        BenchCommand::Cooling { out } => b::cooling::run(&out)?,
        BenchCommand::Starformation { out } => b::starformation::run(&out)?,
        BenchCommand::Steps { n, from_myr, out } => b::steps::run(n, from_myr, &out)?,
        BenchCommand::Branching {
            n,
            shared_myr,
            after_myr,
            out,
        } => b::branching::run(n, shared_myr, after_myr, &out)?,
        BenchCommand::Galaxy {
            n,
            myr,
            from_myr,
            overhead_myr,
            out,
        } => b::galaxy::run(n, myr, from_myr, overhead_myr, &out)?,
        BenchCommand::Convergence { n, myr, out } => b::convergence::run_scan(n, myr, &out)?,
        BenchCommand::All { out } => b::all(&out)?,
        BenchCommand::Scaling {
            n,
            myr,
            repeats,
            gravity_only,
            out,
        } => {
            #[cfg(feature = "mpi")]
            b::scaling::run(
                b::scaling::Setup {
                    n,
                    myr,
                    gravity_only,
                },
                repeats,
                &out,
            )?;
            #[cfg(not(feature = "mpi"))]
            {
                let _ = (n, myr, repeats, gravity_only, out);
                anyhow::bail!("bench scaling needs the mpi feature")
            }
        }
        BenchCommand::Live {
            n,
            steps,
            points,
            endpoint,
            out,
        } => {
            #[cfg(all(feature = "ros2", feature = "mcap", feature = "rerun"))]
            baryon::bench::live::run(n, steps, points, &endpoint, &out)?;
            #[cfg(not(all(feature = "ros2", feature = "mcap", feature = "rerun")))]
            {
                let _ = (n, steps, points, endpoint, out);
                anyhow::bail!("bench live needs the ros2, mcap and rerun features")
            }
        }
    }
    Ok(())
}
