//! Interaction-list mix of one full gravity pass on a checkpoint's particles:
//! `cargo run --release --example list_mix -- out/bench-state/.../checkpoint.bin`.
fn main() {
    let path = std::path::PathBuf::from(std::env::args().nth(1).expect("checkpoint path"));
    let s = baryon::io::checkpoint::load(&path)
        .expect("checkpoint")
        .state;
    let p = &s.particles;
    let mut g = s.gravity.params;
    if let Some(v) = std::env::var("GROUP_SIZE")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        g.shape.group_size = v;
    }
    let tree = baryon::core::tree::Tree::build(&p.pos, &p.mass, g.shape);
    let h = baryon::core::gravity::softening::support_for_epsilon(g.softening);
    let mut t2 = tree.clone();
    let build = time_min(|| {
        std::hint::black_box(baryon::core::tree::Tree::build(&p.pos, &p.mass, g.shape));
    });
    let refit = time_min(|| t2.refit(&p.pos, &p.mass));
    println!("build {:.2} ms, refit {:.2} ms", 1e3 * build, 1e3 * refit);
    let (c, nn, f) = baryon::core::gravity::list_composition(&tree, g.opening, h);
    let n = p.len() as f64;
    println!(
        "{} particles, {} groups: per target {:.0} cells, {:.0} near, {:.0} far",
        p.len(),
        tree.groups.len(),
        c as f64 / n,
        nn as f64 / n,
        f as f64 / n
    );
    // The minimum of five passes: these machines are noisy.
    let (mut tw, mut te, mut ni) = (f64::INFINITY, f64::INFINITY, 0);
    for _ in 0..5 {
        let (w, e, n) = baryon::core::gravity::profile_split(&tree, g.opening, h);
        (tw, te, ni) = (tw.min(w), te.min(e), n);
    }
    println!(
        "one thread: walk {tw:.3} s, evaluation {te:.3} s, {:.2e} interactions/s in evaluation",
        ni as f64 / te
    );
}

#[allow(dead_code)]
fn time_min(mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..7 {
        let t = std::time::Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}
