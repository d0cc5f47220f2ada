//! A local (Taylor) expansion of the field of distant cells about a
//! super-group's centre: the cells a super-group's walk accepts that lie
//! beyond [`LOCAL_REACH`] of its half-diagonals (and whose truncation the
//! opening criterion allows, `Criterion::local`) are summed once into the
//! expansion's coefficients (the derivatives of 1/r at the centre), and each
//! target then evaluates one polynomial instead of one term per cell, as a
//! fast multipole method's M2L and L2P do. Every target of the super-group
//! sees the same coefficients, so a particle's force does not depend on
//! which others are active.
//!
//! With y the offset of the centre from a cell's centre of mass (mass m,
//! traceless quadrupole Q = Σ m (3 d dᵀ − |d|² I), eq. 3.11) and r the
//! target's offset from the centre, the cell's unit potential
//! m/|y + r| + (x·Q·x)/(2|x|⁵) (x = y + r) is expanded as
//! A0 + A1·r + ½ r·A2·r + ⅙ A3:rrr, where A_n gathers m Dₙ(y) and
//! ⅙ Q:D_{n+2}(y) (Dₙ = ∇ⁿ 1/|y|), the quadrupole to A2. The acceleration
//! is A1 + A2 r + ½ A3:rr: the monopole to second order in r/|y|, the
//! quadrupole to first; the first terms left out are at most ~4 (R/d)³ of
//! the cell's monopole force and ~(R/d)² of its quadrupole's (R the
//! half-diagonal, d = |y|).

use glam::DVec3;

/// A cell may join the local expansion when its centre of mass lies beyond
/// this many half-diagonals of the super-group's box from its centre ...
/// At 8 the relaxed galaxy's force error against the direct sum is
/// unchanged (3 × 160 000: p50 6.6e-4, p99 1.70e-3 with and without;
/// 3 × 40 000: p50 5.25e-4, p99 1.72e-3 and 1.73e-3), and so are the
/// Plummer sphere's at every θ and α of `bench gravity`, while a full pass
/// of the 3 × 160 000 galaxy evaluates 42% fewer cells per target (1014 →
/// 592); at 4 the galaxy's p50 starts to grow (5.34e-4).
pub const LOCAL_REACH: f64 = 8.0;

/// ... and when the expansion's truncation is at most this share of the
/// error the opening criterion allows the cell (`Criterion::local`; a guard
/// for high-accuracy settings, not binding in the runs above).
pub const LOCAL_ERROR_SHARE: f64 = 0.25;

/// The coefficients of a local expansion (unit G; internal units).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Local {
    /// Cells summed in.
    pub cells: u32,
    /// Σ of the unit potential at the centre.
    a0: f64,
    /// Its gradient: the acceleration at the centre.
    a1: [f64; 3],
    /// Its Hessian: xx, yy, zz, xy, xz, yz.
    a2: [f64; 6],
    /// Its third derivatives: xxx, yyy, zzz, xxy, xxz, xyy, yyz, xzz, yzz, xyz.
    a3: [f64; 10],
}

impl Local {
    /// Forgets every cell.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Adds a cell of mass `m` and traceless quadrupole `q` (xx yy zz xy xz
    /// yz) whose centre of mass lies at `-y` from the expansion's centre.
    #[inline]
    pub fn add(&mut self, y: DVec3, m: f64, q: &[f64; 6]) {
        let r2 = y.length_squared();
        let rinv = 1.0 / r2.sqrt();
        let rinv2 = rinv * rinv;
        let r3 = rinv * rinv2;
        let r5 = r3 * rinv2;
        let r7 = r5 * rinv2;
        let r9 = r7 * rinv2;
        let [x, yy, z] = y.to_array();
        let [qxx, qyy, qzz, qxy, qxz, qyz] = *q;
        // Q y and y·Q·y.
        let qv = [
            qxx * x + qxy * yy + qxz * z,
            qxy * x + qyy * yy + qyz * z,
            qxz * x + qyz * yy + qzz * z,
        ];
        let s = x * qv[0] + yy * qv[1] + z * qv[2];
        let v = [x, yy, z];
        self.cells += 1;
        self.a0 += m * rinv + 0.5 * s * r5;
        for i in 0..3 {
            self.a1[i] += -m * v[i] * r3 - 2.5 * v[i] * s * r7 + qv[i] * r5;
        }
        // A2: m (3 y yᵀ/r⁵ − I/r³) + 17.5 s y yᵀ/r⁹ − 2.5 (2 y qᵀ + 2 q yᵀ + s I)/r⁷ + Q/r⁵.
        let qm = [[qxx, qxy, qxz], [qxy, qyy, qyz], [qxz, qyz, qzz]];
        for (c, (i, j)) in PAIRS.iter().enumerate() {
            let (i, j) = (*i, *j);
            let d = if i == j { 1.0 } else { 0.0 };
            self.a2[c] += m * (3.0 * v[i] * v[j] * r5 - d * r3) + 17.5 * s * v[i] * v[j] * r9
                - 2.5 * (2.0 * v[i] * qv[j] + 2.0 * qv[i] * v[j] + s * d) * r7
                + qm[i][j] * r5;
        }
        // A3: m (−15 y y y/r⁷ + 3 (y δ + y δ + y δ)/r⁵).
        for (c, (i, j, k)) in TRIPLES.iter().enumerate() {
            let (i, j, k) = (*i, *j, *k);
            let d = |a: usize, b: usize| if a == b { 1.0 } else { 0.0 };
            let delta = v[i] * d(j, k) + v[j] * d(i, k) + v[k] * d(i, j);
            self.a3[c] += m * (-15.0 * v[i] * v[j] * v[k] * r7 + 3.0 * delta * r5);
        }
    }

    /// The unit acceleration and potential at offset `r` from the centre:
    /// [a_x, a_y, a_z, φ] with φ = −(the unit potential), as the kernels sum them.
    #[inline]
    pub fn at(&self, r: DVec3) -> [f64; 4] {
        if self.cells == 0 {
            return [0.0; 4];
        }
        let [x, y, z] = r.to_array();
        let [hxx, hyy, hzz, hxy, hxz, hyz] = self.a2;
        let [txxx, tyyy, tzzz, txxy, txxz, txyy, tyyz, txzz, tyzz, txyz] = self.a3;
        let (xx, yy, zz, xy, xz, yz) = (x * x, y * y, z * z, x * y, x * z, y * z);
        // ½ A3:rr.
        let t = [
            0.5 * (txxx * xx + txyy * yy + txzz * zz) + txxy * xy + txxz * xz + txyz * yz,
            0.5 * (txxy * xx + tyyy * yy + tyzz * zz) + txyy * xy + txyz * xz + tyyz * yz,
            0.5 * (txxz * xx + tyyz * yy + tzzz * zz) + txyz * xy + txzz * xz + tyzz * yz,
        ];
        let h = [
            hxx * x + hxy * y + hxz * z,
            hxy * x + hyy * y + hyz * z,
            hxz * x + hyz * y + hzz * z,
        ];
        let a = [
            self.a1[0] + h[0] + t[0],
            self.a1[1] + h[1] + t[1],
            self.a1[2] + h[2] + t[2],
        ];
        // A0 + A1·r + ½ r·A2·r + ⅙ A3:rrr, the last two from h and t.
        let phi = self.a0
            + self.a1[0] * x
            + self.a1[1] * y
            + self.a1[2] * z
            + 0.5 * (h[0] * x + h[1] * y + h[2] * z)
            + (t[0] * x + t[1] * y + t[2] * z) / 3.0;
        [a[0], a[1], a[2], -phi]
    }
}

/// The index pairs of the Hessian's six components.
const PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// The index triples of the third derivatives' ten components.
const TRIPLES: [(usize, usize, usize); 10] = [
    (0, 0, 0),
    (1, 1, 1),
    (2, 2, 2),
    (0, 0, 1),
    (0, 0, 2),
    (0, 1, 1),
    (1, 1, 2),
    (0, 2, 2),
    (1, 2, 2),
    (0, 1, 2),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::tree::add_point_quadrupole;
    use rand::{Rng, SeedableRng};

    /// Acceleration and potential of a cell's monopole and quadrupole at
    /// offset x from its centre of mass, summed directly (unit G).
    fn direct(x: DVec3, m: f64, q: &[f64; 6]) -> [f64; 4] {
        let r2 = x.length_squared();
        let r = r2.sqrt();
        let [qxx, qyy, qzz, qxy, qxz, qyz] = *q;
        let qx = DVec3::new(
            qxx * x.x + qxy * x.y + qxz * x.z,
            qxy * x.x + qyy * x.y + qyz * x.z,
            qxz * x.x + qyz * x.y + qzz * x.z,
        );
        let s = x.dot(qx);
        let a = -m * x / (r2 * r) - 2.5 * s * x / r.powi(7) + qx / r.powi(5);
        [a.x, a.y, a.z, -(m / r + 0.5 * s / r.powi(5))]
    }

    /// Against the direct sum of the same multipoles at points of the box,
    /// the expansion's error falls as the third power of R/d (second order
    /// in r/d for the force, as the series says) and the potential's as the
    /// fourth; at 8 half-diagonals they are below 1e-3 of the cells' summed
    /// force and 1e-4 of their potential.
    #[test]
    fn expansion_matches_the_multipoles_to_third_order() {
        let half = 1.0; // the box's half-diagonal
        let (mut worst, mut worst_phi) = (Vec::new(), Vec::new());
        for reach in [8.0, 16.0, 32.0] {
            // The same cells and points at every reach, only farther.
            let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
            let mut local = Local::default();
            let mut cells = Vec::new();
            for _ in 0..20 {
                // A cell of 30 points of spread ~ the box's size.
                let dir = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
                let com_off = dir.normalize() * reach * half * rng.random_range(1.0..2.0);
                let (mut q, mut m, mut pts) = ([0.0; 6], 0.0, Vec::new());
                for _ in 0..30 {
                    let d = DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5;
                    let mk = rng.random_range(0.5..1.5);
                    pts.push((d * half, mk));
                    m += mk;
                }
                let c = pts.iter().map(|(d, mk)| *d * *mk).sum::<DVec3>() / m;
                for (d, mk) in &pts {
                    add_point_quadrupole(&mut q, *d - c, *mk);
                }
                // The cell's centre of mass at com_off from the box centre: y = −com_off.
                local.add(-com_off, m, &q);
                cells.push((com_off, m, q));
            }
            assert_eq!(local.cells, 20);
            let (mut err, mut err_phi) = (0.0f64, 0.0f64);
            for _ in 0..200 {
                let r = (DVec3::new(rng.random(), rng.random(), rng.random()) - 0.5) * 2.0
                    / 3f64.sqrt();
                let r = r * half;
                let mut d = [0.0; 4];
                let (mut scale, mut scale_phi) = (0.0, 0.0);
                for (c, m, q) in &cells {
                    let v = direct(r - *c, *m, q);
                    for (a, b) in d.iter_mut().zip(v) {
                        *a += b;
                    }
                    scale += m / (r - *c).length_squared();
                    scale_phi += m / (r - *c).length();
                }
                let e = local.at(r);
                let da = DVec3::new(e[0] - d[0], e[1] - d[1], e[2] - d[2]).length();
                err = err.max(da / scale);
                err_phi = err_phi.max((e[3] - d[3]).abs() / scale_phi);
            }
            worst.push(err);
            worst_phi.push(err_phi);
        }
        // Third order: doubling d divides the error by 8 (more while the
        // higher terms still count).
        assert!(worst[0] / worst[1] > 7.0, "{worst:?}");
        assert!(worst[1] / worst[2] > 7.0, "{worst:?}");
        assert!(worst[0] < 1e-3, "{worst:?}");
        // The potential, one order higher (⅙ A3:rrr kept).
        assert!(worst_phi[1] / worst_phi[2] > 12.0, "{worst_phi:?}");
        assert!(worst_phi[0] < 1e-4, "{worst_phi:?}");
    }
}
