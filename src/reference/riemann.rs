//! Exact solution of the Riemann problem for an ideal gas (Toro 2009, ch. 4):
//! the star-region pressure from Newton iterations on the pressure function,
//! then sampling of the self-similar solution at x/t.

/// A primitive state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Density.
    pub rho: f64,
    /// Velocity.
    pub u: f64,
    /// Pressure.
    pub p: f64,
}

/// The exact solution of one Riemann problem.
#[derive(Clone, Copy, Debug)]
pub struct Riemann {
    /// Left state.
    pub left: State,
    /// Right state.
    pub right: State,
    /// Adiabatic index.
    pub gamma: f64,
    /// Pressure in the star region.
    pub p_star: f64,
    /// Velocity in the star region (of the contact).
    pub u_star: f64,
}

fn sound(s: &State, g: f64) -> f64 {
    (g * s.p / s.rho).sqrt()
}

/// Pressure function f_K(p) and its derivative (Toro eqs. 4.6–4.7, 4.37).
fn f_k(p: f64, s: &State, g: f64) -> (f64, f64) {
    let c = sound(s, g);
    if p > s.p {
        let a = 2.0 / ((g + 1.0) * s.rho);
        let b = (g - 1.0) / (g + 1.0) * s.p;
        let q = (a / (p + b)).sqrt();
        ((p - s.p) * q, q * (1.0 - 0.5 * (p - s.p) / (b + p)))
    } else {
        let e = (g - 1.0) / (2.0 * g);
        (
            2.0 * c / (g - 1.0) * ((p / s.p).powf(e) - 1.0),
            (p / s.p).powf(-(g + 1.0) / (2.0 * g)) / (s.rho * c),
        )
    }
}

impl Riemann {
    /// Solves the problem with the interface at x = 0, t = 0.
    pub fn new(left: State, right: State, gamma: f64) -> Self {
        let g = gamma;
        let mut p = 0.5 * (left.p + right.p);
        for _ in 0..100 {
            let (fl, dl) = f_k(p, &left, g);
            let (fr, dr) = f_k(p, &right, g);
            let f = fl + fr + right.u - left.u;
            let next = (p - f / (dl + dr)).max(1e-12);
            let done = (next - p).abs() < 1e-14 * p;
            p = next;
            if done {
                break;
            }
        }
        let (fl, _) = f_k(p, &left, g);
        let (fr, _) = f_k(p, &right, g);
        let u_star = 0.5 * (left.u + right.u) + 0.5 * (fr - fl);
        Self {
            left,
            right,
            gamma,
            p_star: p,
            u_star,
        }
    }

    /// The state at similarity coordinate s = x / t (Toro §4.5).
    pub fn sample(&self, s: f64) -> State {
        let g = self.gamma;
        let (ps, us) = (self.p_star, self.u_star);
        // Work on the side of the contact the point is on, mirrored to the left.
        let (k, sign) = if s <= us {
            (self.left, 1.0)
        } else {
            (
                State {
                    rho: self.right.rho,
                    u: -self.right.u,
                    p: self.right.p,
                },
                -1.0,
            )
        };
        let s = sign * s;
        let us = sign * us;
        let c = sound(&k, g);
        let out = if ps > k.p {
            // Shock.
            let r = ps / k.p;
            let gm = (g - 1.0) / (g + 1.0);
            let speed = k.u - c * ((g + 1.0) / (2.0 * g) * r + (g - 1.0) / (2.0 * g)).sqrt();
            if s < speed {
                k
            } else {
                State {
                    rho: k.rho * (r + gm) / (gm * r + 1.0),
                    u: us,
                    p: ps,
                }
            }
        } else {
            // Rarefaction.
            let head = k.u - c;
            let c_star = c * (ps / k.p).powf((g - 1.0) / (2.0 * g));
            let tail = us - c_star;
            if s < head {
                k
            } else if s > tail {
                State {
                    rho: k.rho * (ps / k.p).powf(1.0 / g),
                    u: us,
                    p: ps,
                }
            } else {
                let f = 2.0 / (g + 1.0) + (g - 1.0) / ((g + 1.0) * c) * (k.u - s);
                State {
                    rho: k.rho * f.powf(2.0 / (g - 1.0)),
                    u: 2.0 / (g + 1.0) * (c + (g - 1.0) / 2.0 * k.u + s),
                    p: k.p * f.powf(2.0 * g / (g - 1.0)),
                }
            }
        };
        State {
            rho: out.rho,
            u: sign * out.u,
            p: out.p,
        }
    }
}
