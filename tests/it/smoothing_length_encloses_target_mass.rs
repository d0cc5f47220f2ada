//! Each smoothing length encloses the target kernel mass, (4π/3) h³ ρ = M_SPH
//! (seed eq. 3.37), also with unequal particle masses; the tree neighbour search
//! finds exactly the neighbours a brute-force O(N²) search finds; the density of
//! a uniform lattice is recovered.
//!
//! References: the constraint itself (solver tolerance 1e-6 on its log); a
//! brute-force sum over all particles for ρ, ∂ρ/∂h and the neighbour count at the
//! solved h (equal to rounding, 1e-12); the density N m / V of a cubic lattice for
//! interior particles, within 1% (the spline with ~50 neighbours reproduces a
//! lattice to a few 1e-3). On a Poisson box the SPH density is biased high by the
//! self term, (32/3) m of the 50 m kernel mass (measured +29%), so that case only
//! checks the constraint and the brute-force sums.

use baryon::core::hydro::density::{density_all, DensityParams};
use baryon::core::hydro::kernel;
use baryon::core::space::Boundary;
use baryon::core::tree::{Tree, TreeShape};
use glam::DVec3;

use crate::common;
use rand::{Rng, SeedableRng};

#[test]
fn smoothing_length_encloses_target_mass() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let n = 20_000;
    let m0 = 1e-5;
    let pos: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()))
        .collect();
    // A quarter of the particles at half mass, as after star formation with N = 2.
    let mass: Vec<f64> = (0..n)
        .map(|i| if i % 4 == 0 { 0.5 * m0 } else { m0 })
        .collect();
    let tree = Tree::build(&pos, &mass, TreeShape::default());
    let n_ngb = 50.0;
    let p = DensityParams {
        kernel_mass: n_ngb * m0,
        tolerance: 1e-6,
        h_max: 10.0,
    };
    let targets: Vec<usize> = (0..n).collect();
    let guesses = vec![0.01; n];
    let t0 = std::time::Instant::now();
    let res = density_all(&tree, &Boundary::Open, &targets, &guesses, &p, None);
    let its: Vec<u32> = res.iter().map(|r| r.iterations).collect();
    println!(
        "solve {:.3} s, iterations max {} mean {:.1}",
        t0.elapsed().as_secs_f64(),
        its.iter().max().unwrap(),
        its.iter().sum::<u32>() as f64 / n as f64
    );
    for (k, r) in res.iter().enumerate() {
        let enclosed = 4.0 / 3.0 * std::f64::consts::PI * r.h.powi(3) * r.rho;
        assert!(
            (enclosed / p.kernel_mass - 1.0).abs() < 2e-6,
            "particle {k}: {enclosed}"
        );
        assert!(r.f_grad.is_finite() && r.f_grad > 0.0);
    }
    for k in (0..n).step_by(997) {
        let (h, x) = (res[k].h, tree.pos[k]);
        let (mut rho, mut drho, mut cnt) = (0.0, 0.0, 0u32);
        for j in 0..n {
            let r = (tree.pos[j] - x).length();
            if r < h {
                rho += tree.mass[j] * kernel::w(r, h);
                drho += tree.mass[j] * kernel::dw_dh(r, h);
                cnt += 1;
            }
        }
        assert_eq!(cnt, res[k].n_ngb, "neighbour count at {k}");
        assert!((rho / res[k].rho - 1.0).abs() < 1e-12);
        assert!((drho - res[k].drho_dh).abs() < 1e-10 * drho.abs().max(1.0));
    }
}

#[test]
fn lattice_density_is_recovered() {
    let side = 28;
    let dx = 1.0 / side as f64;
    let m = 1e-5;
    let pos = common::cubic_lattice(side, dx);
    let n = pos.len();
    let mass = vec![m; n];
    let tree = Tree::build(&pos, &mass, TreeShape::default());
    let p = DensityParams {
        kernel_mass: 50.0 * m,
        tolerance: 1e-6,
        h_max: 1.0,
    };
    let targets: Vec<usize> = (0..n)
        .filter(|&k| {
            let x = tree.pos[k];
            x.min_element() > 0.2 && x.max_element() < 0.8
        })
        .collect();
    let res = density_all(
        &tree,
        &Boundary::Open,
        &targets,
        &vec![dx; targets.len()],
        &p,
        None,
    );
    let rho_true = m / (dx * dx * dx);
    let worst = res
        .iter()
        .map(|r| (r.rho / rho_true - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "lattice: worst density error {worst:.2e} over {} interior particles",
        res.len()
    );
    assert!(worst < 0.01);
}
