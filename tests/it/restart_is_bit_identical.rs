//! A run continued from a checkpoint is bit-identical to the run that was
//! never interrupted: the checkpoint holds every per-particle field, the clock,
//! the parameters as they are and the totals, and nothing the next step reads
//! is rebuilt differently (trees and the cooling table are rebuilt the same
//! way). Checked on the Sb galaxy with every module (3 × 3000 particles, stars
//! forming): through the library (state → bincode → state) and through the
//! CLI (`baryon run` to 2 Myr, `baryon run --resume` to 4 Myr, against one run
//! to 4 Myr), to the bit. A checkpoint is replaced atomically and a damaged
//! one is refused with its path named.

use baryon::config::Config;
use baryon::core::sim::{SimState, Simulation};
use std::process::Command;

fn galaxy() -> Config {
    crate::common::galaxy_3000()
}

#[test]
fn restart_is_bit_identical() {
    let cfg = galaxy();
    let mut straight = baryon::setup::simulation(&cfg).expect("initial conditions");
    let mut first = baryon::setup::simulation(&cfg).expect("initial conditions");
    for _ in 0..25 {
        straight.step();
        first.step();
    }
    let bytes = bincode::serialize(&first.state()).unwrap();
    drop(first);
    let state: SimState = bincode::deserialize(&bytes).unwrap();
    let mut resumed = Simulation::from_state(state);
    for _ in 0..25 {
        straight.step();
        resumed.step();
    }
    assert!(
        straight.star_totals.stars_formed > 0,
        "stars form in this test"
    );
    assert!(
        straight.state() == resumed.state(),
        "states differ after the restart"
    );
    let bits = |s: &Simulation| {
        s.particles
            .vel
            .iter()
            .map(|v| v.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&straight), bits(&resumed));
}

fn baryon(args: &[&str]) -> std::process::Output {
    let o = Command::new(env!("CARGO_BIN_EXE_baryon"))
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn resumed_cli_run_matches_an_uninterrupted_one() {
    let _turn = crate::common::children();
    let base = std::env::temp_dir().join(format!("baryon-restart-{}", std::process::id()));
    let (a, b) = (base.join("straight"), base.join("resumed"));
    let common = crate::common::SMALL_GALAXY;
    let run = |dir: &std::path::Path, end: &str, resume: bool| {
        let end = format!("time.end_myr={end}");
        let mut args = vec!["run"];
        let d = dir.to_str().unwrap().to_string();
        if resume {
            args.extend(["--resume", &d]);
        } else {
            args.extend(["config/sb_galaxy.toml", "--out", &d]);
        }
        args.extend(common);
        args.extend(["--set", &end]);
        baryon(&args);
    };
    run(&a, "4", false);
    run(&b, "2", false);
    let mid = baryon::io::checkpoint::load(&b.join("checkpoint.bin")).unwrap();
    run(&b, "4", true);
    let (sa, sb) = (
        baryon::io::checkpoint::load(&a.join("checkpoint.bin")).unwrap(),
        baryon::io::checkpoint::load(&b.join("checkpoint.bin")).unwrap(),
    );
    assert!(mid.state.step > 0 && mid.state.step < sa.state.step);
    assert!(sa.state == sb.state, "resumed run differs");
    // stats.csv of the resumed run continues the first part's rows.
    let rows = |d: &std::path::Path| {
        std::fs::read_to_string(d.join("stats.csv"))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(rows(&b), rows(&a));
    // A damaged checkpoint is refused with its path.
    std::fs::write(b.join("checkpoint.bin"), b"not a checkpoint").unwrap();
    let e = baryon::io::checkpoint::load(&b.join("checkpoint.bin"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("checkpoint.bin"), "{e}");
    assert!(
        !b.join("checkpoint.bin.tmp").exists(),
        "no temporary file is left behind"
    );
    std::fs::remove_dir_all(&base).ok();
}
