//! The comparison of the variants: one row per step they all reached, to
//! `comparison.csv` and the live node.

use super::*;
use crate::config::Config;
use crate::outputs::Shared;
use std::path::Path;

/// The variants side by side every `branch.compare_every_myr`: each
/// branch's row (SFR, gas mass, H2 and cold fractions) at its first step at
/// or after each multiple of the interval, sent (to `/baryon/comparison`,
/// the MCAP and `comparison.csv`) once every branch that runs then has
/// passed it, so that the rows of one message are of one time.
pub(crate) struct Compare {
    pub(crate) every: f64,
    /// The same interval [Myr], the rows' times its exact multiples.
    pub(crate) every_myr: f64,
    /// Per branch: its cadence and the time it joined [internal].
    pub(crate) cadence: Vec<(crate::observe::Cadence, f64)>,
    /// Rows waiting for the slowest branch, by multiple.
    pub(crate) rows: std::collections::BTreeMap<u64, Vec<(usize, [f64; 4])>>,
    pub(crate) csv: std::io::BufWriter<std::fs::File>,
}

/// The header of `comparison.csv`.
pub(crate) const COMPARISON_HEADER: &str =
    "t_myr,variant,sfr_msun_per_yr,gas_mass_msun,h2_fraction,cold_fraction";

impl Compare {
    /// `dir/comparison.csv` anew, or (`resumed_at`, the earliest time the
    /// branches resume from [internal]) continued with the rows up to then.
    pub(crate) fn open(
        dir: &Path,
        every_myr: f64,
        resumed_at: Option<f64>,
    ) -> std::io::Result<Self> {
        let path = dir.join("comparison.csv");
        let csv = match resumed_at {
            None => crate::io::create_csv(&path, COMPARISON_HEADER),
            Some(t) => {
                let t_myr = crate::core::units::internal_to_myr(t);
                crate::io::continue_csv(&path, COMPARISON_HEADER, |first| {
                    first
                        .parse::<f64>()
                        .is_ok_and(|x| x <= t_myr * (1.0 + 1e-12))
                })
            }
        }
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        Ok(Self {
            every: crate::core::units::myr_to_internal(every_myr),
            every_myr,
            cadence: Vec::new(),
            rows: Default::default(),
            csv,
        })
    }

    /// A branch joins at time `t` [internal]: its first row at the next multiple after it.
    pub(crate) fn join(&mut self, t: f64) {
        let c = crate::observe::Cadence::starting(self.every, Some(t));
        self.cadence.push((c, t));
    }

    /// After a step of branch `i`: its row, if a multiple has come.
    pub(crate) fn after_step(&mut self, i: usize, b: &Branch) {
        let t = b.runner.sim.time();
        let Some((cadence, _)) = self.cadence.get_mut(i) else {
            return;
        };
        if cadence.due(t) {
            let c = b.runner.sim.census();
            let row = [
                c.sfr_msun_per_yr,
                c.gas_mass_msun,
                c.h2_fraction,
                c.cold_fraction,
            ];
            self.rows
                .entry(cadence.index(t))
                .or_default()
                .push((i, row));
        }
    }

    /// Sends every multiple all branches have passed (or ended before, or
    /// joined after), in order.
    pub(crate) fn send(
        &mut self,
        branches: &[Branch],
        scene: &Config,
        shared: &mut Shared,
    ) -> std::io::Result<()> {
        use crate::interfaces::messages::{BranchComparison, Header, RosMessage, Time};
        use std::io::Write;
        while let Some((&k, _)) = self.rows.first_key_value() {
            let t = k as f64 * self.every;
            let passed = branches.iter().enumerate().all(|(j, b)| {
                let joined = self.cadence.get(j).map_or(f64::INFINITY, |c| c.1);
                b.outcome.is_some()
                    || b.runner.reached(b.t_end)
                    || joined > t
                    || b.runner.sim.time() >= t - 1e-9 * self.every
            });
            if !passed {
                break;
            }
            let mut rows = self.rows.pop_first().map(|(_, r)| r).unwrap_or_default();
            rows.sort_by_key(|r| r.0);
            let t_myr = k as f64 * self.every_myr;
            let mut msg = BranchComparison {
                header: Header {
                    stamp: Time::from_secs_f64(t_myr / scene.live.clock_myr_per_second),
                    frame_id: scene.live.frame_id.clone(),
                },
                t_myr,
                ..Default::default()
            };
            for (j, r) in rows {
                writeln!(
                    self.csv,
                    "{t_myr:.9e},{},{:.9e},{:.9e},{:.9e},{:.9e}",
                    branches[j].name, r[0], r[1], r[2], r[3]
                )?;
                msg.variant.push(branches[j].name.clone());
                msg.sfr_msun_per_yr.push(r[0]);
                msg.gas_mass_msun.push(r[1]);
                msg.h2_fraction.push(r[2]);
                msg.cold_fraction.push(r[3]);
            }
            self.csv.flush()?;
            shared.compare(t_myr, msg.to_cdr())?;
        }
        Ok(())
    }
}
