//! The lockstep scheduler: the variant furthest behind in simulated time
//! steps next; one that fails ends alone.

use super::*;
use crate::core::sim::StepReport;

/// Steps the running branch furthest behind in simulated time (ties to the
/// first listed; `base` not past `until`, a fork scheduled there), ending it
/// alone if its step fails; false when none is left to step or `stop` is set.
pub(crate) fn step_furthest_behind(
    branches: &mut [Branch],
    stop: &std::sync::atomic::AtomicBool,
    until: Option<f64>,
    progress: &mut impl FnMut(&[Branch], usize, &StepReport),
) -> bool {
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        return false;
    }
    let next = branches
        .iter()
        .enumerate()
        .filter(|(i, b)| {
            b.outcome.is_none()
                && !b.runner.reached(b.t_end)
                && (*i > 0 || until.is_none_or(|t| !b.runner.reached(t)))
        })
        .min_by(|(i, a), (j, b)| {
            a.runner
                .sim
                .time()
                .total_cmp(&b.runner.sim.time())
                .then(i.cmp(j))
        })
        .map(|(i, _)| i);
    let Some(i) = next else { return false };
    let b = &mut branches[i];
    let stepped = b.runner.tick().and_then(|r| {
        b.runner.checkpoint_if_due()?;
        Ok(r)
    });
    match stepped {
        Ok(Some(r)) => progress(branches, i, &r),
        Ok(None) => {}
        Err(e) => b.outcome = Some(b.runner.end(Err(e))),
    }
    true
}

/// Runs every branch to its end time in lockstep of simulated time: the
/// branch furthest behind steps next (ties to the first listed), so no branch
/// is ever more than one of its steps ahead of another. A branch whose step
/// fails ends alone (recordings closed, its last good state saved) and the
/// others go on; `stop` (Ctrl-C) ends them all. `progress` sees each step
/// with its branch's index. Every branch's outcome is then set.
pub fn run_lockstep(
    branches: &mut [Branch],
    stop: &std::sync::atomic::AtomicBool,
    mut progress: impl FnMut(usize, &StepReport),
) {
    while step_furthest_behind(
        branches,
        stop,
        None,
        &mut |_: &[Branch], i, r: &StepReport| progress(i, r),
    ) {}
    for b in branches.iter_mut().filter(|b| b.outcome.is_none()) {
        b.outcome = Some(b.runner.end(Ok(())));
    }
}
