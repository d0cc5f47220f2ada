//! The portable kernels: 16 f32 lanes per list, 1/√ by square root and
//! division, the summation order fixed (element s + j into lane j).

use crate::core::gravity::lists::{Lists, LANES};
use crate::core::gravity::softening::{spline_factors_f32, spline_hessian_factors_f32};

/// The portable kernels compiled for AVX2 (the compiler vectorises the lanes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn eval_target_avx2_portable(t: [f32; 3], lists: &[&Lists], h: f32) -> [f64; 4] {
    eval_target_generic(t, lists, h)
}

#[inline(always)]
pub(crate) fn eval_target_generic(t: [f32; 3], lists: &[&Lists], h: f32) -> [f64; 4] {
    let mut acc = [[0.0f32; LANES]; 4];
    for l in lists {
        eval_far(t, &l.far, &mut acc);
        eval_near(t, &l.near, h, &mut acc);
        eval_cells(t, &l.cells, &mut acc);
        eval_soft(t, &l.soft, h, &mut acc);
    }
    let mut out = [0.0f64; 4];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.iter().map(|&v| v as f64).sum();
    }
    out
}

/// Adds lane accumulators into `out`.
#[inline(always)]
pub(crate) fn merge(out: &mut [[f32; LANES]; 4], acc: &[[f32; LANES]; 4]) {
    for (o, a) in out.iter_mut().zip(acc) {
        for (x, y) in o.iter_mut().zip(a) {
            *x += *y;
        }
    }
}

/// Newtonian point masses: a -= m r/r³, φ -= m/r (G applied by the caller).
#[inline(always)]
pub(crate) fn eval_far(t: [f32; 3], l: &[Vec<f32>; 4], out: &mut [[f32; LANES]; 4]) {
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
pub(crate) fn eval_near(t: [f32; 3], l: &[Vec<f32>; 4], h: f32, out: &mut [[f32; LANES]; 4]) {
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
pub(crate) fn eval_cells(t: [f32; 3], c: &[Vec<f32>; 10], out: &mut [[f32; LANES]; 4]) {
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
            let q = [qxx[j], qyy[j], qzz[j], qxy[j], qxz[j], qyz[j]];
            let (qx, qy, qz, rqr) = quad_apply(q, dx, dy, dz);
            let radial = -m[j] * rinv3 - 2.5 * rqr * rinv5 * rinv2;
            acc[0][j] += radial * dx + qx * rinv5;
            acc[1][j] += radial * dy + qy * rinv5;
            acc[2][j] += radial * dz + qz * rinv5;
            acc[3][j] -= m[j] * rinv + 0.5 * rqr * rinv5;
        }
    }
    merge(out, &acc);
}

/// Q x (components) and x·Q·x, for the quadrupole xx yy zz xy xz yz `q`.
#[inline(always)]
pub(crate) fn quad_apply(q: [f32; 6], dx: f32, dy: f32, dz: f32) -> (f32, f32, f32, f32) {
    let [qxx, qyy, qzz, qxy, qxz, qyz] = q;
    let qx = qxx * dx + qxy * dy + qxz * dz;
    let qy = qxy * dx + qyy * dy + qyz * dz;
    let qz = qxz * dx + qyz * dy + qzz * dz;
    (qx, qy, qz, dx * qx + dy * qy + dz * qz)
}

/// Cells within the softening: the softened kernel's monopole, quadrupole
/// and second-moment terms. With p the potential factor of a unit mass
/// (φ = −m p), g its force factor and p2, p3 its higher radial factors
/// (`spline_hessian_factors`), a cell of traceless quadrupole Q and second
/// moment S = Σ m |d|² gives at offset x
/// φ = −m p − [p2 (x·Q·x) + S (r² p2 − 3 g)] / 6 and
/// a = [−m g + (p3 (x·Q·x) + S (5 p2 + r² p3)) / 6] x + (p2 / 3) Q x;
/// beyond h these are the Newtonian terms of [`eval_cells`] (the S terms vanish).
#[inline(always)]
pub(crate) fn eval_soft(t: [f32; 3], c: &[Vec<f32>; 11], h: f32, out: &mut [[f32; LANES]; 4]) {
    let mut acc = [[0.0f32; LANES]; 4];
    let n = c[0].len();
    let hinv = 1.0 / h;
    for s in (0..n).step_by(LANES) {
        let sl = |i: usize| &c[i][s..s + LANES];
        let (x, y, z, m) = (sl(0), sl(1), sl(2), sl(3));
        let (qxx, qyy, qzz, qxy, qxz, qyz) = (sl(4), sl(5), sl(6), sl(7), sl(8), sl(9));
        let spread = sl(10);
        for j in 0..LANES {
            let dx = t[0] - x[j];
            let dy = t[1] - y[j];
            let dz = t[2] - z[j];
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = 1.0 / r2.sqrt();
            let (g, p) = spline_factors_f32(r2, h, hinv);
            let (p2, p3) = spline_hessian_factors_f32(r2, rinv, h, hinv);
            let q = [qxx[j], qyy[j], qzz[j], qxy[j], qxz[j], qyz[j]];
            let (qx, qy, qz, rqr) = quad_apply(q, dx, dy, dz);
            let sj = spread[j];
            let radial = -m[j] * g + (p3 * rqr + sj * (5.0 * p2 + r2 * p3)) * (1.0 / 6.0);
            let qf = p2 * (1.0 / 3.0);
            acc[0][j] += radial * dx + qf * qx;
            acc[1][j] += radial * dy + qf * qy;
            acc[2][j] += radial * dz + qf * qz;
            acc[3][j] -= m[j] * p + (p2 * rqr + sj * (r2 * p2 - 3.0 * g)) * (1.0 / 6.0);
        }
    }
    merge(out, &acc);
}
