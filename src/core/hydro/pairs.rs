//! The force loop's pair sums four pairs at a time: a target's neighbours
//! are gathered first (their separations and their side of the pair, each
//! neighbour's inputs read from one [`Side`] instead of nine arrays), then
//! summed in four lanes, in AVX2 registers where the CPU has them. The
//! portable path takes the same operations in the same order lane by lane
//! (no FMA, the same selects), so both give the same bits.

use super::kernel::NORM;

/// One particle's inputs of the pair sums (tree order), together so that a
/// pair reads one place.
#[derive(Clone, Copy, Debug, Default)]
pub struct Side {
    /// Velocity [km/s].
    pub v: [f64; 3],
    /// Density [1e10 M☉/kpc³].
    pub rho: f64,
    /// f P / ρ² (the grad-h pressure term) [(km/s)² kpc³ / 1e10 M☉].
    pub term: f64,
    /// 1/h [1/kpc].
    pub inv_h: f64,
    /// Sound speed [km/s].
    pub c: f64,
    /// Balsara factor (1 without the switch).
    pub bal: f64,
    /// Mass [1e10 M☉].
    pub m: f64,
    /// 1, or 0 for a particle decoupled from hydro forces.
    pub on: f64,
}

/// Lanes of the sums.
const LANES: usize = 4;

/// A target's pairs, gathered: separations x_i − x_j [kpc], distances [kpc]
/// and the neighbours' sides, padded to a multiple of [`LANES`] with pairs
/// that add nothing. Held in blocks of [`LANES`] pairs, each block a
/// [`COLS`] × [`LANES`] array (dx, dy, dz, r, then the neighbour's vx, vy,
/// vz, ρ, term, 1/h, c, Balsara, m, on, each for the block's four pairs):
/// a pair's values are written at fixed offsets from one place, and the
/// sums load each quantity of four pairs as one vector.
#[derive(Default)]
pub struct Gathered {
    /// The blocks, one after the other.
    cols: Vec<f64>,
    /// Pairs held.
    len: usize,
    /// Pairs the blocks have room for (a multiple of [`LANES`]).
    cap: usize,
}

/// Quantities per pair in [`Gathered`].
const COLS: usize = 14;

/// Values per block of [`Gathered`].
const BLOCK: usize = COLS * LANES;

/// What a target's pairs sum to.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairSums {
    /// Σ m_j (term_i ∇W_i + term_j ∇W_j + Π_ij ∇W̄) over the coupled pairs (to be
    /// subtracted) [km/s per internal time].
    pub acc: [f64; 3],
    /// Σ m_j (ρ_j − ρ_i) ∇W_i over every pair [1e10 M☉/kpc⁴ × 1e10 M☉/kpc³].
    pub grad_rho: [f64; 3],
    /// Σ m_j Π_ij v_ij·r_ij ∇W̄ over the coupled pairs (the viscous heating).
    pub heat: f64,
    /// The largest c_i + c_j − 3 w_ij over the coupled pairs (0 without any) [km/s].
    pub v_sig_max: f64,
}

impl Gathered {
    /// Forgets the last target's pairs.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Room for twice as many pairs (the blocks keep their places).
    #[cold]
    fn grow(&mut self) {
        self.cap = (2 * self.cap).max(64);
        self.cols.resize(self.cap / LANES * BLOCK, 0.0);
    }

    /// Value `c` (0..[`COLS`]) of pair `k`.
    #[inline(always)]
    fn at(&self, c: usize, k: usize) -> f64 {
        self.cols[k / LANES * BLOCK + c * LANES + k % LANES]
    }

    /// Adds the pair with separation `d` [kpc] at distance `r` [kpc] from neighbour `s`.
    #[inline(always)]
    pub fn push(&mut self, d: [f64; 3], r: f64, s: &Side) {
        if self.len == self.cap {
            self.grow();
        }
        let row = [
            d[0], d[1], d[2], r, s.v[0], s.v[1], s.v[2], s.rho, s.term, s.inv_h, s.c, s.bal, s.m,
            s.on,
        ];
        let n = self.len;
        let at = n / LANES * BLOCK + n % LANES;
        debug_assert!(n < self.cap && at + (COLS - 1) * LANES < self.cols.len());
        // SAFETY: n < cap (grown above) and the blocks hold cap / LANES ×
        // BLOCK values, so the pair's last value, at + (COLS − 1) LANES, is
        // inside them: no bounds check per value.
        unsafe {
            let p = self.cols.as_mut_ptr().add(at);
            for (c, v) in row.into_iter().enumerate() {
                *p.add(c * LANES) = v;
            }
        }
        self.len += 1;
    }

    /// Pads to whole lanes with pairs that add nothing (zero mass, 1/h and
    /// separation; unit distance and density, so nothing divides by zero).
    fn pad(&mut self) {
        while !self.len.is_multiple_of(LANES) {
            let none = Side {
                rho: 1.0,
                ..Side::default()
            };
            self.push([0.0; 3], 1.0, &none);
        }
    }

    /// The sums of target `me` over the gathered pairs, with viscosity
    /// coefficient `alpha` and the Balsara switch when `balsara`.
    pub fn sums(&mut self, me: &Side, alpha: f64, balsara: bool) -> PairSums {
        self.pad();
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { sums_avx2(self, me, alpha, balsara) };
        }
        sums_portable(self, me, alpha, balsara)
    }
}

/// The four lanes' partial sums joined in a fixed order.
fn join(lanes: &[[f64; LANES]; 8]) -> PairSums {
    let add = |l: &[f64; LANES]| (l[0] + l[1]) + (l[2] + l[3]);
    let max = |l: &[f64; LANES]| l[0].max(l[1]).max(l[2].max(l[3]));
    PairSums {
        acc: [add(&lanes[0]), add(&lanes[1]), add(&lanes[2])],
        grad_rho: [add(&lanes[3]), add(&lanes[4]), add(&lanes[5])],
        heat: add(&lanes[6]),
        v_sig_max: max(&lanes[7]),
    }
}

/// The sums lane by lane: the operations of [`sums_avx2`], in its order.
fn sums_portable(pairs: &Gathered, me: &Side, alpha: f64, balsara: bool) -> PairSums {
    let mut lanes = [[0.0; LANES]; 8];
    // ∂W/∂r / r; its select max(1 − u, 0) is the AVX2 path's blend.
    let dw = super::kernel::dw_dr_over_r;
    for k in 0..pairs.len {
        let [dx, dy, dz, r, vx, vy, vz, rho, term, inv_h, c, bal, m, on]: [f64; COLS] =
            std::array::from_fn(|q| pairs.at(q, k));
        let l = k % LANES;
        let inv_r = 1.0 / r;
        let dwi = dw(r, inv_r, me.inv_h);
        let g = m * (rho - me.rho) * dwi;
        lanes[3][l] += dx * g;
        lanes[4][l] += dy * g;
        lanes[5][l] += dz * g;
        let dwj = dw(r, inv_r, inv_h);
        let vr = (me.v[0] - vx) * dx + (me.v[1] - vy) * dy + (me.v[2] - vz) * dz;
        // Zero for receding pairs, by a select: in a shock front
        // approaching and receding pairs mix, which a branch mispredicts.
        let w = vr * inv_r;
        let w = if w < 0.0 { w } else { 0.0 };
        let v_sig = me.c + c - 3.0 * w;
        let on_ij = me.on * on;
        let s = v_sig * on_ij;
        lanes[7][l] = if lanes[7][l] > s { lanes[7][l] } else { s };
        let f = if balsara { 0.5 * (me.bal + bal) } else { 1.0 };
        let pi = -alpha * v_sig * w / (me.rho + rho) * f;
        let dw_mean = 0.5 * (dwi + dwj);
        let mm = m * on_ij;
        let a = mm * (me.term * dwi + term * dwj + pi * dw_mean);
        lanes[0][l] += dx * a;
        lanes[1][l] += dy * a;
        lanes[2][l] += dz * a;
        lanes[6][l] += mm * pi * vr * dw_mean;
    }
    join(&lanes)
}

/// The sums in AVX2 registers, four pairs at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sums_avx2(pairs: &Gathered, me: &Side, alpha: f64, balsara: bool) -> PairSums {
    use std::arch::x86_64::*;
    // The quantities' places in a block.
    let [dx, dy, dz, r, vx, vy, vz, rho, term, inv_h, c, bal, m, on]: [usize; COLS] =
        std::array::from_fn(|q| q * LANES);
    let set = |x: f64| _mm256_set1_pd(x);
    let (zero, half) = (_mm256_setzero_pd(), set(0.5));
    let (norm, m12, c18, m6) = (set(NORM), set(-12.0), set(18.0), set(-6.0));
    let one = set(1.0);
    let dw = |r: __m256d, inv_r: __m256d, inv_h: __m256d| {
        let u = _mm256_mul_pd(r, inv_h);
        let h2 = _mm256_mul_pd(inv_h, inv_h);
        let h4 = _mm256_mul_pd(h2, h2);
        let v = _mm256_sub_pd(one, u);
        let v = _mm256_blendv_pd(zero, v, _mm256_cmp_pd::<_CMP_GT_OQ>(v, zero));
        let inner = _mm256_mul_pd(
            _mm256_mul_pd(_mm256_mul_pd(norm, h4), inv_h),
            _mm256_add_pd(m12, _mm256_mul_pd(c18, u)),
        );
        let outer = _mm256_mul_pd(
            _mm256_mul_pd(
                _mm256_mul_pd(norm, h4),
                _mm256_mul_pd(_mm256_mul_pd(m6, v), v),
            ),
            inv_r,
        );
        _mm256_blendv_pd(outer, inner, _mm256_cmp_pd::<_CMP_LT_OQ>(u, half))
    };
    let (inv_hi, rhoi, termi) = (set(me.inv_h), set(me.rho), set(me.term));
    let (vix, viy, viz) = (set(me.v[0]), set(me.v[1]), set(me.v[2]));
    let (ci, oni, bali) = (set(me.c), set(me.on), set(me.bal));
    let (m_alpha, three) = (set(-alpha), set(3.0));
    let mut acc = [zero; 8];
    // The pairs fill whole blocks (padded).
    let (n, cols) = (pairs.len, &pairs.cols);
    debug_assert!(n.is_multiple_of(LANES) && n / LANES * BLOCK <= cols.len());
    let ld = |q: usize, b: usize| _mm256_loadu_pd(cols.as_ptr().add(b + q));
    for k in (0..n / LANES).map(|b| b * BLOCK) {
        let (dxk, dyk, dzk, rk) = (ld(dx, k), ld(dy, k), ld(dz, k), ld(r, k));
        let (mk, rhok) = (ld(m, k), ld(rho, k));
        let inv_r = _mm256_div_pd(one, rk);
        let dwi = dw(rk, inv_r, inv_hi);
        let g = _mm256_mul_pd(_mm256_mul_pd(mk, _mm256_sub_pd(rhok, rhoi)), dwi);
        acc[3] = _mm256_add_pd(acc[3], _mm256_mul_pd(dxk, g));
        acc[4] = _mm256_add_pd(acc[4], _mm256_mul_pd(dyk, g));
        acc[5] = _mm256_add_pd(acc[5], _mm256_mul_pd(dzk, g));
        let dwj = dw(rk, inv_r, ld(inv_h, k));
        let vr = _mm256_add_pd(
            _mm256_add_pd(
                _mm256_mul_pd(_mm256_sub_pd(vix, ld(vx, k)), dxk),
                _mm256_mul_pd(_mm256_sub_pd(viy, ld(vy, k)), dyk),
            ),
            _mm256_mul_pd(_mm256_sub_pd(viz, ld(vz, k)), dzk),
        );
        let w = _mm256_mul_pd(vr, inv_r);
        let w = _mm256_blendv_pd(zero, w, _mm256_cmp_pd::<_CMP_LT_OQ>(w, zero));
        let v_sig = _mm256_sub_pd(_mm256_add_pd(ci, ld(c, k)), _mm256_mul_pd(three, w));
        let on_ij = _mm256_mul_pd(oni, ld(on, k));
        let s = _mm256_mul_pd(v_sig, on_ij);
        acc[7] = _mm256_blendv_pd(s, acc[7], _mm256_cmp_pd::<_CMP_GT_OQ>(acc[7], s));
        let f = if balsara {
            _mm256_mul_pd(half, _mm256_add_pd(bali, ld(bal, k)))
        } else {
            one
        };
        let pi = _mm256_mul_pd(
            _mm256_div_pd(
                _mm256_mul_pd(_mm256_mul_pd(m_alpha, v_sig), w),
                _mm256_add_pd(rhoi, rhok),
            ),
            f,
        );
        let dw_mean = _mm256_mul_pd(half, _mm256_add_pd(dwi, dwj));
        let mm = _mm256_mul_pd(mk, on_ij);
        let a = _mm256_mul_pd(
            mm,
            _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(termi, dwi), _mm256_mul_pd(ld(term, k), dwj)),
                _mm256_mul_pd(pi, dw_mean),
            ),
        );
        acc[0] = _mm256_add_pd(acc[0], _mm256_mul_pd(dxk, a));
        acc[1] = _mm256_add_pd(acc[1], _mm256_mul_pd(dyk, a));
        acc[2] = _mm256_add_pd(acc[2], _mm256_mul_pd(dzk, a));
        acc[6] = _mm256_add_pd(
            acc[6],
            _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(mm, pi), vr), dw_mean),
        );
    }
    let mut lanes = [[0.0; LANES]; 8];
    for (l, a) in lanes.iter_mut().zip(acc) {
        _mm256_storeu_pd(l.as_mut_ptr(), a);
    }
    join(&lanes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_side(rng: &mut impl Rng) -> Side {
        Side {
            v: [
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
            ],
            rho: rng.random_range(0.1..10.0),
            term: rng.random_range(0.0..5.0),
            inv_h: rng.random_range(1.0..3.0),
            c: rng.random_range(1.0..30.0),
            bal: rng.random_range(0.0..1.0),
            m: rng.random_range(0.5..2.0),
            on: if rng.random_bool(0.9) { 1.0 } else { 0.0 },
        }
    }

    /// Both paths give the same bits, and the sums those of a plain pair
    /// loop written from the formulas (to round-off).
    #[test]
    fn the_lanes_sum_what_a_pair_loop_sums() {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(7);
        let mut g = Gathered::default();
        for case in 0..200 {
            let me = random_side(&mut rng);
            let n = rng.random_range(0..90);
            g.clear();
            let mut pairs = vec![];
            for _ in 0..n {
                let s = random_side(&mut rng);
                let d: [f64; 3] = [
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                ];
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                g.push(d, r, &s);
                pairs.push((d, r, s));
            }
            let balsara = case % 2 == 0;
            let simd = g.sums(&me, 0.8, balsara);
            let portable = sums_portable(&g, &me, 0.8, balsara);
            assert_eq!(format!("{simd:?}"), format!("{portable:?}"));
            let mut want = PairSums::default();
            for (d, r, s) in pairs {
                let dwi = super::super::kernel::dw_dr_over_r(r, 1.0 / r, me.inv_h);
                let dwj = super::super::kernel::dw_dr_over_r(r, 1.0 / r, s.inv_h);
                for (g, d) in want.grad_rho.iter_mut().zip(d) {
                    *g += d * s.m * (s.rho - me.rho) * dwi;
                }
                if me.on * s.on == 0.0 {
                    continue;
                }
                let vr: f64 = (0..3).map(|a| (me.v[a] - s.v[a]) * d[a]).sum();
                let w = (vr * (1.0 / r)).min(0.0);
                let v_sig = me.c + s.c - 3.0 * w;
                want.v_sig_max = want.v_sig_max.max(v_sig);
                let f = if balsara { 0.5 * (me.bal + s.bal) } else { 1.0 };
                let pi = -0.8 * v_sig * w / (me.rho + s.rho) * f;
                let dw_mean = 0.5 * (dwi + dwj);
                for (a, d) in want.acc.iter_mut().zip(d) {
                    *a += d * s.m * (me.term * dwi + s.term * dwj + pi * dw_mean);
                }
                want.heat += s.m * pi * vr * dw_mean;
            }
            let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-12 * scale.max(1e-300);
            let scale_acc = want.acc.iter().map(|x| x.abs()).fold(1.0, f64::max);
            let scale_grad = want.grad_rho.iter().map(|x| x.abs()).fold(1.0, f64::max);
            for a in 0..3 {
                assert!(
                    close(simd.acc[a], want.acc[a], scale_acc),
                    "{case}: {simd:?} {want:?}"
                );
                assert!(
                    close(simd.grad_rho[a], want.grad_rho[a], scale_grad),
                    "{case}"
                );
            }
            assert!(
                close(simd.heat, want.heat, want.heat.abs().max(1.0)),
                "{case}"
            );
            assert_eq!(simd.v_sig_max, want.v_sig_max, "{case}");
        }
    }
}
