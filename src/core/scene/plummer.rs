//! A self-gravitating Plummer sphere in equilibrium (Aarseth, Hénon & Wielen 1974).

use crate::core::particles::{Particles, Species};
use crate::core::units::G;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

/// Parameters of a Plummer sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlummerParams {
    /// Number of particles.
    pub n: usize,
    /// Total mass [1e10 M☉].
    pub mass: f64,
    /// Plummer scale radius a [kpc].
    pub scale_radius: f64,
    /// Radii are drawn below this many scale radii (the mass beyond is dropped and
    /// the particle masses renormalised to `mass`).
    pub truncation: f64,
}

impl PlummerParams {
    /// Total energy of the untruncated sphere, −3π G M² / (64 a) [1e10 M☉ (km/s)²].
    pub fn energy(&self) -> f64 {
        -3.0 * PI * G * self.mass * self.mass / (64.0 * self.scale_radius)
    }

    /// Crossing time G M^{5/2} / (2|E|)^{3/2} [internal time units].
    pub fn crossing_time(&self) -> f64 {
        G * self.mass.powf(2.5) / (2.0 * self.energy().abs()).powf(1.5)
    }
}

/// Unit vector uniformly distributed on the sphere.
pub fn random_direction<R: Rng>(rng: &mut R) -> DVec3 {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// Samples the sphere, as dark-matter particles, at rest in its centre-of-mass frame.
pub fn plummer(params: &PlummerParams, seed: u64) -> Particles {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let a = params.scale_radius;
    let c = params.truncation;
    // Mass fraction inside the truncation radius: c³/(1+c²)^{3/2}.
    let x_max = c * c * c / (1.0 + c * c).powf(1.5);
    let m = params.mass / params.n as f64;
    let mut p = Particles::new();
    for i in 0..params.n {
        let x: f64 = rng.random_range(1e-10..x_max);
        let r = a / (x.powf(-2.0 / 3.0) - 1.0).sqrt();
        let pos = r * random_direction(&mut rng);
        // Speed from the distribution function: q = v/v_esc with g(q) = q²(1−q²)^{7/2}.
        let q = loop {
            let q: f64 = rng.random();
            let y: f64 = rng.random_range(0.0..0.1);
            if y < q * q * (1.0 - q * q).powf(3.5) {
                break q;
            }
        };
        let v_esc = (2.0 * G * params.mass / a).sqrt() * (1.0 + r * r / (a * a)).powf(-0.25);
        let vel = q * v_esc * random_direction(&mut rng);
        p.push(Species::DarkMatter, i as u64, m, pos, vel);
    }
    p.to_centre_of_mass_frame();
    p
}
