//! Force error against direct summation and time of one full tree-gravity
//! pass on a checkpoint's particles, per opening criterion:
//! `cargo run --release --example galaxy_opening -- out/bench-state/.../checkpoint.bin`.
//! The relative criterion reads the particles' accelerations of the
//! checkpoint (the old |a|, as a run has them).
use baryon::core::gravity::{tree_gravity, Opening};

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
    if let Some(v) = std::env::var("LEAF_SIZE").ok().and_then(|v| v.parse().ok()) {
        g.shape.leaf_size = v;
    }
    println!("{:?}", g.shape);
    let h = baryon::core::gravity::softening::support_for_epsilon(g.softening);
    let tree = baryon::core::tree::Tree::build(&p.pos, &p.mass, g.shape);
    let n = p.len();
    // Every 1 in `stride` particles against the direct sum.
    let stride = n / 1500;
    let sample: Vec<usize> = (0..n).step_by(stride).collect();
    let exact: Vec<glam::DVec3> = sample
        .iter()
        .map(|&i| baryon::core::gravity::direct::direct_at(&p.pos, &p.mass, p.pos[i], h).0)
        .collect();
    let old: Vec<f64> = p.acc.iter().map(|a| a.length()).collect();
    let mut rows = vec![];
    for theta in [0.5, 0.6, 0.7, 0.8, 0.9] {
        rows.push(Opening::Geometric { theta });
    }
    for alpha in [0.0025, 0.005, 0.01, 0.02, 0.04] {
        rows.push(Opening::Relative {
            alpha,
            theta_fallback: 0.7,
        });
    }
    for o in rows {
        let (mut acc, mut pot) = (vec![glam::DVec3::ZERO; n], vec![0.0; n]);
        let mut best = f64::INFINITY;
        let mut inter = 0;
        for _ in 0..3 {
            let t = std::time::Instant::now();
            let st = tree_gravity(&tree, o, h, None, Some(&old), &mut acc, &mut pot);
            best = best.min(t.elapsed().as_secs_f64());
            inter = st.interactions();
        }
        let mut err: Vec<f64> = sample
            .iter()
            .zip(&exact)
            .map(|(&i, e)| (acc[i] - *e).length() / e.length())
            .collect();
        err.sort_by(f64::total_cmp);
        let q = |f: f64| err[((err.len() - 1) as f64 * f) as usize];
        println!(
            "{o:?}: {best:.3} s, {:.0} interactions per particle, err p50 {:.2e} p90 {:.2e} p99 {:.2e} max {:.2e}",
            inter as f64 / n as f64,
            q(0.5),
            q(0.9),
            q(0.99),
            err[err.len() - 1]
        );
    }
}
