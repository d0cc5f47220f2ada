//! `baryon bench branching`: K variants of the fiducial galaxy forked from one
//! run against the same K variants run separately, on the same cores: wall
//! time to reach the same simulated time from the relaxed initial conditions
//! (cached, so made once for both), the shared stretch included. The
//! separate runs are the same physics (each runs the shared stretch itself,
//! then takes its variant), so their end states must equal the branched
//! variants' bit for bit: the bench checks that too. Order: branched,
//! separate, branched (the machine's drift shows as the two branched times).

use crate::branch::{Family, Variant};
use crate::core::units::myr_to_internal;
use crate::runner::Runner;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// The variants timed: the fiducial run and two of the seed's grid.
const VARIANTS: [&str; 2] = ["a0p1:feedback.efficiency=0.1", "no_h2:h2=off"];

/// `baryon bench branching`: the galaxy at `n` per type, forked after
/// `shared_myr` into [`VARIANTS`] plus base, each run `after_myr` further;
/// `branching.txt` in `out`.
pub fn run(n: usize, shared_myr: f64, after_myr: f64, out: &Path) -> std::io::Result<()> {
    let mut cfg = super::galaxy::fiducial(n)?;
    // No snapshots or tables: the separate runs write nothing either.
    cfg.output.snapshot_every_myr = 0.0;
    cfg.output.galaxy_tables = false;
    let variants: Vec<Variant> = VARIANTS
        .iter()
        .map(|t| Variant::parse(t).map_err(std::io::Error::other))
        .collect::<Result<_, _>>()?;
    let (t_fork, t_end) = (
        myr_to_internal(shared_myr),
        myr_to_internal(shared_myr + after_myr),
    );
    let stop = AtomicBool::new(false);
    let start = || -> std::io::Result<Runner> {
        let sim = crate::setup::simulation(&cfg).map_err(super::config_error)?;
        let mut r = Runner::new(sim, cfg.output.stats_every).with_parameters_of(&cfg);
        r.run_until(t_fork, &stop, |_| {})?;
        Ok(r)
    };
    let dir = std::env::temp_dir().join(format!("baryon-bench-branching-{}", std::process::id()));
    let branched = || -> std::io::Result<(f64, Vec<crate::core::sim::SimState>)> {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)?;
        let t0 = Instant::now();
        let mut trunk = start()?;
        let opts = crate::outputs::Options {
            live: false,
            recordings: false,
            checkpoints: false,
            ..crate::outputs::Options::run()
        };
        let (shared, _) = crate::outputs::attach_shared(&cfg, &dir, &mut trunk, &opts)?;
        let mut family = Family::new(trunk, shared, &cfg, &dir, &opts);
        let texts: Vec<String> = VARIANTS.iter().map(|t| t.to_string()).collect();
        family.fork(&texts)?;
        for b in &mut family.branches {
            b.t_end = t_end;
        }
        family.run(&stop, None, None, |_| {}, |_, _, _| {})?;
        let mut branches = std::mem::take(&mut family.branches);
        let wall = t0.elapsed().as_secs_f64();
        let mut states = Vec::new();
        for b in &mut branches {
            b.outcome.take().unwrap_or(Ok(()))?;
            states.push(b.runner.sim.state());
        }
        Ok((wall, states))
    };
    let separate = || -> std::io::Result<(f64, Vec<crate::core::sim::SimState>)> {
        let t0 = Instant::now();
        let mut states = Vec::new();
        for v in std::iter::once(Variant::base()).chain(variants.iter().cloned()) {
            let trunk = start()?;
            let (sim, parameters, _) = v
                .apply(trunk.sim.state(), &trunk.parameters, &cfg)
                .map_err(std::io::Error::other)?;
            let mut r = Runner::new(sim, cfg.output.stats_every);
            r.parameters = parameters;
            r.run_until(t_end, &stop, |_| {})?;
            states.push(r.sim.state());
        }
        Ok((t0.elapsed().as_secs_f64(), states))
    };
    let (b1, sb) = branched()?;
    let (s, ss) = separate()?;
    let (b2, _) = branched()?;
    let _ = std::fs::remove_dir_all(&dir);
    let k = variants.len() + 1;
    let expected = (shared_myr + k as f64 * after_myr) / (k as f64 * (shared_myr + after_myr));
    let text = format!(
        "bench branching: the fiducial galaxy, 3 x {n}, all physics, from the relaxed ICs (cached),\n\
         forked at {shared_myr} Myr into base + {} ({k} variants), each to {} Myr; 2 threads.\n\
         branched (one run, lockstep): {b1:.1} s, {b2:.1} s (before and after the separate runs)\n\
         separate ({k} runs one after another, each with the shared stretch): {s:.1} s\n\
         ratio branched / separate: {:.2} (the shared stretch run once: {expected:.2} if every Myr cost the same)\n\
         end states of the branched variants equal the separate runs' bit for bit: {}\n",
        VARIANTS.join(", "),
        shared_myr + after_myr,
        0.5 * (b1 + b2) / s,
        if sb == ss { "yes" } else { "NO" }
    );
    print!("{text}");
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("branching.txt"), text)
}
