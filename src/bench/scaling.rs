//! `baryon bench scaling`: strong scaling of a run over MPI ranks on this
//! machine (1 and 2 processes × 1 and 2 threads, alternating, each
//! configuration `repeats` times), the communication volume and the time in
//! collectives per step measured by the ranks (`ranks.csv`), and a model of
//! computation and communication per step fitted to them, from which the
//! parallel efficiency of the seed's 3 × 400 000 galaxy at 16, 64 and 256
//! processes is projected under stated interconnect assumptions.
//!
//! The run measured is the relaxed fiducial galaxy (3 × n) with every module
//! and no recordings (or with gravity alone, `gravity_only`), from the
//! relaxed initial conditions for `myr` Myr.

use super::Table;
use std::path::Path;

/// One measured configuration.
#[derive(Clone, Debug, Default)]
struct Measured {
    procs: usize,
    threads: usize,
    wall_s: f64,
    steps: u64,
    /// Per rank: wall of the loop, time in collectives, summary bytes and
    /// other bytes sent per gravity computation, exported groups per
    /// computation, collective calls.
    ranks: Vec<[f64; 6]>,
    /// Gravity computations of rank 0.
    computations: f64,
}

/// Interconnect assumed for the projection: latency per collective stage [s]
/// and bandwidth per rank [bytes/s] (100 Gb/s InfiniBand HDR100/EDR with one
/// rank per core sharing a node's link among 32 cores: 12.5 GB/s / 32).
const LATENCY_S: f64 = 2e-6;
const BANDWIDTH_PER_RANK: f64 = 12.5e9 / 32.0;

/// What to run.
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    /// Particles per type.
    pub n: usize,
    /// Simulated time of each run [Myr].
    pub myr: f64,
    /// Gravity alone (`scene.modules = ["gravity"]`) instead of every module.
    pub gravity_only: bool,
}

/// Runs the scene over `procs` ranks × `threads` threads.
fn measure(
    exe: &Path,
    out: &Path,
    setup: Setup,
    procs: usize,
    threads: usize,
) -> std::io::Result<Measured> {
    let Setup {
        n,
        myr,
        gravity_only,
    } = setup;
    let dir = out.join(format!("scaling-run-{procs}x{threads}"));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cmd = super::mpirun(procs);
    cmd.arg(exe)
        .args(["--threads", &threads.to_string(), "run"])
        .arg(super::scene("sb_galaxy.toml"))
        .args(["--quiet", "--out"])
        .arg(&dir);
    let modules = if gravity_only {
        vec!["scene.modules=[\"gravity\"]".to_string()]
    } else {
        Vec::new()
    };
    for s in modules.into_iter().chain([
        format!("ic.n_per_type={n}"),
        format!("time.end_myr={myr}"),
        "live.enabled=false".into(),
        "output.mcap=false".into(),
        "output.rerun=false".into(),
    ]) {
        cmd.args(["--set", &s]);
    }
    let o = cmd.output()?;
    if !o.status.success() {
        return Err(std::io::Error::other(format!(
            "mpirun -np {procs} failed: {}",
            String::from_utf8_lossy(&o.stderr)
        )));
    }
    let ranks = std::fs::read_to_string(dir.join("ranks.csv"));
    let mut m = Measured {
        procs,
        threads,
        ..Default::default()
    };
    match ranks {
        Ok(text) => {
            for line in text.lines().skip(1) {
                let c: Vec<f64> = line.split(',').map(|v| v.parse().unwrap_or(0.0)).collect();
                // Bytes per gravity computation: the summary, and everything
                // else this rank sent (exports, ghosts, answers, reductions).
                let comps = c[9].max(1.0);
                m.ranks
                    .push([c[2], c[3], c[6], c[5] / comps - c[6], c[8], c[4]]);
                m.steps = c[10] as u64;
                m.computations = c[9];
            }
            m.wall_s = m.ranks.iter().map(|r| r[0]).fold(0.0, f64::max);
        }
        Err(_) => {
            // One process: the plain run (no ranks.csv); its stats.csv has
            // the wall clock of each step (column 21).
            let stats = std::fs::read_to_string(dir.join("stats.csv"))?;
            let rows: Vec<Vec<&str>> = stats
                .lines()
                .skip(1)
                .map(|l| l.split(',').collect())
                .collect();
            let first: f64 = rows[0][20].parse().unwrap_or(0.0);
            let last = rows.last().expect("rows");
            m.wall_s = last[20].parse::<f64>().unwrap_or(0.0) - first;
            m.steps = last[0].parse().unwrap_or(0);
            m.computations = m.steps as f64;
            m.ranks.push([m.wall_s, 0.0, 0.0, 0.0, 0.0, 0.0]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(m)
}

/// Runs the suite: `reports`-style scaling.csv and scaling.txt in `out`.
pub fn run(setup: Setup, repeats: usize, out: &Path) -> std::io::Result<()> {
    let exe = std::env::current_exe()?;
    // The relaxed initial conditions first (made once, then cached).
    measure(&exe, out, Setup { myr: 0.5, ..setup }, 1, 2)?;
    let configs = [(1, 1), (2, 1), (1, 2), (2, 2)];
    let mut table = Table::create(
        out,
        "scaling.csv",
        "repeat,procs,threads,wall_s,steps,s_per_step,speedup_vs_1x1,mpi_s_max,mpi_s_mean,summary_bytes,export_bytes_per_rank,exported_groups_per_rank",
        true,
    )?;
    let mut all: Vec<Vec<Measured>> = Vec::new();
    for rep in 0..repeats {
        let mut this = Vec::new();
        // Alternate the order between repeats so drifts of the machine's load
        // fall on every configuration alike.
        let order: Vec<(usize, usize)> = if rep % 2 == 0 {
            configs.to_vec()
        } else {
            configs.iter().rev().copied().collect()
        };
        for (p, t) in order {
            this.push(measure(&exe, out, setup, p, t)?);
        }
        this.sort_by_key(|m| (m.threads, m.procs));
        let base = this
            .iter()
            .find(|m| m.procs == 1 && m.threads == 1)
            .map_or(f64::NAN, |m| m.wall_s);
        for m in &this {
            let k = m.ranks.len() as f64;
            let mpi_max = m.ranks.iter().map(|r| r[1]).fold(0.0, f64::max);
            let mpi_mean = m.ranks.iter().map(|r| r[1]).sum::<f64>() / k;
            let mean = |j: usize| m.ranks.iter().map(|r| r[j]).sum::<f64>() / k;
            table.row(&format!(
                "{rep},{},{},{:.3},{},{:.5},{:.3},{:.3},{:.3},{:.0},{:.0},{:.1}",
                m.procs,
                m.threads,
                m.wall_s,
                m.steps,
                m.wall_s / m.steps.max(1) as f64,
                base / m.wall_s,
                mpi_max,
                mpi_mean,
                mean(2),
                mean(3),
                mean(4)
            ))?;
        }
        all.push(this);
    }
    table.close()?;
    let text = model(&all, setup);
    std::fs::write(out.join("scaling.txt"), &text)?;
    println!("{text}");
    Ok(())
}

/// The fitted model and the projection, as text.
fn model(all: &[Vec<Measured>], setup: Setup) -> String {
    let n = setup.n;
    let pick = |p: usize, t: usize| -> Vec<&Measured> {
        all.iter()
            .flat_map(|r| r.iter())
            .filter(|m| m.procs == p && m.threads == t)
            .collect()
    };
    let best = |v: &[&Measured]| v.iter().map(|m| m.wall_s).fold(f64::INFINITY, f64::min);
    let one = pick(1, 1);
    let two = pick(2, 1);
    let (t1, t2) = (best(&one), best(&two));
    let steps = one.first().map_or(1, |m| m.steps.max(1)) as f64;
    let m2 = two
        .iter()
        .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s))
        .expect("a 2-process run");
    let k = m2.ranks.len() as f64;
    let comps = m2.computations.max(1.0);
    let mpi_mean = m2.ranks.iter().map(|r| r[1]).sum::<f64>() / k;
    let compute = m2.ranks.iter().map(|r| r[0] - r[1]).collect::<Vec<_>>();
    let compute_mean = compute.iter().sum::<f64>() / k;
    let compute_max = compute.iter().copied().fold(0.0, f64::max);
    // Work the split adds (export walks, two trees), as a fraction of the
    // one-process work; the imbalance of the compute between ranks.
    let overhead = 2.0 * compute_mean / t1 - 1.0;
    let imbalance = compute_max / compute_mean;
    let summary = m2.ranks.iter().map(|r| r[2]).sum::<f64>() / k;
    let export2 = m2.ranks.iter().map(|r| r[3]).sum::<f64>() / k;
    let n2 = 3.0 * n as f64;
    let mut s = String::new();
    s += &format!(
        "# baryon bench scaling: the relaxed fiducial galaxy, 3 x {n}, {}, {} Myr from the relaxed initial conditions, no recordings\n\n",
        if setup.gravity_only { "gravity alone" } else { "every module" },
        setup.myr
    );
    s += "Measured on this machine (2 cores; shared memory between the ranks), best of the repeats:\n";
    for (p, t) in [(1, 1), (2, 1), (1, 2), (2, 2)] {
        let b = best(&pick(p, t));
        s += &format!(
            "- {p} process(es) x {t} thread(s): {b:.2} s for {steps:.0} steps, speed-up {:.2} over 1 x 1\n",
            t1 / b
        );
    }
    s += &format!(
        "- at 2 x 1, per gravity computation ({comps:.0} of them): each rank's summary {summary:.0} bytes, and {export2:.0} bytes of everything else it sent (gravity exports and answers, SPH ghosts and their refresh, reductions); time in collectives {mpi_mean:.2} s of {t2:.2} s per rank (transfer and waiting for the slower rank)\n"
    );
    s += &format!(
        "- the split's extra work {:.1}% of the one-process work (export walks, ghosts, two trees); compute imbalance between the ranks {imbalance:.3}\n\n",
        100.0 * overhead
    );
    s += "Model per gravity step on P ranks for N particles (one thread per rank):\n";
    s += "  t(P) = C(N)/P x (1 + x(P)) x imbalance + c x L x log2(P) + [(P-1) x S + E(P)] / B\n";
    s += "  C(N) = C(N2) x (N log N)/(N2 log N2)  (the tree walk; same steps per Myr)\n";
    s +=
        "  x(P) = x2 x ((N2/2)/(N/P))^(1/3)       (export work: boundary groups / domain groups)\n";
    s += "  E(P) = E2 x ((N/P)/(N2/2))^(2/3)       (exports and ghosts: the domain's surface)\n";
    s += &format!(
        "  fitted: C(N2) = {:.4} s per step (N2 = {n2:.0}), x2 = {overhead:.3}, imbalance {imbalance:.3}, S = {summary:.0} B, E2 = {export2:.0} B\n",
        t1 / steps
    );
    let calls = m2.ranks[0][5] / m2.steps.max(1) as f64;
    s += &format!(
        "  measured: c = {calls:.1} collectives per step; assumed: L = {:.0} us per stage, B = {:.0} MB/s per rank (100 Gb/s shared by 32 ranks of a node)\n\n",
        LATENCY_S * 1e6,
        BANDWIDTH_PER_RANK / 1e6
    );
    let big: f64 = 1.2e6;
    let c_big = t1 / steps * (big * big.ln()) / (n2 * n2.ln());
    s += "Projection for the seed's galaxy, 3 x 400 000 particles:\n";
    s += "| P | compute [s/step] | latency [s/step] | transfer [s/step] | t(P) [s/step] | efficiency |\n|---|---|---|---|---|---|\n";
    for p in [16.0f64, 64.0, 256.0] {
        let x = overhead.max(0.0) * ((n2 / 2.0) / (big / p)).powf(1.0 / 3.0);
        let compute = c_big / p * (1.0 + x) * imbalance;
        let lat = calls * LATENCY_S * p.log2();
        let e = export2 * ((big / p) / (n2 / 2.0)).powf(2.0 / 3.0);
        let transfer = ((p - 1.0) * summary + e) / BANDWIDTH_PER_RANK;
        let t = compute + lat + transfer;
        s += &format!(
            "| {p:.0} | {compute:.4} | {lat:.6} | {transfer:.4} | {t:.4} | {:.2} |\n",
            c_big / (p * t)
        );
    }
    s += "\nAssumptions: the same time-step distribution at 3 x 400 000 as measured here (steps per Myr unchanged), \
one rank per core, the measured imbalance and export overhead scaled by the domains' surface to volume, \
collectives in log2(P) stages. The summaries are all-gathered, so their volume grows as P: \
past a few hundred ranks they, not the exports, bound the efficiency (GADGET-2's top-level tree has the same term).\n";
    s
}
