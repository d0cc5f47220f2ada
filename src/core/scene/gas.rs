//! The hydro test scenes: a uniform box at rest, the Sod shock tube, the Sedov
//! point explosion and the Evrard collapse (SWIFT's `examples/` set). Sod, Sedov
//! and the box are periodic and gravity-free; Evrard is open and self-gravitating.
//! Quantities are in internal units (kpc, km/s, 1e10 M☉; time unit 977.8 Myr);
//! with gravity off the equations are scale-free, so unit densities and
//! pressures reproduce the dimensionless problems.

use crate::core::particles::Particles;
use crate::core::space::Boundary;
use crate::core::units::G;
use crate::core::units::GAMMA_MONATOMIC;
use glam::DVec3;

/// Points of an nx × ny × nz cubic lattice of spacing `dx`, cell-centred, from `origin`.
pub fn lattice(n: [usize; 3], dx: f64, origin: DVec3) -> Vec<DVec3> {
    let mut pos = Vec::with_capacity(n[0] * n[1] * n[2]);
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                pos.push(origin + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * dx);
            }
        }
    }
    pos
}

/// Smoothing-length guess for particles of mass m at density ρ and N_ngb neighbours [kpc].
pub fn h_guess(m: f64, rho: f64, n_ngb: f64) -> f64 {
    (3.0 * n_ngb * m / (4.0 * std::f64::consts::PI * rho)).cbrt()
}

/// A uniform periodic gas box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GasBoxParams {
    /// Particles per side.
    pub n_side: usize,
    /// Box side [kpc].
    pub size: f64,
    /// Density [1e10 M☉/kpc³].
    pub density: f64,
    /// Pressure [1e10 M☉/kpc³ (km/s)²].
    pub pressure: f64,
    /// Bulk velocity of the whole box [km/s].
    pub velocity: DVec3,
    /// Adiabatic index γ.
    pub gamma: f64,
}

/// A cubic lattice at uniform density and pressure, moving with `velocity`.
pub fn gas_box(p: &GasBoxParams) -> (Particles, Boundary) {
    let dx = p.size / p.n_side as f64;
    let m = p.density * dx * dx * dx;
    let a = p.pressure / p.density.powf(p.gamma);
    let mut out = Particles::new();
    for (k, x) in lattice([p.n_side; 3], dx, DVec3::ZERO)
        .into_iter()
        .enumerate()
    {
        out.push_gas(k as u64, m, x, p.velocity, a, h_guess(m, p.density, 50.0));
    }
    (
        out,
        Boundary::Periodic {
            size: DVec3::splat(p.size),
        },
    )
}

/// Sets each gas particle's entropy so that its pressure, with the SPH density it
/// will have at the first step (N_ngb = 50), equals `pressure(x)`: a jump in
/// density then carries no spurious pressure blip from the kernel smoothing.
pub fn entropy_for_pressure(
    p: &mut Particles,
    boundary: &Boundary,
    gamma: f64,
    pressure: impl Fn(DVec3) -> f64,
) {
    for (i, rho, h) in sph_densities(p, boundary) {
        p.gas.entropy[i] = pressure(p.pos[i]) / rho.powf(gamma);
        p.gas.h[i] = h;
    }
}

/// Sets each gas particle's entropy for the specific energy `u` [(km/s)²] at
/// the SPH density it will have at the first step (N_ngb = 50).
pub fn entropy_for_energy(p: &mut Particles, boundary: &Boundary, gamma: f64, u: f64) {
    let ng = p.count(crate::core::particles::Species::Gas);
    entropy_for_energies(p, boundary, gamma, &vec![u; ng]);
}

/// Sets gas particle i's entropy for its specific energy `u[i]` [(km/s)²] at
/// the SPH density it will have at the first step (N_ngb = 50).
pub fn entropy_for_energies(p: &mut Particles, boundary: &Boundary, gamma: f64, u: &[f64]) {
    for (i, rho, h) in sph_densities(p, boundary) {
        p.gas.entropy[i] = crate::core::hydro::eos::entropy_from_u(gamma, u[i], rho);
        p.gas.rho[i] = rho;
        p.gas.h[i] = h;
    }
}

/// Fills the gas density and smoothing length (N_ngb = 50) where a scene left
/// them unset, keeping the entropies.
pub fn fill_densities(p: &mut Particles, boundary: &Boundary) {
    let ng = p.count(crate::core::particles::Species::Gas);
    if p.gas.rho[..ng].iter().all(|&r| r > 0.0) {
        return;
    }
    for (i, rho, h) in sph_densities(p, boundary) {
        p.gas.rho[i] = rho;
        p.gas.h[i] = h;
    }
}

/// SPH density and smoothing length (N_ngb = 50, from the current guesses) of
/// every gas particle: (index, ρ, h).
fn sph_densities(p: &Particles, boundary: &Boundary) -> Vec<(usize, f64, f64)> {
    use crate::core::hydro::density::{density_all, DensityParams};
    use crate::core::tree::{Tree, TreeShape};
    let ng = p.count(crate::core::particles::Species::Gas);
    let tree = Tree::build(&p.pos[..ng], &p.mass[..ng], TreeShape::default());
    let m = p.mass[..ng].iter().sum::<f64>() / ng as f64;
    let dp = DensityParams {
        kernel_mass: 50.0 * m,
        tolerance: 1e-6,
        h_max: 0.998 * boundary.max_radius().min(1e3),
    };
    let targets: Vec<usize> = (0..ng).collect();
    let guesses: Vec<f64> = tree.order.iter().map(|&i| p.gas.h[i as usize]).collect();
    let d = density_all(&tree, boundary, &targets, &guesses, &dp, None);
    d.iter()
        .enumerate()
        .map(|(k, r)| (tree.order[k] as usize, r.rho, r.h))
        .collect()
}

/// A glass: `n` points in the periodic unit cube with no lattice planes, made by
/// letting random points settle under SPH pressure with strong damping, as SWIFT
/// makes its `glassCube` files. A lattice is an equilibrium too, but a lattice
/// stretched along one axis (a 1D rarefaction) keeps only ~3 particle planes
/// inside a kernel and its errors stop falling with resolution.
pub fn glass(n: usize, seed: u64) -> Vec<DVec3> {
    use crate::core::hydro::sph::HydroParams;
    use crate::core::sim::{Physics, Simulation, TimeParams};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let boundary = Boundary::Periodic { size: DVec3::ONE };
    let m = 1.0 / n as f64;
    let mut p = Particles::new();
    for k in 0..n {
        let x = DVec3::new(rng.random(), rng.random(), rng.random());
        p.push_gas(k as u64, m, x, DVec3::ZERO, 1.0, h_guess(m, 1.0, 50.0));
    }
    let physics = Physics::gas_only(
        boundary,
        HydroParams {
            alpha: 0.0,
            limiter_bins: None,
            ..Default::default()
        },
    );
    // c = 1.3 and h ≈ 0.2 n^(-1/3) · 2.3: one step of about a tenth of a sound
    // crossing of h; velocities are damped every step so the points creep to rest.
    let dt = 0.1 * 2.3 * (1.0 / n as f64).cbrt();
    let time = TimeParams {
        eta: 0.025,
        dt_max: dt,
        reorder_every: 16,
    };
    let mut sim = Simulation::with_physics(p, physics, time, 0.0);
    for _ in 0..200 {
        sim.step();
        for v in &mut sim.particles.vel {
            *v *= 0.5;
        }
        // Keep the gas isentropic: relaxation, not heating.
        for a in &mut sim.particles.gas.entropy {
            *a = 1.0;
        }
    }
    let p = &sim.particles;
    let mut out: Vec<(u64, DVec3)> = p.id.iter().copied().zip(p.pos.iter().copied()).collect();
    out.sort_by_key(|&(id, _)| id);
    out.into_iter().map(|(_, x)| x).collect()
}

/// The Sod (1978) shock tube in a periodic 3D box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SodParams {
    /// Glass tiles per unit length: the cross-section is one tile, 1/tiles wide,
    /// and the mean dense-side spacing is 1 / (tiles × ∛glass_particles).
    pub tiles_per_length: usize,
    /// Particles in a dense-side glass tile (the thin side's tile has 1/8 as many).
    pub glass_particles: usize,
    /// Left (dense) state: density, pressure.
    pub left: (f64, f64),
    /// Right state: density, pressure; the density must be left / 8 (equal masses).
    pub right: (f64, f64),
    /// Adiabatic index γ.
    pub gamma: f64,
}

impl Default for SodParams {
    fn default() -> Self {
        Self {
            tiles_per_length: 6,
            glass_particles: 1216,
            left: (1.0, 1.0),
            right: (0.125, 0.1),
            gamma: GAMMA_MONATOMIC,
        }
    }
}

/// Sod tube along x in [0, 2): the left state fills [0, 1), the right [1, 2), so
/// the interface of interest is at x = 1 (the periodic one at x = 0 sends its
/// waves away from it). Each side is tiled with a glass (equal particle masses,
/// 8 times fewer in a thin-side tile); entropies follow from the SPH densities
/// (see [`entropy_for_pressure`]).
pub fn sod(p: &SodParams) -> (Particles, Boundary) {
    let k = p.tiles_per_length;
    let w = 1.0 / k as f64;
    let dense = glass(p.glass_particles, 7);
    let thin = glass((p.glass_particles / 8).max(1), 8);
    let m = p.left.0 * w * w * w / dense.len() as f64;
    let mut out = Particles::new();
    let mut id = 0u64;
    for (tile, x0) in [(&dense, 0.0), (&thin, 1.0)] {
        let rho = m * tile.len() as f64 / (w * w * w);
        for t in 0..k {
            for x in tile.iter() {
                let pos = DVec3::new(x0 + (t as f64 + x.x) * w, x.y * w, x.z * w);
                out.push_gas(id, m, pos, DVec3::ZERO, 1.0, h_guess(m, rho, 50.0));
                id += 1;
            }
        }
    }
    let boundary = Boundary::Periodic {
        size: DVec3::new(2.0, w, w),
    };
    let (pl, pr) = (p.left.1, p.right.1);
    entropy_for_pressure(&mut out, &boundary, p.gamma, |x| {
        if x.x < 1.0 {
            pl
        } else {
            pr
        }
    });
    (out, boundary)
}

/// The Sedov–Taylor point explosion in a uniform periodic box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SedovParams {
    /// Particles per side.
    pub n_side: usize,
    /// Box side [kpc].
    pub size: f64,
    /// Ambient density [1e10 M☉/kpc³].
    pub density: f64,
    /// Explosion energy [1e10 M☉ (km/s)²].
    pub energy: f64,
    /// Ambient thermal energy as a fraction of the explosion energy.
    pub ambient_fraction: f64,
    /// The energy goes to the particles closer to the centre than this many lattice spacings.
    pub injection_cells: f64,
    /// Adiabatic index γ.
    pub gamma: f64,
}

impl Default for SedovParams {
    fn default() -> Self {
        Self {
            n_side: 32,
            size: 1.0,
            density: 1.0,
            energy: 1.0,
            ambient_fraction: 1e-6,
            injection_cells: 2.0,
            gamma: GAMMA_MONATOMIC,
        }
    }
}

/// A lattice with the explosion energy shared equally, as thermal energy, by
/// the particles near the centre of the box.
pub fn sedov(p: &SedovParams) -> (Particles, Boundary) {
    let n = p.n_side;
    let dx = p.size / n as f64;
    let m = p.density * dx * dx * dx;
    let total_mass = m * (n * n * n) as f64;
    let u_ambient = p.ambient_fraction * p.energy / total_mass;
    let centre = DVec3::splat(0.5 * p.size);
    let pos = lattice([n; 3], dx, DVec3::ZERO);
    let hot = |x: &DVec3| (*x - centre).length() < p.injection_cells * dx;
    let n_hot = pos.iter().filter(|x| hot(x)).count().max(1);
    let u_hot = p.energy / (n_hot as f64 * m);
    let mut out = Particles::new();
    for (k, x) in pos.into_iter().enumerate() {
        let u = if hot(&x) { u_hot } else { u_ambient };
        let a = crate::core::hydro::eos::entropy_from_u(p.gamma, u, p.density);
        out.push_gas(k as u64, m, x, DVec3::ZERO, a, h_guess(m, p.density, 50.0));
    }
    (
        out,
        Boundary::Periodic {
            size: DVec3::splat(p.size),
        },
    )
}

/// The Evrard (1988) adiabatic collapse of a cold gas sphere with ρ ∝ 1/r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvrardParams {
    /// Approximate number of particles.
    pub n: usize,
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Radius [kpc].
    pub radius: f64,
    /// Specific internal energy in units of G M / R (Evrard's 0.05).
    pub u_over_gm_r: f64,
    /// Adiabatic index γ.
    pub gamma: f64,
}

impl EvrardParams {
    /// The dynamical time sqrt(R³ / (G M)), the unit of Evrard's times [internal].
    pub fn time_unit(&self) -> f64 {
        (self.radius.powi(3) / (G * self.mass)).sqrt()
    }
}

/// A cubic lattice cut to a sphere and stretched radially, r → R (r/R)^(3/2), so
/// that the enclosed mass goes as r² (ρ = M / (2π R² r)); at rest, u uniform.
pub fn evrard(p: &EvrardParams) -> Particles {
    let side = (2.0 * (3.0 * p.n as f64 / (4.0 * std::f64::consts::PI)).cbrt()).ceil() as usize;
    let dx = 2.0 / side as f64;
    let unit: Vec<DVec3> = lattice([side; 3], dx, DVec3::splat(-1.0))
        .into_iter()
        .filter(|x| x.length() < 1.0)
        .collect();
    let m = p.mass / unit.len() as f64;
    let u = p.u_over_gm_r * G * p.mass / p.radius;
    let mut out = Particles::new();
    for (k, x) in unit.into_iter().enumerate() {
        let r = x.length();
        let stretched = x * r.sqrt() * p.radius;
        let rr = (r.powf(1.5) * p.radius).max(1e-3 * p.radius);
        let rho = p.mass / (2.0 * std::f64::consts::PI * p.radius * p.radius * rr);
        let a = crate::core::hydro::eos::entropy_from_u(p.gamma, u, rho);
        out.push_gas(
            k as u64,
            m,
            stretched,
            DVec3::ZERO,
            a,
            h_guess(m, rho, 50.0),
        );
    }
    out
}

/// The cooling box: one gas particle per combination of hydrogen density,
/// temperature, metallicity and H2 fraction, far apart and at rest, so that
/// with only the `cooling` module each cools on its own at fixed density.
#[derive(Clone, Debug, PartialEq)]
pub struct CoolingBoxParams {
    /// Hydrogen number densities [cm⁻³].
    pub n_h_cm3: Vec<f64>,
    /// Initial temperatures [K].
    pub temperature_k: Vec<f64>,
    /// Metallicities [Fe/H].
    pub metallicity_feh: Vec<f64>,
    /// H2 mass fractions of the hydrogen.
    pub h2_fraction: Vec<f64>,
    /// Adiabatic index γ.
    pub gamma: f64,
}

pub use crate::core::units::{rho_of_n_h, u_of_temperature};

/// The particles of a cooling box, 1 kpc apart, of 1 M☉ each.
pub fn cooling_box(p: &CoolingBoxParams) -> Particles {
    let mut out = Particles::new();
    let mut id = 0u64;
    for &n_h in &p.n_h_cm3 {
        for &t in &p.temperature_k {
            for &feh in &p.metallicity_feh {
                for &f in &p.h2_fraction {
                    let rho = rho_of_n_h(n_h);
                    let a = crate::core::hydro::eos::entropy_from_u(
                        p.gamma,
                        u_of_temperature(t, p.gamma),
                        rho,
                    );
                    let x = DVec3::new(id as f64, 0.0, 0.0);
                    out.push_gas(id, 1e-10, x, DVec3::ZERO, a, 0.1);
                    let i = out.count(crate::core::particles::Species::Gas) - 1;
                    out.gas.rho[i] = rho;
                    out.gas.metallicity[i] = feh;
                    out.gas.h2_fraction[i] = f;
                    id += 1;
                }
            }
        }
    }
    out
}
