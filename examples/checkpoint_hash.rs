//! The redesign's behaviour check: 30 steps of `config/sb_galaxy.toml` at
//! 3 × 3000 (all modules, stars forming), then the checkpoint's SHA-256.
//! `cargo run --release --example checkpoint_hash -- OUT_DIR`
use sha2::{Digest, Sha256};

fn main() {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or("out/checkpoint_hash".into()),
    );
    std::fs::create_dir_all(&dir).unwrap();
    let set = vec![
        "ic.n_per_type=3000".to_string(),
        format!("ic.cache_dir={}", dir.join("ic-cache").display()),
    ];
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = baryon::config::Config::load(&root.join("config/sb_galaxy.toml"), &set).unwrap();
    let mut runner = baryon::runner::Runner::new(
        baryon::setup::simulation(&cfg).unwrap(),
        cfg.output.stats_every,
    )
    .with_parameters_of(&cfg);
    runner.start().unwrap();
    for _ in 0..30 {
        runner.tick().unwrap();
    }
    let path = dir.join("checkpoint.bin");
    baryon::io::checkpoint::save(&path, &runner.sim, &runner.parameters).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    println!(
        "step {} stars formed {} checkpoint {} bytes sha256 {:x}",
        runner.sim.step,
        runner.sim.star_totals.stars_formed,
        bytes.len(),
        Sha256::digest(&bytes)
    );
}
