//! With few active gas particles (most steps) the SPH step predicts every
//! smoothing length but the rest of the gas only where the targets' loops
//! read it. The run does not change by a bit: the Sb galaxy with every
//! module (3 × 3000 particles, stars forming) against the same run with
//! every gas particle predicted at every step.

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn sparse_prediction_matches_the_full_pass() {
    let cfg = crate::common::galaxy_3000();
    let mut sparse = baryon::setup::simulation(&cfg).unwrap();
    let mut full = baryon::setup::simulation(&cfg).unwrap();
    full.hydro.as_mut().expect("gas").predict_all = true;
    let (mut few, mut steps) = (0, 0);
    while steps < 40 {
        let a = sparse.step();
        let b = full.step();
        steps += 1;
        assert_eq!(a.n_active, b.n_active, "step {}", a.step);
        let ng = sparse
            .particles
            .count(baryon::core::particles::Species::Gas);
        if a.n_active_gas > 0 && a.n_active_gas * 64 < ng {
            few += 1;
        }
        let (p, q) = (&sparse.particles, &full.particles);
        crate::common::assert_same_motion(p, q, a.step);
        let (g, h) = (&p.gas, &q.gas);
        for (name, x, y) in [
            ("entropy", &g.entropy, &h.entropy),
            ("h", &g.h, &h.h),
            ("rho", &g.rho, &h.rho),
            ("dA/dt", &g.da_dt, &h.da_dt),
            ("div v", &g.div_v, &h.div_v),
            ("balsara", &g.balsara, &h.balsara),
            ("v_sig", &g.v_sig_max, &h.v_sig_max),
        ] {
            assert_eq!(bits(x), bits(y), "{name}, step {}", a.step);
        }
        assert_eq!(p.ti_end, q.ti_end, "step ends, step {}", a.step);
    }
    assert!(few >= 5, "{few} steps took the sparse prediction");
    assert!(
        sparse.star_totals.stars_formed > 0,
        "stars form in this test"
    );
}
