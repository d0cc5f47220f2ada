//! The runner asks for potentials only on the steps that report energies
//! (its stats rows, the step after a parameter change; synchronised steps
//! compute them anyway): the run itself does not change by a bit, the
//! reported rows get the potentials they got before, and `energies()` after
//! a step without them recomputes every particle's. Checked on the Sb galaxy
//! with every module (3 × 3000 particles, stars forming) against a run that
//! computes the potentials at every step.

use baryon::config::Config;
use baryon::runner::Runner;

fn galaxy() -> Config {
    crate::common::galaxy_3000()
}

#[test]
fn potentials_only_where_energies_are_reported() {
    let cfg = galaxy();
    // Rows every step: potentials at every step, as before.
    let mut every = Runner::new(baryon::setup::simulation(&cfg).unwrap(), 1);
    let mut rows = Runner::new(baryon::setup::simulation(&cfg).unwrap(), 4);
    let (mut row_steps, mut skipped) = (0, 0);
    for _ in 0..24 {
        let a = every.tick().unwrap().expect("running");
        let b = rows.tick().unwrap().expect("running");
        assert_eq!(a.step, b.step);
        let (pa, pb) = (&every.sim.particles, &rows.sim.particles);
        crate::common::assert_same_motion(pa, pb, a.step);
        let active = every.sim.active().to_vec();
        let same_pot = (0..pa.len())
            .filter(|&i| active[i])
            .all(|i| pa.pot[i].to_bits() == pb.pot[i].to_bits());
        if a.step.is_multiple_of(4) || a.synchronised {
            assert!(same_pot, "the potentials of a row's step, step {}", a.step);
            row_steps += 1;
        } else if !same_pot {
            skipped += 1;
        }
    }
    assert!(row_steps >= 6, "{row_steps} row steps");
    assert!(skipped > 0, "some steps really skip the potentials");
    assert!(
        every.sim.star_totals.stars_formed > 0,
        "stars form in this test"
    );
    // After a step without potentials the exact energies recompute them all.
    every.sim.want_potentials = true;
    rows.sim.want_potentials = false;
    every.sim.step();
    rows.sim.step();
    if !rows.sim.active().iter().all(|&a| a) {
        let (ea, eb) = (every.sim.energies(), rows.sim.energies());
        assert_eq!(ea.kinetic.to_bits(), eb.kinetic.to_bits());
        // Tree potentials of other walks (the step's relative criterion
        // against the geometric one of `energies`): equal to the tree's accuracy.
        let rel = (ea.potential - eb.potential).abs() / ea.potential.abs();
        assert!(
            rel < 1e-3,
            "potential energy {} vs {}",
            ea.potential,
            eb.potential
        );
        let stale = rows.sim.energies_as_computed();
        assert!(stale.potential.is_finite());
    }
}
