//! Group walks of the tree for gravity: one walk per group of particles builds an
//! interaction list (cells accepted as multipoles, particles taken one by one),
//! then a vectorised kernel evaluates it for each active particle of the group.
//!
//! A cell is accepted as a multipole for the whole group when its centre of mass
//! is farther than `rmax + h` from the group's bounding box (so the multipole
//! series converges and every pair is beyond the softening) and the opening
//! criterion holds: geometric `l < θ d`, or GADGET's relative criterion
//! `G M l² / d⁴ ≤ α |a_old|` with the group's smallest old acceleration. Lists are
//! evaluated in f32 on coordinates relative to the group centre, accumulated in
//! 16 independent lanes (a fixed summation order, so results do not depend on
//! thread count); cells are summed with monopole and quadrupole (eq. 3.10).

use super::{Tree, NONE};
use crate::core::gravity::softening::spline_factors_f32;
use crate::core::units::G;
use glam::DVec3;
use rayon::prelude::*;

/// How cells are accepted as multipoles.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Opening {
    /// Barnes–Hut: accept when the cell size over its distance is below θ.
    Geometric {
        /// Opening angle θ (dimensionless).
        theta: f64,
    },
    /// GADGET's relative criterion: accept when the estimated quadrupole-order error
    /// G M l²/d⁴ is below α times the particle's old acceleration; falls back to the
    /// geometric θ where no old acceleration is known.
    Relative {
        /// Tolerated relative force error α (dimensionless).
        alpha: f64,
        /// Opening angle used where the old acceleration is unknown (zero).
        theta_fallback: f64,
    },
}

impl Opening {
    /// Sets θ: the geometric criterion's angle, or the relative criterion's fallback.
    pub fn set_theta(&mut self, theta: f64) {
        match self {
            Opening::Geometric { theta: t } => *t = theta,
            Opening::Relative { theta_fallback, .. } => *theta_fallback = theta,
        }
    }
}

/// What a gravity walk counted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WalkStats {
    /// Target particles evaluated.
    pub targets: u64,
    /// Target–cell (multipole) interactions.
    pub node_interactions: u64,
    /// Target–particle interactions.
    pub particle_interactions: u64,
}

impl WalkStats {
    /// All interactions evaluated.
    pub fn interactions(&self) -> u64 {
        self.node_interactions + self.particle_interactions
    }
}

impl std::ops::AddAssign for WalkStats {
    fn add_assign(&mut self, o: Self) {
        self.targets += o.targets;
        self.node_interactions += o.node_interactions;
        self.particle_interactions += o.particle_interactions;
    }
}

const LANES: usize = 16;
/// Coordinate given to padding entries (zero mass): far beyond any softening from
/// the group centre, yet near enough that 1/r⁷ stays a normal f32 (denormals cost
/// a microcode assist each, which made the kernels ten times slower).
const PAD_COORD: f32 = 1.0e4;

/// Interaction lists of one group, reused between groups by each thread.
#[derive(Default)]
struct Lists {
    /// Particles that may be within the softening of a target: x, y, z, m.
    near: [Vec<f32>; 4],
    /// Particles beyond the softening of every target: x, y, z, m.
    far: [Vec<f32>; 4],
    /// Cells: x, y, z, m, qxx, qyy, qzz, qxy, qxz, qyz.
    cells: [Vec<f32>; 10],
}

impl Lists {
    fn clear(&mut self) {
        self.near.iter_mut().for_each(Vec::clear);
        self.far.iter_mut().for_each(Vec::clear);
        self.cells.iter_mut().for_each(Vec::clear);
    }

    fn pad(&mut self) {
        fn pad_list(v: &mut [Vec<f32>]) {
            while !v[0].len().is_multiple_of(LANES) {
                v[0].push(PAD_COORD);
                for c in v[1..].iter_mut() {
                    c.push(0.0);
                }
            }
        }
        pad_list(&mut self.near);
        pad_list(&mut self.far);
        pad_list(&mut self.cells);
    }
}

/// Distance from point `p` to the box [lo, hi] (zero inside).
#[inline]
fn point_box_distance(p: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let d = (lo - p).max(DVec3::ZERO).max(p - hi);
    d.length()
}

/// Distance between boxes [alo, ahi] and [blo, bhi] (zero when they overlap).
#[inline]
fn box_box_distance(alo: DVec3, ahi: DVec3, blo: DVec3, bhi: DVec3) -> f64 {
    let d = (alo - bhi).max(DVec3::ZERO).max(blo - ahi);
    d.length()
}

/// Tree gravity at the active particles: writes the acceleration [internal units]
/// and potential [(km/s)²] of every particle `i` with `active[i]` (all when
/// `active` is `None`) into `acc[i]`, `pot[i]`; others are left untouched.
/// `support_h` is the spline support h = 2.8 ε [kpc]; `old_acc` (particle order)
/// feeds the relative criterion.
pub fn tree_gravity(
    tree: &Tree,
    opening: Opening,
    support_h: f64,
    active: Option<&[bool]>,
    old_acc: Option<&[f64]>,
    acc: &mut [DVec3],
    pot: &mut [f64],
) -> WalkStats {
    let n = tree.len();
    if n == 0 {
        return WalkStats::default();
    }
    let is_active = |k: usize| active.is_none_or(|a| a[tree.order[k] as usize]);
    // Tile a tree-order result buffer by the groups that have work to do.
    let mut buf = vec![[0.0f64; 4]; n];
    let mut jobs: Vec<(u32, &mut [[f64; 4]])> = Vec::with_capacity(tree.groups.len());
    let mut rest: &mut [[f64; 4]] = &mut buf;
    for &g in &tree.groups {
        let node = &tree.nodes[g as usize];
        let (head, tail) = rest.split_at_mut(node.count as usize);
        rest = tail;
        let r = node.first as usize..(node.first + node.count) as usize;
        if r.clone().any(is_active) {
            jobs.push((g, head));
        }
    }
    let stats = jobs
        .into_par_iter()
        .map_init(Lists::default, |lists, (g, out)| {
            walk_group(tree, g, opening, support_h, active, old_acc, lists, out)
        })
        .reduce(WalkStats::default, |mut a, b| {
            a += b;
            a
        });
    for (k, r) in buf.iter().enumerate() {
        if is_active(k) {
            let i = tree.order[k] as usize;
            acc[i] = DVec3::new(r[0], r[1], r[2]);
            pot[i] = r[3];
        }
    }
    stats
}

#[allow(clippy::too_many_arguments)]
fn walk_group(
    tree: &Tree,
    g: u32,
    opening: Opening,
    h: f64,
    active: Option<&[bool]>,
    old_acc: Option<&[f64]>,
    lists: &mut Lists,
    out: &mut [[f64; 4]],
) -> WalkStats {
    let group = &tree.nodes[g as usize];
    let first = group.first as usize;
    let range = first..first + group.count as usize;
    let targets: Vec<usize> = range
        .clone()
        .filter(|&k| active.is_none_or(|a| a[tree.order[k] as usize]))
        .collect();
    let (glo, ghi) = (group.lo, group.hi);
    let centre = 0.5 * (glo + ghi);
    let amin = match old_acc {
        Some(a) => targets
            .iter()
            .map(|&k| a[tree.order[k] as usize])
            .fold(f64::INFINITY, f64::min),
        None => 0.0,
    };
    // Without an old acceleration the relative criterion has no scale: use θ.
    let opening = match opening {
        Opening::Relative { theta_fallback, .. } if !(amin > 0.0 && amin.is_finite()) => {
            Opening::Geometric {
                theta: theta_fallback,
            }
        }
        o => o,
    };
    lists.clear();
    let nodes = &tree.nodes;
    let mut n = 0usize;
    while n < nodes.len() {
        let node = &nodes[n];
        if node.mass == 0.0 {
            n = node.next as usize;
            continue;
        }
        let d = point_box_distance(node.com, glo, ghi);
        let accept = d > node.rmax + h
            && match opening {
                Opening::Geometric { theta } => node.size < theta * d,
                Opening::Relative { alpha, .. } => {
                    G * node.mass * node.size * node.size <= alpha * amin * d * d * d * d
                }
            };
        if accept {
            let c = &mut lists.cells;
            let rel = node.com - centre;
            c[0].push(rel.x as f32);
            c[1].push(rel.y as f32);
            c[2].push(rel.z as f32);
            c[3].push(node.mass as f32);
            for (j, q) in node.quad.iter().enumerate() {
                c[4 + j].push(*q as f32);
            }
            n = node.next as usize;
        } else if node.child == NONE {
            let list = if box_box_distance(node.lo, node.hi, glo, ghi) > h {
                &mut lists.far
            } else {
                &mut lists.near
            };
            for k in node.first as usize..(node.first + node.count) as usize {
                let rel = tree.pos[k] - centre;
                list[0].push(rel.x as f32);
                list[1].push(rel.y as f32);
                list[2].push(rel.z as f32);
                list[3].push(tree.mass[k] as f32);
            }
            n = node.next as usize;
        } else {
            n = node.child as usize;
        }
    }
    let stats = WalkStats {
        targets: targets.len() as u64,
        node_interactions: (lists.cells[0].len() * targets.len()) as u64,
        particle_interactions: ((lists.near[0].len() + lists.far[0].len()) * targets.len()) as u64,
    };
    lists.pad();
    let _ftz = FlushDenormals::new();
    for &k in &targets {
        let t = tree.pos[k] - centre;
        let r = eval_target([t.x as f32, t.y as f32, t.z as f32], lists, h as f32);
        out[k - first] = [r[0] * G, r[1] * G, r[2] * G, r[3] * G];
    }
    stats
}

/// Sets the flush-to-zero and denormals-are-zero bits of MXCSR while alive and
/// restores the caller's value on drop. The f32 kernels meet denormals in real
/// data (products of small masses and large distances), and each one costs a
/// microcode assist: with the bits set the evaluation ran 5.7× faster (1.5e8 →
/// 8.3e8 interactions/s on one core) for contributions below 1e-38 that do not
/// matter at f32 precision. Deterministic: the same bits on every thread.
struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushDenormals {
    #[inline]
    fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let mut saved: u32 = 0;
            // SAFETY: stmxcsr/ldmxcsr only read and write the SSE control register
            // through a local variable.
            unsafe {
                std::arch::asm!("stmxcsr [{}]", in(reg) &mut saved, options(nostack));
                let set = saved | 0x8040;
                std::arch::asm!("ldmxcsr [{}]", in(reg) &set, options(nostack, readonly));
            }
            Self { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {}
    }
}

impl Drop for FlushDenormals {
    #[inline]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the value saved in `new`.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &self.saved, options(nostack, readonly));
        }
    }
}

/// Forces the portable kernels (for the bench's side-by-side of the two).
static PORTABLE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Uses the portable kernels (1/√ by square root and division, vectorised by
/// the compiler for AVX2 where the CPU has it) instead of the AVX2 + FMA ones
/// when `on`: the gravity bench times both in alternating windows.
#[doc(hidden)]
pub fn use_portable_kernels(on: bool) {
    PORTABLE.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Evaluates one target against the three lists, picking the widest vector unit
/// available at run time.
fn eval_target(t: [f32; 3], lists: &Lists, h: f32) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if !PORTABLE.load(std::sync::atomic::Ordering::Relaxed) {
        // AVX2 first: on these Xeons the 512-bit divide and square root are
        // slower per lane than two 256-bit ones (measured 1.4e9 vs 8e8 cell
        // interactions/s on one core).
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function is compiled for.
            return unsafe { eval_target_avx2(t, lists, h) };
        }
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: as above.
        return unsafe { eval_target_avx2_portable(t, lists, h) };
    }
    eval_target_generic(t, lists, h)
}

/// The portable kernels compiled for AVX2 (the compiler vectorises the lanes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn eval_target_avx2_portable(t: [f32; 3], lists: &Lists, h: f32) -> [f64; 4] {
    eval_target_generic(t, lists, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn eval_target_avx2(t: [f32; 3], lists: &Lists, h: f32) -> [f64; 4] {
    let mut acc = [[0.0f32; LANES]; 4];
    // The lists are padded to a multiple of LANES, as the kernels read them.
    avx2::eval_far(t, &lists.far, &mut acc);
    eval_near(t, &lists.near, h, &mut acc);
    avx2::eval_cells(t, &lists.cells, &mut acc);
    let mut out = [0.0f64; 4];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.iter().map(|&v| v as f64).sum();
    }
    out
}

/// The far-particle and cell kernels in AVX2 + FMA: the same lanes and the
/// same summation order as the portable ones (element s + j into lane j), with
/// 1/√r² from the hardware estimate refined by one Newton step (relative
/// error ~1e-7, at f32 precision) instead of a square root and a division,
/// which cost ten times more cycles per lane on these cores.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::LANES;
    use std::arch::x86_64::*;

    /// 1/√x to f32 precision: rsqrt estimate (12 bits) and one Newton step.
    #[inline(always)]
    unsafe fn rsqrt(x: __m256) -> __m256 {
        let y = _mm256_rsqrt_ps(x);
        let xyy = _mm256_mul_ps(_mm256_mul_ps(x, y), y);
        // y (3 − x y²) / 2
        _mm256_mul_ps(
            _mm256_mul_ps(_mm256_set1_ps(0.5), y),
            _mm256_sub_ps(_mm256_set1_ps(3.0), xyy),
        )
    }

    #[inline(always)]
    unsafe fn load(v: &[f32], at: usize) -> __m256 {
        debug_assert!(at + 8 <= v.len());
        _mm256_loadu_ps(v.as_ptr().add(at))
    }

    /// Adds two halves of lane accumulators into `out`.
    #[inline(always)]
    unsafe fn merge(out: &mut [[f32; LANES]; 4], acc: &[[__m256; 2]; 4]) {
        for (o, a) in out.iter_mut().zip(acc) {
            let mut lanes = [0.0f32; LANES];
            _mm256_storeu_ps(lanes.as_mut_ptr(), a[0]);
            _mm256_storeu_ps(lanes.as_mut_ptr().add(8), a[1]);
            for (x, y) in o.iter_mut().zip(lanes) {
                *x += y;
            }
        }
    }

    /// Newtonian point masses: a −= m r/r³, φ −= m/r (G applied by the caller).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval_far(t: [f32; 3], l: &[Vec<f32>; 4], out: &mut [[f32; LANES]; 4]) {
        let (tx, ty, tz) = (
            _mm256_set1_ps(t[0]),
            _mm256_set1_ps(t[1]),
            _mm256_set1_ps(t[2]),
        );
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        let n = l[0].len();
        for s in (0..n).step_by(LANES) {
            for (half, o) in [s, s + 8].into_iter().enumerate() {
                let dx = _mm256_sub_ps(tx, load(&l[0], o));
                let dy = _mm256_sub_ps(ty, load(&l[1], o));
                let dz = _mm256_sub_ps(tz, load(&l[2], o));
                let m = load(&l[3], o);
                let r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
                let rinv = rsqrt(r2);
                let mr = _mm256_mul_ps(m, rinv);
                let mr3 = _mm256_mul_ps(_mm256_mul_ps(mr, rinv), rinv);
                acc[0][half] = _mm256_fnmadd_ps(mr3, dx, acc[0][half]);
                acc[1][half] = _mm256_fnmadd_ps(mr3, dy, acc[1][half]);
                acc[2][half] = _mm256_fnmadd_ps(mr3, dz, acc[2][half]);
                acc[3][half] = _mm256_sub_ps(acc[3][half], mr);
            }
        }
        merge(out, &acc);
    }

    /// Cells: monopole plus quadrupole of eq. 3.10 and its gradient.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn eval_cells(t: [f32; 3], c: &[Vec<f32>; 10], out: &mut [[f32; LANES]; 4]) {
        let (tx, ty, tz) = (
            _mm256_set1_ps(t[0]),
            _mm256_set1_ps(t[1]),
            _mm256_set1_ps(t[2]),
        );
        let mut acc = [[_mm256_setzero_ps(); 2]; 4];
        let n = c[0].len();
        for s in (0..n).step_by(LANES) {
            for (half, o) in [s, s + 8].into_iter().enumerate() {
                let dx = _mm256_sub_ps(tx, load(&c[0], o));
                let dy = _mm256_sub_ps(ty, load(&c[1], o));
                let dz = _mm256_sub_ps(tz, load(&c[2], o));
                let m = load(&c[3], o);
                let (qxx, qyy, qzz) = (load(&c[4], o), load(&c[5], o), load(&c[6], o));
                let (qxy, qxz, qyz) = (load(&c[7], o), load(&c[8], o), load(&c[9], o));
                let r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
                let rinv = rsqrt(r2);
                let rinv2 = _mm256_mul_ps(rinv, rinv);
                let rinv3 = _mm256_mul_ps(rinv, rinv2);
                let rinv5 = _mm256_mul_ps(rinv3, rinv2);
                let qx = _mm256_fmadd_ps(qxz, dz, _mm256_fmadd_ps(qxy, dy, _mm256_mul_ps(qxx, dx)));
                let qy = _mm256_fmadd_ps(qyz, dz, _mm256_fmadd_ps(qyy, dy, _mm256_mul_ps(qxy, dx)));
                let qz = _mm256_fmadd_ps(qzz, dz, _mm256_fmadd_ps(qyz, dy, _mm256_mul_ps(qxz, dx)));
                let rqr = _mm256_fmadd_ps(dz, qz, _mm256_fmadd_ps(dy, qy, _mm256_mul_ps(dx, qx)));
                // radial = −m/r³ − 5/2 (r·Q·r)/r⁷
                let radial = _mm256_fnmadd_ps(
                    _mm256_mul_ps(_mm256_set1_ps(2.5), rqr),
                    _mm256_mul_ps(rinv5, rinv2),
                    _mm256_sub_ps(_mm256_setzero_ps(), _mm256_mul_ps(m, rinv3)),
                );
                acc[0][half] = _mm256_add_ps(
                    acc[0][half],
                    _mm256_fmadd_ps(radial, dx, _mm256_mul_ps(qx, rinv5)),
                );
                acc[1][half] = _mm256_add_ps(
                    acc[1][half],
                    _mm256_fmadd_ps(radial, dy, _mm256_mul_ps(qy, rinv5)),
                );
                acc[2][half] = _mm256_add_ps(
                    acc[2][half],
                    _mm256_fmadd_ps(radial, dz, _mm256_mul_ps(qz, rinv5)),
                );
                // φ −= m/r + (r·Q·r)/(2 r⁵)
                let phi = _mm256_fmadd_ps(
                    _mm256_mul_ps(_mm256_set1_ps(0.5), rqr),
                    rinv5,
                    _mm256_mul_ps(m, rinv),
                );
                acc[3][half] = _mm256_sub_ps(acc[3][half], phi);
            }
        }
        merge(out, &acc);
    }
}

#[inline(always)]
fn eval_target_generic(t: [f32; 3], lists: &Lists, h: f32) -> [f64; 4] {
    let mut acc = [[0.0f32; LANES]; 4];
    eval_far(t, &lists.far, &mut acc);
    eval_near(t, &lists.near, h, &mut acc);
    eval_cells(t, &lists.cells, &mut acc);
    let mut out = [0.0f64; 4];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.iter().map(|&v| v as f64).sum();
    }
    out
}

/// Adds lane accumulators into `out`.
#[inline(always)]
fn merge(out: &mut [[f32; LANES]; 4], acc: &[[f32; LANES]; 4]) {
    for (o, a) in out.iter_mut().zip(acc) {
        for (x, y) in o.iter_mut().zip(a) {
            *x += *y;
        }
    }
}

/// Newtonian point masses: a -= m r/r³, φ -= m/r (G applied by the caller).
#[inline(always)]
fn eval_far(t: [f32; 3], l: &[Vec<f32>; 4], out: &mut [[f32; LANES]; 4]) {
    // Local accumulators stay in registers; the caller's array would be a
    // loop-carried dependency through memory.
    let mut acc = [[0.0f32; LANES]; 4];
    let n = l[0].len();
    for s in (0..n).step_by(LANES) {
        let (x, y, z, m) = (
            &l[0][s..s + LANES],
            &l[1][s..s + LANES],
            &l[2][s..s + LANES],
            &l[3][s..s + LANES],
        );
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = 1.0 / r2.sqrt();
            let mr = m[j] * rinv;
            let mr3 = mr * rinv * rinv;
            acc[0][j] -= mr3 * dx;
            acc[1][j] -= mr3 * dy;
            acc[2][j] -= mr3 * dz;
            acc[3][j] -= mr;
        }
    }
    merge(out, &acc);
}

/// Spline-softened point masses; a source at zero distance (the target) is skipped.
#[inline(always)]
fn eval_near(t: [f32; 3], l: &[Vec<f32>; 4], h: f32, out: &mut [[f32; LANES]; 4]) {
    let mut acc = [[0.0f32; LANES]; 4];
    let n = l[0].len();
    let hinv = 1.0 / h;
    for s in (0..n).step_by(LANES) {
        let (x, y, z, m) = (
            &l[0][s..s + LANES],
            &l[1][s..s + LANES],
            &l[2][s..s + LANES],
            &l[3][s..s + LANES],
        );
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let valid = r2 > 0.0;
            let r2 = if valid { r2 } else { 1.0 };
            let mj = if valid { m[j] } else { 0.0 };
            let (g, p) = spline_factors_f32(r2, h, hinv);
            acc[0][j] -= mj * g * dx;
            acc[1][j] -= mj * g * dy;
            acc[2][j] -= mj * g * dz;
            acc[3][j] -= mj * p;
        }
    }
    merge(out, &acc);
}

/// Cells: monopole plus quadrupole of eq. 3.10 and its gradient.
#[inline(always)]
fn eval_cells(t: [f32; 3], c: &[Vec<f32>; 10], out: &mut [[f32; LANES]; 4]) {
    let mut acc = [[0.0f32; LANES]; 4];
    let n = c[0].len();
    for s in (0..n).step_by(LANES) {
        let sl = |i: usize| &c[i][s..s + LANES];
        let (x, y, z, m) = (sl(0), sl(1), sl(2), sl(3));
        let (qxx, qyy, qzz, qxy, qxz, qyz) = (sl(4), sl(5), sl(6), sl(7), sl(8), sl(9));
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = 1.0 / r2.sqrt();
            let rinv2 = rinv * rinv;
            let rinv3 = rinv * rinv2;
            let rinv5 = rinv3 * rinv2;
            let qx = qxx[j] * dx + qxy[j] * dy + qxz[j] * dz;
            let qy = qxy[j] * dx + qyy[j] * dy + qyz[j] * dz;
            let qz = qxz[j] * dx + qyz[j] * dy + qzz[j] * dz;
            let rqr = dx * qx + dy * qy + dz * qz;
            let radial = -m[j] * rinv3 - 2.5 * rqr * rinv5 * rinv2;
            acc[0][j] += radial * dx + qx * rinv5;
            acc[1][j] += radial * dy + qy * rinv5;
            acc[2][j] += radial * dz + qz * rinv5;
            acc[3][j] -= m[j] * rinv + 0.5 * rqr * rinv5;
        }
    }
    merge(out, &acc);
}

/// Single-threaded split of a full tree-gravity pass into list building and list
/// evaluation: returns (walk seconds, evaluation seconds, interactions).
#[doc(hidden)]
pub fn profile_split(tree: &Tree, opening: Opening, support_h: f64) -> (f64, f64, u64) {
    let mut lists = Lists::default();
    let inactive = vec![false; tree.len()];
    let mut out = vec![[0.0f64; 4]; 4096];
    let (mut tw, mut te, mut ni) = (0.0, 0.0, 0u64);
    for &g in &tree.groups {
        let node = &tree.nodes[g as usize];
        let t0 = std::time::Instant::now();
        let s = walk_group_lists_only(tree, &inactive, g, opening, support_h, &mut lists);
        let t1 = std::time::Instant::now();
        let centre = 0.5 * (node.lo + node.hi);
        let _ftz = FlushDenormals::new();
        for k in node.first as usize..(node.first + node.count) as usize {
            let t = tree.pos[k] - centre;
            let r = eval_target(
                [t.x as f32, t.y as f32, t.z as f32],
                &lists,
                support_h as f32,
            );
            out[(k - node.first as usize) % 4096] = r;
        }
        te += t1.elapsed().as_secs_f64();
        tw += (t1 - t0).as_secs_f64();
        ni += s * node.count as u64;
    }
    std::hint::black_box(&out);
    (tw, te, ni)
}

fn walk_group_lists_only(
    tree: &Tree,
    inactive: &[bool],
    g: u32,
    opening: Opening,
    h: f64,
    lists: &mut Lists,
) -> u64 {
    let mut out = vec![[0.0f64; 4]; tree.nodes[g as usize].count as usize];
    // Evaluate no target: an all-inactive mask.
    walk_group(tree, g, opening, h, Some(inactive), None, lists, &mut out);
    (lists.cells[0].len() + lists.near[0].len() + lists.far[0].len()) as u64
}
