//! Splits one single-threaded tree-gravity pass into list building and list
//! evaluation, to see which half to optimise:
//! `cargo run --release --example profile_walk [N] [theta]`.

use baryon::core::gravity::{profile_split, Opening};
use baryon::core::scene::plummer::{plummer, PlummerParams};
use baryon::core::tree::{Tree, TreeShape};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let theta: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0.7);
    let p = plummer(
        &PlummerParams {
            n,
            mass: 1.0,
            scale_radius: 1.0,
            truncation: 30.0,
        },
        1,
    );
    let tree = Tree::build(&p.pos, &p.mass, TreeShape::default());
    let (w, e, k) = profile_split(&tree, Opening::Geometric { theta }, 0.056);
    println!(
        "N = {n}, theta = {theta}: walk {w:.3} s, evaluation {e:.3} s, {k} interactions (with padding), {:.3e} evaluated/s",
        k as f64 / e
    );
}
