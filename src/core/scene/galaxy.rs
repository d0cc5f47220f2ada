//! The Sb disc galaxy of the seed (ch. 5 §1, table 5.1): Miyamoto–Nagai
//! stellar and gas discs (eqs. 5.1–5.2), Plummer bulge and dark halo
//! (eq. 5.3), equal particle numbers per component type; disc velocities from
//! Toomre Q (eqs. 5.4–5.8) around the circular velocity of the actual tree
//! accelerations, with an asymmetric-drift correction; isotropic Jeans
//! dispersions for the spheroids (eq. 5.9); the metallicity gradient of
//! eq. 5.10; gas at 100 K. Sampling is reproducible from the seed.

use super::plummer::random_direction;
use super::slab::metallicity_gradient;
use crate::core::gravity::{Gravity, GravityModel, GravityParams};
use crate::core::particles::{Particles, Species};
use crate::core::units::GAMMA_MONATOMIC;
use crate::core::units::{u_of_temperature, G};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

/// A Miyamoto–Nagai disc: mass [1e10 M☉], radial scale a and vertical scale b [kpc].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MiyamotoNagai {
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Radial scale length a [kpc].
    pub a: f64,
    /// Vertical scale length b [kpc].
    pub b: f64,
}

/// A Plummer sphere: mass [1e10 M☉] and scale radius [kpc].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlummerSphere {
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Scale radius [kpc].
    pub r: f64,
}

impl MiyamotoNagai {
    /// Potential (eq. 5.1) [(km/s)²].
    pub fn potential(&self, r: f64, z: f64) -> f64 {
        let s = self.a + (z * z + self.b * self.b).sqrt();
        -G * self.mass / (r * r + s * s).sqrt()
    }

    /// Density (eq. 5.2) [1e10 M☉/kpc³].
    pub fn density(&self, r: f64, z: f64) -> f64 {
        let (a, b) = (self.a, self.b);
        let zb = (z * z + b * b).sqrt();
        let s = a + zb;
        b * b * self.mass / (4.0 * PI) * (a * r * r + (a + 3.0 * zb) * s * s)
            / ((r * r + s * s).powf(2.5) * zb.powi(3))
    }

    /// Radial force per unit mass −∂Φ/∂R · (−1) = ∂Φ/∂R at (R, z) [(km/s)²/kpc].
    pub fn dphi_dr(&self, r: f64, z: f64) -> f64 {
        let s = self.a + (z * z + self.b * self.b).sqrt();
        G * self.mass * r / (r * r + s * s).powf(1.5)
    }

    /// ∂Φ/∂z at (R, z) [(km/s)²/kpc].
    pub fn dphi_dz(&self, r: f64, z: f64) -> f64 {
        let zb = (z * z + self.b * self.b).sqrt();
        let s = self.a + zb;
        G * self.mass * z * s / (zb * (r * r + s * s).powf(1.5))
    }

    /// ∂Φ/∂r along the spherical radius, averaged over the sphere of radius r
    /// (32-point midpoint rule in cos θ) [(km/s)²/kpc].
    pub fn mean_radial_force(&self, r: f64) -> f64 {
        let n = 32;
        (0..n)
            .map(|k| {
                let mu = (k as f64 + 0.5) / n as f64;
                let (z, rc) = (r * mu, r * (1.0 - mu * mu).sqrt());
                (rc * self.dphi_dr(rc, z) + z * self.dphi_dz(rc, z)) / r
            })
            .sum::<f64>()
            / n as f64
    }

    /// Surface density Σ(R) = ∫ρ dz [1e10 M☉/kpc²] (numerical, to 1e-6).
    pub fn surface_density(&self, r: f64) -> f64 {
        // ρ falls as z⁻³ to z⁻⁵: integrate in u = asinh(z/b) to 200 b.
        let n = 400;
        let umax = (200.0f64).asinh();
        let du = umax / n as f64;
        let mut s = 0.0;
        for k in 0..=n {
            let u = k as f64 * du;
            let z = self.b * u.sinh();
            let w = if k == 0 || k == n { 0.5 } else { 1.0 };
            s += w * self.density(r, z) * self.b * u.cosh() * du;
        }
        2.0 * s
    }
}

impl PlummerSphere {
    /// Potential [(km/s)²].
    pub fn potential(&self, r: f64) -> f64 {
        -G * self.mass / (r * r + self.r * self.r).sqrt()
    }

    /// Density (eq. 5.3) [1e10 M☉/kpc³].
    pub fn density(&self, r: f64) -> f64 {
        3.0 * self.mass / (4.0 * PI * self.r.powi(3)) * (1.0 + r * r / (self.r * self.r)).powf(-2.5)
    }

    /// dΦ/dr [(km/s)²/kpc].
    pub fn dphi_dr(&self, r: f64) -> f64 {
        G * self.mass * r / (r * r + self.r * self.r).powf(1.5)
    }
}

/// The galaxy model (seed table 5.1 by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GalaxyModel {
    /// Dark halo.
    pub halo: PlummerSphere,
    /// Stellar bulge.
    pub bulge: PlummerSphere,
    /// Stellar disc.
    pub disc: MiyamotoNagai,
    /// Gas disc.
    pub gas: MiyamotoNagai,
}

impl Default for GalaxyModel {
    /// Seed table 5.1 (Sb): M_h 1.7e11, M_d 4.5e10, M_b 1.1e10, M_g 0.9e10 M☉;
    /// r_h 12, a_d 5, h_d 0.5, r_b 1, a_g 11.8, h_g 0.2 kpc.
    fn default() -> Self {
        Self {
            halo: PlummerSphere {
                mass: 17.0,
                r: 12.0,
            },
            bulge: PlummerSphere { mass: 1.1, r: 1.0 },
            disc: MiyamotoNagai {
                mass: 4.5,
                a: 5.0,
                b: 0.5,
            },
            gas: MiyamotoNagai {
                mass: 0.9,
                a: 11.8,
                b: 0.2,
            },
        }
    }
}

impl GalaxyModel {
    /// ∂Φ/∂R of all components at (R, z) [(km/s)²/kpc].
    pub fn dphi_dr(&self, r: f64, z: f64) -> f64 {
        let sph = (r * r + z * z).sqrt().max(1e-12);
        self.disc.dphi_dr(r, z)
            + self.gas.dphi_dr(r, z)
            + (self.halo.dphi_dr(sph) + self.bulge.dphi_dr(sph)) * r / sph
    }

    /// Circular velocity in the plane, v_c² = R ∂Φ/∂R, of each component and
    /// the total: (halo, bulge, disc, gas, total) [km/s].
    pub fn rotation_curve(&self, r: f64) -> [f64; 5] {
        let v = |d: f64| (r * d).max(0.0).sqrt();
        let parts = [
            self.halo.dphi_dr(r),
            self.bulge.dphi_dr(r),
            self.disc.dphi_dr(r, 0.0),
            self.gas.dphi_dr(r, 0.0),
        ];
        [
            v(parts[0]),
            v(parts[1]),
            v(parts[2]),
            v(parts[3]),
            v(parts.iter().sum()),
        ]
    }

    /// Ω² = (1/R) ∂Φ/∂R and κ² = ∂²Φ/∂R² + (3/R) ∂Φ/∂R in the plane (eqs. 5.5, 5.7) [(km/s/kpc)²].
    pub fn omega2_kappa2(&self, r: f64) -> (f64, f64) {
        let d = self.dphi_dr(r, 0.0);
        let h = 1e-4 * r.max(1e-3);
        let d2 = (self.dphi_dr(r + h, 0.0) - self.dphi_dr((r - h).max(0.0), 0.0))
            / (r + h - (r - h).max(0.0));
        (d / r, d2 + 3.0 * d / r)
    }

    /// Effective enclosed mass r² ⟨∂Φ/∂r⟩ / G for the spheroids' Jeans
    /// equation: the spheroids exactly, the discs by their radial force
    /// averaged over the sphere of radius r [1e10 M☉].
    fn enclosed_mass(&self, r: f64) -> f64 {
        let pl = |s: &PlummerSphere| s.mass * r.powi(3) / (r * r + s.r * s.r).powf(1.5);
        let mn = |d: &MiyamotoNagai| r * r * d.mean_radial_force(r) / G;
        pl(&self.halo) + pl(&self.bulge) + mn(&self.disc) + mn(&self.gas)
    }

    /// Isotropic Jeans dispersion σ² (eq. 5.9) of a Plummer component at r [(km/s)²].
    pub fn jeans_sigma2(&self, s: &PlummerSphere, r: f64, r_max: f64) -> f64 {
        // ∫_r^∞ ρ(u) G M(u)/u² du in u = r_c tan θ-like steps: log spacing to 1e3 r_max.
        let n = 600;
        let (lo, hi) = (r.max(1e-4 * s.r).ln(), (1e3 * r_max.max(r)).ln());
        let dl = (hi - lo) / n as f64;
        let mut sum = 0.0;
        for k in 0..=n {
            let u = (lo + k as f64 * dl).exp();
            let w = if k == 0 || k == n { 0.5 } else { 1.0 };
            sum += w * s.density(u) * G * self.enclosed_mass(u) / (u * u) * u * dl;
        }
        sum / s.density(r)
    }
}

/// How to sample the galaxy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GalaxyParams {
    /// The mass model.
    pub model: GalaxyModel,
    /// Gas particles (as many stellar and dark-matter particles; the stars split
    /// between disc and bulge in proportion to their masses).
    pub n_per_type: usize,
    /// Toomre Q of both discs (seed: 1).
    pub toomre_q: f64,
    /// Discs are sampled inside this cylindrical radius [kpc].
    pub disc_r_max: f64,
    /// Spheroids are sampled inside this many scale radii.
    pub sphere_truncation: f64,
    /// Gas temperature [K] (seed: 100).
    pub gas_temperature_k: f64,
    /// [Fe/H] at the centre (seed: +0.5) and its slope [dex/kpc] (seed: −0.1).
    pub metallicity: (f64, f64),
    /// Adiabatic index of the gas.
    pub gamma: f64,
    /// Gravitational softening for the circular velocities [kpc].
    pub softening: f64,
    /// Seed of the sampling.
    pub seed: u64,
    /// Relaxation with gravity alone before the start [Myr] (seed ch. 5 §1.4: 300).
    pub relax_myr: f64,
    /// How the mass beyond the truncations is handled.
    pub masses: ComponentMasses,
}

/// The component masses of the sampled galaxy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ComponentMasses {
    /// Each component has table 5.1's mass, spread over its profile inside
    /// the truncation (the profile scaled by the mass beyond it: the gas disc
    /// by 1 / 0.72 at R < 40 kpc, the stellar disc by 1 / 0.88).
    #[default]
    Table,
    /// Each component keeps only its profile's mass inside the truncation
    /// (the gas disc 6.45e9 M☉ of table 5.1's 0.9e10).
    Truncated,
}

impl Default for GalaxyParams {
    fn default() -> Self {
        Self {
            model: GalaxyModel::default(),
            n_per_type: 40_000,
            toomre_q: 1.0,
            disc_r_max: 40.0,
            sphere_truncation: 10.0,
            gas_temperature_k: 100.0,
            metallicity: (0.5, -0.1),
            gamma: GAMMA_MONATOMIC,
            softening: softening_for(3 * 40_000),
            seed: 1,
            relax_myr: 0.0,
            masses: ComponentMasses::Table,
        }
    }
}

/// Softening scaled as N^(−1/3) from 100 pc at 1.2 million particles (seed eq. 5.14) [kpc].
pub fn softening_for(n_total: usize) -> f64 {
    0.1 * (n_total as f64 / 1.2e6).powf(-1.0 / 3.0)
}

/// Positions of a Miyamoto–Nagai disc inside R < r_max, |z| < max(30 b, 5 kpc),
/// exactly: cells of a (R, z) grid chosen by their mass bound, then rejection
/// inside the cell against its largest density (ρ falls with R and |z|, so at
/// its inner corner). Also returns the mass inside those bounds [1e10 M☉].
/// The fraction of each component's mass inside its truncation (gas, halo,
/// disc, bulge), as the sampling bounds it.
pub fn mass_inside_truncation(gp: &GalaxyParams) -> [f64; 4] {
    let m = &gp.model;
    let disc = |d: &MiyamotoNagai| {
        sample_disc(d, 0, gp.disc_r_max, &mut rand_pcg::Pcg64::seed_from_u64(0)).1 / d.mass
    };
    let sphere = |c: f64| c.powi(3) / (1.0 + c * c).powf(1.5);
    [
        disc(&m.gas),
        sphere(gp.sphere_truncation),
        disc(&m.disc),
        sphere(gp.sphere_truncation),
    ]
}

/// The model the sampled particles follow inside the truncations: table
/// 5.1's ([`GalaxyModel::default`]) with each mass divided by its fraction
/// inside for [`ComponentMasses::Table`], the table's itself for `Truncated`.
pub fn sampled_model(gp: &GalaxyParams) -> GalaxyModel {
    let mut m = gp.model;
    if gp.masses == ComponentMasses::Table {
        let [gas, halo, disc, bulge] = mass_inside_truncation(gp);
        m.gas.mass /= gas;
        m.halo.mass /= halo;
        m.disc.mass /= disc;
        m.bulge.mass /= bulge;
    }
    m
}

fn sample_disc<R: Rng>(d: &MiyamotoNagai, n: usize, r_max: f64, rng: &mut R) -> (Vec<DVec3>, f64) {
    let (nr, nz) = (300usize, 300usize);
    let z_max = (30.0 * d.b).max(5.0);
    // Cells finer near the centre and the plane: R and z nodes on sinh scales.
    let rn = |k: usize| d.a * ((k as f64 / nr as f64) * (r_max / d.a).asinh()).sinh();
    let zn = |k: usize| d.b * ((k as f64 / nz as f64) * (z_max / d.b).asinh()).sinh();
    let mut cdf = Vec::with_capacity(nr * nz);
    let (mut total, mut inside) = (0.0, 0.0);
    for i in 0..nr {
        let (r0, r1) = (rn(i), rn(i + 1));
        for j in 0..nz {
            let (z0, z1) = (zn(j), zn(j + 1));
            let vol = PI * (r1 * r1 - r0 * r0) * (z1 - z0);
            total += d.density(r0, z0) * vol;
            // Both signs of z: twice the half-space cell.
            inside += 2.0 * d.density(0.5 * (r0 + r1), 0.5 * (z0 + z1)) * vol;
            cdf.push(total);
        }
    }
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let u = rng.random_range(0.0..total);
        let c = cdf.partition_point(|&v| v < u).min(nr * nz - 1);
        let (i, j) = (c / nz, c % nz);
        let (r0, r1, z0, z1) = (rn(i), rn(i + 1), zn(j), zn(j + 1));
        let r = (rng.random_range(r0 * r0..r1 * r1)).sqrt();
        let z = rng.random_range(z0..z1);
        if rng.random_range(0.0..1.0) * d.density(r0, z0) > d.density(r, z) {
            continue;
        }
        let phi = rng.random_range(0.0..2.0 * PI);
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        out.push(DVec3::new(r * phi.cos(), r * phi.sin(), sign * z));
    }
    (out, inside)
}

/// Positions of a Plummer sphere truncated at `c` scale radii (inverse CDF),
/// and the mass inside the truncation [1e10 M☉].
fn sample_sphere<R: Rng>(s: &PlummerSphere, n: usize, c: f64, rng: &mut R) -> (Vec<DVec3>, f64) {
    let x_max = c.powi(3) / (1.0 + c * c).powf(1.5);
    let pos = (0..n)
        .map(|_| {
            let x: f64 = rng.random_range(1e-12..x_max);
            let r = s.r / (x.powf(-2.0 / 3.0) - 1.0).sqrt();
            r * random_direction(rng)
        })
        .collect();
    (pos, s.mass * x_max)
}

/// The galaxy's particles (gas, dark matter, disc, bulge), centred and at rest.
pub fn sb_galaxy(gp: &GalaxyParams) -> Particles {
    // The particles follow the sampled model inside the truncations (its
    // velocities too); their masses sum to its mass there.
    let sampled = GalaxyParams {
        model: sampled_model(gp),
        ..*gp
    };
    let gp = &sampled;
    let m = &gp.model;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(gp.seed);
    let n = gp.n_per_type;
    let stars = m.disc.mass + m.bulge.mass;
    let n_bulge = ((n as f64) * m.bulge.mass / stars).round() as usize;
    let n_disc = n - n_bulge;
    // Each component is its (sampled) profile inside the truncation; the mass
    // beyond is dropped (particle masses are the mass inside over N).
    let (gas_pos, gas_mass) = sample_disc(&m.gas, n, gp.disc_r_max, &mut rng);
    let (halo_pos, halo_mass) = sample_sphere(&m.halo, n, gp.sphere_truncation, &mut rng);
    let (disc_pos, disc_mass) = sample_disc(&m.disc, n_disc, gp.disc_r_max, &mut rng);
    let (bulge_pos, bulge_mass) = sample_sphere(&m.bulge, n_bulge, gp.sphere_truncation, &mut rng);
    let mut p = Particles::new();
    let u = u_of_temperature(gp.gas_temperature_k, gp.gamma);
    let mut id = 0u64;
    let m_gas = gas_mass / n as f64;
    for x in &gas_pos {
        // Entropy set for the local analytic density (refined by the first density loop).
        let rho = m.gas.density(x.truncate().length(), x.z).max(1e-12);
        let a = crate::core::hydro::eos::entropy_from_u(gp.gamma, u, rho);
        let h = (3.0 * 50.0 * m_gas / (4.0 * PI * rho)).cbrt();
        p.push_gas(id, m_gas, *x, DVec3::ZERO, a, h.min(10.0));
        id += 1;
    }
    for (s, pos, mass) in [
        (Species::DarkMatter, &halo_pos, halo_mass / n as f64),
        (Species::Disc, &disc_pos, disc_mass / n_disc.max(1) as f64),
        (
            Species::Bulge,
            &bulge_pos,
            bulge_mass / n_bulge.max(1) as f64,
        ),
    ] {
        for x in pos.iter() {
            p.push(s, id, mass, *x, DVec3::ZERO);
            id += 1;
        }
    }
    metallicity_gradient(&mut p, gp.metallicity.0, gp.metallicity.1);
    set_velocities(&mut p, gp, &mut rng);
    if gp.relax_myr > 0.0 {
        p = relax(p, gp);
    }
    p
}

/// The seed's relaxation (ch. 5 §1.4): `relax_myr` of evolution with gravity
/// alone for every particle (the gas collisionless too), so the discs adjust
/// their dispersions without the annulus instability; then positions and
/// synchronous velocities are kept, the metallicity is set again from the new
/// radii and the gas is put back at its temperature on its SPH density.
pub fn relax(p: Particles, gp: &GalaxyParams) -> Particles {
    use crate::core::sim::{Physics, Simulation, TimeParams};
    use crate::core::units::myr_to_internal;
    let physics = Physics::gravity_only(
        GravityModel::Tree,
        GravityParams {
            softening: gp.softening,
            ..Default::default()
        },
    );
    let time = TimeParams {
        dt_max: myr_to_internal(5.0),
        ..Default::default()
    };
    let mut sim = Simulation::with_physics(p, physics, time, 0.0);
    let t_end = myr_to_internal(gp.relax_myr);
    // A line every 10 s of wall time, for runs watched through a log.
    let mut said = std::time::Instant::now();
    while sim.time() < t_end * (1.0 - 1e-12) {
        sim.step();
        if said.elapsed().as_secs_f64() >= 10.0 {
            tracing::info!(
                "relaxing: t = {:.1} / {} Myr (step {})",
                crate::core::units::internal_to_myr(sim.time()),
                gp.relax_myr,
                sim.step
            );
            said = std::time::Instant::now();
        }
    }
    let vel = sim.synchronous_velocities();
    let mut p = sim.particles;
    p.vel = vel;
    p.acc.fill(DVec3::ZERO);
    p.to_centre_of_mass_frame();
    metallicity_gradient(&mut p, gp.metallicity.0, gp.metallicity.1);
    let u = u_of_temperature(gp.gas_temperature_k, gp.gamma);
    super::gas::entropy_for_energy(&mut p, &crate::core::space::Boundary::Open, gp.gamma, u);
    p
}

/// Surface densities of the discs and the radial dispersion of eq. 5.4 on a
/// logarithmic radius grid (linear interpolation in ln R).
struct DiscProfiles {
    ln_r0: f64,
    dln: f64,
    /// (σ_R [km/s], [Σ_disc, Σ_gas] [1e10 M☉/kpc²]) at each node.
    nodes: Vec<(f64, [f64; 2])>,
}

impl DiscProfiles {
    fn new(m: &GalaxyModel, q: f64, r_max: f64) -> Self {
        let (ln_r0, ln_r1, n) = ((1e-3f64).ln(), r_max.ln(), 1500usize);
        let dln = (ln_r1 - ln_r0) / (n - 1) as f64;
        let nodes = (0..n)
            .map(|k| {
                let r = (ln_r0 + k as f64 * dln).exp();
                let sig = [m.disc.surface_density(r), m.gas.surface_density(r)];
                let (_, k2) = m.omega2_kappa2(r);
                // Eq. 5.4 with Σ the total (stars + gas) surface density.
                let sr = 3.36 * G * q * (sig[0] + sig[1]) / k2.max(1e-30).sqrt();
                (sr, sig)
            })
            .collect();
        Self { ln_r0, dln, nodes }
    }

    fn at(&self, r: f64) -> (f64, [f64; 2]) {
        let x =
            ((r.max(1e-3).ln() - self.ln_r0) / self.dln).clamp(0.0, (self.nodes.len() - 1) as f64);
        let k = (x as usize).min(self.nodes.len() - 2);
        let w = x - k as f64;
        let (a, b) = (self.nodes[k], self.nodes[k + 1]);
        let l = |u: f64, v: f64| u + w * (v - u);
        (l(a.0, b.0), [l(a.1[0], b.1[0]), l(a.1[1], b.1[1])])
    }
}

/// Disc velocities from Q and the tree accelerations, spheroid ones from Jeans.
fn set_velocities<R: Rng>(p: &mut Particles, gp: &GalaxyParams, rng: &mut R) {
    let m = &gp.model;
    let mut gravity = Gravity::new(
        GravityModel::Tree,
        GravityParams {
            softening: gp.softening,
            ..Default::default()
        },
    );
    gravity.prepare(p);
    let mut acc = vec![DVec3::ZERO; p.len()];
    let mut pot = vec![0.0; p.len()];
    gravity.accelerations(p, None, None, &mut acc, &mut pot);
    // Box–Muller: a standard normal deviate.
    let gauss = |rng: &mut R| -> f64 {
        let u: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
        let v: f64 = rng.random_range(0.0..1.0);
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    };
    let profiles = DiscProfiles::new(m, gp.toomre_q, gp.disc_r_max * 1.2);
    for (s, disc, which) in [(Species::Gas, m.gas, 1usize), (Species::Disc, m.disc, 0)] {
        let sigma_own = |r: f64| profiles.at(r).1[which];
        let sigma_r = |r: f64| profiles.at(r).0;
        for i in p.range(s) {
            let x = p.pos[i];
            let r = x.truncate().length().max(1e-6);
            let (o2, k2) = m.omega2_kappa2(r);
            let sr = sigma_r(r);
            let sphi = sr * (k2 / (4.0 * o2)).sqrt();
            let sz = (2.0 * PI * G * disc.b * sigma_own(r)).sqrt();
            // Circular speed from the tree: v_c² = R a_R with a_R inward.
            let rhat = DVec3::new(x.x / r, x.y / r, 0.0);
            let vc2 = (-acc[i].dot(rhat) * r).max(0.0);
            // Asymmetric drift (Hernquist 1993): v_φ² = v_c² + σ_R² (1 − κ²/4Ω² + d ln(Σ σ_R²)/d ln R).
            let dl = 0.01;
            let f = |rr: f64| (sigma_own(rr) * sigma_r(rr).powi(2)).ln();
            let slope = (f(r * (1.0 + dl)) - f(r * (1.0 - dl))) / (2.0 * dl);
            let vphi2 = vc2 + sr * sr * (1.0 - k2 / (4.0 * o2) + slope);
            let vphi = vphi2.max(0.0).sqrt() + sphi * gauss(rng);
            let vr = sr * gauss(rng);
            let vz = sz * gauss(rng);
            let phihat = DVec3::new(-rhat.y, rhat.x, 0.0);
            p.vel[i] = rhat * vr + phihat * vphi + DVec3::Z * vz;
        }
    }
    for (s, sph) in [(Species::DarkMatter, m.halo), (Species::Bulge, m.bulge)] {
        let r_max = gp.sphere_truncation * sph.r;
        // σ²(r) on a log grid (the Jeans integral is costly), interpolated in ln r.
        let (l0, l1, nodes) = ((1e-3 * sph.r).ln(), (1.01 * r_max).ln(), 400usize);
        let dl = (l1 - l0) / (nodes - 1) as f64;
        let table: Vec<f64> = (0..nodes)
            .map(|k| m.jeans_sigma2(&sph, (l0 + k as f64 * dl).exp(), r_max))
            .collect();
        let sigma2_at = |r: f64| {
            let x = ((r.max(1e-12).ln() - l0) / dl).clamp(0.0, (nodes - 1) as f64);
            let k = (x as usize).min(nodes - 2);
            table[k] + (x - k as f64) * (table[k + 1] - table[k])
        };
        for i in p.range(s) {
            let r = p.pos[i].length();
            let sigma = sigma2_at(r).max(0.0).sqrt();
            p.vel[i] = DVec3::new(gauss(rng), gauss(rng), gauss(rng)) * sigma;
        }
    }
    p.to_centre_of_mass_frame();
}
