//! A run and its variants: the fork between two steps, the fork at the
//! start, the resume, and the run in lockstep with scheduled and live forks.

use super::folder::seed_folder;
use super::*;
use crate::config::Config;
use crate::core::sim::{Simulation, StepReport};
use crate::outputs::Options;
use crate::outputs::Shared;
use crate::runner::Runner;
use std::path::{Path, PathBuf};

/// A run and, once it is forked, its variants side by side: `base` (the
/// run as it was, which keeps its live node `/baryon` and its place in the
/// recordings) first, then each variant with its node `/baryon/<name>` and
/// its subtree of the same recordings, each with its folder `DIR/<name>/`.
/// Unforked, the one branch is the run itself in `DIR`.
pub struct Family {
    /// The branches; the first is the run, then `base`.
    pub branches: Vec<Branch>,
    /// The outputs they share.
    pub shared: Shared,
    /// The run's folder.
    pub dir: PathBuf,
    /// The scene configuration of the run (the variants' base).
    pub scene: Config,
    /// Whether the run has been forked.
    pub forked: bool,
    pub(crate) checkpoints: bool,
    pub(crate) manifest: Manifest,
    pub(crate) compare: Option<Compare>,
}

/// What a fork did: the variants made and those refused with the reason.
#[derive(Clone, Debug, Default)]
pub struct Forked {
    /// Names of the variants made.
    pub accepted: Vec<String>,
    /// `SPEC: reason` of each variant refused.
    pub refused: Vec<String>,
    /// Step of the state they start from.
    pub step: u64,
    /// Simulated time of that state [Myr].
    pub time_myr: f64,
    /// What each new variant's outputs say (where they publish).
    pub notes: Vec<String>,
}

impl Family {
    /// The run `runner` of `scene` in `dir`, with the shared outputs
    /// [`crate::outputs::attach_run`] gave it, not yet forked.
    pub fn new(runner: Runner, shared: Shared, scene: &Config, dir: &Path, opts: &Options) -> Self {
        let mut f = Self::empty(shared, scene, dir, opts);
        f.branches.push(Branch {
            name: BASE.into(),
            dir: dir.to_path_buf(),
            t_end: crate::core::units::myr_to_internal(scene.time.end_myr),
            runner,
            outcome: None,
        });
        f
    }

    pub(crate) fn empty(shared: Shared, scene: &Config, dir: &Path, opts: &Options) -> Self {
        Self {
            branches: Vec::new(),
            shared,
            dir: dir.to_path_buf(),
            scene: scene.clone(),
            forked: false,
            checkpoints: opts.checkpoints,
            manifest: Manifest::default(),
            compare: None,
        }
    }

    /// Forks the running `base` at its current step into `variants` (each
    /// `[NAME:]KEY=VALUE,...`; refused ones are said with their reason and
    /// the others made). The first fork moves the run's folder files to
    /// `DIR/base/` (continued there from the trunk's) and writes the state at
    /// the branch to `DIR/checkpoint.bin`; every variant's folder is seeded
    /// with `base`'s files so far.
    pub fn fork(&mut self, variants: &[String]) -> std::io::Result<Forked> {
        let mut out = Forked::default();
        let made = self.admit(variants, &mut out);
        if made.is_empty() {
            let sim = &self.branches[0].runner.sim;
            out.step = sim.step;
            out.time_myr = crate::core::units::internal_to_myr(sim.time());
            return Ok(out);
        }
        if !self.forked {
            self.move_base()?;
        }
        let t_now = self.branches[0].runner.sim.time();
        let base = &mut self.branches[0];
        // base's folder covers its state: the variants start from its files.
        base.runner.flush()?;
        let state = base.runner.sim.state();
        let parameters = base.runner.parameters.clone();
        let base_dir = base.dir.clone();
        let t_end = base.t_end;
        out.step = state.step;
        out.time_myr = crate::core::units::internal_to_myr(state.timeline.time(state.ti_current));
        for v in made {
            let (sim, values, cfg) = v
                .apply(state.clone(), &parameters, &self.scene)
                .map_err(std::io::Error::other)?;
            let vdir = self.dir.join(&v.name);
            seed_folder(&base_dir, &vdir).map_err(|e| {
                std::io::Error::new(e.kind(), format!("preparing {}: {e}", vdir.display()))
            })?;
            let mut runner = Runner::resumed(sim, values, cfg.output.stats_every);
            let notes = self.shared.attach_variant(
                &v.name,
                &cfg,
                &vdir,
                &mut runner,
                true,
                self.checkpoints,
            )?;
            out.notes
                .extend(notes.into_iter().map(|n| format!("[{}] {n}", v.name)));
            if let Some((path, _)) = &runner.checkpoint {
                crate::io::checkpoint::save(path, &runner.sim, &runner.parameters)?;
            }
            self.manifest.variant.push(ManifestEntry {
                name: v.name.clone(),
                overrides: v.text.clone(),
                step: out.step,
                time_myr: out.time_myr,
            });
            out.accepted.push(v.name.clone());
            self.branches.push(Branch {
                name: v.name,
                dir: vdir,
                runner,
                t_end: t_end.min(crate::core::units::myr_to_internal(cfg.time.end_myr)),
                outcome: None,
            });
            if let Some(c) = &mut self.compare {
                c.join(t_now);
            }
        }
        self.manifest.write(&self.dir)?;
        Ok(out)
    }

    /// The variants of `texts` that parse, are new and that the scene can
    /// take; the others go to `out.refused` with their reason.
    pub(crate) fn admit(&self, texts: &[String], out: &mut Forked) -> Vec<Variant> {
        let mut made: Vec<Variant> = Vec::new();
        for text in texts {
            let admitted = Variant::parse(text).and_then(|v| {
                if self.branches.iter().any(|b| b.name == v.name)
                    || made.iter().any(|m| m.name == v.name)
                {
                    return Err(format!("a variant named {} exists", v.name));
                }
                v.config(&self.scene).map(|_| v)
            });
            match admitted {
                Ok(v) => made.push(v),
                Err(e) => out.refused.push(format!("{text}: {e}")),
            }
        }
        made
    }

    /// The first fork: the trunk's state at the branch in `DIR/checkpoint.bin`,
    /// its folder files ended, and `base` continuing them in `DIR/base/`.
    pub(crate) fn move_base(&mut self) -> std::io::Result<()> {
        let base = &mut self.branches[0];
        let bdir = self.dir.join(BASE);
        base.runner.end_folder()?;
        seed_folder(&self.dir, &bdir).map_err(|e| {
            std::io::Error::new(e.kind(), format!("preparing {}: {e}", bdir.display()))
        })?;
        crate::outputs::attach_folder(
            &unbranched(&self.scene),
            &bdir,
            &mut base.runner,
            true,
            self.checkpoints,
        )?;
        if let Some((path, _)) = &base.runner.checkpoint {
            crate::io::checkpoint::save(path, &base.runner.sim, &base.runner.parameters)?;
        }
        base.dir = bdir;
        let sim = &base.runner.sim;
        self.manifest = Manifest {
            step: sim.step,
            time_myr: crate::core::units::internal_to_myr(sim.time()),
            variant: vec![ManifestEntry {
                name: BASE.into(),
                overrides: String::new(),
                step: sim.step,
                time_myr: crate::core::units::internal_to_myr(sim.time()),
            }],
        };
        self.forked = true;
        let t = base.runner.sim.time();
        let mut c = Compare::open(&self.dir, self.scene.branch.compare_every_myr, None)?;
        c.join(t);
        self.compare = Some(c);
        Ok(())
    }

    /// A fork at the start: `base` and each variant a fresh run of its own
    /// configuration from the initial conditions (the seed's grid), so a
    /// variant equals `baryon run` of the scene with its values set. The
    /// shared outputs are the run's, in `dir`; each variant's folder is
    /// `dir/<name>/`.
    pub fn fork_at_start(
        scene: &Config,
        dir: &Path,
        variants: &[String],
        opts: &Options,
    ) -> std::io::Result<(Self, Forked)> {
        let fresh = |cfg: &Config| -> std::io::Result<Runner> {
            let sim = crate::setup::simulation(cfg).map_err(std::io::Error::other)?;
            Ok(Runner::new(sim, cfg.output.stats_every).with_parameters_of(cfg))
        };
        let mut runner = fresh(scene)?;
        let (shared, mut notes) = crate::outputs::attach_shared(scene, dir, &mut runner, opts)?;
        let mut family = Self::new(runner, shared, scene, dir, opts);
        let bdir = dir.join(BASE);
        let base = &mut family.branches[0];
        crate::outputs::attach_folder(
            &unbranched(scene),
            &bdir,
            &mut base.runner,
            false,
            opts.checkpoints,
        )?;
        base.runner.start()?;
        base.dir = bdir;
        family.forked = true;
        family.manifest.variant.push(ManifestEntry {
            name: BASE.into(),
            overrides: String::new(),
            step: 0,
            time_myr: crate::core::units::internal_to_myr(base.runner.sim.time()),
        });
        let mut out = Forked {
            time_myr: crate::core::units::internal_to_myr(base.runner.sim.time()),
            ..Default::default()
        };
        family.manifest.time_myr = out.time_myr;
        for v in family.admit(variants, &mut out) {
            let cfg = v.config(scene).map_err(std::io::Error::other)?;
            let vdir = dir.join(&v.name);
            let mut runner = fresh(&cfg)?;
            let n = family.shared.attach_variant(
                &v.name,
                &cfg,
                &vdir,
                &mut runner,
                false,
                opts.checkpoints,
            )?;
            notes.extend(n.into_iter().map(|n| format!("[{}] {n}", v.name)));
            runner.start()?;
            family.manifest.variant.push(ManifestEntry {
                name: v.name.clone(),
                overrides: v.text.clone(),
                step: 0,
                time_myr: out.time_myr,
            });
            out.accepted.push(v.name.clone());
            family.branches.push(Branch {
                name: v.name,
                dir: vdir,
                t_end: crate::core::units::myr_to_internal(cfg.time.end_myr),
                runner,
                outcome: None,
            });
        }
        let mut c = Compare::open(dir, scene.branch.compare_every_myr, None)?;
        for b in &mut family.branches {
            if let Some((path, _)) = &b.runner.checkpoint {
                crate::io::checkpoint::save(path, &b.runner.sim, &b.runner.parameters)?;
            }
            // The initial state is on a multiple: its row is the first.
            c.cadence
                .push((crate::observe::Cadence::new(c.every), b.runner.sim.time()));
            let i = c.cadence.len() - 1;
            c.after_step(i, b);
        }
        family.compare = Some(c);
        family.manifest.write(dir)?;
        out.notes = notes;
        Ok((family, out))
    }

    /// Resumes every variant of the branched run in `dir` from its own
    /// checkpoint (`sets` overriding each one's configuration, e.g. the end
    /// time); the shared recordings start anew in `dir` as a resumed run's
    /// (`run-from-step-N`, N `base`'s step).
    pub fn resume(
        dir: &Path,
        manifest: Manifest,
        sets: &[String],
        opts: &Options,
    ) -> Result<(Self, Vec<String>), Box<dyn std::error::Error + Send + Sync>> {
        let mut family: Option<Self> = None;
        let mut notes = Vec::new();
        for e in &manifest.variant {
            let vdir = dir.join(&e.name);
            let cfg = Config::load(&vdir.join("config.toml"), sets)?;
            let cp = crate::io::checkpoint::load(&vdir.join("checkpoint.bin"))?;
            let sim = Simulation::from_state(cp.state);
            let mut runner = Runner::resumed(sim, cp.parameters, cfg.output.stats_every);
            let f = match &mut family {
                None => {
                    // base: the run's shared outputs, its files in dir/base.
                    let (shared, n) = crate::outputs::attach_shared(&cfg, dir, &mut runner, opts)?;
                    notes.extend(n);
                    let mut f = Self::empty(shared, &cfg, dir, opts);
                    f.forked = true;
                    crate::outputs::attach_folder(
                        &cfg,
                        &vdir,
                        &mut runner,
                        true,
                        opts.checkpoints,
                    )?;
                    family.insert(f)
                }
                Some(f) => {
                    let n = f.shared.attach_variant(
                        &e.name,
                        &cfg,
                        &vdir,
                        &mut runner,
                        true,
                        opts.checkpoints,
                    )?;
                    notes.extend(n.into_iter().map(|n| format!("[{}] {n}", e.name)));
                    f
                }
            };
            f.branches.push(Branch {
                name: e.name.clone(),
                dir: vdir.clone(),
                t_end: crate::core::units::myr_to_internal(cfg.time.end_myr),
                runner,
                outcome: None,
            });
        }
        let mut family = family.ok_or("the manifest lists no variant")?;
        family.manifest = manifest;
        let t0 = family
            .branches
            .iter()
            .map(|b| b.runner.sim.time())
            .fold(f64::INFINITY, f64::min);
        let mut c = Compare::open(dir, family.scene.branch.compare_every_myr, Some(t0))?;
        for b in &family.branches {
            c.join(b.runner.sim.time());
        }
        family.compare = Some(c);
        Ok((family, notes))
    }

    /// Runs the family to its end: [`run_lockstep`], with a fork at the
    /// first step at or after `scheduled` = (time [internal], variants) and
    /// at each branch request of the live service (answered with what was
    /// forked, or refused).
    pub fn run(
        &mut self,
        stop: &std::sync::atomic::AtomicBool,
        mut scheduled: Option<(f64, Vec<String>)>,
        requests: Option<&BranchRequests>,
        mut on_fork: impl FnMut(&Forked),
        mut progress: impl FnMut(&[Branch], usize, &StepReport),
    ) -> std::io::Result<()> {
        loop {
            // The scheduled fork, at base's first step at or after its time
            // (none once base has reached its end).
            let base = &self.branches[0].runner;
            let end = self.branches[0].t_end;
            if let Some((_, variants)) = scheduled
                .take_if(|(t, _)| base.reached(*t))
                .filter(|_| !base.reached(end))
            {
                let f = self.fork(&variants)?;
                on_fork(&f);
            }
            #[cfg(feature = "ros2")]
            if let Some(rx) = requests {
                while let Ok((request, answer)) = rx.try_recv() {
                    let base = &self.branches[0];
                    let f = if base.outcome.is_some() || base.runner.reached(base.t_end) {
                        Forked {
                            refused: request
                                .variants
                                .iter()
                                .map(|v| format!("{v}: base has reached its end"))
                                .collect(),
                            ..Default::default()
                        }
                    } else {
                        self.fork(&request.variants)?
                    };
                    on_fork(&f);
                    let _ = answer.send(crate::interfaces::messages::BranchResponse {
                        accepted: f.accepted.clone(),
                        refused: f.refused.clone(),
                        step: f.step,
                        time_myr: f.time_myr,
                    });
                }
            }
            #[cfg(not(feature = "ros2"))]
            let _ = requests;
            let until = scheduled.as_ref().map(|(t, _)| *t);
            let compare = &mut self.compare;
            let stepped = step_furthest_behind(
                &mut self.branches,
                stop,
                until,
                &mut |b: &[Branch], i, r: &StepReport| {
                    if let Some(c) = compare.as_mut() {
                        c.after_step(i, &b[i]);
                    }
                    progress(b, i, r)
                },
            );
            if let Some(c) = &mut self.compare {
                c.send(&self.branches, &self.scene, &mut self.shared)?;
            }
            if !stepped {
                break;
            }
        }
        for b in self.branches.iter_mut().filter(|b| b.outcome.is_none()) {
            b.outcome = Some(b.runner.end(Ok(())));
        }
        if let Some(c) = &mut self.compare {
            c.send(&self.branches, &self.scene, &mut self.shared)?;
        }
        Ok(())
    }
}
