//! SPH density by summation (eq. 3.27) with the smoothing length of each particle
//! set so that its kernel holds a fixed mass, (4π/3) h³ ρ = M_SPH (eq. 3.37), and
//! the grad-h correction f (eq. 3.40). With unequal particle masses (after star
//! formation) the constraint stays on mass, not on neighbour number (seed ch. 4 §5).
//!
//! As in GADGET-2 the same loop, once h has converged, gives the velocity
//! divergence and curl (for the Balsara switch and star formation). Candidates are
//! gathered from the tree (or a group's shared pool) within 3% beyond the
//! guess, and the Newton iterations run on that list; one that outgrows it is
//! gathered again 25% beyond the current h.

use super::kernel;
use crate::core::space::Boundary;
use crate::core::tree::neighbours::{for_each_within_in, Pool};
use crate::core::tree::Tree;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Density, smoothing length, grad-h term and velocity gradients of one particle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DensityResult {
    /// Density [1e10 M☉/kpc³].
    pub rho: f64,
    /// Smoothing length, the kernel support [kpc].
    pub h: f64,
    /// ∂ρ/∂h [1e10 M☉/kpc⁴].
    pub drho_dh: f64,
    /// grad-h correction f = [1 + h/(3ρ) ∂ρ/∂h]⁻¹ (eq. 3.40).
    pub f_grad: f64,
    /// Neighbours inside h (the particle itself included).
    pub n_ngb: u32,
    /// Iterations the h solver took.
    pub iterations: u32,
    /// ∇·v [km/s/kpc] (zero when no velocities were given).
    pub div_v: f64,
    /// ∇×v [km/s/kpc].
    pub curl_v: DVec3,
}

/// Parameters of the smoothing-length solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensityParams {
    /// Mass in a kernel, M_SPH = N_ngb × m_gas,initial [1e10 M☉].
    pub kernel_mass: f64,
    /// Tolerance on |ln((4π/3) h³ ρ / M_SPH)| (≈ the relative error of the enclosed mass).
    pub tolerance: f64,
    /// Largest allowed smoothing length [kpc] (a lone particle stops here; below
    /// half the box side in a periodic box).
    pub h_max: f64,
}

/// The first candidates are gathered this much beyond the guessed h.
const FIRST_SEARCH_FACTOR: f64 = 1.03;

/// Later lists (the h iterations outgrew the first) this much beyond the
/// current h, so that a few Newton steps run on one list.
const SEARCH_FACTOR: f64 = 1.25;

/// Solves (4π/3) h³ ρ(h) = M at point `x` from the guess `h0` by Newton steps on
/// ln M(h) against ln h (d ln M / d ln h = 3 + h ρ'/ρ = 3/f), each step at most a
/// factor 2 in h, kept inside a bracket that log-bisection narrows when Newton
/// leaves it. The enclosed mass grows monotonically with h, so the root is unique.
pub fn solve_h(
    tree: &Tree,
    boundary: &Boundary,
    x: DVec3,
    h0: f64,
    p: &DensityParams,
) -> DensityResult {
    density_at(tree, boundary, x, h0, p, None)
}

/// [`solve_h`], then the velocity gradients at the solved h when `vel` gives the
/// tree-order velocities and the particle's own velocity.
pub fn density_at(
    tree: &Tree,
    boundary: &Boundary,
    x: DVec3,
    h0: f64,
    p: &DensityParams,
    vel: Option<(&[DVec3], DVec3)>,
) -> DensityResult {
    density_at_excluding(tree, boundary, x, h0, p, vel, None)
}

/// [`density_at`] leaving out the particle at tree position `exclude` (a new
/// star's remnant gas, seed ch. 4 §6).
pub fn density_at_excluding(
    tree: &Tree,
    boundary: &Boundary,
    x: DVec3,
    h0: f64,
    p: &DensityParams,
    vel: Option<(&[DVec3], DVec3)>,
    exclude: Option<usize>,
) -> DensityResult {
    match vel {
        Some((v, vi)) => {
            let v = |k: usize| v[k];
            density_with_pool(tree, boundary, x, h0, p, Some((&v, vi)), exclude, None)
        }
        None => {
            density_with_pool::<fn(usize) -> DVec3>(tree, boundary, x, h0, p, None, exclude, None)
        }
    }
}

/// The radius [kpc] within which candidates are gathered for smoothing length
/// h: a little beyond it the first time (the guess is the h predicted by the
/// drift, usually within a per cent: on Sedov 64³ a margin of 3% instead of
/// 25% took the run from 27.6 to about 25 s, the kernel sums running over fewer
/// candidates outside h), further when the iterations outgrew the first list
/// (the guess was off).
fn search_reach(h: f64, p: &DensityParams, first: bool) -> f64 {
    let factor = if first {
        FIRST_SEARCH_FACTOR
    } else {
        SEARCH_FACTOR
    };
    (h * factor).min(p.h_max.max(h))
}

/// The first search radius of [`density_at`] from the guess `h0` [kpc].
fn first_reach(h0: f64, p: &DensityParams) -> f64 {
    search_reach(h0.clamp(1e-12, p.h_max), p, true)
}

/// [`density_at_excluding`], the first search taken from `pool`: candidates
/// shared by a box holding `x` that a search of radius `pool.1` from any point
/// of the box would find ([`Pool::fill`] with that radius).
#[allow(clippy::too_many_arguments)]
fn density_with_pool<V: Fn(usize) -> DVec3>(
    tree: &Tree,
    boundary: &Boundary,
    x: DVec3,
    h0: f64,
    p: &DensityParams,
    vel: Option<(&V, DVec3)>,
    exclude: Option<usize>,
    pool: Option<(&Pool, f64)>,
) -> DensityResult {
    // One scratch per thread, so that no search allocates.
    thread_local!(static SCRATCH: std::cell::Cell<Scratch> = std::cell::Cell::default());
    let mut sc = SCRATCH.with(|c| c.take());
    let out = density_in(tree, boundary, (x, h0), p, vel, exclude, pool, &mut sc);
    SCRATCH.with(|c| c.set(sc));
    out
}

/// The candidates of one density solve in columns: tree positions and
/// separations as gathered (for the velocity gradients), and r², r and
/// masses padded to [`SUM_LANES`] (r² = r = ∞ and m = 0 in the pads) for the
/// kernel sums.
#[derive(Default)]
struct Scratch {
    k: Vec<u32>,
    /// x − x_k [kpc].
    d: Vec<DVec3>,
    r2: Vec<f64>,
    /// √r², taken once per candidate rather than at every iteration.
    r: Vec<f64>,
    m: Vec<f64>,
    /// Indices of the candidates inside the solved h.
    inside: Vec<u32>,
    /// Candidates all four pushed columns (k, d, r², m) have room for: the
    /// smallest of their capacities (kept as they are cleared).
    cap: usize,
}

impl Scratch {
    /// Forgets the candidates.
    fn clear(&mut self) {
        self.k.clear();
        self.d.clear();
        self.r2.clear();
        self.r.clear();
        self.m.clear();
    }

    /// Room for twice as many candidates in the four pushed columns.
    #[cold]
    fn grow(&mut self) {
        let more = self.cap.max(64);
        self.k.reserve(more);
        self.d.reserve(more);
        self.r2.reserve(more);
        self.m.reserve(more);
        self.cap = self
            .k
            .capacity()
            .min(self.d.capacity())
            .min(self.r2.capacity())
            .min(self.m.capacity());
    }

    /// Adds candidate k at separation d, r² = |d|², of mass m: one room
    /// check for the four columns (they always hold as many).
    #[inline(always)]
    fn push(&mut self, k: usize, d: DVec3, r2: f64, m: f64) {
        let n = self.k.len();
        if n == self.cap {
            self.grow();
        }
        debug_assert!(n < self.cap && [self.d.len(), self.r2.len(), self.m.len()] == [n; 3]);
        // SAFETY: every column holds n values and has room for cap > n.
        unsafe {
            self.k.as_mut_ptr().add(n).write(k as u32);
            self.d.as_mut_ptr().add(n).write(d);
            self.r2.as_mut_ptr().add(n).write(r2);
            self.m.as_mut_ptr().add(n).write(m);
            self.k.set_len(n + 1);
            self.d.set_len(n + 1);
            self.r2.set_len(n + 1);
            self.m.set_len(n + 1);
        }
    }

    /// The distances, and the pads of the sums' columns.
    fn finish(&mut self) {
        self.r.extend(self.r2.iter().map(|&r2| r2.sqrt()));
        while !self.r2.len().is_multiple_of(SUM_LANES) {
            self.r2.push(f64::INFINITY);
            self.r.push(f64::INFINITY);
            self.m.push(0.0);
        }
    }
}

/// Lanes of the kernel sums (independent partial sums, joined in a fixed order).
const SUM_LANES: usize = 4;

/// Σ m w(u), Σ m (3w + u w′) and the count over the candidates with r² < h²
/// (u = r/h), branch-free in [`SUM_LANES`] partial sums.
fn kernel_sums(r2: &[f64], r: &[f64], m: &[f64], h: f64) -> (f64, f64, u32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { kernel_sums_avx2(r2, r, m, h) };
    }
    kernel_sums_in(r2, r, m, h)
}

/// [`kernel_sums`] compiled for AVX2: the lanes in one register, the same
/// IEEE operations (no FMA), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn kernel_sums_avx2(r2: &[f64], r: &[f64], m: &[f64], h: f64) -> (f64, f64, u32) {
    kernel_sums_in(r2, r, m, h)
}

/// The body of [`kernel_sums`].
#[inline(always)]
fn kernel_sums_in(r2: &[f64], r: &[f64], m: &[f64], h: f64) -> (f64, f64, u32) {
    let (h2, inv_h) = (h * h, 1.0 / h);
    let (mut a, mut b, mut n) = ([0.0; SUM_LANES], [0.0; SUM_LANES], [0u32; SUM_LANES]);
    let chunks = r2
        .chunks_exact(SUM_LANES)
        .zip(r.chunks_exact(SUM_LANES))
        .zip(m.chunks_exact(SUM_LANES));
    for ((r2, r), m) in chunks {
        for l in 0..SUM_LANES {
            let inside = r2[l] < h2;
            let u = r[l] * inv_h;
            let (w, dw) = kernel::shape(u);
            let t = 3.0 * w + u * dw;
            a[l] += if inside { m[l] * w } else { 0.0 };
            b[l] += if inside { m[l] * t } else { 0.0 };
            n[l] += inside as u32;
        }
    }
    (
        (a[0] + a[1]) + (a[2] + a[3]),
        (b[0] + b[1]) + (b[2] + b[3]),
        n.iter().sum(),
    )
}

/// The body of [`density_with_pool`] on a scratch.
#[allow(clippy::too_many_arguments)]
fn density_in<V: Fn(usize) -> DVec3>(
    tree: &Tree,
    boundary: &Boundary,
    (x, h0): (DVec3, f64),
    p: &DensityParams,
    vel: Option<(&V, DVec3)>,
    exclude: Option<usize>,
    pool: Option<(&Pool, f64)>,
    sc: &mut Scratch,
) -> DensityResult {
    let target = p.kernel_mass;
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut h = h0.clamp(1e-12, p.h_max);
    sc.clear();
    let mut reach = 0.0;
    let mut it = 0;
    loop {
        it += 1;
        if h > reach || sc.k.is_empty() {
            reach = search_reach(h, p, sc.k.is_empty());
            sc.clear();
            match pool.filter(|&(_, r)| reach <= r) {
                // The same candidates in the same order as the walk below.
                Some((cands, _)) => {
                    let r2max = reach * reach;
                    let lim = r2max as f32;
                    cands.each_within(
                        boundary,
                        x,
                        reach,
                        |_| lim,
                        |k, y| {
                            let d = y - tree.pos[k];
                            let r2 = d.length_squared();
                            if r2 < r2max && Some(k) != exclude {
                                sc.push(k, d, r2, tree.mass[k]);
                            }
                        },
                    );
                }
                None => for_each_within_in(tree, boundary, x, reach, |k, d, r2| {
                    if Some(k) != exclude {
                        sc.push(k, d, r2, tree.mass[k]);
                    }
                }),
            }
            sc.finish();
        }
        // Σ m w(u) and Σ m (3w + u w′), the factors of h applied once.
        let (s0, s1, n) = kernel_sums(&sc.r2, &sc.r, &sc.m, h);
        let (h2, inv_h) = (h * h, 1.0 / h);
        let norm = kernel::NORM * inv_h * inv_h * inv_h;
        let (rho, drho) = (norm * s0, -norm * inv_h * s1);
        let mass = 4.0 / 3.0 * PI * h * h * h * rho;
        let g = (mass / target).ln();
        let converged = g.abs() < p.tolerance;
        let capped = h >= p.h_max && g < 0.0;
        if converged || capped || it >= 100 {
            // GADGET-2's guard: a lone particle (or a pathological h) gets no correction.
            let q = if rho > 0.0 {
                h / (3.0 * rho) * drho
            } else {
                0.0
            };
            let mut out = DensityResult {
                rho,
                h,
                drho_dh: drho,
                f_grad: if q > -0.9 { 1.0 / (1.0 + q) } else { 1.0 },
                n_ngb: n,
                iterations: it,
                ..Default::default()
            };
            if let Some((v, vi)) = vel {
                // The candidates inside h gathered without a branch (those
                // outside, few after a first search but half after a later
                // one, fall in no order a branch predictor can follow), so
                // that only their velocities are read; the sums are those of
                // a pass over all with the others masked to zero.
                let inside = &mut sc.inside;
                let n = sc.k.len();
                inside.resize(n, 0);
                let mut n_in = 0;
                for (j, &r2) in sc.r2[..n].iter().enumerate() {
                    inside[n_in] = j as u32;
                    n_in += (r2 < h2 && r2 > 0.0) as usize;
                }
                for &j in &inside[..n_in] {
                    let j = j as usize;
                    let r = sc.r[j];
                    let f = kernel::dw_dr_over_r(r, 1.0 / r, inv_h);
                    let grad = sc.d[j] * (sc.m[j] * f);
                    let dv = v(sc.k[j] as usize) - vi;
                    out.div_v += dv.dot(grad);
                    out.curl_v += grad.cross(dv);
                }
            }
            if rho > 0.0 {
                out.div_v /= rho;
                out.curl_v /= rho;
            }
            return out;
        }
        if g < 0.0 {
            lo = lo.max(h);
        } else {
            hi = hi.min(h);
        }
        let slope = 3.0 + h * drho / rho;
        let step = if slope > 1e-3 {
            (-g / slope).clamp(-std::f64::consts::LN_2, std::f64::consts::LN_2)
        } else {
            std::f64::consts::LN_2
        };
        let newton = h * step.exp();
        h = if newton > lo && newton < hi {
            newton
        } else if lo > 0.0 && hi.is_finite() {
            (lo * hi).sqrt()
        } else {
            newton
        }
        .min(p.h_max);
    }
}

/// Density and smoothing length of every point in `targets` (tree positions),
/// in parallel, each starting from its guess; with `vel` (tree order) also the
/// velocity divergence and curl.
pub fn density_all(
    tree: &Tree,
    boundary: &Boundary,
    targets: &[usize],
    guesses: &[f64],
    p: &DensityParams,
    vel: Option<&[DVec3]>,
) -> Vec<DensityResult> {
    match vel {
        Some(v) => density_all_with(tree, boundary, targets, guesses, p, Some(&|k: usize| v[k])),
        None => density_all_with::<fn(usize) -> DVec3>(tree, boundary, targets, guesses, p, None),
    }
}

/// [`density_all`] with `vel` giving the velocity at a tree position (the
/// step's prediction as the loop meets each neighbour).
pub fn density_all_with<V: Fn(usize) -> DVec3 + Sync>(
    tree: &Tree,
    boundary: &Boundary,
    targets: &[usize],
    guesses: &[f64],
    p: &DensityParams,
    vel: Option<&V>,
) -> Vec<DensityResult> {
    // Without ascending targets: a walk per target.
    let per_target = || {
        targets
            .par_iter()
            .zip(guesses)
            .map(|(&k, &h0)| {
                let v = vel.map(|v| (v, v(k)));
                density_with_pool(tree, boundary, tree.pos[k], h0, p, v, None, None)
            })
            .collect()
    };
    // One candidate walk per tree group with targets (ascending tree
    // positions) and image, shared by its targets' first searches.
    let Some(jobs) = tree.split_by_cells(&tree.groups, targets, |t| t) else {
        return per_target();
    };
    let per_group: Vec<Vec<DensityResult>> = jobs
        .into_par_iter()
        .map_init(Pool::default, |pool: &mut Pool, (_, range)| {
            let (mine, h0s) = (&targets[range.clone()], &guesses[range]);
            let r = h0s.iter().map(|&h0| first_reach(h0, p)).fold(0.0, f64::max);
            let bounds = tree.bounds_of(mine.iter().copied());
            pool.fill(tree, boundary, bounds, r, |_| r, None);
            mine.iter()
                .zip(h0s)
                .map(|(&k, &h0)| {
                    let v = vel.map(|v| (v, v(k)));
                    let x = tree.pos[k];
                    density_with_pool(tree, boundary, x, h0, p, v, None, Some((&*pool, r)))
                })
                .collect()
        })
        .collect();
    per_group.into_iter().flatten().collect()
}
