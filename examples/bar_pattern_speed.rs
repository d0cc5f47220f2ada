//! Pattern speed of the bar that forms in the stellar disc during the seed's
//! gravity-only relaxation, from the m = 2 phase inside 4 kpc at two times:
//! `cargo run --release --example bar_pattern_speed -- N MYR DT_MYR`.
use baryon::core::diagnostics::galaxy::fourier_modes;
use baryon::core::particles::{Particles, Species};
use baryon::core::scene::galaxy::{relax, sb_galaxy, softening_for, GalaxyParams};

/// m = 2 phase [rad] and amplitude of the stellar disc between 1 and 4 kpc.
fn bar(p: &Particles) -> (f64, f64) {
    let r = p.range(Species::Disc);
    let m = fourier_modes(
        &p.pos[r.clone()],
        &p.mass[r],
        glam::DVec3::ZERO,
        &[1.0, 4.0],
        2,
    );
    // The seed's φ = arctan(a/b); the position angle of the bar is half of it.
    (m[0].a.atan2(m[0].b), m[0].amplitude)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(10_000, |s| s.parse().unwrap());
    let myr: f64 = a.get(2).map_or(300.0, |s| s.parse().unwrap());
    let dt: f64 = a.get(3).map_or(5.0, |s| s.parse().unwrap());
    let gp = GalaxyParams {
        n_per_type: n,
        softening: softening_for(3 * n),
        relax_myr: myr,
        seed: 5,
        ..Default::default()
    };
    let p0 = relax(
        sb_galaxy(&GalaxyParams {
            relax_myr: 0.0,
            ..gp
        }),
        &gp,
    );
    let p1 = relax(
        p0.clone(),
        &GalaxyParams {
            relax_myr: dt,
            ..gp
        },
    );
    let ((f0, c0), (f1, c1)) = (bar(&p0), bar(&p1));
    // φ(m=2) turns twice as fast as the bar; unwrap to the smallest turn.
    let mut d = f1 - f0;
    d -= (d / (2.0 * std::f64::consts::PI)).round() * 2.0 * std::f64::consts::PI;
    // In internal units (kpc, km/s) a rate in rad per time unit is in km/s/kpc.
    let km_s_kpc = 0.5 * d.abs() / (dt / baryon::core::units::TIME_UNIT_MYR);
    println!(
        "C2(1-4 kpc) {c0:.3} at {myr} Myr, {c1:.3} at {} Myr; pattern speed {km_s_kpc:.1} km/s/kpc",
        myr + dt
    );
}
