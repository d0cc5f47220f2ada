//! Output faults: an output folder that cannot be made is refused at the start
//! with the path named and nothing run; a disk that fills during the run
//! (a tmpfs of 48 KiB as the output folder) stops it with an error naming the
//! cause, and the state is saved where it can be (the temporary folder, since
//! the output folder is full; loadable); a disk full from the start (stats.csv
//! on /dev/full) is refused at once.

use std::process::Command;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("baryon-faults-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    // Process ids come round again: what an earlier run left here goes.
    let p = d.join(name);
    let _ = std::fs::remove_file(&p);
    let _ = std::fs::remove_dir_all(&p);
    p
}

const ARGS: [&str; 10] = [
    "--quiet",
    "--set",
    "ic.n=500",
    "--set",
    "live.enabled=false",
    "--set",
    "output.mcap=false",
    "--set",
    "output.rerun=false",
    "--set",
];

/// Runs the Plummer scene to `end_myr` into `out` through `cmd` (baryon itself
/// or a wrapper of it); asserts that it fails and returns its stderr.
fn failed_run(mut cmd: Command, end_myr: &str, out: &std::path::Path) -> String {
    let o = cmd
        .args(["run", "config/plummer.toml"])
        .args(ARGS)
        .arg(format!("time.end_myr={end_myr}"))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "{err}");
    err
}

#[test]
fn unwritable_output_and_full_disk_are_reported() {
    let _turn = crate::common::children();
    let bin = env!("CARGO_BIN_EXE_baryon");
    // A folder below a regular file cannot exist.
    let file = tmp("a_file");
    std::fs::write(&file, "x").unwrap();
    let err = failed_run(Command::new(bin), "5", &file.join("run"));
    println!("unwritable: {err}");
    assert!(
        err.contains("creating output folder") && err.contains("a_file/run"),
        "{err}"
    );

    // A disk full from the start: stats.csv is /dev/full; refused at once.
    if std::path::Path::new("/dev/full").exists() {
        let out = tmp("full");
        std::fs::create_dir_all(&out).unwrap();
        std::os::unix::fs::symlink("/dev/full", out.join("stats.csv")).unwrap();
        let err = failed_run(Command::new(bin), "200", &out);
        println!("full disk at start: {err}");
        assert!(
            err.contains("stats.csv") && err.contains("No space left on device"),
            "{err}"
        );
    } else {
        eprintln!("no /dev/full here; full-disk-at-start case skipped");
    }

    // A disk that fills during the run: the output folder is a 48 KiB tmpfs
    // (in a private mount namespace), too small for the run's stats.csv and
    // for its checkpoint, which goes to the temporary folder instead.
    let out = tmp("tmpfs");
    std::fs::create_dir_all(&out).unwrap();
    let mount = format!("mount -t tmpfs -o size=48k tmpfs '{}'", out.display());
    let namespaced = |then: &str| {
        let mut c = Command::new("unshare");
        c.args(["-m", "--propagation", "private", "sh", "-c"])
            .arg(format!("{mount}{then}"))
            .arg("sh");
        c
    };
    if !namespaced("").status().is_ok_and(|s| s.success()) {
        eprintln!("no private mount namespace here; full-disk-mid-run case skipped");
        return;
    }
    let mut cmd = namespaced(" && exec \"$@\"");
    cmd.arg(bin);
    let err = failed_run(cmd, "200", &out);
    println!("disk filling mid-run: {err}");
    assert!(err.contains("No space left on device"), "{err}");
    let saved = err
        .split("is saved in ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no saved state named: {err}"));
    let cp =
        baryon::io::checkpoint::load(std::path::Path::new(saved)).expect("the state was saved");
    assert!(cp.state.step > 0);
    std::fs::remove_file(saved).unwrap();
}

/// A recorded run on a disk that fills (a 72 MiB tmpfs, the clouds recorded
/// every step) stops cleanly before it is full: the disk-space guard ends it
/// with the free space and the way to continue named, the recordings are
/// closed and the checkpoint fits in the reserve left for it (loadable).
#[test]
fn recorded_run_stops_before_the_disk_is_full() {
    let _turn = crate::common::children();
    let bin = env!("CARGO_BIN_EXE_baryon");
    let out = tmp("guarded");
    std::fs::create_dir_all(&out).unwrap();
    let script = format!(
        "mount -t tmpfs -o size=72m tmpfs '{0}' && \"$@\"; s=$?; cp '{0}/checkpoint.bin' '{0}.checkpoint' 2>/dev/null; \
         ls -l '{0}' >&2; exit $s",
        out.display()
    );
    let probe = Command::new("unshare")
        .args(["-m", "--propagation", "private", "true"])
        .status();
    if !probe.is_ok_and(|s| s.success()) {
        eprintln!("no private mount namespace here; disk-guard case skipped");
        return;
    }
    let o = Command::new("unshare")
        .args([
            "-m",
            "--propagation",
            "private",
            "sh",
            "-c",
            &script,
            "sh",
            bin,
        ])
        .args(["run", "config/plummer.toml", "--quiet", "--out"])
        .arg(&out)
        .args([
            "--set",
            "ic.n=3000",
            "--set",
            "live.enabled=false",
            "--set",
            "output.record_every_myr=0",
            "--set",
            "time.end_myr=1e5",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    println!("guarded: {err}");
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("MB are free in") && err.contains("--resume"),
        "{err}"
    );
    assert!(!err.contains("No space left"), "{err}");
    let mut cp_path = out.clone().into_os_string();
    cp_path.push(".checkpoint");
    let cp = baryon::io::checkpoint::load(std::path::Path::new(&cp_path))
        .expect("the checkpoint was written in the output folder");
    assert!(cp.state.step > 0);
    std::fs::remove_file(&cp_path).ok();
}
