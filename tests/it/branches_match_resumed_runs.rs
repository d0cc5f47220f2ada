//! A branched run's variants are runs of their own: each equals, to the bit,
//! a fresh run resumed from the checkpoint at the branch step with that
//! variant's overrides (`baryon run --resume DIR --variant ...`), and the
//! `base` variant equals the run never branched — so stepping the variants in
//! lockstep on shared cores changes nothing in any of them. A refused variant
//! is refused with its reason and the others run; a killed branched run
//! (`kill -9`) resumes every variant from its own checkpoint to the same bits
//! as an uninterrupted one; a variant whose state turns non-finite stops
//! alone while the others reach their end. Checked on the Sb galaxy with
//! every module at 3 × 2000 particles (stars form, H2 and cooling act).

use baryon::branch::{run_lockstep, Branch, Variant};
use baryon::io::checkpoint::{load, Checkpoint};
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::SMALL_GALAXY as COMMON;

fn baryon(args: &[&str]) -> std::process::Output {
    let o = Command::new(env!("CARGO_BIN_EXE_baryon"))
        .args(args)
        .args(COMMON)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn fresh(dir: &Path, end_myr: &str, extra: &[&str]) -> String {
    let end = format!("time.end_myr={end_myr}");
    let d = dir.to_str().unwrap();
    let mut args = vec!["run", "config/sb_galaxy.toml", "--out", d, "--set", &end];
    args.extend(extra);
    String::from_utf8_lossy(&baryon(&args).stderr).into_owned()
}

fn state(dir: &Path) -> Checkpoint {
    load(&dir.join("checkpoint.bin")).unwrap()
}

/// stats.csv without its wall-clock column (the only one that may differ).
fn rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("stats.csv")).unwrap();
    let wall = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "wall_s")
        .unwrap();
    text.lines()
        .map(|l| {
            let mut c: Vec<&str> = l.split(',').collect();
            c.remove(wall);
            c.join(",")
        })
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("baryon-branch-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

#[test]
fn branches_match_resumed_runs() {
    let _turn = crate::common::children();
    let base = scratch("match");
    let (a, b, c, straight) = (
        base.join("branched"),
        base.join("fb"),
        base.join("noh2"),
        base.join("straight"),
    );
    let fb = "fb:feedback.efficiency=0.3,h2.uv_scale=5";
    let stderr = fresh(
        &a,
        "8",
        &[
            "--branch-at-myr",
            "2",
            "--variant",
            fb,
            "--variant",
            "h2=off",
            "--variant",
            "gravity=off",
            "--variant",
            "feedback.efficiency=7",
            "--variant",
            "cooling=off",
        ],
    );
    // The refusals name the reason; the others ran.
    for reason in [
        "gravity cannot be switched in a branch",
        "feedback.efficiency = 7 is not allowed: expected a number in [0, 1]",
        "\"cooling\" with \"h2\"",
    ] {
        assert!(stderr.contains(reason), "{reason} not in {stderr}");
    }
    for v in ["base", "fb", "no_h2"] {
        assert!(a.join(v).join("checkpoint.bin").exists(), "{v}: {stderr}");
    }
    assert!(!a.join("no_cooling").exists());
    // The trunk to the branch, then each variant resumed from a copy of its checkpoint.
    fresh(&b, "2", &[]);
    let at_branch = state(&b);
    assert_eq!(at_branch, state(&a), "the trunks differ at the branch");
    std::fs::create_dir_all(&c).unwrap();
    for f in ["checkpoint.bin", "config.toml", "stats.csv"] {
        std::fs::copy(b.join(f), c.join(f)).unwrap();
    }
    let resume = |dir: &Path, variant: &str| {
        let d = dir.to_str().unwrap();
        let args = [
            "run",
            "--resume",
            d,
            "--set",
            "time.end_myr=8",
            "--variant",
            variant,
        ];
        baryon(&args);
    };
    resume(&b, fb);
    resume(&c, "h2=off");
    fresh(&straight, "8", &[]);
    let (va, vb, vc) = (state(&a.join("fb")), state(&b), state(&c));
    assert!(
        va.state.step > at_branch.state.step + 3,
        "the variants ran on"
    );
    assert!(va == vb, "variant fb differs from its resumed run");
    assert!(
        state(&a.join("no_h2")) == vc,
        "variant no_h2 differs from its resumed run"
    );
    assert!(
        state(&a.join("base")) == state(&straight),
        "base differs from the unbranched run"
    );
    // The overrides took effect, and only in their variant.
    let p = |cp: &Checkpoint, n: &str| cp.parameters.iter().find(|(k, _)| k == n).map(|x| x.1);
    assert_eq!(p(&va, "feedback.efficiency"), Some(0.3));
    assert_eq!(p(&va, "h2.uv_scale"), Some(5.0));
    assert_eq!(
        p(&state(&a.join("base")), "feedback.efficiency"),
        Some(0.01)
    );
    assert_eq!(va.state.feedback.unwrap().efficiency, 0.3);
    assert!(vc.state.h2.is_none() && p(&vc, "h2.uv_scale").is_none());
    let ng = vc
        .state
        .particles
        .count(baryon::core::particles::Species::Gas);
    assert!(vc.state.particles.gas.h2_fraction[..ng]
        .iter()
        .all(|&f| f == 0.0));
    let base_h2 = &state(&a.join("base")).state.particles.gas.h2_fraction;
    assert!(
        base_h2.iter().any(|&f| f > 0.0),
        "H2 forms in the base variant"
    );
    // Each variant's folder reads as a whole run: the trunk's rows, then its own.
    assert_eq!(rows(&a.join("fb")), rows(&b));
    assert_eq!(rows(&a.join("base")), rows(&straight));
    let config = std::fs::read_to_string(a.join("no_h2").join("config.toml")).unwrap();
    let cfg: baryon::config::Config = toml::from_str(&config).unwrap();
    assert!(!cfg.has(baryon::core::scene::Module::H2));
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn killed_branched_run_resumes_every_variant() {
    let _turn = crate::common::children();
    let base = scratch("kill");
    let (killed, whole) = (base.join("killed"), base.join("whole"));
    let args = |d: &Path| -> Vec<String> {
        [
            "run",
            "config/sb_galaxy.toml",
            "--out",
            d.to_str().unwrap(),
            "--set",
            "time.end_myr=40",
            "--set",
            "output.checkpoint_every_minutes=0.001",
            "--branch-at-myr",
            "3",
            "--variant",
            "feedback.efficiency=0.2",
            "--variant",
            "star_formation=off,feedback=off",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain(COMMON.iter().map(|s| s.to_string()))
        .collect()
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_baryon"))
        .args(args(&killed))
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill once every variant has checkpointed past the branch (bounded wait).
    let names = [
        "base",
        "feedback_efficiency_0p2",
        "no_star_formation__no_feedback",
    ];
    let started = std::time::Instant::now();
    let past_branch = || {
        let Ok(Some(m)) = baryon::branch::Manifest::read(&killed) else {
            return false;
        };
        names.iter().all(|n| {
            load(&killed.join(n).join("checkpoint.bin")).is_ok_and(|c| c.state.step > m.step + 3)
        })
    };
    while !past_branch() {
        assert!(
            started.elapsed().as_secs() < 120,
            "no checkpoint past the branch"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before the kill"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let stopped: Vec<u64> = names
        .iter()
        .map(|n| state(&killed.join(n)).state.step)
        .collect();
    baryon(&["run", "--resume", killed.to_str().unwrap()]);
    let a: Vec<String> = args(&whole);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = Command::new(env!("CARGO_BIN_EXE_baryon"))
        .args(&a)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (n, stop) in names.iter().zip(stopped) {
        let (k, w) = (state(&killed.join(n)), state(&whole.join(n)));
        assert!(k.state.step > stop, "{n} resumed and ran on");
        assert!(k == w, "variant {n} differs after kill -9 and resume");
        assert_eq!(
            rows(&killed.join(n)),
            rows(&whole.join(n)),
            "{n}: stats.csv"
        );
    }
    let cp = state(&whole.join(names[2]));
    assert!(cp.state.star_formation.is_none() && cp.state.feedback.is_none());
    std::fs::remove_dir_all(&base).ok();
}

/// A variant whose state turns non-finite stops alone with its diagnostic;
/// the others reach their end. Lockstep: each step is taken by the branch
/// furthest behind in simulated time.
#[test]
fn failing_variant_stops_alone() {
    let cfg = baryon::config::Config::load(
        Path::new("config/plummer.toml"),
        &["ic.n=400".into(), "time.end_myr=1e9".into()],
    )
    .unwrap();
    let sim = baryon::setup::simulation(&cfg).unwrap();
    let t_end = sim.time() + 40.0 * sim.timeline.dt_max;
    let mut branches: Vec<Branch> = [
        "a:gravity.opening_angle=0.5",
        "b:gravity.opening_angle=0.9",
        "c:gravity.opening_angle=0.3",
    ]
    .iter()
    .map(|t| {
        let v = Variant::parse(t).unwrap();
        let (sim, parameters, _) = v.apply(sim.state(), &[], &cfg).unwrap();
        let mut runner = baryon::runner::Runner::new(sim, 1);
        runner.parameters = parameters;
        Branch {
            name: v.name,
            dir: PathBuf::new(),
            runner,
            t_end,
            outcome: None,
        }
    })
    .collect();
    branches[1].runner.sim.particles.vel[7].x = f64::NAN;
    let mut times: Vec<f64> = branches.iter().map(|b| b.runner.sim.time()).collect();
    let mut ahead = 0.0f64;
    let stop = std::sync::atomic::AtomicBool::new(false);
    run_lockstep(&mut branches, &stop, |i, r| {
        // Before this step branch i was the furthest behind of those running
        // (the failing one, 1, stops early).
        times[i] = r.time;
        if i != 1 {
            ahead = ahead.max(r.time - times[0].min(times[2]));
        }
    });
    let dt_max = branches[0].runner.sim.timeline.dt_max;
    assert!(
        ahead <= dt_max,
        "a branch ran {ahead} ahead (a step is at most {dt_max})"
    );
    let err = branches[1]
        .outcome
        .as_ref()
        .unwrap()
        .as_ref()
        .unwrap_err()
        .to_string();
    assert!(err.contains("non-finite"), "{err}");
    for i in [0, 2] {
        assert!(branches[i].outcome.as_ref().unwrap().is_ok());
        assert!(
            branches[i].runner.reached(t_end),
            "branch {i} reached its end"
        );
        let theta = [0.5, 0.9, 0.3][i];
        assert_eq!(
            branches[i].runner.sim.gravity.params.opening,
            baryon::core::gravity::Opening::Geometric { theta }
        );
    }
}

/// A fork at the start (the seed's grid) makes each variant a fresh run of
/// its own configuration: equal, to the bit and row for row, to `baryon run`
/// of the scene with the variant's values set (here H2 off from the first
/// step, which a fork of a started state could not give); and so is a
/// variant of a scene's fork at the start run alone (`--only NAME`).
#[test]
fn fork_at_start_equals_fresh_runs() {
    let _turn = crate::common::children();
    let base = scratch("start");
    let (a, f, plain) = (base.join("grid"), base.join("fresh"), base.join("plain"));
    fresh(
        &a,
        "3",
        &[
            "--branch-at-myr",
            "0",
            "--variant",
            "x:feedback.efficiency=0.3,h2=off",
        ],
    );
    fresh(
        &f,
        "3",
        &[
            "--set",
            "feedback.efficiency=0.3",
            "--set",
            r#"scene.modules=["gravity", "hydro", "star_formation", "feedback", "cooling"]"#,
        ],
    );
    fresh(&plain, "3", &[]);
    // The same variant of a scene's fork at the start, run alone (`--only`,
    // as one job of the grid): that run too, in its folder OUT/<name>/.
    let alone = base.join("alone");
    let d = alone.to_str().unwrap();
    baryon(&[
        "run",
        "config/sb_galaxy_grid.toml",
        "--out",
        d,
        "--only",
        "a0p4_no_h2",
        "--set",
        "time.end_myr=3",
    ]);
    let f04 = base.join("fresh04");
    fresh(
        &f04,
        "3",
        &[
            "--set",
            "feedback.efficiency=0.4",
            "--set",
            r#"scene.modules=["gravity", "hydro", "star_formation", "feedback", "cooling"]"#,
        ],
    );
    assert!(
        state(&alone.join("a0p4_no_h2")) == state(&f04),
        "--only a0p4_no_h2 differs from its fresh run"
    );
    assert_eq!(rows(&alone.join("a0p4_no_h2")), rows(&f04));
    assert!(
        state(&a.join("x")) == state(&f),
        "variant x differs from its fresh run"
    );
    assert!(
        state(&a.join("base")) == state(&plain),
        "base differs from the plain run"
    );
    assert_eq!(rows(&a.join("x")), rows(&f));
    assert_eq!(rows(&a.join("base")), rows(&plain));
    assert!(state(&f).state.h2.is_none() && state(&f).state.step > 2);
    std::fs::remove_dir_all(&base).ok();
}
