//! Over K ranks only rank 0 runs the observers, and they see the run one
//! process would show them (the ranks as threads, `core::domain::testing`;
//! the same code runs under `mpirun`):
//!
//! - at step 0 of the Sb galaxy (3 × 1500, every module), the published
//!   clouds (gas with n_H, T, h, f_H2; stars; dark matter; 400 points each)
//!   are the one-process clouds point for point — the same particles picked
//!   (decimation keeps the smallest id hashes, which each rank's smallest
//!   contain), positions and masses exact, the SPH fields measured
//!   identical in f32 (bound 1e-6 relative: densities are summed over
//!   ghosts, and one f64 ulp can move an f32 rounding by 6e-8) —, the
//!   census is the one-process census within 1e-12, and `Frame::particles` holds
//!   every particle once;
//! - a parameter change taken on rank 0 (as its live node does) applies on
//!   every rank before the same step, and `run.paused` holds every rank;
//! - a non-finite value on rank 1 stops every rank at that step (each
//!   saying which particle, quantity and module), and rank 0
//!   writes every rank's last good state (kept every `GUARD_EVERY` steps)
//!   as one checkpoint that resumes on one process.

use baryon::config::Config;
use baryon::core::domain::testing::on_ranks;
use baryon::core::domain::Comm;
use baryon::core::sim::Simulation;
use baryon::observe::{Frame, Observer};
use baryon::params::{Change, Value};
use baryon::runner::{Runner, GUARD_EVERY};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// The scene on rank 0 (or one process), started on `comm`'s ranks.
fn simulation(cfg: &Config, comm: Option<Arc<dyn Comm>>) -> Simulation {
    let lead = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let (p, t) = if lead {
        baryon::setup::initial_state(cfg).expect("initial conditions")
    } else {
        Default::default()
    };
    let t = match &comm {
        Some(c) => baryon::core::domain::gather_all(&**c, &t)[0],
        None => t,
    };
    Simulation::with_physics_on(
        p,
        baryon::setup::physics(cfg),
        baryon::setup::time_params(cfg),
        t,
        comm,
    )
}

/// What rank 0's observer saw of the first frame.
#[derive(Clone, Debug, Default)]
struct Seen {
    /// Each cloud's rows (field names, then values per point), sorted.
    clouds: Vec<(Vec<&'static str>, Vec<Vec<f32>>)>,
    census: Option<baryon::core::diagnostics::Census>,
    n_stats: u64,
    ids: Vec<u64>,
}

struct Spy(Arc<Mutex<Option<Seen>>>);

impl Observer for Spy {
    fn on_frame(&mut self, f: &Frame) -> std::io::Result<()> {
        let mut seen = self.0.lock().unwrap();
        if seen.is_some() {
            return Ok(());
        }
        let s = f.snapshot(400);
        let rows = |c: &baryon::snapshot::Cloud| {
            let w = c.names.len();
            let mut r: Vec<Vec<f32>> = c.values.chunks(w).map(|x| x.to_vec()).collect();
            r.sort_by(|a, b| a.partial_cmp(b).unwrap());
            (c.names.clone(), r)
        };
        let mut ids = f.particles().id.clone();
        ids.sort_unstable();
        *seen = Some(Seen {
            clouds: vec![rows(&s.gas), rows(&s.stars), rows(&s.dark_matter)],
            census: Some(f.census()),
            n_stats: s.stats.n_particles,
            ids,
        });
        Ok(())
    }
}

/// The first frame of the galaxy as rank 0's observer sees it.
fn first_frame(cfg: &Config, comm: Option<Arc<dyn Comm>>) -> Option<Seen> {
    let lead = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let mut runner = Runner::new(simulation(cfg, comm), 1);
    let seen = Arc::new(Mutex::new(None));
    if lead {
        runner.observers.push(Box::new(Spy(seen.clone())));
    }
    runner.start().unwrap();
    // A step after it: the observers read that frame too (and no rank waits).
    runner.tick().unwrap();
    let s = seen.lock().unwrap().clone();
    s
}

#[test]
fn observers_over_ranks_see_what_one_process_shows() {
    let cfg = Config::load(
        std::path::Path::new("config/sb_galaxy.toml"),
        &[
            "ic.n_per_type=1500".into(),
            "ic.relax_myr=0".into(),
            "gravity.softening_kpc=0.5".into(),
        ],
    )
    .unwrap();
    let one = first_frame(&cfg, None).expect("one process");
    let n = 4500;
    assert_eq!(one.ids.len(), n);
    for k in [2, 3] {
        let ranks = on_ranks(k, |c| first_frame(&cfg, Some(c)));
        assert!(
            ranks[1..].iter().all(Option::is_none),
            "only rank 0 observes"
        );
        let got = ranks[0].clone().expect("rank 0's observer");
        assert_eq!(got.ids, one.ids, "K = {k}: every particle once");
        assert_eq!(got.n_stats, n as u64, "K = {k}: stats count every rank's");
        let (c1, ck) = (one.census.unwrap(), got.census.unwrap());
        for (a, b, what) in [
            (c1.gas_mass_msun, ck.gas_mass_msun, "gas mass"),
            (c1.star_mass_msun, ck.star_mass_msun, "star mass"),
            (c1.h2_fraction, ck.h2_fraction, "H2 fraction"),
            (c1.cold_fraction, ck.cold_fraction, "cold fraction"),
        ] {
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1e-30),
                "K = {k}: {what} {a} vs {b}"
            );
        }
        for ((names, rows1), (names_k, rows_k)) in one.clouds.iter().zip(&got.clouds) {
            assert_eq!(names, names_k);
            assert_eq!(rows1.len(), 400, "{names:?}: the budget is filled");
            assert_eq!(rows1.len(), rows_k.len(), "K = {k}: {names:?} points");
            let mut worst = 0.0f64;
            for (a, b) in rows1.iter().zip(rows_k) {
                assert_eq!(a[..4], b[..4], "K = {k}: the same particles, exact");
                for (x, y) in a[4..].iter().zip(&b[4..]) {
                    if x.is_nan() && y.is_nan() {
                        continue;
                    }
                    let d = ((x - y).abs() / x.abs().max(1e-30)) as f64;
                    worst = worst.max(d);
                }
            }
            eprintln!("K = {k}: {} within {worst:.1e}", names.join(","));
            assert!(worst <= 1e-6, "K = {k}: {names:?} differ by {worst:e}");
        }
    }
}

/// Plummer, N = 2000, on `comm`'s ranks.
fn plummer(comm: Option<Arc<dyn Comm>>) -> Runner {
    let cfg = Config::load(
        std::path::Path::new("config/plummer.toml"),
        &["ic.n=2000".into()],
    )
    .unwrap();
    Runner::new(simulation(&cfg, comm), 1).with_parameters_of(&cfg)
}

#[test]
fn parameter_changes_apply_on_every_rank_at_the_same_step() {
    let ranks = on_ranks(2, |c| {
        let lead = c.rank() == 0;
        let mut runner = plummer(Some(c));
        let commands = runner.commands();
        let mut seen = Vec::new();
        for tick in 0..12 {
            if lead {
                // Only rank 0's commands count (its live node takes them).
                let change = |name: &str, value| Change {
                    name: name.into(),
                    value,
                };
                match tick {
                    3 => commands
                        .send(change("gravity.opening_angle", Value::Double(0.45)))
                        .unwrap(),
                    6 => commands
                        .send(change("run.paused", Value::Bool(true)))
                        .unwrap(),
                    9 => commands
                        .send(change("run.paused", Value::Bool(false)))
                        .unwrap(),
                    _ => {}
                }
            }
            let stepped = runner.tick().unwrap().is_some();
            seen.push((
                runner.sim.step,
                stepped,
                format!("{:?}", runner.sim.gravity.params.opening),
            ));
        }
        seen
    });
    assert_eq!(ranks[0], ranks[1], "every rank alike");
    let s = &ranks[0];
    assert!(!s[2].2.contains("0.45") && s[3].2.contains("0.45"), "{s:?}");
    assert_eq!(s[3].0, 4, "applied before step 4");
    let held: Vec<bool> = s.iter().map(|x| x.1).collect();
    assert_eq!(
        held,
        [true, true, true, true, true, true, false, false, false, true, true, true],
        "paused for ticks 6–8 on every rank"
    );
}

#[test]
fn a_non_finite_value_on_one_rank_saves_every_ranks_last_good_state() {
    let cp = std::env::temp_dir().join(format!("baryon-nan-ranks-{}.bin", std::process::id()));
    let good = GUARD_EVERY + 5;
    let outcomes = on_ranks(2, |c| {
        let rank = c.rank();
        let mut runner = plummer(Some(c));
        runner.checkpoint = Some((cp.clone(), None));
        for _ in 0..good {
            runner.tick().unwrap();
        }
        if rank == 1 {
            runner.sim.particles.vel[5].x = f64::NAN;
        }
        let err = runner
            .run_until(1e9, &AtomicBool::new(false), |_| {})
            .expect_err("every rank stops");
        (err.to_string(), runner.sim.step)
    });
    for (r, (msg, step)) in outcomes.iter().enumerate() {
        eprintln!("rank {r}: {msg}");
        assert_eq!(*step, good + 1, "rank {r} stops at the failing step");
        assert!(msg.contains("the last good state (step"), "{msg}");
    }
    for (msg, _) in &outcomes {
        assert!(msg.contains("non-finite position of particle id"), "{msg}");
        assert!(msg.contains(&cp.display().to_string()), "{msg}");
    }
    let saved = baryon::io::checkpoint::load(&cp).expect("rank 0 wrote the checkpoint");
    std::fs::remove_file(&cp).ok();
    let state = saved.state;
    assert_eq!(state.particles.len(), 2000, "every rank's particles");
    assert!(state.step <= good && state.step + GUARD_EVERY >= good);
    assert!(state.particles.pos.iter().all(|x| x.is_finite()));
    // It resumes (on one process: the checkpoint of two ranks, cut for one).
    let mut sim = Simulation::from_state(baryon::core::sim::SimState {
        ranks: None,
        ..state
    });
    let r = sim.step();
    assert!(sim.check_finite().is_ok() && r.n_active > 0);
}
