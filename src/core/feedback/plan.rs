//! The shares of one birth (seed eqs. 4.43–4.44): the star's own smoothing
//! sphere over the gas tree (remnant excluded), the kernel weights that sum
//! to one, the seed's fixed-neighbour choice; the same for every model.

use super::{Birth, FeedbackParams, Share};
use crate::core::hydro::density::{density_at_excluding, DensityParams};
use crate::core::hydro::kernel;
use crate::core::space::Boundary;
use crate::core::star_formation::uniform;
use crate::core::tree::neighbours::for_each_within_in;
use crate::core::tree::Tree;
use glam::DVec3;

impl FeedbackParams {
    /// The shares of one birth: the star's smoothing sphere over the gas tree
    /// (`kernel_mass` as for gas), its neighbours and their weights. The star's
    /// solved smoothing length is returned with them.
    pub fn plan(
        &self,
        b: &Birth,
        tree: &Tree,
        boundary: &Boundary,
        dp: &DensityParams,
    ) -> (f64, Vec<Share>) {
        let h0 = density_at_excluding(tree, boundary, b.pos, b.h, dp, None, b.remnant).h;
        let mut ngb: Vec<(usize, DVec3, f64)> = Vec::new();
        for_each_within_in(tree, boundary, b.pos, h0, |k, d, r2| {
            if Some(k) != b.remnant {
                // d = star − neighbour: the outward direction is −d.
                let r = r2.sqrt();
                let dir = if r > 0.0 {
                    -d / r
                } else {
                    fallback_direction(self.seed, b.id, tree.order[k] as u64)
                };
                ngb.push((k, dir, kernel::w(r, h0)));
            }
        });
        if let Some(n_fb) = self.neighbours {
            let n = ngb.len();
            if n > n_fb as usize {
                let p = n_fb as f64 / n as f64;
                let chosen: Vec<_> = ngb
                    .iter()
                    .copied()
                    .filter(|&(k, _, _)| uniform(self.seed, b.id, tree.order[k] as u64, 1) < p)
                    .collect();
                if !chosen.is_empty() {
                    ngb = chosen;
                }
            }
        }
        let total: f64 = ngb.iter().map(|n| n.2).sum();
        let e = self.energy(b.mass, b.n_h);
        let shares = ngb
            .into_iter()
            .map(|(k, dir, w)| Share {
                k,
                dir,
                energy: e * w / total,
                weight: w / total,
            })
            .collect();
        (h0, shares)
    }
}

/// A reproducible random unit vector (for a neighbour exactly on the star).
pub(super) fn fallback_direction(seed: u64, star: u64, gas: u64) -> DVec3 {
    let z = 2.0 * uniform(seed, star, gas, 2) - 1.0;
    let phi = std::f64::consts::TAU * uniform(seed, star, gas, 3);
    let s = (1.0 - z * z).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z)
}
