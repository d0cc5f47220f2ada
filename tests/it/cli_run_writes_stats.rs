//! `baryon run` on the Kepler scene writes a stats.csv whose columns are those
//! documented and whose energy is conserved to the leapfrog's accuracy.
//!
//! Reference: the two-body energy E = −G m1 m2 / (2a) of the analytic orbit; at
//! η = 0.025 with individual steps the measured |ΔE/E| over ten orbits is ~1e-5,
//! so 1e-3 bounds it with margin, and E at step 0 must equal the analytic value to
//! 1e-9 (only the softening, 2.8 pc at ≥ 500 pc, differs).

use std::process::Command;

/// Runs `baryon run <config> --set ...` without the live node into a scratch
/// folder and returns its stats.csv.
fn run(name: &str, config: &str, sets: &[&str]) -> String {
    let out = std::env::temp_dir().join(format!("baryon-{name}-{}", std::process::id()));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_baryon"));
    cmd.args([
        "run",
        config,
        "--quiet",
        "--set",
        "live.enabled=false",
        "--out",
    ])
    .arg(&out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("stats.csv")).unwrap();
    std::fs::remove_dir_all(&out).ok();
    text
}

#[test]
fn cli_run_writes_stats() {
    let _turn = crate::common::children();
    let text = run("kepler", "config/kepler.toml", &["time.end_myr=100"]);
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,t_myr,dt_min_myr,n_active,n_active_gas,e_kin,e_pot,e_thermal,e_tot,momentum_x,momentum_y,momentum_z,h2_fraction,gas_mass_msun,new_star_mass_msun,sfr_10myr_msun_per_yr,sfr_inst_msun_per_yr,stars_formed,feedback_energy_erg,cold_fraction,wall_s,param_changes"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').take(14).map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 100);
    let e_exact = -baryon::core::units::G * 0.75 * 0.25 / 2.0;
    let e0 = rows[0][8];
    assert!((e0 / e_exact - 1.0).abs() < 1e-9, "{e0} vs {e_exact}");
    for r in &rows {
        assert!(
            ((r[8] - e0) / e0).abs() < 1e-3,
            "energy drift at step {}",
            r[0]
        );
    }
    let last = rows.last().unwrap();
    assert!((last[1] - 100.0).abs() < 1e-6, "ends at the end time");
}

/// A hydro scene from its config file: the gas box's thermal energy in stats.csv
/// is M P / ((γ − 1) ρ) = 1.5 (internal units) within the 0.5% by which the SPH
/// density of a 10³ lattice differs from 1 (measured 1.5035), the same at every
/// row to 1e-12, and nothing moves.
#[test]
fn cli_runs_a_hydro_scene() {
    let _turn = crate::common::children();
    let text = run(
        "gas-box",
        "config/gas_box.toml",
        &["ic.n_side=10", "time.end_myr=200"],
    );
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(14).map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 8, "{} rows", rows.len());
    for r in &rows {
        assert!((r[7] / 1.5 - 1.0).abs() < 5e-3, "thermal energy {}", r[7]);
        assert!(
            (r[7] / rows[0][7] - 1.0).abs() < 1e-12,
            "thermal energy changes: {}",
            r[7]
        );
        assert!(r[5].abs() < 1e-18, "kinetic energy {}", r[5]);
        assert_eq!(r[4], 1000.0, "every gas particle active (synchronised box)");
    }
}

/// The h2_slab scene runs from the CLI with cooling added: the global H2
/// fraction in stats.csv only rises as the clusters age (the gas is static and
/// cools at fixed density), and the thermal energy only falls.
#[test]
fn cli_runs_the_h2_slab_with_cooling() {
    let _turn = crate::common::children();
    let text = run(
        "h2-slab",
        "config/h2_slab.toml",
        &[
            "ic.n_side=8",
            "ic.n_layers=8",
            "scene.modules=[\"h2\",\"cooling\"]",
            "ic.temperature_k=3000.0",
        ],
    );
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(14).map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 40, "{} rows", rows.len());
    for w in rows.windows(2) {
        assert!(
            w[1][12] >= w[0][12] - 1e-12,
            "H2 fraction fell: {:?}",
            (w[0][12], w[1][12])
        );
        assert!(w[1][7] <= w[0][7] * (1.0 + 1e-12), "thermal energy rose");
    }
    let (first, last) = (&rows[0], rows.last().unwrap());
    assert!(
        last[12] > first[12],
        "H2 fraction {} -> {}",
        first[12],
        last[12]
    );
    assert!(
        last[7] < 0.5 * first[7],
        "cooling: {} -> {}",
        first[7],
        last[7]
    );
}

/// The README's main job, `config/sb_galaxy.toml`, runs from the CLI with every
/// module on (here at 3 × 2000 particles for 3 Myr): finite energies, and the
/// gas plus new-star mass constant as stars form (to 1e-9, the CSV's digits).
#[test]
fn cli_runs_the_sb_galaxy_with_all_physics() {
    let _turn = crate::common::children();
    let text = run(
        "sb-galaxy",
        "config/sb_galaxy.toml",
        &[
            "ic.n_per_type=2000",
            "time.end_myr=3",
            "gravity.softening_kpc=0.5",
            "output.stats_every=1",
        ],
    );
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .take(header.len() - 1)
                .map(|x| x.parse().unwrap())
                .collect()
        })
        .collect();
    assert!(rows.len() > 3, "{} rows", rows.len());
    let (gas, stars) = (col("gas_mass_msun"), col("new_star_mass_msun"));
    let m0 = rows[0][gas] + rows[0][stars];
    for r in &rows {
        assert!(r[col("e_tot")].is_finite() && r[col("e_thermal")] > 0.0);
        assert!(((r[gas] + r[stars]) / m0 - 1.0).abs() < 1e-9);
        assert!((0.0..=1.0).contains(&r[col("h2_fraction")]));
        assert!((0.0..=1.0).contains(&r[col("cold_fraction")]));
    }
}
