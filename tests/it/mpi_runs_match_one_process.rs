//! `mpirun -np K baryon run config/plummer.toml` (Open MPI, shared memory and
//! loopback TCP only) runs the one-process physics: for K = 1, 2 and 3 the
//! potential energy of the initial conditions — a mass-weighted sum of every
//! particle's tree potential — is the direct sum's to the tree's accuracy, the
//! energy is conserved as on one process, and K = 2 twice gives the same
//! stats.csv bit for bit.
//!
//! N = 4096 of the scene's sphere, θ = 0.7, to 15 Myr (half a crossing time,
//! ~130 steps). Reference: the direct-sum run (`gravity.solver = "direct"`,
//! exact but for f64 round-off). Measured here: the tree's E_pot differs from
//! it by 8.6e-5 on K = 1 and 2.0e-5, 2.2e-5 on K = 2, 3 (the truncation
//! error, signed, mostly cancelling in the sum; K ranks cut the tree into
//! smaller ones); bound 1e-3 for every K. |ΔE/E| over the run, at the
//! scene's η = 0.025, is 4.6e-4, 5.9e-4, 6.5e-4 for K = 1, 2, 3 (the
//! leapfrog's error; K moves it through the time bins the forces pick):
//! bound twice K = 1's.

use std::path::PathBuf;
use std::process::Command;

const SETS: [&str; 5] = [
    "ic.n=4096",
    "time.end_myr=15",
    "live.enabled=false",
    "output.mcap=false",
    "output.rerun=false",
];

/// The mpirun of the tests: K ranks over shared memory and loopback TCP.
fn mpirun(k: usize) -> Command {
    baryon::bench::mpirun(k)
}

/// A scratch folder for `tag` (emptied).
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("baryon-mpi-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `baryon --threads 1 run ARGS --quiet --out OUT --set SETS...` over `k`
/// ranks (0: without mpirun; with `--resume` the run's own folder): its
/// stats.csv (in OUT/NAME with `--only NAME`).
fn baryon_run(k: usize, args: &[&str], sets: &[&str], out: &std::path::Path) -> String {
    let mut cmd = if k == 0 {
        Command::new(env!("CARGO_BIN_EXE_baryon"))
    } else {
        let mut c = mpirun(k);
        c.arg(env!("CARGO_BIN_EXE_baryon"));
        c
    };
    cmd.args(["--threads", "1", "run"])
        .args(args)
        .arg("--quiet");
    if !args.contains(&"--resume") {
        cmd.arg("--out").arg(out);
    }
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd
        .output()
        .expect("mpirun (Open MPI: scripts/system_deps.sh installs it)");
    assert!(
        o.status.success(),
        "K = {k} {args:?}: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    // `--only NAME` runs in OUT/NAME.
    let folder = match args.iter().position(|a| *a == "--only") {
        Some(i) => out.join(args[i + 1]),
        None => out.to_path_buf(),
    };
    std::fs::read_to_string(folder.join("stats.csv")).expect("stats.csv on rank 0")
}

/// stats.csv of the Plummer scene run over `k` ranks (0: without mpirun),
/// with `extra` overrides.
fn run(k: usize, tag: &str, extra: &[&str]) -> String {
    let out = scratch(tag);
    let sets: Vec<&str> = SETS.iter().chain(extra).copied().collect();
    let text = baryon_run(k, &["config/plummer.toml"], &sets, &out);
    std::fs::remove_dir_all(&out).ok();
    text
}

/// (e_pot at step 0, e_tot at step 0, e_tot at the end, last step).
fn energies(stats: &str) -> (f64, f64, f64, u64) {
    let rows: Vec<Vec<&str>> = stats
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let f = |r: &Vec<&str>, c: usize| r[c].parse::<f64>().expect("number");
    let (first, last) = (&rows[0], rows.last().expect("rows"));
    (
        f(first, 6),
        f(first, 8),
        f(last, 8),
        last[0].parse().expect("step"),
    )
}

/// Every column but the wall clock's (the 21st).
fn without_wall(stats: &str) -> Vec<String> {
    stats
        .lines()
        .map(|l| {
            let mut c: Vec<&str> = l.split(',').collect();
            c.remove(20);
            c.join(",")
        })
        .collect()
}

#[test]
fn mpi_runs_match_one_process() {
    let _turn = crate::common::children();
    let direct = run(0, "direct", &["gravity.solver=\"direct\""]);
    let (pot_exact, ..) = energies(&direct);
    let mut d_e1 = f64::NAN;
    for k in [1, 2, 3] {
        let stats = run(k, &format!("k{k}"), &[]);
        let (pot, e0, e1, steps) = energies(&stats);
        let d_pot = ((pot - pot_exact) / pot_exact).abs();
        let d_e = ((e1 - e0) / e0).abs();
        eprintln!("K = {k}: E_pot error {d_pot:.2e}, |dE/E| {d_e:.2e}, {steps} steps");
        assert!(
            d_pot < 1e-3,
            "K = {k}: E_pot {pot} against the direct sum's {pot_exact}"
        );
        if k == 1 {
            d_e1 = d_e;
        }
        assert!(
            d_e < 2.0 * d_e1,
            "K = {k}: |dE/E| = {d_e:e}, K = 1 {d_e1:e}"
        );
        assert!(steps > 50, "K = {k}: only {steps} steps");
        if k == 2 {
            let again = run(k, "k2-again", &[]);
            assert_eq!(
                without_wall(&stats),
                without_wall(&again),
                "K = 2 twice differs"
            );
        }
    }
}

/// A 2-rank Plummer run without end in a scratch folder for `tag` (with
/// `extra` overrides), once it is stepping (stats.csv has rows; at most 60 s).
fn long_run(tag: &str, extra: &[&str]) -> (std::process::Child, PathBuf) {
    let out = scratch(tag);
    let mut cmd = mpirun(2);
    cmd.arg(env!("CARGO_BIN_EXE_baryon"))
        .args([
            "--threads",
            "1",
            "run",
            "config/plummer.toml",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    for s in SETS[2..]
        .iter()
        .chain(&["time.end_myr=100000"])
        .chain(extra)
    {
        cmd.args(["--set", s]);
    }
    let child = cmd.spawn().expect("mpirun");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(out.join("stats.csv")).map_or(true, |t| t.lines().count() < 5) {
        assert!(started.elapsed().as_secs() < 60, "the run never started");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    (child, out)
}

/// A rank killed mid-run ends the run on every rank: Open MPI's mpirun sees
/// the rank die and ends the others, within seconds (measured ~2 s; bound 30 s),
/// with a message naming the rank and the signal.
#[test]
fn a_killed_rank_ends_the_run() {
    let _turn = crate::common::children();
    let (mut child, out) = long_run("kill", &["time.max_dt_myr=0.01"]);
    // The ranks are mpirun's children (Open MPI 4 starts them directly).
    let ranks = Command::new("pgrep")
        .args(["-P", &child.id().to_string()])
        .output()
        .expect("pgrep");
    let pids: Vec<String> = String::from_utf8_lossy(&ranks.stdout)
        .split_whitespace()
        .map(String::from)
        .collect();
    assert_eq!(pids.len(), 2, "two ranks under mpirun: {pids:?}");
    let killed = std::time::Instant::now();
    Command::new("kill")
        .args(["-9", &pids[1]])
        .status()
        .expect("kill");
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(!status.success(), "the run ended as if nothing happened");
            break;
        }
        if killed.elapsed().as_secs() > 30 {
            let _ = child.kill();
            panic!("the other rank still runs 30 s after one was killed");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let o = child.wait_with_output().expect("output");
    let text = String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("exited on signal 9"),
        "mpirun's message: {text}"
    );
    eprintln!(
        "the run ended {:.1} s after the kill",
        killed.elapsed().as_secs_f64()
    );
    std::fs::remove_dir_all(&out).ok();
}

/// The step and e_tot of stats.csv's last row.
fn step_and_energy(stats: &str) -> (u64, f64) {
    let last: Vec<&str> = stats.lines().last().expect("rows").split(',').collect();
    (
        last[0].parse().expect("step"),
        last[8].parse().expect("e_tot"),
    )
}

/// Last stats.csv row of `scene` over `k` ranks (0: without mpirun): (step, e_tot).
fn last_row(k: usize, scene: &str, tag: &str, sets: &[&str]) -> (u64, f64) {
    let out = scratch(tag);
    let sets: Vec<&str> = sets.iter().chain(&SETS[2..]).copied().collect();
    let text = baryon_run(k, &[scene], &sets, &out);
    std::fs::remove_dir_all(&out).ok();
    step_and_energy(&text)
}

/// SPH over MPI ranks (the Sedov blast, 16³, to R = 0.35): the ghosts give
/// each particle one process's neighbours, so K = 2 and 3 take the same
/// steps and end with the same energy as one process, to round-off (pair
/// sums in another order; measured: equal to the printed 13 digits; bound
/// 1e-9 relative).
#[test]
fn sph_over_mpi_matches_one_process() {
    let _turn = crate::common::children();
    let sets = ["ic.n_side=16"];
    let (s1, e1) = last_row(0, "config/sedov.toml", "sedov1", &sets);
    for k in [2, 3] {
        let (sk, ek) = last_row(k, "config/sedov.toml", &format!("sedov{k}"), &sets);
        eprintln!("Sedov K = {k}: step {sk}, e_tot {ek:e} (one process: {s1}, {e1:e})");
        assert_eq!(sk, s1, "K = {k}: other steps");
        assert!(
            ((ek - e1) / e1).abs() < 1e-9,
            "K = {k}: e_tot {ek} against {e1}"
        );
    }
}

/// The Sb galaxy with every module (gravity, SPH, cooling, H2, star
/// formation, kinetic feedback) at 3 × 3000 for 20 Myr over K = 2 and 3
/// ranks against one process. The ranks change the order of the force sums
/// (round-off, amplified by the stochastic star formation); measured here:
/// the same 54 stars and SFR on K = 1, 2, 3, e_tot within 3e-5 and 9e-5,
/// the H2 fraction 0.1557 against 0.1553. Bounds: e_tot within 1e-3, stars
/// formed within 10% (at least 3), gas mass within 1e-3, H2 fraction
/// within 0.01.
#[test]
fn galaxy_over_mpi_matches_one_process() {
    let _turn = crate::common::children();
    let sets = [
        "ic.n_per_type=3000",
        "ic.relax_myr=0",
        "gravity.softening_kpc=0.5",
        "time.end_myr=20",
    ];
    let row = |k: usize| -> Vec<f64> {
        let out = scratch(&format!("galaxy{k}"));
        let all: Vec<&str> = sets.iter().chain(&SETS[2..]).copied().collect();
        let text = baryon_run(k, &["config/sb_galaxy.toml"], &all, &out);
        std::fs::remove_dir_all(&out).ok();
        let last = text.lines().last().expect("rows").to_string();
        last.split(',')
            .take(20)
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect()
    };
    // Columns: 8 e_tot, 12 h2_fraction, 13 gas mass, 17 stars formed.
    let one = row(0);
    for k in [2, 3] {
        let r = row(k);
        eprintln!(
            "galaxy K = {k}: e_tot {:e} ({:e}), H2 {} ({}), gas {:e} ({:e}), stars {} ({})",
            r[8], one[8], r[12], one[12], r[13], one[13], r[17], one[17]
        );
        assert!(((r[8] - one[8]) / one[8]).abs() < 1e-3, "K = {k}: e_tot");
        assert!((r[12] - one[12]).abs() < 0.01, "K = {k}: H2 fraction");
        assert!(
            ((r[13] - one[13]) / one[13]).abs() < 1e-3,
            "K = {k}: gas mass"
        );
        assert!(one[17] >= 10.0, "the galaxy forms stars in 20 Myr");
        assert!(
            (r[17] - one[17]).abs() <= (0.1 * one[17]).max(3.0),
            "K = {k}: stars formed"
        );
    }
}

/// A run over 2 ranks checkpointed at its end (10 Myr) and resumed to 20 Myr
/// on 2 ranks is the uninterrupted 2-rank run bit for bit (each rank gets its
/// own state back: particles in their order, kept trees, totals); resumed on
/// 3 ranks or on one process (every particle cut again) it goes on with the
/// other K's round-off: measured 4e-5 in e_tot at 20 Myr; bound 1e-3, and
/// the same step count.
#[test]
fn checkpoint_over_ranks_resumes_on_any_k() {
    let _turn = crate::common::children();
    let sets: Vec<&str> = SETS[2..].iter().chain(&["ic.n=4096"]).copied().collect();
    let go = |k: usize, args: &[&str], dir: &PathBuf| baryon_run(k, args, &sets, dir);
    let whole = scratch("cp-whole");
    let uninterrupted = go(
        2,
        &["config/plummer.toml", "--set", "time.end_myr=20"],
        &whole,
    );
    let (steps, e) = step_and_energy(&uninterrupted);
    for k in [2, 3, 0] {
        let dir = scratch(&format!("cp-{k}"));
        go(
            2,
            &["config/plummer.toml", "--set", "time.end_myr=10"],
            &dir,
        );
        let d = dir.display().to_string();
        let resumed = go(k, &["--resume", &d, "--set", "time.end_myr=20"], &dir);
        let (sk, ek) = step_and_energy(&resumed);
        eprintln!(
            "written on 2, resumed on {k}: step {sk}, e_tot {ek:e} (uninterrupted {steps}, {e:e})"
        );
        assert_eq!(sk, steps, "resumed on {k}: other steps");
        if k == 2 {
            assert_eq!(
                without_wall(&resumed),
                without_wall(&uninterrupted),
                "same K: not bit for bit"
            );
        } else {
            assert!(
                ((ek - e) / e).abs() < 1e-3,
                "resumed on {k}: e_tot {ek} against {e}"
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }
    std::fs::remove_dir_all(&whole).ok();
}

/// Ctrl-C (SIGINT to mpirun, which passes it to the ranks) ends a run over
/// ranks at one step on every rank, with the checkpoint written and a
/// message saying how to resume; within 30 s (measured ~1 s).
#[test]
fn ctrl_c_over_ranks_writes_the_checkpoint() {
    let _turn = crate::common::children();
    let (mut child, out) = long_run("int", &[]);
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    let sent = std::time::Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if sent.elapsed().as_secs() > 30 {
            let _ = child.kill();
            panic!("the ranks still run 30 s after Ctrl-C");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let o = child.wait_with_output().expect("output");
    let text = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(text.contains("interrupted at t ="), "no message: {text}");
    let cp = baryon::io::checkpoint::load(&out.join("checkpoint.bin")).expect("a checkpoint");
    let split = cp.state.ranks.as_ref().expect("written over ranks");
    assert_eq!(split.counts.len(), 2);
    assert_eq!(cp.state.particles.len(), 16384, "every rank's particles");
    eprintln!(
        "stopped {:.1} s after SIGINT at step {}",
        sent.elapsed().as_secs_f64(),
        cp.state.step
    );
    std::fs::remove_dir_all(&out).ok();
}

/// HDF5 snapshots over ranks: at each snapshot time every rank's particles
/// go to rank 0, which writes the one file (the GADGET/SWIFT layout of a
/// one-process run): the Sedov blast's snapshot on 2 ranks holds every
/// particle once, each where the one-process snapshot has it (the runs are
/// equal to round-off: bound 1e-9 kpc), and its time.
#[cfg(feature = "hdf5")]
#[test]
fn snapshots_over_ranks_hold_every_particle() {
    use baryon::core::space::Boundary;
    let sets = ["ic.n_side=16", "output.snapshot_every_myr=25"];
    let (one, two) = (scratch("snap1"), scratch("snap2"));
    {
        let _turn = crate::common::children();
        let all: Vec<&str> = sets.iter().chain(&SETS[2..]).copied().collect();
        baryon_run(0, &["config/sedov.toml"], &all, &one);
        baryon_run(2, &["config/sedov.toml"], &all, &two);
    }
    let _files = crate::common::hdf5_files();
    let boundary = Boundary::Periodic {
        size: glam::DVec3::ONE,
    };
    let read = |d: &PathBuf| {
        baryon::io::hdf5::read(&d.join("snapshot_0001.hdf5"), 5.0 / 3.0, &boundary)
            .expect("snapshot_0001.hdf5")
    };
    let (a, b) = (read(&one), read(&two));
    assert_eq!(a.time, b.time, "the same snapshot time");
    assert_eq!(b.particles.len(), 4096, "every particle once");
    let mut at = std::collections::HashMap::new();
    for (i, id) in a.particles.id.iter().enumerate() {
        at.insert(*id, a.particles.pos[i]);
    }
    let mut worst: f64 = 0.0;
    for (i, id) in b.particles.id.iter().enumerate() {
        let x = at
            .remove(id)
            .expect("an id of the one-process snapshot, once");
        worst = worst.max((b.particles.pos[i] - x).length());
    }
    assert!(at.is_empty(), "particles missing from the 2-rank snapshot");
    eprintln!("snapshot over 2 ranks: largest offset from one process {worst:e} kpc");
    assert!(worst < 1e-9, "positions differ by {worst} kpc");
    std::fs::remove_dir_all(&one).ok();
    std::fs::remove_dir_all(&two).ok();
}

/// Every output of a run over 2 ranks is the one-process run's: the galaxy
/// (3 × 3000, every module) to 2 Myr with the MCAP and Rerun recordings, the
/// diagnostics tables (rank 0 writes them all; the other rank computes the
/// census, clouds and particles they read; the snapshots have their own
/// test below).
/// Reference: the same run on one process. At t = 0 the state is the same,
/// so the tables' rows agree to the sums' order (bound 1e-9 relative; the
/// velocity dispersion, after the first half kick, 1e-3; the T-n_H
/// histogram column by column, at most two particles changing temperature
/// cell: the initial 100 K gas lies on a cell edge), the
/// first recorded clouds are the same points (positions and masses exact,
/// the other fields within 1e-6), the stats message counts every rank's
/// 9000 particles; both recordings hold the same channels and as many
/// cloud messages (one per recorded Myr), and run.rrd grows as run.mcap
/// does (the same frames as entities and series; within the spread of
/// Rerun's wall-time batching).
#[test]
#[cfg(feature = "mcap")]
fn outputs_over_ranks_are_the_one_process_outputs() {
    use baryon::interfaces::messages::{GalaxyStats, PointCloud2, RosMessage};
    let _turn = crate::common::children();
    let sets = [
        "ic.n_per_type=3000",
        "ic.relax_myr=0",
        "gravity.softening_kpc=0.5",
        "time.end_myr=2",
        "live.enabled=false",
        "output.mcap=true",
        "output.rerun=true",
        "output.galaxy_tables=true",
    ];
    let dirs: Vec<PathBuf> = [0, 2]
        .iter()
        .map(|&k| {
            let out = scratch(&format!("outputs{k}"));
            baryon_run(k, &["config/sb_galaxy.toml"], &sets, &out);
            out
        })
        .collect();
    // The tables: every file, its rows at t = 0.
    let tables = std::fs::read_dir(dirs[0].join("diagnostics")).expect("diagnostics/");
    let mut compared = 0;
    for f in tables {
        let name = f.unwrap().file_name();
        let read = |d: &PathBuf| std::fs::read_to_string(d.join("diagnostics").join(&name));
        let (one, two) = (
            read(&dirs[0]).unwrap(),
            read(&dirs[1]).expect("the same table"),
        );
        let at_start = |t: &str| -> Vec<Vec<String>> {
            t.lines()
                .skip(1)
                .filter(|l| l.split(',').next().and_then(|v| v.parse::<f64>().ok()) == Some(0.0))
                .map(|l| l.split(',').map(String::from).collect())
                .collect()
        };
        let (a, b) = (at_start(&one), at_start(&two));
        if name == "phase.csv" {
            // The initial gas sits at 100 K, on the log T = 2 cell edge: a
            // particle falls either side with the round-off of its H2
            // fraction (its density and the prior star formation's UV sum
            // in another order over ranks). The density columns hold the
            // same mass; at most two particles change temperature cell.
            let cells = |rows: &[Vec<String>]| -> Vec<(i64, i64, f64)> {
                rows.iter()
                    .map(|r| {
                        let f = |k: usize| r[k].parse::<f64>().unwrap();
                        (
                            (f(1) * 10.0).round() as i64,
                            (f(2) * 10.0).round() as i64,
                            f(3),
                        )
                    })
                    .collect()
            };
            let (ca, cb) = (cells(&a), cells(&b));
            let column = |c: &[(i64, i64, f64)], n: i64| -> f64 {
                c.iter().filter(|x| x.0 == n).map(|x| x.2).sum()
            };
            let mut l1 = 0.0;
            for &(n, t, _) in ca.iter().chain(&cb) {
                let get = |c: &[(i64, i64, f64)]| {
                    c.iter().find(|x| x.0 == n && x.1 == t).map_or(0.0, |x| x.2)
                };
                l1 += (get(&ca) - get(&cb)).abs();
                let (ma, mb) = (column(&ca, n), column(&cb, n));
                // (Fractions are written to 7 digits.)
                assert!(
                    (ma - mb).abs() <= 1e-6 * ma,
                    "phase.csv: column {n}: {ma} vs {mb}"
                );
            }
            // Each differing cell was counted twice above (once per side).
            assert!(
                l1 / 2.0 <= 2.0 * 2.0 / 3000.0,
                "phase.csv: L1 {l1} at t = 0"
            );
            compared += a.len();
            continue;
        }
        assert_eq!(a.len(), b.len(), "{name:?}: rows at t = 0");
        for (ra, rb) in a.iter().zip(&b) {
            for (c, (x, y)) in ra.iter().zip(rb).enumerate() {
                // The vertical velocity dispersion reads velocities, which
                // carry the first half kick: its tree forces differ with K
                // by the truncation error (~1e-3, `tree::remote`); measured
                // 1.4e-4.
                let bound = if name == "vertical.csv" && c == 6 {
                    1e-3
                } else {
                    1e-9
                };
                match (x.parse::<f64>(), y.parse::<f64>()) {
                    (Ok(x), Ok(y)) => assert!(
                        (x - y).abs() <= bound * x.abs().max(1e-300) || (x.is_nan() && y.is_nan()),
                        "{name:?}: {ra:?} vs {rb:?}"
                    ),
                    _ => assert_eq!(x, y, "{name:?}"),
                }
            }
            compared += 1;
        }
    }
    assert!(compared > 100, "{compared} table rows at t = 0");
    // The recordings.
    let messages = |d: &PathBuf| -> Vec<(String, Vec<u8>)> {
        let bytes = std::fs::read(d.join("run.mcap")).expect("run.mcap");
        mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.topic.clone(), m.data.into_owned())
            })
            .collect()
    };
    let (one, two) = (messages(&dirs[0]), messages(&dirs[1]));
    let count = |ms: &[(String, Vec<u8>)], topic: &str| ms.iter().filter(|m| m.0 == topic).count();
    for topic in ["/baryon/gas", "/baryon/stars", "/baryon/dark_matter"] {
        assert_eq!(count(&one, topic), count(&two, topic), "{topic} messages");
        assert!(count(&one, topic) >= 2, "{topic}: clouds at 0 and 1 Myr");
        let first = |ms: &[(String, Vec<u8>)]| {
            let m = ms.iter().find(|m| m.0 == topic).expect("a cloud");
            PointCloud2::from_cdr(&m.1).expect("a PointCloud2")
        };
        let (c1, c2) = (first(&one), first(&two));
        let names: Vec<String> = c1.fields.iter().map(|f| f.name.clone()).collect();
        let rows = |c: &PointCloud2| -> Vec<Vec<f32>> {
            let cols: Vec<Vec<f32>> = names.iter().map(|n| c.field_f32(n).unwrap()).collect();
            let mut r: Vec<Vec<f32>> = (0..cols[0].len())
                .map(|i| cols.iter().map(|c| c[i]).collect())
                .collect();
            r.sort_by(|a, b| a.partial_cmp(b).unwrap());
            r
        };
        let (r1, r2) = (rows(&c1), rows(&c2));
        assert!(!r1.is_empty());
        assert_eq!(r1.len(), r2.len(), "{topic}: points");
        for (a, b) in r1.iter().zip(&r2) {
            assert_eq!(a[..4], b[..4], "{topic}: the same particles");
            for (x, y) in a[4..].iter().zip(&b[4..]) {
                assert!(
                    (x - y).abs() <= 1e-6 * x.abs() || (x.is_nan() && y.is_nan()),
                    "{topic}: {a:?} vs {b:?}"
                );
            }
        }
    }
    let stats = two.iter().find(|m| m.0 == "/baryon/stats").expect("stats");
    let stats = GalaxyStats::from_cdr(&stats.1).expect("GalaxyStats");
    assert_eq!(stats.n_particles, 9000, "every rank's particles");
    // run.rrd holds what run.mcap holds (the same frames, as entities and
    // series): its size over ranks follows the MCAP's (which grows with the
    // recorded steps, and K may take a step more or less). Rerun batches by
    // wall time, so its size also moves with the machine's load: measured
    // 1.00 alone and 1.26 beside the rest of the suite; bound [0.7, 1.5).
    // (The clouds themselves are checked point for point in the MCAP above:
    // both recorders read the same snapshot of the frame.)
    let size = |d: &PathBuf, f: &str| std::fs::metadata(d.join(f)).expect(f).len() as f64;
    let rrd = size(&dirs[1], "run.rrd") / size(&dirs[0], "run.rrd");
    let mcap = size(&dirs[1], "run.mcap") / size(&dirs[0], "run.mcap");
    eprintln!("over 2 ranks / one process: run.rrd {rrd:.3}, run.mcap {mcap:.3}");
    assert!(
        (0.7..1.5).contains(&(rrd / mcap)),
        "run.rrd size ratio {rrd} against run.mcap's {mcap}"
    );
    for d in dirs {
        std::fs::remove_dir_all(d).ok();
    }
}

/// A scene that forks at the start (the seed's grid) is refused over ranks
/// with the way to run it — each variant alone, one job each (`--only
/// NAME`) — and a variant so run over 2 ranks is its one-process run within
/// the round-off of K (the galaxy test above: e_tot within 1e-3), in
/// OUT/<name>/ with its own configuration (H2 off, no fork).
#[test]
fn a_variant_of_the_grid_runs_alone_over_ranks() {
    let _turn = crate::common::children();
    let sets = [
        "ic.n_per_type=2000",
        "ic.relax_myr=0",
        "gravity.softening_kpc=0.5",
        "time.end_myr=3",
        "live.enabled=false",
        "output.mcap=false",
        "output.rerun=false",
    ];
    let refused = mpirun(2)
        .arg(env!("CARGO_BIN_EXE_baryon"))
        .args([
            "--threads",
            "1",
            "run",
            "config/sb_galaxy_grid.toml",
            "--quiet",
        ])
        .output()
        .expect("mpirun");
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(
        err.contains("does not branch") && err.contains("--only NAME (base, a0,"),
        "{err}"
    );
    let last = |k: usize| -> (Vec<f64>, String) {
        let out = scratch(&format!("only{k}"));
        baryon_run(
            k,
            &["config/sb_galaxy_grid.toml", "--only", "a0_no_h2"],
            &sets,
            &out,
        );
        let dir = out.join("a0_no_h2");
        let stats = std::fs::read_to_string(dir.join("stats.csv")).unwrap();
        let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        std::fs::remove_dir_all(&out).ok();
        let row = stats.lines().last().unwrap().split(',').take(20);
        (row.map(|v| v.parse().unwrap_or(f64::NAN)).collect(), cfg)
    };
    let (one, cfg) = last(0);
    let (two, _) = last(2);
    let cfg: baryon::config::Config = toml::from_str(&cfg).unwrap();
    assert!(
        cfg.branch.variants.is_empty(),
        "no fork in the variant's folder"
    );
    assert!(
        !cfg.scene.modules.iter().any(|m| m == "h2"),
        "{:?}",
        cfg.scene.modules
    );
    assert_eq!(cfg.feedback.efficiency, 0.0);
    eprintln!(
        "--only a0_no_h2: e_tot {:e} on one process, {:e} over 2",
        one[8], two[8]
    );
    assert!(((two[8] - one[8]) / one[8]).abs() < 1e-3, "e_tot");
    assert_eq!(one[12], 0.0, "no H2 without the module");
}

/// The run over ranks is the library's (`baryon::over_ranks::run`; the
/// binary only parses the command line and calls it): driven over K = 2
/// thread ranks in this process (`core::domain::testing`), it writes the
/// stats.csv of `mpirun -np 2` bit for bit but the wall clock, and a
/// ranks.csv whose particle counts are the MPI run's. Reference: the MPI
/// run of the same scene; any difference in what the two orchestrate
/// (initial conditions, decomposition, checkpoint policy, outputs) shows in
/// the energies.
#[test]
fn over_ranks_in_threads_is_the_mpirun_run() {
    let _turn = crate::common::children();
    let mpi_out = scratch("lib-mpi");
    let mpi = baryon_run(2, &["config/plummer.toml"], &SETS, &mpi_out);
    let lib_out = scratch("lib-threads");
    let path = PathBuf::from("config/plummer.toml");
    let sets: Vec<String> = SETS.iter().map(|s| s.to_string()).collect();
    let cfg = baryon::config::Config::load(&path, &sets).expect("the scene");
    let ended = baryon::core::domain::testing::on_ranks(2, |comm| {
        let scene = baryon::over_ranks::Scene {
            path: path.clone(),
            cfg: cfg.clone(),
            resume: None,
            out: Some(lib_out.clone()),
            options: baryon::outputs::Options::run(),
        };
        let stop = std::sync::atomic::AtomicBool::new(false);
        baryon::over_ranks::run(comm, scene, &stop, &mut |_| {}, &mut |_| {})
            .map(|e| (e.held, e.step))
            .map_err(|e| e.to_string())
    });
    let (held, step) = ended[0].clone().expect("rank 0's run");
    assert_eq!(ended[1].clone().expect("rank 1's run").1, step);
    assert_eq!(held.iter().sum::<u64>(), 4096, "every particle on a rank");
    let lib = std::fs::read_to_string(lib_out.join("stats.csv")).expect("stats.csv");
    assert_eq!(without_wall(&lib), without_wall(&mpi));
    let counts = |dir: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("ranks.csv"))
            .expect("ranks.csv")
            .lines()
            .skip(1)
            .map(|l| l.split(',').take(2).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(counts(&lib_out), counts(&mpi_out));
    assert!(
        lib_out.join("checkpoint.bin").exists(),
        "the checkpoint at the end"
    );
    std::fs::remove_dir_all(&mpi_out).ok();
    std::fs::remove_dir_all(&lib_out).ok();
}
