//! A reference integration of du/dt = H − rate(u) with an energy floor: RK4
//! with steps of 1e-4 of the local cooling time u / |du/dt| (far more accurate
//! than the scheme it checks, and sharing no code with it).

/// u after `dt` from `u0`, never below `floor` (where net cooling stops).
pub fn rk4(u0: f64, dt: f64, heat: f64, floor: f64, rate: impl Fn(f64) -> f64) -> f64 {
    let f = |u: f64| {
        let r = heat - rate(u);
        if u <= floor && r < 0.0 {
            0.0
        } else {
            r
        }
    };
    let (mut u, mut t) = (u0.max(floor), 0.0);
    while t < dt {
        let r = f(u);
        if r == 0.0 {
            break;
        }
        let h = (1e-4 * u / r.abs()).min(dt - t);
        let k1 = f(u);
        let k2 = f(u + 0.5 * h * k1);
        let k3 = f(u + 0.5 * h * k2);
        let k4 = f(u + h * k3);
        u = (u + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)).max(floor);
        t += h;
    }
    u
}
