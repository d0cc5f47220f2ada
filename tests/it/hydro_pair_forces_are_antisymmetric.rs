//! The SPH force conserves momentum to round-off: every pair closer than
//! max(h_i, h_j) is seen from both sides and its terms are antisymmetric, so
//! |Σ m a| / Σ m |a| stays at the 1e-13 level of f64 sums over ~10⁵ terms
//! (tolerance 1e-11). Viscosity only heats (dA/dt ≥ 0), signal velocities are at
//! least 2c, and the Balsara switch is ≈ 1 in pure compression and ≈ 0 in pure
//! shear (within 2% on a lattice, where the SPH estimates of ∇·v and ∇×v of a
//! linear field are exact to discretisation error). Reference for the neighbour
//! walk: a brute-force O(N²) sum of the same kernel terms. A few targets get
//! the same forces, bit for bit, as in a pass over all.

use baryon::core::hydro::density::{density_all, DensityParams, DensityResult};
use baryon::core::hydro::forces::{balsara, hydro_forces, GasView, Viscosity};
use baryon::core::space::Boundary;
use baryon::core::tree::cell_h_max;
use baryon::core::tree::{Tree, TreeShape};
use glam::DVec3;

use crate::common;
use rand::{Rng, SeedableRng};

struct Gas {
    tree: Tree,
    h: Vec<f64>,
    rho: Vec<f64>,
    f: Vec<f64>,
}

fn params(m: f64) -> DensityParams {
    DensityParams {
        kernel_mass: 50.0 * m,
        tolerance: 1e-8,
        h_max: 100.0,
    }
}

fn gas(pos: Vec<DVec3>, m: f64) -> Gas {
    let n = pos.len();
    let tree = Tree::build(&pos, &vec![m; n], TreeShape::default());
    let all: Vec<usize> = (0..n).collect();
    let d = density_all(
        &tree,
        &Boundary::Open,
        &all,
        &vec![0.05; n],
        &params(m),
        None,
    );
    Gas {
        tree,
        h: d.iter().map(|r| r.h).collect(),
        rho: d.iter().map(|r| r.rho).collect(),
        f: d.iter().map(|r| r.f_grad).collect(),
    }
}

/// The density loop's velocity gradients at the already solved h.
fn gradients(g: &Gas, m: f64, vel: &[DVec3], targets: &[usize]) -> Vec<DensityResult> {
    let guesses: Vec<f64> = targets.iter().map(|&k| g.h[k]).collect();
    density_all(
        &g.tree,
        &Boundary::Open,
        targets,
        &guesses,
        &params(m),
        Some(vel),
    )
}

#[test]
fn hydro_pair_forces_are_antisymmetric() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let n = 4000;
    let pos: Vec<DVec3> = (0..n)
        .map(|_| DVec3::new(rng.random::<f64>(), rng.random(), rng.random()) * 2.0 - 1.0)
        .collect();
    let g = gas(pos, 1e-4);
    let gamma = 5.0 / 3.0;
    // Random entropies and a converging, rotating velocity field with noise.
    let vel: Vec<DVec3> = g
        .tree
        .pos
        .iter()
        .map(|x| {
            -30.0 * *x
                + 10.0 * DVec3::new(-x.y, x.x, 0.0)
                + DVec3::new(rng.random(), rng.random(), rng.random()) * 5.0
        })
        .collect();
    let a: Vec<f64> = (0..n).map(|_| rng.random_range(1e3..1e4)).collect();
    let pressure: Vec<f64> = (0..n).map(|i| a[i] * g.rho[i].powf(gamma)).collect();
    let c: Vec<f64> = (0..n)
        .map(|i| (gamma * pressure[i] / g.rho[i]).sqrt())
        .collect();
    let view = GasView {
        vel: &vel,
        h: &g.h,
        rho: &g.rho,
        f_grad: &g.f,
        pressure: &pressure,
        sound_speed: &c,
        time_bin: &vec![0u8; n],
        decoupled: &[],
        boundary: Boundary::Open,
    };
    let hmax = cell_h_max(&g.tree, &g.h);
    let all: Vec<usize> = (0..n).collect();
    let grads = gradients(&g, 1e-4, &vel, &all);
    let bal: Vec<f64> = (0..n)
        .map(|i| balsara(grads[i].div_v, grads[i].curl_v.length(), c[i], g.h[i]))
        .collect();
    let visc = Viscosity {
        alpha: 0.8,
        gamma,
        balsara: true,
    };
    let forces = hydro_forces(&g.tree, &hmax, &view, &bal, &visc, &all);
    let m = 1e-4;
    let total: DVec3 = forces.iter().map(|f| f.acc * m).sum();
    let scale: f64 = forces.iter().map(|f| f.acc.length() * m).sum();
    println!("|sum m a| / sum m|a| = {:.2e}", total.length() / scale);
    assert!(total.length() < 1e-11 * scale);
    for (i, f) in forces.iter().enumerate() {
        assert!(f.da_dt >= 0.0, "viscosity cooled particle {i}");
        assert!(f.v_sig_max >= 2.0 * c[i] * (1.0 - 1e-12));
    }
    assert!(
        forces.iter().any(|f| f.da_dt > 0.0),
        "the converging flow must be heated"
    );
    // A few targets (fewer than one per 64 particles: each neighbour's
    // inputs taken as it is met) get the bits the full pass gave them.
    let few: Vec<usize> = (0..n).step_by(97).collect();
    assert!(few.len() * 64 < n);
    let sparse = hydro_forces(&g.tree, &hmax, &view, &bal, &visc, &few);
    for (f, &k) in sparse.iter().zip(&few) {
        assert_eq!(*f, forces[k], "target {k}");
    }
    // Pair completeness: the walk's count of pairs within max(h_i, h_j), read
    // off the divergence of the field v_j = e_x for j != i (v_i = 0), against a
    // brute-force sum of the same terms over all particles.
    for i in (0..n).step_by(401) {
        let mut vel1 = vec![DVec3::X; n];
        vel1[i] = DVec3::ZERO;
        let walk = gradients(&g, m, &vel1, &[i])[0].div_v;
        let mut brute = 0.0;
        for j in 0..n {
            let rij = g.tree.pos[i] - g.tree.pos[j];
            let r = rij.length();
            if j != i && r < g.h[i] {
                let grad = rij * (baryon::core::hydro::kernel::dw_dr(r, g.h[i]) / r);
                brute += m * DVec3::X.dot(grad);
            }
        }
        brute /= g.rho[i];
        assert!(
            (walk - brute).abs() <= 1e-12 * brute.abs().max(1e-300),
            "{walk} vs {brute}"
        );
    }
}

#[test]
fn balsara_switch_separates_compression_from_shear() {
    let side = 20;
    let dx = 0.05;
    let pos = common::cubic_lattice(side, dx);
    let n = pos.len();
    let g = gas(pos, 1e-5);
    let interior: Vec<usize> = (0..n)
        .filter(|&k| {
            let x = g.tree.pos[k] / (side as f64 * dx);
            x.min_element() > 0.3 && x.max_element() < 0.7
        })
        .collect();
    for (field, expect) in [(0usize, 1.0), (1usize, 0.0)] {
        let vel: Vec<DVec3> = g
            .tree
            .pos
            .iter()
            .map(|x| {
                if field == 0 {
                    -100.0 * *x
                } else {
                    DVec3::new(100.0 * x.y, 0.0, 0.0)
                }
            })
            .collect();
        let grads = gradients(&g, 1e-5, &vel, &interior);
        for (k, gr) in interior.iter().zip(&grads) {
            let b = balsara(gr.div_v, gr.curl_v.length(), 1.0, g.h[*k]);
            assert!((b - expect).abs() < 0.02, "field {field}: balsara {b}");
            if field == 0 {
                assert!(
                    (gr.div_v / -300.0 - 1.0).abs() < 0.02,
                    "div v = {}",
                    gr.div_v
                );
            } else {
                assert!(
                    (gr.curl_v.z / -100.0 - 1.0).abs() < 0.02,
                    "curl v = {:?}",
                    gr.curl_v
                );
            }
        }
    }
}
