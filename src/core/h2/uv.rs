//! The FUV flux of young stars at gas particles, summed through a tree like a
//! 1/r² force (seed ch. 4 §4): the tree of the young stars carries their
//! luminosity as its "mass", so each cell's monopole is the cell's luminosity
//! at its centre of light, accepted when its size over its distance is below θ.
//! Each target is softened by ε (flux L / 4π(r² + ε²)), so a star inside a gas
//! particle does not give it an infinite field.

use crate::core::tree::{Tree, TreeShape, NONE};
use glam::DVec3;
use std::f64::consts::PI;

/// Sources as a box sees them ([`Sources::list_for_box`]): positions [kpc]
/// and luminosities [erg s⁻¹], one column each.
#[derive(Clone, Debug, Default)]
pub struct SourceList {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    l: Vec<f64>,
}

impl SourceList {
    fn clear(&mut self) {
        for c in [&mut self.x, &mut self.y, &mut self.z, &mut self.l] {
            c.clear();
        }
    }

    fn push(&mut self, p: DVec3, l: f64) {
        self.x.push(p.x);
        self.y.push(p.y);
        self.z.push(p.z);
        self.l.push(l);
    }

    /// Entries held.
    pub fn len(&self) -> usize {
        self.l.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.l.is_empty()
    }
}

/// Cells per side of the grid whose cells share a walk (32: the galaxy's flux
/// took 2.4% of its run at 64, 1.2% at 32, 3.2% with a walk per particle) ([`Sources::cell_of`]).
const FLUX_CELLS: f64 = 32.0;

/// Young stars as sources: positions [kpc] and luminosities [erg s⁻¹].
#[derive(Clone, Debug, Default)]
pub struct Sources {
    tree: Tree,
    theta: f64,
}

impl Sources {
    /// Builds the tree of sources, opened with angle `theta`.
    pub fn new(pos: &[DVec3], lum: &[f64], theta: f64) -> Self {
        let shape = TreeShape {
            leaf_size: 8,
            group_size: 8,
            ..TreeShape::default()
        };
        Self {
            tree: Tree::build(pos, lum, shape),
            theta,
        }
    }

    /// Number of sources.
    pub fn len(&self) -> usize {
        self.tree.len()
    }

    /// True without sources.
    pub fn is_empty(&self) -> bool {
        self.tree.is_empty()
    }

    /// Total luminosity [erg s⁻¹].
    pub fn total(&self) -> f64 {
        self.tree.nodes.first().map_or(0.0, |n| n.mass)
    }

    /// Flux at `x` [erg s⁻¹ kpc⁻²] with softening `eps` [kpc], through the
    /// tree: the walk for the point alone ([`Self::list_for_box`]).
    pub fn flux_at(&self, x: DVec3, eps: f64) -> f64 {
        let mut list = SourceList::default();
        self.list_for_box(x, x, &mut list);
        Self::flux_from(&list, x, eps)
    }

    /// The sources every point of the box [lo, hi] may take as the tree
    /// gives them, into `list`: each cell accepted for the whole box (θ and
    /// rmax measured from the box's nearest point, so it is accepted from
    /// each of its points too) at its centre of light, and the stars of the
    /// leaves it opens. Summed by [`Self::flux_from`] for the box's points,
    /// one walk serves them all and opens at least what each one's would.
    pub fn list_for_box(&self, lo: DVec3, hi: DVec3, list: &mut SourceList) {
        let t = &self.tree;
        list.clear();
        let mut k = 0usize;
        // The walk's one-cache-line cells; the full node only for a leaf's range.
        while k < t.walk.len() {
            let n = &t.walk[k];
            let d2 = (n.com.clamp(lo, hi) - n.com).length_squared();
            let far = d2 > n.rmax * n.rmax && n.size * n.size < self.theta * self.theta * d2;
            if far {
                list.push(n.com, n.mass);
                k = n.next as usize;
            } else if n.child == NONE {
                let leaf = &t.nodes[k];
                let r = leaf.first as usize..(leaf.first + leaf.count) as usize;
                for (p, l) in t.pos[r.clone()].iter().zip(&t.mass[r]) {
                    list.push(*p, *l);
                }
                k = n.next as usize;
            } else {
                k = n.child as usize;
            }
        }
    }

    /// The cell of a fixed grid over the sources' root box (`FLUX_CELLS` per
    /// side, extended beyond the box) that holds `x`: points of one cell share
    /// one walk ([`Self::cell_box`], [`Self::list_for_box`]). The grid is the
    /// sources' own, so a point's flux does not depend on which other points
    /// are computed with it (over ranks, the one-process result).
    pub fn cell_of(&self, x: DVec3) -> [i64; 3] {
        let (lo, side) = self.grid();
        let c = (x - lo) / side;
        [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64]
    }

    /// The box [lo, hi] of grid cell `c` ([`Self::cell_of`]) [kpc].
    pub fn cell_box(&self, c: [i64; 3]) -> (DVec3, DVec3) {
        let (lo, side) = self.grid();
        let at = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64);
        (lo + at * side, lo + (at + 1.0) * side)
    }

    /// The grid's origin and cell side [kpc].
    fn grid(&self) -> (DVec3, f64) {
        let root = &self.tree.nodes[0];
        let side = root.size / FLUX_CELLS;
        (root.lo, if side > 0.0 { side } else { 1.0 })
    }

    /// Flux at `x` [erg s⁻¹ kpc⁻²] with softening `eps` [kpc] from a list of
    /// [`Self::list_for_box`] for a box holding `x`.
    pub fn flux_from(list: &SourceList, x: DVec3, eps: f64) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { flux_from_avx2(list, x, eps) };
        }
        flux_from_lanes(list, x, eps)
    }

    /// The same flux by direct summation over every source (the reference).
    pub fn flux_direct(&self, x: DVec3, eps: f64) -> f64 {
        let t = &self.tree;
        let s: f64 = t
            .pos
            .iter()
            .zip(&t.mass)
            .map(|(p, l)| l / ((*p - x).length_squared() + eps * eps))
            .sum();
        s / (4.0 * PI)
    }
}

/// [`Sources::flux_from`] in AVX2 registers: the lanes of
/// [`flux_from_lanes`], the same operations, the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn flux_from_avx2(list: &SourceList, x: DVec3, eps: f64) -> f64 {
    use std::arch::x86_64::*;
    let e2 = _mm256_set1_pd(eps * eps);
    let (px, py, pz) = (
        _mm256_set1_pd(x.x),
        _mm256_set1_pd(x.y),
        _mm256_set1_pd(x.z),
    );
    let mut acc = _mm256_setzero_pd();
    let n = list.l.len();
    let ld = |v: &[f64], c: usize| _mm256_loadu_pd(v.as_ptr().add(c));
    for c in (0..n - n % 4).step_by(4) {
        let dx = _mm256_sub_pd(ld(&list.x, c), px);
        let dy = _mm256_sub_pd(ld(&list.y, c), py);
        let dz = _mm256_sub_pd(ld(&list.z, c), pz);
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        );
        acc = _mm256_add_pd(acc, _mm256_div_pd(ld(&list.l, c), _mm256_add_pd(r2, e2)));
    }
    let mut lanes = [0.0f64; 4];
    _mm256_storeu_pd(lanes.as_mut_ptr(), acc);
    flux_tail(list, x, eps, lanes)
}

/// [`Sources::flux_from`] in four independent partial sums, joined in a fixed order.
fn flux_from_lanes(list: &SourceList, x: DVec3, eps: f64) -> f64 {
    let e2 = eps * eps;
    let mut lanes = [0.0f64; 4];
    let n = list.l.len();
    for c in (0..n - n % 4).step_by(4) {
        for (j, lane) in lanes.iter_mut().enumerate() {
            let d = DVec3::new(list.x[c + j], list.y[c + j], list.z[c + j]) - x;
            *lane += list.l[c + j] / (d.length_squared() + e2);
        }
    }
    flux_tail(list, x, eps, lanes)
}

/// The four lanes joined, the entries past the last whole four added.
#[inline(always)]
fn flux_tail(list: &SourceList, x: DVec3, eps: f64, lanes: [f64; 4]) -> f64 {
    let n = list.l.len();
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for c in n - n % 4..n {
        let d = DVec3::new(list.x[c], list.y[c], list.z[c]) - x;
        sum += list.l[c] / (d.length_squared() + eps * eps);
    }
    sum / (4.0 * PI)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A box's list gives each of its points the direct sum's flux to the
    /// tree's accuracy (θ = 0.3: within 3%, as a walk per point; exact with
    /// the tree opened everywhere), and both builds of the sum the same bits.
    #[test]
    fn a_box_list_gives_its_points_their_flux() {
        let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(3);
        let pos: Vec<DVec3> = (0..1500)
            .map(|_| {
                DVec3::new(
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-0.2..0.2),
                )
            })
            .collect();
        let lum: Vec<f64> = (0..1500)
            .map(|_| 1e38 * rng.random_range(1.0..100.0))
            .collect();
        for (theta, bound) in [(0.3, 3e-2), (1e-6, 1e-12)] {
            let s = Sources::new(&pos, &lum, theta);
            let mut list = SourceList::default();
            let mut worst = 0.0f64;
            for _ in 0..100 {
                let c = DVec3::new(
                    rng.random_range(-6.0..6.0),
                    rng.random_range(-6.0..6.0),
                    0.0,
                );
                let pts: Vec<DVec3> = (0..16)
                    .map(|_| {
                        c + DVec3::new(
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.1..0.1),
                        )
                    })
                    .collect();
                let lo = pts.iter().copied().reduce(DVec3::min).unwrap();
                let hi = pts.iter().copied().reduce(DVec3::max).unwrap();
                s.list_for_box(lo, hi, &mut list);
                assert!(list.len() <= s.len() + s.tree.nodes.len());
                for &x in &pts {
                    let f = Sources::flux_from(&list, x, 0.02);
                    assert_eq!(f.to_bits(), flux_from_lanes(&list, x, 0.02).to_bits());
                    worst = worst.max((f / s.flux_direct(x, 0.02) - 1.0).abs());
                }
            }
            assert!(worst < bound, "θ = {theta}: worst {worst:e}");
            // The grid's cells hold the points they are named for.
            for _ in 0..1000 {
                let x = DVec3::new(
                    rng.random_range(-9.0..9.0),
                    rng.random_range(-9.0..9.0),
                    rng.random_range(-1.0..1.0),
                );
                let (lo, hi) = s.cell_box(s.cell_of(x));
                assert!(
                    x.cmpge(lo).all() && x.cmple(hi).all(),
                    "{x} outside {lo} {hi}"
                );
            }
        }
    }
}
