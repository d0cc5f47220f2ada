//! The middleware runs below the simulation: the threads of the live node
//! (its Zenoh or DDS runtime, parameter server and sender) are put under
//! `SCHED_BATCH` at nice +[`MIDDLEWARE_NICE`], so that a flood of requests or
//! a burst of publishing takes the CPU the simulation leaves over rather than
//! the simulation's share (measured by `scripts/bench_param_flood.py`). Under
//! contention they still get about a tenth of a core each; requests beyond
//! that wait in the socket, and clouds are dropped oldest first.

/// Nice value of the middleware threads (the simulation's stay at 0).
pub const MIDDLEWARE_NICE: i32 = 10;

/// Lowers the calling thread to `SCHED_BATCH` (no wake-up preemption of the
/// simulation) at nice +[`MIDDLEWARE_NICE`]; threads it starts from then on
/// inherit both. A refusal by the system only costs the priority, so it is
/// logged and the run goes on.
pub fn demote_current_thread() {
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: plain system calls on the calling thread (id 0) with a valid
        // parameter block; neither touches memory of ours afterwards.
        let (policy, nice) = unsafe {
            (
                libc::sched_setscheduler(0, libc::SCHED_BATCH, &param),
                libc::setpriority(libc::PRIO_PROCESS, 0, MIDDLEWARE_NICE),
            )
        };
        if policy != 0 || nice != 0 {
            tracing::warn!(
                "could not lower the middleware thread's priority: {}",
                std::io::Error::last_os_error()
            );
        }
    }
}

/// Runs `f` on a new demoted thread and returns its result, so that every
/// thread `f` starts (a Zenoh runtime, a DDS participant, a sender) runs
/// below the simulation.
pub fn in_background<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("baryon-start".into())
            .spawn_scoped(s, || {
                demote_current_thread();
                f()
            })
            .expect("spawn a thread")
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
    })
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// Nice value and policy of thread `tid` from /proc (fields 19 and 41 of stat).
    fn nice_and_policy(tid: i64) -> (i64, i64) {
        let stat = std::fs::read_to_string(format!("/proc/self/task/{tid}/stat")).unwrap();
        let f: Vec<&str> = stat[stat.rfind(')').unwrap() + 2..].split(' ').collect();
        (f[16].parse().unwrap(), f[38].parse().unwrap())
    }

    #[test]
    fn background_threads_and_their_children_run_below_the_caller() {
        // SAFETY: gettid has no preconditions.
        let me = unsafe { libc::gettid() } as i64;
        let (child, grandchild) = in_background(|| {
            let child = unsafe { libc::gettid() } as i64;
            let grandchild = std::thread::spawn(|| {
                let t = unsafe { libc::gettid() } as i64;
                nice_and_policy(t)
            })
            .join()
            .unwrap();
            (nice_and_policy(child), grandchild)
        });
        let batch = libc::SCHED_BATCH as i64;
        assert_eq!(child, (MIDDLEWARE_NICE as i64, batch));
        assert_eq!(grandchild, (MIDDLEWARE_NICE as i64, batch));
        assert_eq!(nice_and_policy(me).1, libc::SCHED_OTHER as i64);
    }
}
