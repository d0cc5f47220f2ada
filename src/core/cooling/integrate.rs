//! Integration of the energy equation with radiative cooling at fixed density
//! (seed eq. 4.30, isochoric): du/dt = H − Λ(u)/ρ, with H the heating rate
//! (viscosity) and Λ the volume cooling rate.
//!
//! A step is explicit when the explicit change is below a fraction (0.1) of u,
//! as in the seed (Heun's second-order rule, when it agrees with the Euler
//! estimate to 1% of u). Otherwise it is cut into substeps, each changing u by about
//! that fraction and each solved implicitly (the trapezoidal rule, second
//! order, solved on a bracket as GADGET's `DoCooling` does, by false position), so that
//! any cooling time from 1e-8 to 1e3 steps is followed accurately and never
//! oscillates; a particle on the floor with net cooling stays there; after
//! [`CoolingSolver::max_substeps`] substeps the rest of the step is one
//! backward-Euler substep (L-stable: lands at equilibrium or on the floor). The result is never
//! below the floor and never NaN for finite inputs.

/// Settings of the cooling integration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoolingSolver {
    /// Largest relative change of u in an explicit step (the seed's 0.1).
    pub max_change: f64,
    /// Relative change of u aimed at in each implicit substep.
    pub substep_change: f64,
    /// Most substeps per step before the remainder is taken in one implicit substep.
    pub max_substeps: u32,
    /// Most root-finding iterations of an implicit substep (Illinois false position).
    pub bisections: u32,
}

impl Default for CoolingSolver {
    fn default() -> Self {
        Self {
            max_change: 0.1,
            substep_change: 0.05,
            max_substeps: 1000,
            bisections: 60,
        }
    }
}

/// What an integration did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CoolingReport {
    /// Substeps taken (1 for an explicit step).
    pub substeps: u32,
    /// Cooling-rate evaluations.
    pub evaluations: u32,
    /// True when the step ended on the floor.
    pub on_floor: bool,
}

impl CoolingSolver {
    /// Advances u over `dt` with heating `heat` (per unit mass and time) and the
    /// cooling `rate(u)` = Λ/ρ (per unit mass and time, ≥ 0 for cooling), never
    /// below `u_floor`. Units are the caller's, consistent.
    pub fn advance(
        &self,
        u0: f64,
        dt: f64,
        heat: f64,
        u_floor: f64,
        rate: impl Fn(f64) -> f64,
    ) -> (f64, CoolingReport) {
        let mut rep = CoolingReport::default();
        let mut eval = |u: f64| {
            rep.evaluations += 1;
            let r = rate(u);
            if r.is_finite() {
                r
            } else {
                0.0
            }
        };
        let mut u = u0.max(u_floor);
        let mut left = dt.max(0.0);
        // The rate at u when the last substep already evaluated it (its root).
        let mut known: Option<f64> = None;
        while left > 0.0 {
            let r = heat - known.take().unwrap_or_else(|| eval(u));
            if u <= u_floor && r <= 0.0 {
                rep.on_floor = true;
                break;
            }
            let explicit = r * left;
            if explicit.abs() <= self.max_change * u {
                // Heun's rule, kept when it agrees with the Euler step to a tenth
                // of the allowed change (the rate may fall steeply, e.g. just
                // above 10^4 K, within a 10% change of u).
                let u1 = (u + explicit).max(u_floor);
                let r1 = heat - eval(u1);
                let u2 = (u + 0.5 * left * (r + r1)).max(u_floor);
                if (u2 - u1).abs() <= 0.1 * self.max_change * u {
                    u = u2;
                    rep.substeps += 1;
                    break;
                }
            }
            {
                let last = rep.substeps + 1 >= self.max_substeps;
                let h = if last {
                    left
                } else {
                    (self.substep_change * u / r.abs()).min(left)
                };
                // Trapezoidal (second order) while the substeps are short; the
                // catch-all last one is backward Euler (L-stable: no overshoot).
                let step = Implicit {
                    u,
                    h,
                    heat,
                    rate_now: (!last).then_some(heat - r),
                    net: r,
                    u_floor,
                };
                let rate;
                (u, rate) = self.implicit(&step, &mut eval);
                known = Some(rate);
                left -= h;
            }
            rep.substeps += 1;
        }
        rep.substeps = rep.substeps.max(1);
        rep.on_floor = rep.on_floor || u <= u_floor;
        (u, rep)
    }

    /// One implicit substep by root finding: backward Euler u′ = u + h (H − rate(u′))
    /// when `rate_now` is `None`, else the trapezoidal rule u′ = u + h (H −
    /// (rate(u) + rate(u′))/2). Returns u′ and rate(u′). The residual is ≥ 0 at the
    /// top of the bracket (cooling only lowers u); when it is already ≥ 0 at
    /// the floor the floor is the answer.
    fn implicit(&self, s: &Implicit, eval: &mut impl FnMut(f64) -> f64) -> (f64, f64) {
        let (w, fixed) = match s.rate_now {
            None => (1.0, s.heat),
            Some(r0) => (0.5, s.heat - 0.5 * r0),
        };
        let (u, h) = (s.u, s.h);
        // x, the residual at x and the rate there.
        let mut at = |x: f64| {
            let rate = eval(x);
            (x, x - u - h * (fixed - w * rate), rate)
        };
        // The bracket that always holds: [floor, top].
        let floor = s.u_floor;
        let top = (u + h * fixed.max(0.0)).max(floor);
        // A narrower one first, twice the Euler change about u (the substep
        // is sized for a change of `substep_change`): the false position
        // then needs a few iterations rather than a dozen. Where its ends
        // do not bracket the root they bound it from one side, and the wide
        // end takes their place.
        let reach = 2.0 * (h * s.net).abs();
        let (near_lo, near_hi) = ((u - reach).max(floor), (u + reach).min(top));
        let (lo, hi) = if near_lo < near_hi {
            let a = at(near_lo);
            if a.1 >= 0.0 {
                // The root lies below: [floor, near_lo].
                (if floor < a.0 { at(floor) } else { a }, a)
            } else {
                let b = at(near_hi);
                if b.1 > 0.0 {
                    (a, b)
                } else {
                    // The root lies above: [near_hi, top].
                    (b, if b.0 < top { at(top) } else { b })
                }
            }
        } else {
            let a = at(floor);
            if a.1 >= 0.0 {
                return (a.0, a.2);
            }
            (a, at(top))
        };
        if lo.1 >= 0.0 {
            return (lo.0, lo.2);
        }
        if hi.1 <= 0.0 {
            return (hi.0, hi.2);
        }
        let ((mut lo, mut f_lo, mut r_lo), (mut hi, mut f_hi, mut r_hi)) = (lo, hi);
        // Illinois false position on the bracket: superlinear on these smooth
        // residuals, and never leaves the bracket (so never below the floor).
        let mut side = 0i8;
        for _ in 0..self.bisections {
            let mut mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
            if !(mid > lo && mid < hi) {
                mid = 0.5 * (lo + hi);
            }
            let (_, fm, rm) = at(mid);
            if fm > 0.0 {
                (hi, f_hi, r_hi) = (mid, fm, rm);
                if side == 1 {
                    f_lo *= 0.5;
                }
                side = 1;
            } else {
                (lo, f_lo, r_lo) = (mid, fm, rm);
                if side == -1 {
                    f_hi *= 0.5;
                }
                side = -1;
            }
            if hi - lo <= 1e-8 * hi || fm.abs() <= 1e-10 * hi {
                break;
            }
        }
        if f_hi.abs() < f_lo.abs() {
            (hi, r_hi)
        } else {
            (lo, r_lo)
        }
    }
}

/// One implicit substep's inputs (see [`CoolingSolver::implicit`]).
struct Implicit {
    /// u at the start of the substep.
    u: f64,
    /// The substep's length.
    h: f64,
    /// The heating rate H.
    heat: f64,
    /// rate(u) for the trapezoidal rule, `None` for backward Euler.
    rate_now: Option<f64>,
    /// The net rate at u, H − rate(u) (sizes the first bracket).
    net: f64,
    /// The energy floor.
    u_floor: f64,
}
