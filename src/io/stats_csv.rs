//! `stats.csv`: one row of global numbers per step that has energies.

use crate::core::units::{internal_to_myr, ENERGY_UNIT_ERG, MASS_UNIT_MSUN, TIME_UNIT_MYR};
use crate::observe::{Frame, Observer};
use std::io::Write;
use std::path::Path;

/// Header of `stats.csv`.
pub const STATS_HEADER: &str =
    "step,t_myr,dt_min_myr,n_active,n_active_gas,e_kin,e_pot,e_thermal,e_tot,momentum_x,momentum_y,momentum_z,h2_fraction,gas_mass_msun,new_star_mass_msun,sfr_10myr_msun_per_yr,sfr_inst_msun_per_yr,stars_formed,feedback_energy_erg,cold_fraction,wall_s,param_changes";

/// Writes `stats.csv`: one row per frame that carries energies.
pub struct StatsCsv {
    out: std::io::BufWriter<std::fs::File>,
}

impl StatsCsv {
    /// Creates (replaces) `dir/stats.csv` holding the header.
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        Ok(Self {
            out: super::create_csv(&dir.join("stats.csv"), STATS_HEADER)?,
        })
    }

    /// Continues `dir/stats.csv` for a run resumed from the checkpoint of
    /// step `from_step`: the rows after that step (written before a crash, and
    /// about to be redone) and a partial last line are dropped first, so that
    /// every step appears once.
    pub fn append(dir: &Path, from_step: u64) -> std::io::Result<Self> {
        let keep = |first: &str| first.parse::<u64>().is_ok_and(|s| s <= from_step);
        Ok(Self {
            out: super::continue_csv(&dir.join("stats.csv"), STATS_HEADER, keep)?,
        })
    }
}

impl Observer for StatsCsv {
    fn name(&self) -> &str {
        "stats.csv"
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    fn on_frame(&mut self, f: &Frame) -> std::io::Result<()> {
        let Some(e) = f.energies else { return Ok(()) };
        let changes: Vec<String> = f
            .changes
            .iter()
            .map(|c| format!("{}={}", c.name, c.value))
            .collect();
        let c = f.census();
        writeln!(
            self.out,
            "{},{:.9e},{:.6e},{},{},{:.12e},{:.12e},{:.12e},{:.12e},{:.6e},{:.6e},{:.6e},{:.6e},{:.9e},{:.9e},{:.6e},{:.6e},{},{:.6e},{:.6e},{:.4},{}",
            f.report.step,
            internal_to_myr(f.report.time),
            internal_to_myr(f.report.dt_min),
            f.report.n_active,
            f.report.n_active_gas,
            e.kinetic,
            e.potential,
            e.thermal,
            e.total(),
            e.momentum.x,
            e.momentum.y,
            e.momentum.z,
            c.h2_fraction,
            c.gas_mass_msun,
            c.new_star_mass_msun,
            c.sfr_msun_per_yr,
            if f.report.dt_step > 0.0 {
                f.report.mass_formed * MASS_UNIT_MSUN / (f.report.dt_step * TIME_UNIT_MYR * 1e6)
            } else {
                0.0
            },
            c.stars_formed,
            c.feedback_energy * ENERGY_UNIT_ERG,
            c.cold_fraction,
            f.wall_s,
            changes.join(";")
        )
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("baryon-stats-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_killed_run_leaves_the_stats_header() {
        let d = scratch("header");
        // forget: the process dies without running destructors (kill -9).
        std::mem::forget(StatsCsv::create(&d).unwrap());
        let text = std::fs::read_to_string(d.join("stats.csv")).unwrap();
        assert_eq!(text, format!("{STATS_HEADER}\n"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_resumed_run_drops_the_rows_it_will_redo() {
        let d = scratch("append");
        let body = format!("{STATS_HEADER}\n0,a\n5,b\n10,c\n15,d\n20,partial");
        std::fs::write(d.join("stats.csv"), body).unwrap();
        let mut s = StatsCsv::append(&d, 10).unwrap();
        writeln!(s.out, "15,e").unwrap();
        s.finish().unwrap();
        let text = std::fs::read_to_string(d.join("stats.csv")).unwrap();
        assert_eq!(text, format!("{STATS_HEADER}\n0,a\n5,b\n10,c\n15,e\n"));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
