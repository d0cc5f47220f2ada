//! Records the git commit the binary is built from (`BARYON_GIT_COMMIT`, for
//! the snapshots' provenance): `unknown` outside a git checkout.
use std::path::Path;
use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=BARYON_GIT_COMMIT={commit}");
    // Rerun when HEAD moves: HEAD itself and the folder of the branch it
    // names (a folder is scanned whole, so a loose ref written after its
    // refs were packed is seen too; only paths that exist, since a missing
    // one would rerun every build).
    let mut watched = vec![".git/HEAD".to_string(), ".git/packed-refs".to_string()];
    if let Ok(head) = std::fs::read_to_string(".git/HEAD") {
        if let Some(r) = head.trim().strip_prefix("ref: ") {
            if let Some(dir) = Path::new(".git").join(r).parent() {
                watched.push(dir.to_string_lossy().into_owned());
            }
        }
    }
    for p in watched.iter().filter(|p| Path::new(p).exists()) {
        println!("cargo:rerun-if-changed={p}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
