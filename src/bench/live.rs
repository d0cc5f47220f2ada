//! `baryon bench live`: what publishing and recording cost per step.
//!
//! The same deterministic run (a 3 × n particle sphere, individual time steps)
//! is stepped with no observer, with the Zenoh node publishing every step to a
//! subscriber in this process (so the bytes really move), with the MCAP
//! recorder, and with the Rerun recorder; the baseline is run before and after
//! and averaged. Each row gives the mean step time and the overhead against
//! the baseline.

use super::gravity::three_species_sphere;
use crate::config::Config;
use crate::core::gravity::GravityModel;
use crate::core::sim::Simulation;
use crate::observe::Observer;
use crate::runner::Runner;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;
use zenoh::Wait;

/// One configuration's result.
#[derive(Clone, Debug)]
pub struct LiveRow {
    /// What was attached.
    pub name: String,
    /// Mean wall time per step [s].
    pub step_s: f64,
    /// Overhead against the baseline [fraction].
    pub overhead: f64,
    /// Bytes a subscriber received (Zenoh row only).
    pub bytes_received: u64,
}

fn step_time(cfg: &Config, n: usize, steps: u64, observer: Option<Box<dyn Observer>>) -> f64 {
    let (_, params) = crate::setup::gravity(cfg);
    let sim = Simulation::new(
        three_species_sphere(n),
        GravityModel::Tree,
        params,
        crate::setup::time_params(cfg),
        0.0,
    );
    let mut runner = Runner::new(sim, 1);
    runner.observers.extend(observer);
    runner.start().expect("start");
    let t0 = Instant::now();
    for _ in 0..steps {
        runner.tick().expect("tick");
    }
    for o in &mut runner.observers {
        o.finish().expect("finish");
    }
    t0.elapsed().as_secs_f64() / steps as f64
}

/// Runs the live bench: `n` particles per species, `steps` steps per configuration,
/// clouds of at most `points` points, Zenoh on `endpoint`, files in `dir`.
pub fn live_bench(
    n: usize,
    steps: u64,
    points: usize,
    endpoint: &str,
    dir: &std::path::Path,
) -> Vec<LiveRow> {
    let mut cfg = Config::load(std::path::Path::new("config/plummer.toml"), &[])
        .expect("config/plummer.toml");
    cfg.live.cloud_max_points = points;
    cfg.live.zenoh_listen = vec![endpoint.to_string()];
    cfg.gravity.softening_kpc = 0.02 * (1e5 / (3 * n) as f64).cbrt();
    cfg.time.max_dt_myr = 0.5;
    let base1 = step_time(&cfg, n, steps, None);

    let node =
        crate::adapters::zenoh_node::start(&cfg, std::sync::mpsc::channel().0).expect("zenoh node");
    let received = Arc::new(AtomicU64::new(0));
    let mut sub_cfg = zenoh::Config::default();
    sub_cfg.insert_json5("mode", "\"client\"").expect("mode");
    sub_cfg
        .insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .expect("connect");
    sub_cfg
        .insert_json5("scouting/multicast/enabled", "false")
        .expect("scouting");
    let session = zenoh::open(sub_cfg).wait().expect("subscriber session");
    let r = received.clone();
    let sub = session
        .declare_subscriber(format!("{}/**", cfg.live.domain_id))
        .callback(move |s| {
            r.fetch_add(s.payload().len() as u64, Ordering::Relaxed);
        })
        .wait()
        .expect("subscriber");
    std::thread::sleep(std::time::Duration::from_millis(500));
    let zenoh_s = step_time(&cfg, n, steps, Some(Box::new(node)));
    std::thread::sleep(std::time::Duration::from_millis(200));
    drop(sub);
    let bytes = received.load(Ordering::Relaxed);

    // The worst case: full clouds at every step.
    let every_step = crate::adapters::Recording {
        every: 1,
        clouds_every_myr: 0.0,
        max_points: points,
    };
    let mcap = crate::adapters::mcap_rec::McapRecorder::create(
        &dir.join("bench.mcap"),
        every_step,
        &cfg.live,
    )
    .expect("mcap");
    let mcap_s = step_time(&cfg, n, steps, Some(Box::new(mcap)));
    let rerun = crate::adapters::rerun_log::RerunLogger::create(
        &dir.join("bench.rrd"),
        &crate::adapters::Viewer::None,
        every_step,
        &cfg.live,
    )
    .expect("rrd");
    let rerun_s = step_time(&cfg, n, steps, Some(Box::new(rerun)));
    let base2 = step_time(&cfg, n, steps, None);
    let base = 0.5 * (base1 + base2);
    let row = |name: &str, s: f64, b: u64| LiveRow {
        name: name.into(),
        step_s: s,
        overhead: s / base - 1.0,
        bytes_received: b,
    };
    vec![
        row(
            &format!("baseline (runs {base1:.4} s and {base2:.4} s)"),
            base,
            0,
        ),
        row(
            "zenoh: 7 topics every step, subscriber attached",
            zenoh_s,
            bytes,
        ),
        row("mcap recording every step", mcap_s, 0),
        row("rerun recording every step", rerun_s, 0),
    ]
}

/// `baryon bench live`: [`live_bench`] into `out/live.csv`, with the verdict
/// on the Zenoh overhead; the scratch recordings are removed.
pub fn run(
    n: usize,
    steps: u64,
    points: usize,
    endpoint: &str,
    out: &std::path::Path,
) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    println!(
        "threads: {}; {n} particles per species ({} in all), clouds of at most {points} points, {steps} steps per row",
        rayon::current_num_threads(),
        3 * n
    );
    let rows = live_bench(n, steps, points, endpoint, out);
    let mut csv = super::Table::create(
        out,
        "live.csv",
        "configuration,step_s,overhead,bytes_received",
        false,
    )?;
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
        csv.write(&format!(
            "\"{}\",{},{},{}",
            r.name, r.step_s, r.overhead, r.bytes_received
        ))?;
    }
    csv.close()?;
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
