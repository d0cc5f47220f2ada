//! Prints the stellar-disc surface density after/before the seed's gravity-only
//! relaxation in 2 kpc annuli, with the m = 2 amplitude C2 of each annulus after it
//! (a bar, not an axisymmetric ring, when large): `cargo run --release --example relax_profile -- N MYR [Q]`.
use baryon::core::particles::{Particles, Species};
use baryon::core::scene::galaxy::{relax, sb_galaxy, softening_for, GalaxyParams};

fn profile(p: &Particles) -> [f64; 7] {
    let mut s = [0.0f64; 7];
    for i in p.range(Species::Disc) {
        let k = ((p.pos[i].truncate().length() - 1.0) / 2.0).floor();
        if (0.0..7.0).contains(&k) {
            s[k as usize] += p.mass[i];
        }
    }
    s
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).map_or(10_000, |s| s.parse().unwrap());
    let myr: f64 = a.get(2).map_or(300.0, |s| s.parse().unwrap());
    let q: f64 = a.get(3).map_or(1.0, |s| s.parse().unwrap());
    let gp = GalaxyParams {
        toomre_q: q,
        n_per_type: n,
        softening: softening_for(3 * n),
        relax_myr: myr,
        seed: 5,
        ..Default::default()
    };
    let p0 = sb_galaxy(&GalaxyParams {
        relax_myr: 0.0,
        ..gp
    });
    let t = std::time::Instant::now();
    let p1 = relax(p0.clone(), &gp);
    let (x, y) = (profile(&p0), profile(&p1));
    println!(
        "N = 3 x {n}, {myr} Myr in {:.0} s",
        t.elapsed().as_secs_f64()
    );
    let edges: Vec<f64> = (0..=8)
        .map(|k| {
            if k == 0 {
                0.0
            } else {
                1.0 + 2.0 * (k - 1) as f64
            }
        })
        .collect();
    let r = p1.range(Species::Disc);
    let c2 = baryon::core::diagnostics::galaxy::fourier_modes(
        &p1.pos[r.clone()],
        &p1.mass[r],
        glam::DVec3::ZERO,
        &edges,
        2,
    );
    for k in 0..7 {
        println!(
            "R {:2}-{:2} kpc: {:.3}  C2 {:.3}",
            1 + 2 * k,
            3 + 2 * k,
            y[k] / x[k],
            c2[k + 1].amplitude
        );
    }
    println!("R  0- 1 kpc: C2 {:.3}", c2[0].amplitude);
}
