//! HDF5 snapshots in the GADGET/SWIFT layout (feature `hdf5`):
//! - a snapshot of a star-forming run read back as initial conditions gives
//!   every particle's id, species, mass, position and velocity at the
//!   snapshot's time exactly, its
//!   metallicity, H2 fraction and birth time to 1e-12, and the gas the same
//!   specific internal energy (to 1e-12) at the code's own density;
//! - a run started from the file takes the header's time;
//! - files with a missing dataset, a wrong shape, a negative mass, a NaN, a
//!   count that contradicts the header or a duplicated id are refused with an
//!   error naming the dataset (and the row).
#![cfg(feature = "hdf5")]

use baryon::config::Config;
use baryon::core::particles::{Particles, Species};
use baryon::io::hdf5::{read, write_simulation, Hdf5Error};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::common::hdf5_files as serial;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("baryon-hdf5-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Per id: species, mass, position, velocity, and gas/star extras.
type Row = (Species, f64, [f64; 3], [f64; 3], f64, f64, f64);

fn rows(p: &Particles, gamma: f64) -> HashMap<u64, Row> {
    let mut m = HashMap::new();
    for s in Species::ALL {
        for (k, i) in p.range(s).enumerate() {
            let (a, b, c) = match s {
                Species::Gas => (
                    baryon::core::hydro::eos::u_from_entropy(gamma, p.gas.entropy[k], p.gas.rho[k]),
                    p.gas.metallicity[k],
                    p.gas.h2_fraction[k],
                ),
                Species::NewStars => (p.stars.birth_time[k], p.stars.metallicity[k], 0.0),
                _ => (0.0, 0.0, 0.0),
            };
            m.insert(
                p.id[i],
                (
                    s,
                    p.mass[i],
                    p.pos[i].to_array(),
                    p.vel[i].to_array(),
                    a,
                    b,
                    c,
                ),
            );
        }
    }
    m
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

#[test]
fn hdf5_snapshot_round_trips() {
    let _turn = serial();
    // A galaxy with every species, and a box that forms stars.
    for (file, sets, steps) in [
        (
            "config/sb_galaxy.toml",
            vec![
                "ic.n_per_type=1500",
                "ic.relax_myr=0",
                "gravity.softening_kpc=0.6",
            ],
            3,
        ),
        (
            "config/sf_box.toml",
            vec!["ic.n_side=10", "time.max_dt_myr=1.0"],
            12,
        ),
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = Config::load(Path::new(file), &sets).unwrap();
        let mut sim = baryon::setup::simulation(&cfg).unwrap();
        for _ in 0..steps {
            sim.step();
        }
        let gamma = sim.gamma();
        let path = tmp(&format!("{}.hdf5", cfg.scene.name));
        write_simulation(&path, &sim, &cfg).unwrap();
        let back = read(&path, gamma, &cfg.ic.boundary()).unwrap();
        assert_eq!(back.time, sim.time(), "{file}: header Time");
        // The file holds the state at its time (velocities and entropies
        // moved from the middle of each step to now).
        let now = sim.at_current_time(&sim.particles);
        let (a, b) = (rows(&now, gamma), rows(&back.particles, gamma));
        assert_eq!(a.len(), b.len());
        let n_new = back.particles.count(Species::NewStars);
        if file.contains("sf_box") {
            assert!(n_new > 0, "the box formed no star in {steps} steps");
        }
        let mut worst_u = 0.0f64;
        for (id, ra) in &a {
            let rb = &b[id];
            assert_eq!(
                (ra.0, ra.1, ra.2, ra.3),
                (rb.0, rb.1, rb.2, rb.3),
                "{file}: particle {id}"
            );
            assert!(
                close(ra.5, rb.5) && close(ra.6, rb.6),
                "{file}: particle {id}: {ra:?} vs {rb:?}"
            );
            assert!(
                close(ra.4, rb.4) || ra.0 == Species::Gas,
                "{file}: birth time of {id}"
            );
            if ra.0 == Species::Gas {
                worst_u = worst_u.max((ra.4 - rb.4).abs() / ra.4);
            }
        }
        println!(
            "{file}: {} particles, {n_new} new stars, worst relative u error {worst_u:.1e}",
            a.len()
        );
        assert!(
            worst_u < 1e-12,
            "{file}: internal energy changed by {worst_u:e}"
        );

        // The run from the file starts at the header's time.
        let mut cfg2 = cfg.clone();
        cfg2.ic = baryon::config::IcConfig::File { path: path.clone() };
        cfg2.validate().unwrap();
        let sim2 = baryon::setup::simulation(&cfg2).unwrap();
        assert_eq!(sim2.time(), sim.time());
        assert_eq!(sim2.particles.len(), sim.particles.len());
    }
}

/// Writes a small GADGET-style file by hand, with `break_it` applied.
fn handmade(name: &str, break_it: &str) -> PathBuf {
    let path = tmp(name);
    let f = hdf5::File::create(&path).unwrap();
    let n = 4usize;
    let h = f.create_group("Header").unwrap();
    let mut counts = [n as u32, 0, 0, 0, 0, 0];
    if break_it == "count" {
        counts[0] = 5;
    }
    h.new_attr::<u32>()
        .shape(6)
        .create("NumPart_Total")
        .unwrap()
        .write_raw(&counts)
        .unwrap();
    let g = f.create_group("PartType0").unwrap();
    let mut pos: Vec<f64> = (0..3 * n).map(|k| k as f64 * 0.1).collect();
    let mut mass = vec![1e-4; n];
    let mut u = vec![100.0; n];
    let mut ids: Vec<u64> = (1..=n as u64).collect();
    match break_it {
        "negative_mass" => mass[2] = -1e-4,
        "nan" => pos[7] = f64::NAN,
        "negative_u" => u[1] = -5.0,
        "duplicate" => ids[3] = 1,
        _ => {}
    }
    let cols = if break_it == "shape" { 2 } else { 3 };
    if break_it != "missing" {
        g.new_dataset::<f64>()
            .shape([n, cols])
            .create("Coordinates")
            .unwrap()
            .write_raw(&pos[..n * cols])
            .unwrap();
    }
    g.new_dataset::<f64>()
        .shape([n, 3])
        .create("Velocities")
        .unwrap()
        .write_raw(&vec![0.0; 3 * n])
        .unwrap();
    g.new_dataset::<f64>()
        .shape([n])
        .create("Masses")
        .unwrap()
        .write_raw(&mass)
        .unwrap();
    g.new_dataset::<u64>()
        .shape([n])
        .create("ParticleIDs")
        .unwrap()
        .write_raw(&ids)
        .unwrap();
    g.new_dataset::<f64>()
        .shape([n])
        .create("InternalEnergy")
        .unwrap()
        .write_raw(&u)
        .unwrap();
    f.close().unwrap();
    path
}

#[test]
fn bad_initial_condition_files_are_refused_with_the_dataset_named() {
    let _turn = serial();
    let open = baryon::core::space::Boundary::Open;
    let ok = read(&handmade("ok.hdf5", ""), 5.0 / 3.0, &open).unwrap();
    assert_eq!(ok.particles.count(Species::Gas), 4);
    let cases = [
        ("missing", "PartType0/Coordinates is missing"),
        (
            "shape",
            "PartType0/Coordinates has shape [4, 2], expected N x 3",
        ),
        (
            "negative_mass",
            "PartType0/Masses[2] = -0.0001 is not allowed",
        ),
        ("nan", "PartType0/Coordinates[2] = NaN is not allowed"),
        (
            "negative_u",
            "PartType0/InternalEnergy[1] = -5 is not allowed",
        ),
        (
            "count",
            "NumPart_Total[0] = 5 but PartType0/Coordinates has 4 rows",
        ),
        ("duplicate", "ParticleIDs: 1 appears twice"),
    ];
    for (what, expected) in cases {
        let e: Hdf5Error = read(&handmade(&format!("{what}.hdf5"), what), 5.0 / 3.0, &open)
            .err()
            .unwrap_or_else(|| panic!("{what}: accepted"));
        let msg = e.to_string();
        println!("{what}: {msg}");
        assert!(msg.contains(expected), "{what}: {msg}");
    }
}

/// `baryon ic --out` writes a file a scene can start from; a damaged file is
/// refused by `baryon run` with exit code 2, the dataset named, nothing written.
#[test]
fn cli_starts_from_an_ic_file_and_refuses_a_bad_one() {
    let _turn = serial();
    let bin = env!("CARGO_BIN_EXE_baryon");
    let ic = tmp("cli_ic.hdf5");
    let o = std::process::Command::new(bin)
        .args([
            "ic",
            "config/sb_galaxy.toml",
            "--n",
            "1000",
            "--set",
            "ic.relax_myr=0",
            "--out",
        ])
        .arg(&ic)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let scene = |path: &Path| {
        format!(
            "[scene]\nname = \"from_file\"\nmodules = [\"gravity\", \"hydro\", \"cooling\"]\n\
             [ic]\nkind = \"file\"\npath = \"{}\"\n[gravity]\nsoftening_kpc = 0.7\n\
             [time]\nend_myr = 2.0\n[live]\nenabled = false\n[output]\nmcap = false\nrerun = false\n",
            path.display()
        )
    };
    let good = tmp("from_file.toml");
    std::fs::write(&good, scene(&ic)).unwrap();
    let out = tmp("from_file_run");
    let o = std::process::Command::new(bin)
        .args(["run", "--quiet"])
        .arg(&good)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stats = std::fs::read_to_string(out.join("stats.csv")).unwrap();
    assert!(stats.lines().count() > 2, "{stats}");

    let bad = handmade("cli_bad.hdf5", "negative_mass");
    let bad_scene = tmp("bad_file.toml");
    std::fs::write(&bad_scene, scene(&bad)).unwrap();
    let out = tmp("bad_file_run");
    let o = std::process::Command::new(bin)
        .args(["run", "--quiet"])
        .arg(&bad_scene)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("PartType0/Masses[2]") && err.contains("positive mass"),
        "{err}"
    );
    assert!(
        !out.exists(),
        "nothing may be written for refused initial conditions"
    );
}
