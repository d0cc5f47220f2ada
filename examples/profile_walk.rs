use baryon::core::scene::plummer::{plummer, PlummerParams};
use baryon::core::tree::walk::{profile_split, Opening};
use baryon::core::tree::{Tree, TreeShape};
fn main() {
    let p = plummer(&PlummerParams { n: 100_000, mass: 1.0, scale_radius: 1.0, truncation: 30.0 }, 1);
    let tree = Tree::build(&p.pos, &p.mass, TreeShape::default());
    let (w, e, n) = profile_split(&tree, Opening::Geometric { theta: 0.7 }, 0.056);
    println!("walk {w:.3} s eval {e:.3} s, {n} interactions (incl padding), eval rate {:.3e}/s", n as f64 / e);
    let (w, e, n) = profile_split(&tree, Opening::Geometric { theta: 0.7 }, 0.056);
}
