//! Supernova feedback at the birth of each new star (seed ch. 4 §6, eqs.
//! 4.43–4.44): E = α_fb ε_SN m_*, ε_SN = 1e49 erg M☉⁻¹ (one 1e51 erg SNII per
//! 100 M☉ formed), shared among the gas inside the star's own smoothing sphere
//! (solved over the gas alone, without a remnant at the star's position) with
//! kernel weights W(r_i0, h_0) / Σ_k W(r_k0, h_0) that sum to one; and the
//! seed's variants: kinetic (momentum, fiducial), thermal with cooling switched
//! off, kinetic with hydrodynamic decoupling, a fixed number of neighbours, a
//! boost in dense gas. The engine (`sim.rs`) plans each star's shares with
//! [`FeedbackParams::plan`] and gives each with [`FeedbackParams::inject`].

use crate::core::hydro::density::{density_at_excluding, DensityParams};
use crate::core::hydro::kernel;
use crate::core::space::Boundary;
use crate::core::star_formation::uniform;
use crate::core::tree::neighbours::for_each_within_in;
use crate::core::tree::Tree;
use crate::core::units::ENERGY_UNIT_ERG;
use glam::DVec3;

/// Allowed feedback efficiency α_fb (dimensionless).
pub const EFFICIENCY_RANGE: crate::core::range::Range = crate::core::range::Range::new(0.0, 1.0);

/// SNII energy per unit stellar mass formed [erg M☉⁻¹] (seed: 1e51 erg per 100 M☉).
pub const EPSILON_SN_ERG_PER_MSUN: f64 = 1e49;

/// How the energy is given.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum FeedbackModel {
    /// Velocity kicks √(2E_i/m_i) away from the star (Navarro & White 1993; the seed's fiducial).
    KineticMomentum,
    /// Heating, with cooling switched off on the heated gas for a time.
    Thermal {
        /// How long cooling stays off [internal time].
        cooling_off: f64,
    },
    /// Kicks, the kicked gas decoupled from hydro forces (Springel & Hernquist 2003).
    KineticDecoupled {
        /// Longest decoupling [internal time].
        max_time: f64,
        /// Recoupled earlier when n_H falls below this [cm⁻³].
        recouple_nh_cm3: f64,
    },
}

/// Feedback parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeedbackParams {
    /// The model.
    pub model: FeedbackModel,
    /// Efficiency α_fb: the fraction of ε_SN given to the gas.
    pub efficiency: f64,
    /// Only about this many neighbours, each chosen with probability N_fb / N_ngb
    /// (the seed's fixed-neighbour variant); `None`: all.
    pub neighbours: Option<u32>,
    /// Twice the energy (at most 1e51 erg per SN) for stars born above this n_H [cm⁻³].
    pub dense_boost_nh_cm3: Option<f64>,
    /// Seed of the neighbour choice.
    pub seed: u64,
}

impl Default for FeedbackParams {
    fn default() -> Self {
        Self {
            model: FeedbackModel::KineticMomentum,
            efficiency: 0.1,
            neighbours: None,
            dense_boost_nh_cm3: None,
            seed: 0,
        }
    }
}

/// A star just born, as feedback sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Birth {
    /// Star id.
    pub id: u64,
    /// Position [kpc].
    pub pos: DVec3,
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Smoothing length guess (the parent's) [kpc].
    pub h: f64,
    /// n_H of the parent gas [cm⁻³].
    pub n_h: f64,
    /// Tree position of the remnant gas at the star's position, if any.
    pub remnant: Option<usize>,
}

/// Energy one gas neighbour receives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Share {
    /// Gas tree position.
    pub k: usize,
    /// Unit vector from the star to the neighbour.
    pub dir: DVec3,
    /// Energy [1e10 M☉ (km/s)²].
    pub energy: f64,
    /// Kernel weight (the weights of a star sum to one).
    pub weight: f64,
}

impl FeedbackParams {
    /// Gives one share `s` of a star's energy to gas particle `j` at time `t`
    /// [internal], as the model does: thermal raises its entropy at fixed density
    /// by E/m, switches its cooling off and raises its signal velocity to twice
    /// the new sound speed; the kinetic models kick it by sqrt(2E/m) along the
    /// share's direction, its signal velocity at least the sum of this step's
    /// kicks (`kicks`, per particle: the seed's feedback limiter), and the
    /// decoupled model decouples it.
    pub fn inject(
        &self,
        s: &Share,
        j: usize,
        p: &mut crate::core::particles::Particles,
        gamma: f64,
        t: f64,
        kicks: &mut std::collections::BTreeMap<usize, DVec3>,
    ) {
        use crate::core::hydro::sph::Hydro;
        let m = p.mass[j];
        match self.model {
            FeedbackModel::Thermal { cooling_off } => {
                let g = &mut p.gas;
                let du = s.energy / m;
                g.entropy[j] += Hydro::entropy_from_u(gamma, du, g.rho[j]);
                g.cooling_off_until[j] = g.cooling_off_until[j].max(t + cooling_off);
                let u = Hydro::u_from_entropy(gamma, g.entropy[j], g.rho[j]);
                let c = (gamma * (gamma - 1.0) * u).sqrt();
                g.v_sig_max[j] = g.v_sig_max[j].max(2.0 * c);
            }
            FeedbackModel::KineticMomentum | FeedbackModel::KineticDecoupled { .. } => {
                let dv = s.dir * (2.0 * s.energy / m).sqrt();
                p.vel[j] += dv;
                let total = kicks.entry(j).or_insert(DVec3::ZERO);
                *total += dv;
                p.gas.v_sig_max[j] = p.gas.v_sig_max[j].max(total.length());
                if let FeedbackModel::KineticDecoupled { max_time, .. } = self.model {
                    p.gas.decoupled_until[j] = t + max_time;
                }
            }
        }
    }

    /// Energy of a star of mass m [1e10 M☉] born in gas of n_H [cm⁻³]; [1e10 M☉ (km/s)²].
    pub fn energy(&self, mass: f64, n_h: f64) -> f64 {
        let mut alpha = self.efficiency;
        if self.dense_boost_nh_cm3.is_some_and(|t| n_h > t) {
            alpha = (2.0 * alpha).min(1.0);
        }
        alpha * EPSILON_SN_ERG_PER_MSUN * mass * crate::core::units::MASS_UNIT_MSUN
            / ENERGY_UNIT_ERG
    }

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
fn fallback_direction(seed: u64, star: u64, gas: u64) -> DVec3 {
    let z = 2.0 * uniform(seed, star, gas, 2) - 1.0;
    let phi = std::f64::consts::TAU * uniform(seed, star, gas, 3);
    let s = (1.0 - z * z).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z)
}
