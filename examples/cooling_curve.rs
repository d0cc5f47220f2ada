//! Prints the seed's cooling function at n_H = 1 cm⁻³ (as seed figs. 4.8 and 4.14).
use baryon::core::cooling::seed::SeedCooling;

fn main() {
    let c = SeedCooling::new();
    println!("logT  feh  f_h2  log_metals  log_h2  log_total");
    for feh in [-3.0, -1.0, 0.0] {
        for f in [0.0, 0.1] {
            for k in 0..=16 {
                let lt = 2.0 + 0.25 * k as f64;
                let t = 10f64.powf(lt);
                let m = c.lambda_metals(t, 1.0, f, feh);
                let h = c.lambda_h2(t, 1.0, f);
                println!(
                    "{lt:.2} {feh:+.1} {f:.1} {:.3} {:.3} {:.3}",
                    m.log10(),
                    h.max(1e-300).log10(),
                    (m + h).log10()
                );
            }
        }
    }
}
