//! A run resumed from a checkpoint that is older than its files (a kill after
//! the tables were written past the checkpoint) writes every diagnostics row
//! once: the tables drop the rows after the checkpoint's time and the
//! cadences continue as the uninterrupted run has them, so every
//! `diagnostics/*.csv` equals the uninterrupted run's, byte for byte (the rows
//! are functions of the state, which a resume reproduces to the bit). Checked
//! on the Sb galaxy with every module and the tables on (m = 2 modes and the
//! births every 0.5 Myr, the rest every 2 Myr): one run to 6 Myr; one to
//! 3.2 Myr, resumed to 6 Myr, then resumed again to 6 Myr from the 3.2 Myr
//! checkpoint; and `births.csv` lists every star of the final state once,
//! with its birth time.

use std::path::Path;
use std::process::Command;

const TABLES: [&str; 6] = [
    "profiles.csv",
    "vertical.csv",
    "phase.csv",
    "ks.csv",
    "fourier_m2.csv",
    "births.csv",
];

fn run(dir: &Path, end: &str, resume: bool) {
    let d = dir.to_str().unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_baryon"));
    c.arg("run");
    if resume {
        c.args(["--resume", d]);
    } else {
        c.args(["config/sb_galaxy.toml", "--out", d]);
    }
    c.arg("--quiet");
    for s in [
        "live.enabled=false",
        "ic.n_per_type=1000",
        "ic.relax_myr=0",
        "gravity.softening_kpc=0.5",
        "output.mcap=false",
        "output.rerun=false",
        "output.galaxy_tables=true",
        "output.snapshot_every_myr=2",
        "output.fourier_every_myr=0.5",
        &format!("time.end_myr={end}"),
    ] {
        c.args(["--set", s]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn table(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join("diagnostics").join(name)).unwrap()
}

#[test]
fn resumed_tables_keep_each_row_once() {
    let _turn = crate::common::children();
    let base = std::env::temp_dir().join(format!("baryon-tables-{}", std::process::id()));
    let (a, b) = (base.join("straight"), base.join("resumed"));
    run(&a, "6", false);
    run(&b, "3.2", false);
    let early = std::fs::read(b.join("checkpoint.bin")).unwrap();
    run(&b, "6", true);
    // As after a kill: the files reach 6 Myr, the checkpoint is the 3.2 Myr
    // one (between two Fourier times: births after 3 Myr not yet written).
    std::fs::write(b.join("checkpoint.bin"), &early).unwrap();
    run(&b, "6", true);
    for name in TABLES {
        let (ta, tb) = (table(&a, name), table(&b, name));
        assert!(ta.lines().count() > 2, "{name} has rows");
        let times = |t: &str| {
            let mut v: Vec<String> = t
                .lines()
                .skip(1)
                .map(|l| l.split(',').next().unwrap().to_string())
                .collect();
            v.dedup();
            v
        };
        assert_eq!(
            times(&tb),
            times(&ta),
            "{name}: the resumed run's row times"
        );
        assert!(ta == tb, "{name} differs from the uninterrupted run's");
    }
    // births.csv holds every star formed, once, at its birth time.
    let state = baryon::io::checkpoint::load(&a.join("checkpoint.bin"))
        .unwrap()
        .state;
    let p = &state.particles;
    let r = p.range(baryon::core::particles::Species::NewStars);
    let mut formed: Vec<(u64, String)> = r
        .clone()
        .map(|i| {
            let t = baryon::core::units::internal_to_myr(p.stars.birth_time[i - r.start]);
            (p.id[i], format!("{t:.9}"))
        })
        .collect();
    let mut listed: Vec<(u64, String)> = table(&a, "births.csv")
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[2].parse().unwrap(), c[0].to_string())
        })
        .collect();
    formed.sort();
    listed.sort();
    assert!(!formed.is_empty(), "stars form");
    assert_eq!(listed, formed, "births.csv: each star formed, once");
    std::fs::remove_dir_all(&base).ok();
}
