//! The tree force converges to the direct sum as the opening angle shrinks.
//!
//! Reference: O(N²) direct summation with the same spline softening, on a Plummer
//! sphere of 20 000 particles. With quadrupoles and the rmax + h acceptance rule the p99 relative error of a
//! walk measured here is 1.7e-4 at θ = 0.3, 1.2e-3 at 0.5, 4e-3 at 0.7, 1.2e-2 at 1 (cf. Hernquist
//! 1987; GADGET-2 paper fig. 4); the bounds below leave a factor 2–3 of
//! margin, and the error must fall monotonically as θ falls. The relative
//! criterion at α = 0.0025 must give a p99 below 1%.

use baryon::core::gravity::direct::direct_sum;
use baryon::core::gravity::softening::support_for_epsilon;
use baryon::core::gravity::{tree_gravity, Opening};
use baryon::core::scene::plummer::{plummer, PlummerParams};
use baryon::core::tree::{Tree, TreeShape};
use glam::DVec3;

/// The test sphere: 20 000 particles, unit mass and scale radius, truncated at 30.
fn plummer_20k(seed: u64) -> baryon::core::particles::Particles {
    plummer(
        &PlummerParams {
            n: 20_000,
            mass: 1.0,
            scale_radius: 1.0,
            truncation: 30.0,
        },
        seed,
    )
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn gravity_tree_matches_direct_sum() {
    let p = plummer_20k(7);
    let h = support_for_epsilon(0.01);
    let sample: Vec<usize> = (0..p.len()).step_by(17).collect();
    let reference = direct_sum(&p.pos, &p.mass, &sample, h);
    let tree = Tree::build(&p.pos, &p.mass, TreeShape::GRAVITY);
    let n = p.len();
    let errors = |opening: Opening, old: Option<&[f64]>| {
        let mut acc = vec![DVec3::ZERO; n];
        let mut pot = vec![0.0; n];
        tree_gravity(&tree, opening, h, None, old, &mut acc, &mut pot);
        let e: Vec<f64> = sample
            .iter()
            .zip(&reference)
            .map(|(&i, (a, _))| (acc[i] - *a).length() / a.length())
            .collect();
        let pe: Vec<f64> = sample
            .iter()
            .zip(&reference)
            .map(|(&i, (_, ph))| ((pot[i] - ph) / ph).abs())
            .collect();
        (percentile(e, 0.99), percentile(pe, 0.99))
    };
    let mut last = f64::INFINITY;
    for (theta, bound) in [(1.0, 0.03), (0.7, 0.01), (0.5, 0.003), (0.3, 5e-4)] {
        let (p99, pot99) = errors(Opening::Geometric { theta }, None);
        println!("theta {theta}: force err p99 {p99:.2e}, potential err p99 {pot99:.2e}");
        assert!(p99 < bound, "theta {theta}: p99 {p99} >= {bound}");
        assert!(
            pot99 < bound,
            "theta {theta}: potential p99 {pot99} >= {bound}"
        );
        assert!(p99 < last, "error did not fall with theta");
        last = p99;
    }
    let old: Vec<f64> = {
        let mut acc = vec![DVec3::ZERO; n];
        let mut pot = vec![0.0; n];
        tree_gravity(
            &tree,
            Opening::Geometric { theta: 0.5 },
            h,
            None,
            None,
            &mut acc,
            &mut pot,
        );
        acc.iter().map(|a| a.length()).collect()
    };
    let (p99, _) = errors(
        Opening::Relative {
            alpha: 0.0025,
            theta_fallback: 0.5,
        },
        Some(&old),
    );
    println!("relative 0.0025: p99 {p99:.2e}");
    assert!(p99 < 0.01, "relative criterion p99 {p99}");
}

/// A tree refitted to moved particles (its cells kept, their moments and boxes
/// recomputed) is as accurate as a tree built on the new positions: each
/// particle moves along its velocity for 0.2 of the half-mass crossing time,
/// then both trees are compared with the direct sum at θ = 0.7. The stale
/// partition only costs more interactions.
#[test]
fn refitted_tree_keeps_its_accuracy() {
    let mut p = plummer_20k(11);
    let h = support_for_epsilon(0.01);
    let mut tree = Tree::build(&p.pos, &p.mass, TreeShape::GRAVITY);
    // Plummer units here have G = 43007.1 and M = 1: the half-mass crossing
    // time is ~ r_h / sqrt(G M / r_h) with r_h ~ 1.3.
    let t_cross = 1.3 / (baryon::core::units::G / 1.3).sqrt();
    for (x, v) in p.pos.iter_mut().zip(&p.vel) {
        *x += *v * 0.2 * t_cross;
    }
    tree.refit(&p.pos, &p.mass);
    let fresh = Tree::build(&p.pos, &p.mass, TreeShape::GRAVITY);
    let sample: Vec<usize> = (0..p.len()).step_by(17).collect();
    let reference = direct_sum(&p.pos, &p.mass, &sample, h);
    let n = p.len();
    let err = |t: &Tree| {
        let mut acc = vec![DVec3::ZERO; n];
        let mut pot = vec![0.0; n];
        let stats = tree_gravity(
            t,
            Opening::Geometric { theta: 0.7 },
            h,
            None,
            None,
            &mut acc,
            &mut pot,
        );
        let e: Vec<f64> = sample
            .iter()
            .zip(&reference)
            .map(|(&i, (a, _))| (acc[i] - *a).length() / a.length())
            .collect();
        (percentile(e, 0.99), stats.interactions())
    };
    let (refit, n_refit) = err(&tree);
    let (built, n_built) = err(&fresh);
    println!(
        "theta 0.7 after 0.2 t_cross: p99 refitted {refit:.2e} ({n_refit} interactions), fresh {built:.2e} ({n_built})"
    );
    assert!(refit < 0.01, "refitted tree p99 {refit}");
    assert!(refit < 1.5 * built, "refitted {refit} vs fresh {built}");
    assert!(
        n_refit >= n_built,
        "a stale partition cannot walk fewer cells"
    );
}

/// A walk for a few active particles (every 17th, as on most steps of a
/// run with individual time steps) gives them the forces the full pass
/// gives them, bit for bit, under the geometric criterion: the lists are
/// built for the boxes of whole groups, whichever of their particles are
/// active. (Lists for the box of the active ones alone were tried: 21%
/// fewer interactions per target, but a p99 error of 9.1e-3 against the
/// full pass's 4.0e-3 at θ = 0.7: the accuracy would depend on the
/// activity pattern.)
#[test]
fn sparse_active_walk_gives_the_full_pass_forces() {
    let p = plummer_20k(13);
    let h = support_for_epsilon(0.01);
    let tree = Tree::build(&p.pos, &p.mass, TreeShape::GRAVITY);
    let n = p.len();
    let sample: Vec<usize> = (0..n).step_by(17).collect();
    let mut active = vec![false; n];
    for &i in &sample {
        active[i] = true;
    }
    let opening = Opening::Geometric { theta: 0.7 };
    let run = |mask: Option<&[bool]>| {
        let mut acc = vec![DVec3::ZERO; n];
        let mut pot = vec![0.0; n];
        tree_gravity(&tree, opening, h, mask, None, &mut acc, &mut pot);
        sample.iter().map(|&i| (acc[i], pot[i])).collect::<Vec<_>>()
    };
    let full = run(None);
    let sparse = run(Some(&active));
    assert_eq!(full, sparse);
    // And the untouched particles keep what they had (zero here).
    let mut acc = vec![DVec3::ZERO; n];
    let mut pot = vec![0.0; n];
    tree_gravity(&tree, opening, h, Some(&active), None, &mut acc, &mut pot);
    assert!((0..n)
        .filter(|i| !active[*i])
        .all(|i| acc[i] == DVec3::ZERO && pot[i] == 0.0));
}
