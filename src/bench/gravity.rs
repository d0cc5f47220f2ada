//! Error against run time for the gravity accuracy knobs (`baryon bench gravity`).

use crate::core::gravity::direct::direct_sum;
use crate::core::gravity::softening::support_for_epsilon;
use crate::core::gravity::{tree_gravity, Opening};
use crate::core::scene::plummer::{plummer, PlummerParams};
use crate::core::tree::{Tree, TreeShape};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::path::Path;
use std::time::Instant;

/// One row of the gravity bench.
#[derive(Clone, Debug, PartialEq)]
pub struct GravityRow {
    /// Number of particles.
    pub n: usize,
    /// Opening angle θ (the fallback θ for relative rows).
    pub theta: f64,
    /// `"geometric"` or `"relative"`.
    pub opening: &'static str,
    /// α of the relative criterion (0 for geometric rows).
    pub alpha: f64,
    /// Tree build time [s].
    pub build_s: f64,
    /// Walk time for every particle active [s].
    pub walk_s: f64,
    /// Tree interactions (cells + particles) per second of walk.
    pub interactions_per_s: f64,
    /// Percentiles of |Δa|/|a| against direct summation on the sample.
    pub err: [f64; 4],
    /// Direct-summation time for the sample [s].
    pub direct_sample_s: f64,
    /// Direct-summation interactions per second.
    pub direct_interactions_per_s: f64,
}

/// CSV header matching [`GravityRow::csv`].
pub const GRAVITY_HEADER: &str = "n,theta,build_s,walk_s,interactions_per_s,err_p50,err_p90,err_p99,err_max,opening,alpha,direct_sample_s,direct_interactions_per_s";

impl GravityRow {
    /// The row as CSV.
    pub fn csv(&self) -> String {
        format!(
            "{},{},{:.6},{:.6},{:.4e},{:.4e},{:.4e},{:.4e},{:.4e},{},{},{:.6},{:.4e}",
            self.n,
            self.theta,
            self.build_s,
            self.walk_s,
            self.interactions_per_s,
            self.err[0],
            self.err[1],
            self.err[2],
            self.err[3],
            self.opening,
            self.alpha,
            self.direct_sample_s,
            self.direct_interactions_per_s
        )
    }
}

fn percentiles(mut v: Vec<f64>) -> [f64; 4] {
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    [q(0.5), q(0.9), q(0.99), q(1.0)]
}

/// Runs the bench for one N on a Plummer sphere (a = 1 kpc, M = 1e10 M☉, ε scaled
/// as N^{-1/3} from 20 pc at N = 1e5), every particle active, errors on `sample`
/// random particles. `openings` lists the criteria to time.
pub fn gravity_bench(
    n: usize,
    sample: usize,
    openings: &[Opening],
    shape: TreeShape,
) -> Vec<GravityRow> {
    let (p, h) = bench_sphere(n);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(99);
    let idx: Vec<usize> = (0..sample.min(n)).map(|_| rng.random_range(0..n)).collect();
    let t0 = Instant::now();
    let reference = direct_sum(&p.pos, &p.mass, &idx, h);
    let direct_s = t0.elapsed().as_secs_f64();
    let direct_rate = (idx.len() * n) as f64 / direct_s;
    let mut acc = vec![DVec3::ZERO; n];
    let mut pot = vec![0.0; n];
    // Warm up the thread pool and the caches once.
    let tree = Tree::build(&p.pos, &p.mass, shape);
    tree_gravity(
        &tree,
        Opening::Geometric { theta: 0.7 },
        h,
        None,
        None,
        &mut acc,
        &mut pot,
    );
    let old: Vec<f64> = acc.iter().map(|a| a.length()).collect();
    let mut rows = Vec::new();
    for &opening in openings {
        let t0 = Instant::now();
        let tree = Tree::build(&p.pos, &p.mass, shape);
        let build_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let stats = tree_gravity(&tree, opening, h, None, Some(&old), &mut acc, &mut pot);
        let walk_s = t1.elapsed().as_secs_f64();
        let errs: Vec<f64> = idx
            .iter()
            .zip(&reference)
            .map(|(&i, (a, _))| (acc[i] - *a).length() / a.length())
            .collect();
        let (theta, name, alpha) = match opening {
            Opening::Geometric { theta } => (theta, "geometric", 0.0),
            Opening::Relative {
                alpha,
                theta_fallback,
            } => (theta_fallback, "relative", alpha),
        };
        rows.push(GravityRow {
            n,
            theta,
            opening: name,
            alpha,
            build_s,
            walk_s,
            interactions_per_s: stats.interactions() as f64 / walk_s,
            err: percentiles(errs),
            direct_sample_s: direct_s,
            direct_interactions_per_s: direct_rate,
        });
    }
    rows
}

/// The bench's Plummer sphere of `n` particles and its spline support h [kpc]
/// (ε = 0.02 (1e5 / N)^(1/3)).
fn bench_sphere(n: usize) -> (crate::core::particles::Particles, f64) {
    let p = plummer(
        &PlummerParams {
            n,
            mass: 1.0,
            scale_radius: 1.0,
            truncation: 30.0,
        },
        12345,
    );
    (p, support_for_epsilon(0.02 * (1e5 / n as f64).cbrt()))
}

/// The AVX2 + FMA kernels against the portable ones on the same Plummer sphere
/// of `n` particles (relative criterion α = 0.0025, all particles active):
/// `rounds` alternating full passes of each, both cores busy alike. Returns
/// (portable, AVX2) median walk times [s], interactions per pass, and the
/// p99 relative force error of each against direct summation on a sample.
pub fn kernel_comparison(n: usize, rounds: usize, shape: TreeShape) -> ([f64; 2], u64, [f64; 2]) {
    let (p, h) = bench_sphere(n);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(99);
    let idx: Vec<usize> = (0..1000.min(n)).map(|_| rng.random_range(0..n)).collect();
    let reference = direct_sum(&p.pos, &p.mass, &idx, h);
    let tree = Tree::build(&p.pos, &p.mass, shape);
    let (mut acc, mut pot) = (vec![DVec3::ZERO; n], vec![0.0; n]);
    let geometric = Opening::Geometric { theta: 0.7 };
    tree_gravity(&tree, geometric, h, None, None, &mut acc, &mut pot);
    let old: Vec<f64> = acc.iter().map(|a| a.length()).collect();
    let opening = Opening::Relative {
        alpha: 0.0025,
        theta_fallback: 0.7,
    };
    let mut times = [Vec::new(), Vec::new()];
    let mut errs = [0.0; 2];
    let mut interactions = 0;
    for _ in 0..rounds {
        for (k, portable) in [true, false].into_iter().enumerate() {
            crate::core::gravity::use_portable_kernels(portable);
            let t0 = Instant::now();
            let stats = tree_gravity(&tree, opening, h, None, Some(&old), &mut acc, &mut pot);
            times[k].push(t0.elapsed().as_secs_f64());
            interactions = stats.interactions();
            let e: Vec<f64> = idx
                .iter()
                .zip(&reference)
                .map(|(&i, (a, _))| (acc[i] - *a).length() / a.length())
                .collect();
            errs[k] = percentiles(e)[2];
        }
    }
    crate::core::gravity::use_portable_kernels(false);
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (
        [median(&mut times[0]), median(&mut times[1])],
        interactions,
        errs,
    )
}

/// Lanes of the plain direct loop's partial sums (one AVX2 register of f32).
const CEILING_LANES: usize = 8;

/// Sources of the direct loop in groups of `CEILING_LANES`: x, y, z, m.
type Chunk = [[f32; CEILING_LANES]; 4];

/// The plain direct sum on one target: Plummer-softened Newtonian gravity of
/// all sources in f32, in `CEILING_LANES` independent partial sums.
/// Returns (a_x, a_y, a_z, φ) with G = 1.
fn direct_plain(t: [f32; 3], chunks: &[Chunk], eps2: f32) -> [f32; 4] {
    let mut acc = [[0.0f32; CEILING_LANES]; 4];
    for c in chunks {
        for j in 0..CEILING_LANES {
            let dx = c[0][j] - t[0];
            let dy = c[1][j] - t[1];
            let dz = c[2][j] - t[2];
            let rinv = 1.0 / (dx * dx + dy * dy + dz * dz + eps2).sqrt();
            let mr = c[3][j] * rinv;
            let mr3 = mr * rinv * rinv;
            acc[0][j] += mr3 * dx;
            acc[1][j] += mr3 * dy;
            acc[2][j] += mr3 * dz;
            acc[3][j] -= mr;
        }
    }
    acc.map(|a| a.iter().sum())
}

/// [`direct_plain`] in AVX2 + FMA, 1/√r² as the tree's kernels take it (the
/// hardware estimate and one Newton step): the fastest direct loop on these
/// cores, so the ceiling is not set low.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn direct_plain_avx2(t: [f32; 3], chunks: &[Chunk], eps2: f32) -> [f32; 4] {
    use std::arch::x86_64::*;
    let (tx, ty, tz) = (
        _mm256_set1_ps(t[0]),
        _mm256_set1_ps(t[1]),
        _mm256_set1_ps(t[2]),
    );
    let e2 = _mm256_set1_ps(eps2);
    let mut acc = [_mm256_setzero_ps(); 4];
    for c in chunks {
        let dx = _mm256_sub_ps(_mm256_loadu_ps(c[0].as_ptr()), tx);
        let dy = _mm256_sub_ps(_mm256_loadu_ps(c[1].as_ptr()), ty);
        let dz = _mm256_sub_ps(_mm256_loadu_ps(c[2].as_ptr()), tz);
        let r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_fmadd_ps(dx, dx, e2)));
        let rinv = crate::core::gravity::kernels::avx2::rsqrt(r2);
        let mr = _mm256_mul_ps(_mm256_loadu_ps(c[3].as_ptr()), rinv);
        let mr3 = _mm256_mul_ps(_mm256_mul_ps(mr, rinv), rinv);
        acc[0] = _mm256_fmadd_ps(mr3, dx, acc[0]);
        acc[1] = _mm256_fmadd_ps(mr3, dy, acc[1]);
        acc[2] = _mm256_fmadd_ps(mr3, dz, acc[2]);
        acc[3] = _mm256_sub_ps(acc[3], mr);
    }
    acc.map(|a| {
        let mut lanes = [0.0f32; CEILING_LANES];
        _mm256_storeu_ps(lanes.as_mut_ptr(), a);
        lanes.iter().sum()
    })
}

/// One target's direct sum, in AVX2 + FMA when the cores have them.
fn direct_target(t: [f32; 3], chunks: &[Chunk], eps2: f32) -> [f32; 4] {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the features were just detected.
        return unsafe { direct_plain_avx2(t, chunks, eps2) };
    }
    direct_plain(t, chunks, eps2)
}

/// The sources of `pos`, `mass` as direct-loop chunks (the last padded with
/// massless sources at the origin).
fn chunks_of(pos: &[DVec3], mass: &[f64]) -> Vec<Chunk> {
    let mut chunks = vec![[[0.0f32; CEILING_LANES]; 4]; pos.len().div_ceil(CEILING_LANES)];
    for (i, (x, m)) in pos.iter().zip(mass).enumerate() {
        let c = &mut chunks[i / CEILING_LANES];
        let j = i % CEILING_LANES;
        for (k, v) in [x.x, x.y, x.z, *m].into_iter().enumerate() {
            c[k][j] = v as f32;
        }
    }
    chunks
}

/// The ceiling the tree's interaction rate is measured against: a plain
/// vectorised f32 direct sum over the `n`-particle bench sphere for
/// `targets` of its particles, in parallel over the targets, best of
/// `rounds`. Returns interactions per second.
pub fn direct_ceiling(n: usize, targets: usize, rounds: usize) -> f64 {
    use rayon::prelude::*;
    let (p, h) = bench_sphere(n);
    let eps = h / crate::core::gravity::softening::SPLINE_SUPPORT_PER_EPSILON;
    let eps2 = (eps * eps) as f32;
    let chunks = chunks_of(&p.pos, &p.mass);
    let step = (n / targets.max(1)).max(1);
    let tx: Vec<[f32; 3]> = p
        .pos
        .iter()
        .step_by(step)
        .map(|x| x.as_vec3().to_array())
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t0 = Instant::now();
        let s: f32 = tx
            .par_iter()
            .map(|&t| direct_target(t, &chunks, eps2)[0])
            .sum();
        std::hint::black_box(s);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (tx.len() * chunks.len() * CEILING_LANES) as f64 / best
}

/// The criteria of the standard bench: θ in {0.2, 0.3, 0.5, 0.7, 0.9, 1.0}, and the
/// relative criterion at α in {0.001, 0.0025, 0.005}.
pub fn standard_openings() -> Vec<Opening> {
    let mut v: Vec<Opening> = [0.2, 0.3, 0.5, 0.7, 0.9, 1.0]
        .into_iter()
        .map(|theta| Opening::Geometric { theta })
        .collect();
    for alpha in [0.001, 0.0025, 0.005] {
        v.push(Opening::Relative {
            alpha,
            theta_fallback: 0.7,
        });
    }
    v
}

/// A few lines saying where the rows stand against the targets of the core issue:
/// at N = 1e5, p99 ≤ 1% in under 0.5 s per full force evaluation, tree interactions
/// at ≥ 10% of the direct-sum rate, and cost growing as N log N.
pub fn verdict(rows: &[GravityRow]) -> Vec<String> {
    let mut out = Vec::new();
    let best = |n: usize| {
        rows.iter()
            .filter(|r| r.n == n && r.err[2] <= 0.01)
            .min_by(|a, b| (a.build_s + a.walk_s).total_cmp(&(b.build_s + b.walk_s)))
    };
    for n in [10_000usize, 100_000, 1_000_000] {
        if let Some(r) = best(n) {
            out.push(format!(
                "N = {n}: fastest row with err_p99 <= 1%: {} theta {} alpha {} -> {:.3} s (build {:.3} + walk {:.3}), err_p99 {:.2e}; tree {:.2e} interactions/s = {:.0}% of direct sum ({:.2e}/s){}",
                r.opening,
                r.theta,
                r.alpha,
                r.build_s + r.walk_s,
                r.build_s,
                r.walk_s,
                r.err[2],
                r.interactions_per_s,
                100.0 * r.interactions_per_s / r.direct_interactions_per_s,
                r.direct_interactions_per_s,
                if n == 100_000 {
                    if r.build_s + r.walk_s < 0.5 {
                        " [target < 0.5 s: met]"
                    } else {
                        " [target < 0.5 s: NOT met]"
                    }
                } else {
                    ""
                }
            ));
        }
    }
    // N log N: cost per particle per ln N at θ = 0.7, against the smallest N.
    let at = |n: usize| {
        rows.iter()
            .find(|r| r.n == n && r.opening == "geometric" && (r.theta - 0.7).abs() < 1e-9)
    };
    let ns: Vec<usize> = {
        let mut v: Vec<usize> = rows.iter().map(|r| r.n).collect();
        v.sort();
        v.dedup();
        v
    };
    if let (Some(&n0), true) = (ns.first(), ns.len() > 1) {
        if let Some(r0) = at(n0) {
            let c0 = (r0.build_s + r0.walk_s) / (n0 as f64 * (n0 as f64).ln());
            for &n in &ns[1..] {
                if let Some(r) = at(n) {
                    let c = (r.build_s + r.walk_s) / (n as f64 * (n as f64).ln());
                    out.push(format!(
                        "theta 0.7: cost / (N ln N) at N = {n} is {:.2}x that at N = {n0} (1.0 = exact N log N)",
                        c / c0
                    ));
                }
            }
        }
    }
    out
}

/// The stand-in for the live galaxy of `live_bench`: a Plummer sphere of `3n`
/// particles split into n gas, n disc stars and n dark matter (collisionless
/// here; only the publishing cost is measured).
pub fn three_species_sphere(n: usize) -> crate::core::particles::Particles {
    use crate::core::particles::{Particles, Species};
    let p = plummer(
        &PlummerParams {
            n: 3 * n,
            mass: 1.0,
            scale_radius: 1.0,
            truncation: 30.0,
        },
        4242,
    );
    let mut out = Particles::new();
    for (k, s) in [Species::Gas, Species::Disc, Species::DarkMatter]
        .into_iter()
        .enumerate()
    {
        for i in k * n..(k + 1) * n {
            out.push(s, p.id[i], p.mass[i], p.pos[i], p.vel[i]);
        }
    }
    out
}

/// `baryon bench gravity`: the rows for each N of `ns` (default 1e4, 1e5, 1e6)
/// into `out/gravity.csv`, the verdict, and the plot when matplotlib is there.
pub fn run(ns: Vec<usize>, sample: usize, out: &Path, shape: TreeShape) -> std::io::Result<()> {
    if !(shape.leaf_size >= 1 && shape.group_size >= shape.leaf_size) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "--leaf-size {} --group-size {}: expected 1 <= leaf size <= group size",
                shape.leaf_size, shape.group_size
            ),
        ));
    }
    let ns = if ns.is_empty() {
        vec![10_000, 100_000, 1_000_000]
    } else {
        ns
    };
    println!(
        "threads: {}, leaf size {}, group size {}",
        rayon::current_num_threads(),
        shape.leaf_size,
        shape.group_size
    );
    let mut table = super::Table::create(out, "gravity.csv", GRAVITY_HEADER, true)?;
    let mut rows = Vec::new();
    for n in ns {
        for r in gravity_bench(n, sample, &standard_openings(), shape) {
            table.row(&r.csv())?;
            rows.push(r);
        }
    }
    for line in verdict(&rows) {
        println!("{line}");
    }
    let n_k = 131_072;
    let (t, inter, err) = kernel_comparison(n_k, 5, shape);
    let line = format!(
        "kernels, Plummer {n_k}, relative 0.0025, 5 alternating passes: portable {:.3} s ({:.2e}/s, err_p99 {:.2e}), AVX2+FMA {:.3} s ({:.2e}/s, err_p99 {:.2e}): {:.2}x",
        t[0],
        inter as f64 / t[0],
        err[0],
        t[1],
        inter as f64 / t[1],
        err[1],
        t[0] / t[1]
    );
    println!("{line}");
    let ceiling = direct_ceiling(n_k, 2048, 5);
    let rate = inter as f64 / t[1];
    let ceiling_line = format!(
        "ceiling, Plummer {n_k}: a plain vectorised f32 direct sum runs at {ceiling:.2e} interactions/s; the tree's AVX2 pass above at {rate:.2e}/s = {:.0}% of it [target >= 30%: {}]",
        100.0 * rate / ceiling,
        if rate >= 0.3 * ceiling { "met" } else { "NOT met" }
    );
    println!("{ceiling_line}");
    std::fs::write(
        out.join("gravity_kernels.txt"),
        format!("{line}\n{ceiling_line}\n"),
    )?;
    let csv_path = table.close()?;
    println!("wrote {}", csv_path.display());
    let png = out.join("gravity.png");
    let (py, script) = super::python_script("plot_bench.py");
    match std::process::Command::new(&py)
        .arg(&script)
        .arg(&csv_path)
        .arg(&png)
        .status()
    {
        Ok(s) if s.success() => println!("wrote {}", png.display()),
        _ => println!(
            "no plot: run `{} {} {} {}` with matplotlib installed",
            py.display(),
            script.display(),
            csv_path.display(),
            png.display()
        ),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ceiling's loops (portable and AVX2) compute the softened sum they
    /// claim to time: against the same Plummer-softened sum in f64 on 300
    /// random sources.
    #[test]
    fn direct_plain_matches_an_f64_sum() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let n = 300;
        let src: Vec<[f64; 4]> = (0..n)
            .map(|_| {
                [
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(0.5..1.5),
                ]
            })
            .collect();
        let pos: Vec<DVec3> = src.iter().map(|s| DVec3::new(s[0], s[1], s[2])).collect();
        let mass: Vec<f64> = src.iter().map(|s| s[3]).collect();
        let chunks = chunks_of(&pos, &mass);
        let (t, eps2) = ([0.1f64, -0.2, 0.3], 0.01f64);
        // The sum and the sum of the terms' sizes (the f32 rounding's scale).
        let (mut want, mut size) = ([0.0f64; 4], [0.0f64; 4]);
        for s in &src {
            let d = [s[0] - t[0], s[1] - t[1], s[2] - t[2]];
            let rinv = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + eps2).sqrt();
            let terms = [0, 1, 2].map(|k| s[3] * d[k] * rinv * rinv * rinv);
            for k in 0..3 {
                want[k] += terms[k];
                size[k] += terms[k].abs();
            }
            want[3] -= s[3] * rinv;
            size[3] += s[3] * rinv;
        }
        let tf = t.map(|v| v as f32);
        let portable = direct_plain(tf, &chunks, eps2 as f32);
        let dispatched = direct_target(tf, &chunks, eps2 as f32);
        for got in [portable, dispatched] {
            for k in 0..4 {
                assert!(
                    (got[k] as f64 - want[k]).abs() < 1e-5 * size[k],
                    "component {k}: {} against {}",
                    got[k],
                    want[k]
                );
            }
        }
    }
}
