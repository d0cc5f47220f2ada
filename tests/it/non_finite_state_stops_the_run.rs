//! A NaN anywhere in the particle state stops the run at the step that produced
//! it, with a diagnostic naming the particle, the quantity and the module, and the
//! observers still see their `finish` (recordings closed) but never the bad frame;
//! with checkpoints on, checkpoint.bin holds the last good state kept (at most
//! `GUARD_EVERY` steps before the failing one), which resumes.

use baryon::config::Config;
use baryon::observe::{Frame, Observer};
use baryon::runner::{Runner, GUARD_EVERY};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

#[derive(Default)]
struct Seen {
    frames: Vec<u64>,
    finished: bool,
}

struct Spy(Arc<Mutex<Seen>>);

impl Observer for Spy {
    fn on_frame(&mut self, f: &Frame) -> std::io::Result<()> {
        self.0.lock().unwrap().frames.push(f.report.step);
        Ok(())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.0.lock().unwrap().finished = true;
        Ok(())
    }
}

#[test]
fn non_finite_state_stops_the_run() {
    let cfg = Config::load(
        std::path::Path::new("config/plummer.toml"),
        &["ic.n=500".into()],
    )
    .unwrap();
    let mut runner = Runner::new(
        baryon::setup::simulation(&cfg).expect("initial conditions"),
        1,
    );
    let seen = Arc::new(Mutex::new(Seen::default()));
    runner.observers.push(Box::new(Spy(seen.clone())));
    let cp = std::env::temp_dir().join(format!("baryon-nan-{}.bin", std::process::id()));
    runner.checkpoint = Some((cp.clone(), None));
    let good = GUARD_EVERY + 5;
    for _ in 0..good {
        runner.tick().unwrap();
    }
    // Poison one particle's velocity: the drift spreads it to its position and
    // the tree walk to the accelerations of others.
    let pos_at_good = runner.sim.particles.pos.clone();
    let i = 17;
    let id = runner.sim.particles.id[i];
    runner.sim.particles.vel[i].x = f64::NAN;
    let err = runner
        .run_until(1e9, &AtomicBool::new(false), |_| {})
        .expect_err("the run must stop");
    let msg = err.to_string();
    println!("{msg}");
    assert!(
        msg.contains("non-finite") && msg.contains(&format!("step {}", good + 1)),
        "{msg}"
    );
    let s = seen.lock().unwrap();
    assert!(s.finished, "observers are finished");
    assert_eq!(
        s.frames,
        (1..=good).collect::<Vec<_>>(),
        "the bad frame is not shown"
    );
    // The poisoned velocity shows first in that particle's drifted position.
    assert!(
        msg.contains(&format!("position of particle id {id} ")),
        "{msg}"
    );
    assert!(
        msg.contains("integrator (drift)") && msg.contains("(1 particle(s)"),
        "{msg}"
    );
    // The checkpoint holds the last guard copy: the state at step GUARD_EVERY,
    // 6 steps before the failure, which resumes and steps to the same state
    // as the run had at step `good` (the poison came after it).
    let saved = baryon::io::checkpoint::load(&cp).unwrap();
    assert_eq!(saved.state.step, GUARD_EVERY);
    assert!(
        msg.contains(&format!("step {GUARD_EVERY}, 6 step(s) before")),
        "{msg}"
    );
    let mut resumed = baryon::core::sim::Simulation::from_state(saved.state);
    while resumed.step < good {
        resumed.step();
    }
    assert_eq!(resumed.particles.pos, pos_at_good);
    std::fs::remove_file(&cp).ok();
}
