//! The far-particle and cell kernels in AVX2 + FMA: the same lanes and the
//! same summation order as the portable ones (element s + j into lane j), with
//! 1/√r² from the hardware estimate refined by one Newton step (relative
//! error ~1e-7, at f32 precision) instead of a square root and a division,
//! which cost ten times more cycles per lane on these cores.

use crate::core::gravity::lists::{Lists, LANES};
use std::arch::x86_64::*;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn eval_target_avx2<const POT: bool>(
    t: [f32; 3],
    lists: &[&Lists],
    h: f32,
) -> [f64; 4] {
    let mut acc = [[0.0f32; LANES]; 4];
    // The lists are padded to a multiple of LANES, as the kernels read them.
    // Empty lists skipped (the shared list has cells only): no zero lanes merged.
    for l in lists {
        if !l.far[0].is_empty() {
            eval_far::<POT>(t, &l.far, &mut acc);
        }
        if !l.near[0].is_empty() {
            eval_near::<POT>(t, &l.near, h, &mut acc);
        }
        if !l.cells[0].is_empty() {
            eval_cells::<POT>(t, &l.cells, &mut acc);
        }
        if !l.soft[0].is_empty() {
            eval_soft::<POT>(t, &l.soft, h, &mut acc);
        }
    }
    let mut out = [0.0f64; 4];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.iter().map(|&v| v as f64).sum();
    }
    out
}

/// 1/√x to f32 precision: rsqrt estimate (12 bits) and one Newton step
/// (also the gravity bench's direct-sum ceiling).
#[inline(always)]
pub(crate) unsafe fn rsqrt(x: __m256) -> __m256 {
    let y = _mm256_rsqrt_ps(x);
    let xyy = _mm256_mul_ps(_mm256_mul_ps(x, y), y);
    // y (3 − x y²) / 2
    _mm256_mul_ps(
        _mm256_mul_ps(_mm256_set1_ps(0.5), y),
        _mm256_sub_ps(_mm256_set1_ps(3.0), xyy),
    )
}

#[inline(always)]
pub(crate) unsafe fn load(v: &[f32], at: usize) -> __m256 {
    debug_assert!(at + 8 <= v.len());
    _mm256_loadu_ps(v.as_ptr().add(at))
}

/// The target's coordinates in all 8 lanes.
#[inline(always)]
pub(crate) unsafe fn splat(t: [f32; 3]) -> [__m256; 3] {
    [
        _mm256_set1_ps(t[0]),
        _mm256_set1_ps(t[1]),
        _mm256_set1_ps(t[2]),
    ]
}

/// Target minus entries o..o + 8 of a list (x, y, z first) and its square.
#[inline(always)]
pub(crate) unsafe fn separation(
    t: &[__m256; 3],
    l: &[Vec<f32>],
    o: usize,
) -> (__m256, __m256, __m256, __m256) {
    let dx = _mm256_sub_ps(t[0], load(&l[0], o));
    let dy = _mm256_sub_ps(t[1], load(&l[1], o));
    let dz = _mm256_sub_ps(t[2], load(&l[2], o));
    let r2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
    (dx, dy, dz, r2)
}

/// Adds two halves of lane accumulators into `out`.
#[inline(always)]
pub(crate) unsafe fn merge(out: &mut [[f32; LANES]; 4], acc: &[[__m256; 2]; 4]) {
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
pub(crate) unsafe fn eval_far<const POT: bool>(
    t: [f32; 3],
    l: &[Vec<f32>; 4],
    out: &mut [[f32; LANES]; 4],
) {
    let t = splat(t);
    let mut acc = [[_mm256_setzero_ps(); 2]; 4];
    let n = l[0].len();
    // One half of the 16 lanes at a time, the same sums in each: four
    // accumulators live rather than eight, no spills to the stack.
    for part in 0..2 {
        let mut a = [_mm256_setzero_ps(); 4];
        for o in (8 * part..n).step_by(LANES) {
            let (dx, dy, dz, r2) = separation(&t, l, o);
            let m = load(&l[3], o);
            let rinv = rsqrt(r2);
            let mr = _mm256_mul_ps(m, rinv);
            let mr3 = _mm256_mul_ps(_mm256_mul_ps(mr, rinv), rinv);
            a[0] = _mm256_fnmadd_ps(mr3, dx, a[0]);
            a[1] = _mm256_fnmadd_ps(mr3, dy, a[1]);
            a[2] = _mm256_fnmadd_ps(mr3, dz, a[2]);
            if POT {
                a[3] = _mm256_sub_ps(a[3], mr);
            }
        }
        for (acc, a) in acc.iter_mut().zip(a) {
            acc[part] = a;
        }
    }
    merge(out, &acc);
}

/// The spline's constants at support h, for [`Spline::factors`].
pub(crate) struct Spline {
    pub(crate) h: __m256,
    pub(crate) hinv: __m256,
    pub(crate) h3: __m256,
    pub(crate) h3inv: __m256,
}

impl Spline {
    #[target_feature(enable = "avx2,fma")]
    pub(crate) unsafe fn new(h: f32) -> Self {
        Self {
            h: _mm256_set1_ps(h),
            hinv: _mm256_set1_ps(1.0 / h),
            h3: _mm256_set1_ps(h * h * h),
            h3inv: _mm256_set1_ps(1.0 / (h * h * h)),
        }
    }

    /// The force and potential factors (g, p) of a unit mass at
    /// u = r/h (`rinv` = 1/r, `rinv3` = 1/r³), the spline's three pieces
    /// blended by mask (Newtonian from u = 1).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(crate) unsafe fn factors(
        &self,
        u: __m256,
        rinv: __m256,
        rinv3: __m256,
    ) -> (__m256, __m256) {
        let c = |v: f32| _mm256_set1_ps(v);
        let u2 = _mm256_mul_ps(u, u);
        // The two inner pieces share their factors 1/h³ and 1/h, applied
        // once after the blend (the same products, so the same bits).
        // u < 1/2
        let g_in = _mm256_fmadd_ps(
            u2,
            _mm256_fmsub_ps(c(32.0), u, c(192.0 / 5.0)),
            c(32.0 / 3.0),
        );
        let p_in = _mm256_fnmadd_ps(
            u2,
            _mm256_fmadd_ps(
                u2,
                _mm256_fmsub_ps(c(32.0 / 5.0), u, c(48.0 / 5.0)),
                c(16.0 / 3.0),
            ),
            c(14.0 / 5.0),
        );
        // 1/2 <= u < 1
        let poly_g = _mm256_fmadd_ps(
            u,
            _mm256_fmadd_ps(
                u,
                _mm256_fmadd_ps(u, c(-32.0 / 3.0), c(192.0 / 5.0)),
                c(-48.0),
            ),
            c(64.0 / 3.0),
        );
        let g_mid = _mm256_fnmadd_ps(c(1.0 / 15.0), _mm256_mul_ps(rinv3, self.h3), poly_g);
        // −(u² (…) + (r⁻¹h/15 − 16/5)), negated exactly by the signs of
        // the fused operations (round to nearest is symmetric): times
        // 1/h it is the −1/h × (…) of the piece.
        let minus_poly_p = _mm256_fnmadd_ps(
            u2,
            _mm256_fmadd_ps(
                u,
                _mm256_fmadd_ps(
                    u,
                    _mm256_fmadd_ps(u, c(-32.0 / 15.0), c(48.0 / 5.0)),
                    c(-16.0),
                ),
                c(32.0 / 3.0),
            ),
            _mm256_fnmadd_ps(c(1.0 / 15.0), _mm256_mul_ps(rinv, self.h), c(16.0 / 5.0)),
        );
        let inner = _mm256_cmp_ps::<_CMP_LT_OQ>(u, c(0.5));
        let within = _mm256_cmp_ps::<_CMP_LT_OQ>(u, c(1.0));
        let g_soft = _mm256_mul_ps(self.h3inv, _mm256_blendv_ps(g_mid, g_in, inner));
        let p_soft = _mm256_mul_ps(self.hinv, _mm256_blendv_ps(minus_poly_p, p_in, inner));
        let g = _mm256_blendv_ps(rinv3, g_soft, within);
        let p = _mm256_blendv_ps(rinv, p_soft, within);
        (g, p)
    }
}

/// Spline-softened point masses (eq. 3.13, the branches of
/// `spline_factors_f32` blended by mask); a source at zero distance (the
/// target itself) is skipped.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn eval_near<const POT: bool>(
    t: [f32; 3],
    l: &[Vec<f32>; 4],
    h: f32,
    out: &mut [[f32; LANES]; 4],
) {
    let t = splat(t);
    let c = |v: f32| _mm256_set1_ps(v);
    let spline = Spline::new(h);
    let (one, zero) = (c(1.0), _mm256_setzero_ps());
    let hinv = spline.hinv;
    // Beyond this r² every lane's u = r/h (from the rsqrt estimate, relative
    // error < 1e-6) is ≥ 1, so the blend below would pick the Newtonian
    // factors: eight such sources take them directly, with the same bits.
    let outside2 = c(h * h * (1.0 + 1.0e-5));
    let tiny = c(f32::MIN_POSITIVE);
    let mut acc = [[_mm256_setzero_ps(); 2]; 4];
    let n = l[0].len();
    // One half of the 16 lanes at a time, the same sums in each: four
    // accumulators live rather than eight, no spills to the stack.
    for part in 0..2 {
        let mut a = [_mm256_setzero_ps(); 4];
        for o in (8 * part..n).step_by(LANES) {
            let (dx, dy, dz, r2) = separation(&t, l, o);
            if _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(r2, outside2)) == 0xff {
                let m = load(&l[3], o);
                let rinv = rsqrt(r2);
                let rinv3 = _mm256_mul_ps(_mm256_mul_ps(rinv, rinv), rinv);
                let mg = _mm256_mul_ps(m, rinv3);
                a[0] = _mm256_fnmadd_ps(mg, dx, a[0]);
                a[1] = _mm256_fnmadd_ps(mg, dy, a[1]);
                a[2] = _mm256_fnmadd_ps(mg, dz, a[2]);
                if POT {
                    a[3] = _mm256_fnmadd_ps(m, rinv, a[3]);
                }
                continue;
            }
            // A source at zero distance has zero separation: without φ
            // a finite factor times it adds +0 to sums that start at +0
            // and never become −0, so a floor on r² skips it (the inner
            // piece's factor is finite there; the others, infinite, are
            // blended away). With φ its mass is masked.
            let (r2, m) = if POT {
                let valid = _mm256_cmp_ps::<_CMP_GT_OQ>(r2, zero);
                (
                    _mm256_blendv_ps(one, r2, valid),
                    _mm256_and_ps(load(&l[3], o), valid),
                )
            } else {
                (_mm256_max_ps(r2, tiny), load(&l[3], o))
            };
            let rinv = rsqrt(r2);
            let u = _mm256_mul_ps(_mm256_mul_ps(r2, rinv), hinv);
            let rinv3 = _mm256_mul_ps(_mm256_mul_ps(rinv, rinv), rinv);
            let (g, p) = spline.factors(u, rinv, rinv3);
            let mg = _mm256_mul_ps(m, g);
            a[0] = _mm256_fnmadd_ps(mg, dx, a[0]);
            a[1] = _mm256_fnmadd_ps(mg, dy, a[1]);
            a[2] = _mm256_fnmadd_ps(mg, dz, a[2]);
            if POT {
                a[3] = _mm256_fnmadd_ps(m, p, a[3]);
            }
        }
        for (acc, a) in acc.iter_mut().zip(a) {
            acc[part] = a;
        }
    }
    merge(out, &acc);
}

/// Q x (components) and x·Q·x for the cells at `o` of a cell list
/// (columns 4..10 the quadrupole xx yy zz xy xz yz).
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn quad_apply(
    c: &[Vec<f32>],
    o: usize,
    dx: __m256,
    dy: __m256,
    dz: __m256,
) -> (__m256, __m256, __m256, __m256) {
    let (qxx, qyy, qzz) = (load(&c[4], o), load(&c[5], o), load(&c[6], o));
    let (qxy, qxz, qyz) = (load(&c[7], o), load(&c[8], o), load(&c[9], o));
    let qx = _mm256_fmadd_ps(qxz, dz, _mm256_fmadd_ps(qxy, dy, _mm256_mul_ps(qxx, dx)));
    let qy = _mm256_fmadd_ps(qyz, dz, _mm256_fmadd_ps(qyy, dy, _mm256_mul_ps(qxy, dx)));
    let qz = _mm256_fmadd_ps(qzz, dz, _mm256_fmadd_ps(qyz, dy, _mm256_mul_ps(qxz, dx)));
    let rqr = _mm256_fmadd_ps(dz, qz, _mm256_fmadd_ps(dy, qy, _mm256_mul_ps(dx, qx)));
    (qx, qy, qz, rqr)
}

/// acc += radial · x + f · (Q x), per component.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn add_radial_and_quad(
    acc: &mut [__m256; 4],
    radial: __m256,
    x: [__m256; 3],
    f: __m256,
    qx: [__m256; 3],
) {
    for c in 0..3 {
        acc[c] = _mm256_add_ps(
            acc[c],
            _mm256_fmadd_ps(radial, x[c], _mm256_mul_ps(qx[c], f)),
        );
    }
}

/// Cells: monopole plus quadrupole of eq. 3.10 and its gradient.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn eval_cells<const POT: bool>(
    t: [f32; 3],
    c: &[Vec<f32>; 10],
    out: &mut [[f32; LANES]; 4],
) {
    let t = splat(t);
    let mut acc = [[_mm256_setzero_ps(); 2]; 4];
    let n = c[0].len();
    // One half of the 16 lanes at a time, the same sums in each: four
    // accumulators live rather than eight, no spills to the stack.
    for part in 0..2 {
        let mut a = [_mm256_setzero_ps(); 4];
        for o in (8 * part..n).step_by(LANES) {
            let (dx, dy, dz, r2) = separation(&t, c, o);
            let m = load(&c[3], o);
            let rinv = rsqrt(r2);
            let rinv2 = _mm256_mul_ps(rinv, rinv);
            let rinv3 = _mm256_mul_ps(rinv, rinv2);
            let rinv5 = _mm256_mul_ps(rinv3, rinv2);
            let (qx, qy, qz, rqr) = quad_apply(c, o, dx, dy, dz);
            // radial = −m/r³ − 5/2 (r·Q·r)/r⁷
            let radial = _mm256_fnmadd_ps(
                _mm256_mul_ps(_mm256_set1_ps(2.5), rqr),
                _mm256_mul_ps(rinv5, rinv2),
                _mm256_sub_ps(_mm256_setzero_ps(), _mm256_mul_ps(m, rinv3)),
            );
            add_radial_and_quad(&mut a, radial, [dx, dy, dz], rinv5, [qx, qy, qz]);
            // φ −= m/r + (r·Q·r)/(2 r⁵)
            let phi = _mm256_fmadd_ps(
                _mm256_mul_ps(_mm256_set1_ps(0.5), rqr),
                rinv5,
                _mm256_mul_ps(m, rinv),
            );
            if POT {
                a[3] = _mm256_sub_ps(a[3], phi);
            }
        }
        for (acc, a) in acc.iter_mut().zip(a) {
            acc[part] = a;
        }
    }
    merge(out, &acc);
}

/// Cells within the softening: the terms of the portable `eval_soft`,
/// the spline's pieces blended by mask.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn eval_soft<const POT: bool>(
    t: [f32; 3],
    c: &[Vec<f32>; 11],
    h: f32,
    out: &mut [[f32; LANES]; 4],
) {
    let t = splat(t);
    let k = |v: f32| _mm256_set1_ps(v);
    let spline = Spline::new(h);
    let (hv, hinv) = (spline.h, spline.hinv);
    let h5inv = k(1.0 / (h * h * h * h * h));
    let h7inv = k(1.0 / (h * h * h * h * h * h * h));
    let (half, one) = (k(0.5), k(1.0));
    let mut acc = [[_mm256_setzero_ps(); 2]; 4];
    let n = c[0].len();
    // One half of the 16 lanes at a time, the same sums in each: four
    // accumulators live rather than eight, no spills to the stack.
    for part in 0..2 {
        let mut a = [_mm256_setzero_ps(); 4];
        for o in (8 * part..n).step_by(LANES) {
            let (dx, dy, dz, r2) = separation(&t, c, o);
            let m = load(&c[3], o);
            let rinv = rsqrt(r2);
            let rinv2 = _mm256_mul_ps(rinv, rinv);
            let rinv3 = _mm256_mul_ps(rinv2, rinv);
            let rinv5 = _mm256_mul_ps(rinv3, rinv2);
            let u = _mm256_mul_ps(_mm256_mul_ps(r2, rinv), hinv);
            let ui = _mm256_mul_ps(hv, rinv);
            let ui2 = _mm256_mul_ps(ui, ui);
            let ui3 = _mm256_mul_ps(ui2, ui);
            let ui5 = _mm256_mul_ps(ui3, ui2);
            let (g, p) = spline.factors(u, rinv, rinv3);
            // p2, p3 (`spline_hessian_factors`).
            let p2_in = _mm256_mul_ps(h5inv, _mm256_fnmadd_ps(k(96.0), u, k(384.0 / 5.0)));
            let p3_in = _mm256_mul_ps(_mm256_mul_ps(k(-96.0), h7inv), ui);
            let p2_mid = _mm256_mul_ps(
                h5inv,
                _mm256_fnmadd_ps(
                    k(0.2),
                    ui5,
                    _mm256_fmadd_ps(k(32.0), u, _mm256_fmsub_ps(k(48.0), ui, k(384.0 / 5.0))),
                ),
            );
            let p3_mid = _mm256_mul_ps(
                h7inv,
                _mm256_fmadd_ps(
                    ui5,
                    ui2,
                    _mm256_fmsub_ps(k(32.0), ui, _mm256_mul_ps(k(48.0), ui3)),
                ),
            );
            let p2_out = _mm256_mul_ps(k(3.0), rinv5);
            let p3_out = _mm256_mul_ps(k(-15.0), _mm256_mul_ps(rinv5, rinv2));
            let inner = _mm256_cmp_ps::<_CMP_LT_OQ>(u, half);
            let within = _mm256_cmp_ps::<_CMP_LT_OQ>(u, one);
            let pick = |o: __m256, m: __m256, i: __m256| {
                _mm256_blendv_ps(o, _mm256_blendv_ps(m, i, inner), within)
            };
            let p2 = pick(p2_out, p2_mid, p2_in);
            let p3 = pick(p3_out, p3_mid, p3_in);
            let sp = load(&c[10], o);
            let (qx, qy, qz, rqr) = quad_apply(c, o, dx, dy, dz);
            let sixth = k(1.0 / 6.0);
            // radial = −m g + (p3 rqr + S (5 p2 + r² p3)) / 6
            let s_r = _mm256_mul_ps(sp, _mm256_fmadd_ps(r2, p3, _mm256_mul_ps(k(5.0), p2)));
            let radial = _mm256_fmsub_ps(_mm256_fmadd_ps(p3, rqr, s_r), sixth, _mm256_mul_ps(m, g));
            let qf = _mm256_mul_ps(p2, k(1.0 / 3.0));
            add_radial_and_quad(&mut a, radial, [dx, dy, dz], qf, [qx, qy, qz]);
            // φ −= m p + (p2 rqr + S (r² p2 − 3 g)) / 6
            let s_p = _mm256_mul_ps(sp, _mm256_fmsub_ps(r2, p2, _mm256_mul_ps(k(3.0), g)));
            let phi = _mm256_fmadd_ps(_mm256_fmadd_ps(p2, rqr, s_p), sixth, _mm256_mul_ps(m, p));
            if POT {
                a[3] = _mm256_sub_ps(a[3], phi);
            }
        }
        for (acc, a) in acc.iter_mut().zip(a) {
            acc[part] = a;
        }
    }
    merge(out, &acc);
}
