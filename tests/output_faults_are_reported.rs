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
    d.join(name)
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

#[test]
fn unwritable_output_and_full_disk_are_reported() {
    let bin = env!("CARGO_BIN_EXE_baryon");
    // A folder below a regular file cannot exist.
    let file = tmp("a_file");
    std::fs::write(&file, "x").unwrap();
    let o = Command::new(bin)
        .args(["run", "config/plummer.toml"])
        .args(ARGS)
        .arg("time.end_myr=5")
        .arg("--out")
        .arg(file.join("run"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("unwritable: {err}");
    assert!(!o.status.success());
    assert!(
        err.contains("creating output folder") && err.contains("a_file/run"),
        "{err}"
    );

    // A disk full from the start: stats.csv is /dev/full; refused at once.
    if std::path::Path::new("/dev/full").exists() {
        let out = tmp("full");
        std::fs::create_dir_all(&out).unwrap();
        std::os::unix::fs::symlink("/dev/full", out.join("stats.csv")).unwrap();
        let o = Command::new(bin)
            .args(["run", "config/plummer.toml"])
            .args(ARGS)
            .arg("time.end_myr=200")
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        println!("full disk at start: {err}");
        assert!(!o.status.success());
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
    let script = format!(
        "mount -t tmpfs -o size=48k tmpfs '{}' && exec \"$@\"",
        out.display()
    );
    let o = Command::new("unshare")
        .args(["-m", "--propagation", "private", "sh", "-c", &script, "sh"])
        .arg(bin)
        .args(["run", "config/plummer.toml"])
        .args(ARGS)
        .arg("time.end_myr=200")
        .arg("--out")
        .arg(&out)
        .output();
    let o = match o {
        Ok(o) if !String::from_utf8_lossy(&o.stderr).contains("mount:") => o,
        other => {
            eprintln!(
                "no private mount namespace here ({other:?}); full-disk-mid-run case skipped"
            );
            return;
        }
    };
    let err = String::from_utf8_lossy(&o.stderr);
    println!("disk filling mid-run: {err}");
    assert!(!o.status.success());
    assert!(err.contains("No space left on device"), "{err}");
    let saved = err
        .split("is saved in ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no saved state named: {err}"));
    let cp = baryon::checkpoint::load(std::path::Path::new(saved)).expect("the state was saved");
    assert!(cp.state.step > 0);
    std::fs::remove_file(saved).unwrap();
}
