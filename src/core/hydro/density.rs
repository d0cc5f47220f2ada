//! SPH density by summation (eq. 3.27) with the smoothing length of each particle
//! set so that its kernel holds a fixed mass, (4π/3) h³ ρ = M_SPH (eq. 3.37), and
//! the grad-h correction f (eq. 3.40). With unequal particle masses (after star
//! formation) the constraint stays on mass, not on neighbour number (seed ch. 4 §5).

use super::kernel;
use crate::core::space::Boundary;
use crate::core::tree::neighbours::for_each_within_in;
use crate::core::tree::Tree;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Density, smoothing length and grad-h term of one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensityResult {
    /// Density [1e10 M☉/kpc³].
    pub rho: f64,
    /// Smoothing length, the kernel support [kpc].
    pub h: f64,
    /// ∂ρ/∂h [1e10 M☉/kpc⁴].
    pub drho_dh: f64,
    /// grad-h correction f = [1 + h/(3ρ) ∂ρ/∂h]⁻¹ (eq. 3.40).
    pub f_grad: f64,
    /// Neighbours inside h (the particle itself included).
    pub n_ngb: u32,
    /// Iterations the h solver took.
    pub iterations: u32,
}

/// Parameters of the smoothing-length solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensityParams {
    /// Mass in a kernel, M_SPH = N_ngb × m_gas,initial [1e10 M☉].
    pub kernel_mass: f64,
    /// Tolerance on |ln((4π/3) h³ ρ / M_SPH)| (≈ the relative error of the enclosed mass).
    pub tolerance: f64,
    /// Largest allowed smoothing length [kpc] (a lone particle stops here; below
    /// half the box side in a periodic box).
    pub h_max: f64,
}

/// ρ and ∂ρ/∂h at `x` for support `h`, summing over the tree's particles.
fn sum_at(tree: &Tree, boundary: &Boundary, x: DVec3, h: f64) -> (f64, f64, u32) {
    let (mut rho, mut drho, mut n) = (0.0, 0.0, 0u32);
    for_each_within_in(tree, boundary, x, h, |k, _, r2| {
        let r = r2.sqrt();
        rho += tree.mass[k] * kernel::w(r, h);
        drho += tree.mass[k] * kernel::dw_dh(r, h);
        n += 1;
    });
    (rho, drho, n)
}

/// Solves (4π/3) h³ ρ(h) = M at point `x` from the guess `h0` by Newton steps on
/// ln M(h) against ln h (d ln M / d ln h = 3 + h ρ'/ρ = 3/f), each step at most a
/// factor 2 in h, kept inside a bracket that log-bisection narrows when Newton
/// leaves it. The enclosed mass grows monotonically with h, so the root is unique.
pub fn solve_h(
    tree: &Tree,
    boundary: &Boundary,
    x: DVec3,
    h0: f64,
    p: &DensityParams,
) -> DensityResult {
    let target = p.kernel_mass;
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut h = h0.clamp(1e-12, p.h_max);
    let mut it = 0;
    loop {
        it += 1;
        let (rho, drho, n) = sum_at(tree, boundary, x, h);
        let mass = 4.0 / 3.0 * PI * h * h * h * rho;
        let g = (mass / target).ln();
        let converged = g.abs() < p.tolerance;
        let capped = h >= p.h_max && g < 0.0;
        if converged || capped || it >= 100 {
            // GADGET-2's guard: a lone particle (or a pathological h) gets no correction.
            let x = if rho > 0.0 { h / (3.0 * rho) * drho } else { 0.0 };
            let f_grad = if x > -0.9 { 1.0 / (1.0 + x) } else { 1.0 };
            return DensityResult {
                rho,
                h,
                drho_dh: drho,
                f_grad,
                n_ngb: n,
                iterations: it,
            };
        }
        if g < 0.0 {
            lo = lo.max(h);
        } else {
            hi = hi.min(h);
        }
        let slope = 3.0 + h * drho / rho;
        let step = if slope > 1e-3 {
            (-g / slope).clamp(-std::f64::consts::LN_2, std::f64::consts::LN_2)
        } else {
            std::f64::consts::LN_2
        };
        let newton = h * step.exp();
        h = if newton > lo && newton < hi {
            newton
        } else if lo > 0.0 && hi.is_finite() {
            (lo * hi).sqrt()
        } else {
            newton
        }
        .min(p.h_max);
    }
}

/// Density and smoothing length of every point in `targets` (tree positions),
/// in parallel, each starting from its guess.
pub fn density_all(
    tree: &Tree,
    boundary: &Boundary,
    targets: &[usize],
    guesses: &[f64],
    p: &DensityParams,
) -> Vec<DensityResult> {
    targets
        .par_iter()
        .zip(guesses)
        .map(|(&k, &h0)| solve_h(tree, boundary, tree.pos[k], h0, p))
        .collect()
}
