//! Error against run time for the gravity accuracy knobs (`baryon bench gravity`).

use crate::core::gravity::direct::direct_sum;
use crate::core::gravity::softening::support_for_epsilon;
use crate::core::scene::plummer::{plummer, PlummerParams};
use crate::core::tree::walk::{tree_gravity, Opening};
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
            crate::core::tree::walk::use_portable_kernels(portable);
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
    crate::core::tree::walk::use_portable_kernels(false);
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
    std::fs::write(out.join("gravity_kernels.txt"), format!("{line}\n"))?;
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
