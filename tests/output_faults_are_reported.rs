//! Output faults: an output folder that cannot be made is refused at the start
//! with the path named and nothing run; a disk that fills during the run
//! (stats.csv on /dev/full) stops it with an error naming the file and the
//! cause, and the state is saved where it can be (checkpoint.bin, loadable).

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

    // The disk fills: stats.csv is /dev/full.
    if !std::path::Path::new("/dev/full").exists() {
        eprintln!("no /dev/full here; full-disk case skipped");
        return;
    }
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
    println!("full disk: {err}");
    assert!(!o.status.success());
    assert!(
        err.contains("stats.csv") && err.contains("No space left on device"),
        "{err}"
    );
    let cp = baryon::checkpoint::load(&out.join("checkpoint.bin")).expect("the state was saved");
    assert!(cp.state.step > 0);
}
