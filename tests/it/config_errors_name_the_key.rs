//! Bad scene files are refused with a message naming the key, the value and what
//! is allowed, and `baryon run` exits with code 2 without writing output.

use baryon::config::Config;
use std::path::Path;
use std::process::Command;

/// The refusal of scene `file` with `overrides`.
fn refused(file: &str, overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Config::load(Path::new(file), &o)
        .expect_err("must be refused")
        .to_string()
}

fn err(overrides: &[&str]) -> String {
    refused("config/plummer.toml", overrides)
}

#[test]
fn config_errors_name_the_key() {
    let e = err(&["gravity.opening_angel=0.5"]);
    assert!(
        e.contains("gravity") && e.contains("opening_angel") && e.contains("opening_angle"),
        "{e}"
    );
    let e = err(&["gravity.opening_angle=3.0"]);
    assert!(
        e.contains("gravity.opening_angle") && e.contains('3') && e.contains("[0.05, 1.2]"),
        "{e}"
    );
    let e = err(&["gravity.opening_angle=\"wide\""]);
    assert!(
        e.contains("gravity.opening_angle") && e.contains("string"),
        "{e}"
    );
    let e = err(&["scene.modules=[\"gravity\", \"magic\"]"]);
    assert!(
        e.contains("scene.modules") && e.contains("magic") && e.contains("gravity"),
        "{e}"
    );
    let e = err(&["ic.kind=\"galaxy\""]);
    assert!(
        e.contains("ic") && e.contains("galaxy") && e.contains("plummer"),
        "{e}"
    );
    let e = err(&["ic.radius=3"]);
    assert!(e.contains("radius"), "{e}");
    let e = err(&["time.max_dt_myr=-1"]);
    assert!(e.contains("time.max_dt_myr") && e.contains("> 0"), "{e}");
    let e = Config::from_toml("[scene]\nname = \"x\"\n", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("ic"), "missing section named: {e}");
    let e = err(&["no_equals_sign"]);
    assert!(e.contains("key=value"), "{e}");
    // The molecular fraction needs SPH densities except in the static scenes.
    let e = err(&["scene.modules=[\"gravity\", \"h2\"]"]);
    assert!(
        e.contains("scene.modules") && e.contains("hydro") && e.contains("h2_slab"),
        "{e}"
    );
    let slab = |o: &[&str]| refused("config/h2_slab.toml", o);
    let e = slab(&["h2.uv_scale=-1"]);
    assert!(e.contains("h2.uv_scale") && e.contains("[0, 10000]"), "{e}");
    let e = slab(&["scene.modules=[\"cooling\"]"]);
    assert!(e.contains("scene.modules") && e.contains("h2_slab"), "{e}");
    // Contradictory modules.
    let galaxy = |o: &[&str]| refused("config/sb_galaxy.toml", o);
    let e = galaxy(&["scene.modules=[\"gravity\", \"hydro\", \"feedback\"]"]);
    assert!(
        e.contains("scene.modules") && e.contains("\"star_formation\" with \"feedback\""),
        "{e}"
    );
    let e = galaxy(&["scene.modules=[\"gravity\", \"hydro\", \"h2\"]"]);
    assert!(
        e.contains("scene.modules") && e.contains("\"cooling\" with \"h2\""),
        "{e}"
    );
    for (key, allowed) in [
        ("output.snapshot_every_myr=-1", "[0, 100000]"),
        ("output.fourier_every_myr=1e9", "[0, 100000]"),
        ("output.record_every=0", ">= 1"),
        ("ic.n_per_type=3", "ic.n_per_type"),
    ] {
        let e = galaxy(&[key]);
        let k = key.split('=').next().unwrap();
        assert!(e.contains(k) && e.contains(allowed), "{key}: {e}");
    }
    let e = Config::from_toml(
        "[scene]\nname = \"f\"\nmodules = [\"gravity\"]\n[ic]\nkind = \"file\"\npath = \"/nonexistent/ic.hdf5\"\n",
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("ic.path") && e.contains("an existing HDF5 file"),
        "{e}"
    );
    let e = slab(&["h2.young_age_myr=0"]);
    assert!(
        e.contains("h2.young_age_myr") && e.contains("(0, 1e4]"),
        "{e}"
    );
}

#[test]
fn cli_exits_2_on_a_bad_config_and_writes_nothing() {
    let _turn = crate::common::children();
    let out = std::env::temp_dir().join(format!("baryon-bad-config-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_baryon"))
        .args([
            "run",
            "config/plummer.toml",
            "--quiet",
            "--set",
            "time.eta=-3",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("time.eta") && stderr.contains("(0, 10]"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing may be written for a refused config");
}

/// `ROS_DOMAIN_ID` sets `live.domain_id` as for every ROS 2 node, unless the
/// scene or `--set` gives one; a value ROS 2 cannot use is refused naming
/// the variable. Read back from the run's resolved config.toml.
#[test]
fn ros_domain_id_comes_from_the_environment() {
    let _turn = crate::common::children();
    let out = std::env::temp_dir().join(format!("baryon-domain-{}", std::process::id()));
    let run = |env: &str, extra: &[&str]| {
        let _ = std::fs::remove_dir_all(&out);
        let o = Command::new(env!("CARGO_BIN_EXE_baryon"))
            .args(["run", "config/plummer.toml", "--quiet", "--set", "ic.n=200"])
            .args(["--set", "time.end_myr=0.5", "--set", "live.enabled=false"])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .env("ROS_DOMAIN_ID", env)
            .output()
            .unwrap();
        let cfg = std::fs::read_to_string(out.join("config.toml")).ok();
        let id = cfg.and_then(|c| {
            baryon::config::Config::from_toml(&c, &[])
                .ok()
                .map(|c| c.live.domain_id)
        });
        (
            o.status.code(),
            id,
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    assert_eq!(run("7", &[]).1, Some(7));
    assert_eq!(run("", &[]).1, Some(0));
    assert_eq!(run("7", &["--set", "live.domain_id=3"]).1, Some(3));
    let (code, id, stderr) = run("300", &[]);
    assert_eq!((code, id), (Some(2), None));
    assert!(
        stderr.contains("ROS_DOMAIN_ID") && stderr.contains("[0, 232]"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
