//! The kernels against each other and against direct sums.

use super::portable::*;
use super::*;
use crate::core::gravity::lists::Lists;
use glam::DVec3;
use rand::{Rng, SeedableRng};

/// The AVX2 kernels (rsqrt with a Newton step, branches blended by mask)
/// give the portable kernels' sums to f32 precision, for near particles
/// spanning every branch of the spline (and one at zero distance), far
/// particles and quadrupole cells.
#[test]
fn avx2_kernels_match_portable_ones() {
    #[cfg(target_arch = "x86_64")]
    {
        if !(std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma"))
        {
            return;
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let h = 0.6f32;
        let mut lists = Lists::default();
        let push = |v: &mut [Vec<f32>], x: [f32; 3], rest: &[f32]| {
            for (c, val) in v.iter_mut().zip(x.iter().chain(rest)) {
                c.push(*val);
            }
        };
        let t = [0.1f32, -0.2, 0.05];
        push(&mut lists.near, t, &[1.0]);
        for _ in 0..200 {
            let r = rng.random_range(0.0..1.5 * h);
            let d = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
            let x = DVec3::new(t[0] as f64, t[1] as f64, t[2] as f64) + d.normalize() * r as f64;
            push(
                &mut lists.near,
                [x.x as f32, x.y as f32, x.z as f32],
                &[rng.random_range(0.1..1.0)],
            );
        }
        for _ in 0..100 {
            let x: [f32; 3] = [
                rng.random_range(2.0..5.0),
                rng.random_range(-3.0..3.0),
                rng.random(),
            ];
            push(&mut lists.far, x, &[rng.random_range(0.1..1.0)]);
            let q: Vec<f32> = (0..7)
                .map(|k| {
                    if k == 0 {
                        5.0
                    } else {
                        rng.random_range(-0.5..0.5)
                    }
                })
                .collect();
            push(&mut lists.cells, [x[1] + 4.0, x[0], x[2]], &q);
        }
        lists.pad();
        let portable = eval_target_generic(t, &[&lists], h);
        // SAFETY: the features were detected above.
        let fast = unsafe { eval_target_avx2::<true>(t, &[&lists], h) };
        let scale: f64 = portable[..3].iter().map(|a| a * a).sum::<f64>().sqrt();
        for k in 0..3 {
            assert!(
                (fast[k] - portable[k]).abs() < 1e-5 * scale,
                "{k}: {fast:?} {portable:?}"
            );
        }
        assert!(
            (fast[3] - portable[3]).abs() < 1e-5 * portable[3].abs(),
            "{fast:?} {portable:?}"
        );
        // Without the potential: the same accelerations, bit for bit, and φ = 0.
        // SAFETY: as above.
        let no_phi = unsafe { eval_target_avx2::<false>(t, &[&lists], h) };
        assert_eq!(no_phi, [fast[0], fast[1], fast[2], 0.0]);
        // Each list alone, so that one kernel's error cannot hide behind another's sum.
        for which in 0..3 {
            let mut one = Lists::default();
            match which {
                0 => one.near = lists.near.clone(),
                1 => one.far = lists.far.clone(),
                _ => one.cells = lists.cells.clone(),
            }
            let a = eval_target_generic(t, &[&one], h);
            // SAFETY: as above.
            let b = unsafe { eval_target_avx2::<true>(t, &[&one], h) };
            let s: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            for k in 0..4 {
                assert!(
                    (a[k] - b[k]).abs() < 2e-6 * s,
                    "list {which} component {k}: {a:?} {b:?}"
                );
            }
        }
    }
}

/// A cell within the softening, taken through the softened kernel's
/// multipole (monopole, quadrupole, second moment), gives the direct f64
/// sum of its spline-softened particles far better than its softened
/// monopole does, on every piece of the spline and across its joints;
/// the AVX2 kernel gives the portable one's sums.
#[test]
fn softened_cells_match_the_direct_sum_within_the_softening() {
    use crate::core::gravity::softening::spline_factors;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let h = 0.6;
    let pts: Vec<(DVec3, f64)> = (0..24)
        .map(|_| {
            let d = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
            (d * 0.06, rng.random_range(0.5..1.5))
        })
        .collect();
    let m: f64 = pts.iter().map(|p| p.1).sum();
    let com = pts.iter().map(|p| p.0 * p.1).sum::<DVec3>() / m;
    let (mut q, mut spread) = ([0.0; 6], 0.0);
    for &(x, mi) in &pts {
        crate::core::tree::add_point_quadrupole(&mut q, x - com, mi);
        spread += mi * (x - com).length_squared();
    }
    let (mut worst_soft, mut worst_mono) = (0.0f64, 0.0f64);
    for k in 0..40 {
        // Targets from 0.15 h to 1.3 h of the cell, in varied directions.
        let r = h * (0.15 + 0.029 * k as f64);
        let dir = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
        let t = com + dir.normalize() * r;
        let mut exact = [0.0f64; 4];
        for &(x, mi) in &pts {
            let d = t - x;
            let (g, p) = spline_factors(d.length(), h);
            for c in 0..3 {
                exact[c] -= mi * g * d[c];
            }
            exact[3] -= mi * p;
        }
        // Relative to the target's own position, as the walk's centre.
        let rel = com - t;
        let mut soft = Lists::default();
        for (c, v) in soft.soft.iter_mut().zip(
            [rel.x, rel.y, rel.z, m]
                .into_iter()
                .chain(q)
                .chain([spread]),
        ) {
            c.push(v as f32);
        }
        let mut mono = Lists::default();
        for (c, v) in mono.near.iter_mut().zip([rel.x, rel.y, rel.z, m]) {
            c.push(v as f32);
        }
        soft.pad();
        mono.pad();
        let a = eval_target_generic([0.0; 3], &[&soft], h as f32);
        let b = eval_target_generic([0.0; 3], &[&mono], h as f32);
        let norm = exact[..3].iter().map(|v| v * v).sum::<f64>().sqrt();
        let err = |f: [f64; 4]| {
            (0..3)
                .map(|c| (f[c] - exact[c]).powi(2))
                .sum::<f64>()
                .sqrt()
                / norm
        };
        worst_soft = worst_soft.max(err(a));
        worst_mono = worst_mono.max(err(b));
        assert!(
            (a[3] - exact[3]).abs() < 1e-4 * exact[3].abs(),
            "r {r}: φ {} {}",
            a[3],
            exact[3]
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected.
            let f = unsafe { eval_target_avx2::<true>([0.0; 3], &[&soft], h as f32) };
            for c in 0..4 {
                assert!(
                    (f[c] - a[c]).abs() < 1e-5 * norm.max(a[3].abs()),
                    "r {r} {c}: {f:?} {a:?}"
                );
            }
            // SAFETY: as above.
            let g = unsafe { eval_target_avx2::<false>([0.0; 3], &[&soft], h as f32) };
            assert_eq!(g, [f[0], f[1], f[2], 0.0], "without φ, r {r}");
        }
    }
    assert!(
        worst_mono > 1e-3,
        "the cell is extended enough to test: {worst_mono}"
    );
    assert!(
        worst_soft < 0.05 * worst_mono,
        "softened multipole {worst_soft} vs monopole {worst_mono}"
    );
}
