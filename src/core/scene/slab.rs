//! The `h2_slab` scene: a static, self-shielding gas layer with young star
//! clusters in its mid-plane, to exercise the molecular fraction (seed ch. 4
//! §4) without dynamics. The gas follows ρ(z) = ρ0 sech²(z/z0) (an isothermal
//! sheet), sampled by equal-mass particles on a lattice in x, y and the
//! inverse cumulative mass in z; density and gradient are set analytically
//! (the column Σ = ρ²/|∇ρ| = ρ z0 / (2 |tanh(z/z0)|) is then known exactly).
//! The clusters were born up to `age_spread_myr` ago, so they stop radiating one
//! after another and the gas turns molecular around them as they age.

use crate::core::particles::{Particles, Species};
use crate::core::units::{rho_of_n_h, u_of_temperature, TIME_UNIT_MYR};
use glam::DVec3;
use rand::{Rng, SeedableRng};

/// Parameters of the slab.
#[derive(Clone, Debug, PartialEq)]
pub struct SlabParams {
    /// Particles per side in x and y.
    pub n_side: usize,
    /// Particle layers in z.
    pub n_layers: usize,
    /// Side of the square patch [kpc].
    pub size_kpc: f64,
    /// Scale height z0 [kpc]; the slab extends to ±3 z0.
    pub scale_height_kpc: f64,
    /// Mid-plane hydrogen density [cm⁻³].
    pub n_h_mid_cm3: f64,
    /// Gas temperature [K].
    pub temperature_k: f64,
    /// [Fe/H] at the patch centre.
    pub metallicity_feh: f64,
    /// Radial metallicity gradient [dex/kpc] (seed eq. 5.10: −0.1).
    pub metallicity_gradient_dex_per_kpc: f64,
    /// Number of young star clusters.
    pub clusters: usize,
    /// Mass of each cluster [M☉].
    pub cluster_mass_msun: f64,
    /// Cluster ages are uniform in [0, this) at the start [Myr].
    pub age_spread_myr: f64,
    /// Adiabatic index γ.
    pub gamma: f64,
    /// Seed of the cluster positions and ages.
    pub seed: u64,
}

/// Sets [Fe/H] of every gas particle from the cylindrical radius about the
/// origin: [Fe/H](R) = `centre` + `slope` R (seed eq. 5.10: slope −0.1 dex/kpc).
pub fn metallicity_gradient(p: &mut Particles, centre: f64, slope_dex_per_kpc: f64) {
    let ng = p.count(Species::Gas);
    for i in 0..ng {
        let r = p.pos[i].truncate().length();
        p.gas.metallicity[i] = centre + slope_dex_per_kpc * r;
    }
}

/// The slab's particles: gas first, then the clusters as new stars.
pub fn h2_slab(s: &SlabParams) -> Particles {
    let mut p = Particles::new();
    let z0 = s.scale_height_kpc;
    let rho0 = rho_of_n_h(s.n_h_mid_cm3);
    let edge = 3f64.tanh();
    // Column mass per unit area between ±3 z0: 2 ρ0 z0 tanh 3.
    let n = s.n_side * s.n_side * s.n_layers;
    let mass = 2.0 * rho0 * z0 * edge * s.size_kpc * s.size_kpc / n as f64;
    let dx = s.size_kpc / s.n_side as f64;
    let u = u_of_temperature(s.temperature_k, s.gamma);
    let mut id = 0u64;
    for k in 0..s.n_layers {
        let c = edge * (2.0 * (k as f64 + 0.5) / s.n_layers as f64 - 1.0);
        let z = z0 * c.atanh();
        let rho = rho0 / (z / z0).cosh().powi(2);
        let grad = DVec3::new(0.0, 0.0, -2.0 / z0 * rho * (z / z0).tanh());
        // h holding 50 particle masses at this density (the flux softening uses h/2).
        let h = (50.0 * mass / rho * 3.0 / (4.0 * std::f64::consts::PI)).cbrt();
        for ix in 0..s.n_side {
            for iy in 0..s.n_side {
                let x = DVec3::new(
                    (ix as f64 + 0.5) * dx - 0.5 * s.size_kpc,
                    (iy as f64 + 0.5) * dx - 0.5 * s.size_kpc,
                    z,
                );
                let a = crate::core::hydro::eos::entropy_from_u(s.gamma, u, rho);
                p.push_gas(id, mass, x, DVec3::ZERO, a, h);
                let i = p.count(Species::Gas) - 1;
                p.gas.rho[i] = rho;
                p.gas.grad_rho[i] = grad;
                id += 1;
            }
        }
    }
    metallicity_gradient(
        &mut p,
        s.metallicity_feh,
        s.metallicity_gradient_dex_per_kpc,
    );
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(s.seed);
    for _ in 0..s.clusters {
        let x = DVec3::new(
            rng.random_range(-0.4..0.4) * s.size_kpc,
            rng.random_range(-0.4..0.4) * s.size_kpc,
            0.0,
        );
        let age = rng.random_range(0.0..1.0) * s.age_spread_myr / TIME_UNIT_MYR;
        let feh = s.metallicity_feh + s.metallicity_gradient_dex_per_kpc * x.truncate().length();
        p.push_new_star(id, s.cluster_mass_msun * 1e-10, x, DVec3::ZERO, -age, feh);
        id += 1;
    }
    p
}
