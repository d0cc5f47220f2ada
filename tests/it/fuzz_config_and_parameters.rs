//! Property tests over the two ways input reaches a run, with zero panics
//! allowed: a fixed number of cases drawn from a seeded generator (PCG64), so a
//! failure names its case and reproduces:
//! - the scene parser: arbitrary text, and the galaxy's file with random
//!   overrides of known and unknown keys by values of every TOML type (NaN, ±inf,
//!   huge, negative, strings, arrays, tables). A refusal names the key it is
//!   about; an accepted config validates;
//! - the run-time parameter handler: random names and values of every type; an
//!   accepted value has the declared type and lies in the declared range, and a
//!   run that applies a sequence of accepted changes between steps stays finite.

use baryon::config::Config;
use baryon::params::{validate, Change, Kind, Value, SPECS};
use baryon::runner::Runner;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::path::Path;

/// Every dotted key of the galaxy's resolved config, plus a few that do not exist.
fn keys() -> Vec<String> {
    let cfg = Config::load(Path::new("config/sb_galaxy.toml"), &[]).unwrap();
    let table: toml::Table = toml::from_str(&toml::to_string(&cfg).unwrap()).unwrap();
    let mut out = Vec::new();
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(s) => walk(&key, s, out),
                _ => out.push(key),
            }
        }
    }
    walk("", &table, &mut out);
    out.extend(
        [
            "gravity.opening_angel",
            "nonsense",
            "ic.n_per_typo",
            "time",
            "scene.name.x",
        ]
        .map(String::from),
    );
    out
}

/// A random f64 from every corner: tiny, huge, negative, NaN, ±inf, round.
fn any_f64(r: &mut Pcg64) -> f64 {
    match r.random_range(0..8) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => f64::from_bits(r.random()),
        4 => r.random_range(-2.0..2.0),
        5 => 10f64.powi(r.random_range(-30..30)) * if r.random() { 1.0 } else { -1.0 },
        6 => r.random_range(-5..300) as f64,
        _ => 0.0,
    }
}

/// A TOML value of a random type.
fn toml_value(r: &mut Pcg64) -> String {
    match r.random_range(0..8) {
        0 => {
            let x = any_f64(r);
            if x.is_nan() {
                "nan".into()
            } else if x.is_infinite() {
                (if x > 0.0 { "inf" } else { "-inf" }).into()
            } else {
                format!("{x:?}")
            }
        }
        1 => r.random::<i64>().to_string(),
        2 => r.random_range(-5i64..5).to_string(),
        3 => r.random::<bool>().to_string(),
        4 => format!(
            "\"{}\"",
            ["", "direct", "tree", "x", "kinetic_momentum", "file"][r.random_range(0..6)]
        ),
        5 => "[1, \"x\", 3.5]".into(),
        6 => "{ a = 1 }".into(),
        _ => "[]".into(),
    }
}

/// Random text made of TOML punctuation, keys, numbers and odd characters.
fn any_text(r: &mut Pcg64) -> String {
    const BITS: &[&str] = &[
        "[", "]", "=", "\"", "\n", "#", ".", ",", "{", "}", "scene", "ic", "kind", "name", " ",
        "1e9", "nan", "é", "\\", "'''", "[[", "]]", "true", "-",
    ];
    (0..r.random_range(0..60))
        .map(|_| BITS[r.random_range(0..BITS.len())])
        .collect()
}

#[test]
fn arbitrary_text_never_panics_the_parser() {
    let mut r = Pcg64::seed_from_u64(1);
    for _ in 0..5000 {
        let _ = Config::from_toml(&any_text(&mut r), &[]);
    }
}

#[test]
fn random_overrides_are_refused_by_key_or_accepted_valid() {
    let keys = keys();
    let mut r = Pcg64::seed_from_u64(2);
    let (mut accepted, mut refused) = (0, 0);
    for case in 0..1500 {
        let sets: Vec<String> = (0..r.random_range(1..4))
            .map(|_| {
                format!(
                    "{}={}",
                    keys[r.random_range(0..keys.len())],
                    toml_value(&mut r)
                )
            })
            .collect();
        match Config::load(Path::new("config/sb_galaxy.toml"), &sets) {
            Ok(cfg) => {
                assert!(cfg.validate().is_ok(), "case {case}: {sets:?}");
                accepted += 1;
            }
            Err(e) => {
                let msg = e.to_string();
                // The message names one of the keys set, or a part of one.
                let named = sets.iter().any(|s| {
                    let key = s.split('=').next().unwrap();
                    key.split('.').any(|part| msg.contains(part))
                });
                assert!(named, "case {case}: {sets:?}: {msg}");
                refused += 1;
            }
        }
    }
    println!("config overrides: {accepted} accepted, {refused} refused with the key named");
}

#[test]
fn parameter_values_are_accepted_only_in_range() {
    let cfg = Config::load(Path::new("config/sb_galaxy.toml"), &[]).unwrap();
    let mut r = Pcg64::seed_from_u64(3);
    let (mut accepted, mut refused) = (0, 0);
    for case in 0..20_000 {
        let which = r.random_range(0..SPECS.len() + 2);
        let value = match r.random_range(0..4) {
            0 => Value::Double(any_f64(&mut r)),
            1 => Value::Integer(r.random()),
            2 => Value::Integer(r.random_range(-3..300)),
            _ => Value::Bool(r.random()),
        };
        let name = SPECS.get(which).map_or("no.such_parameter", |s| s.name);
        match validate(&cfg, name, value) {
            Ok(v) => {
                let s = SPECS[which];
                let ok = match (s.kind, v) {
                    (Kind::Double { min, max }, Value::Double(x)) => {
                        x.is_finite() && x >= min && x <= max
                    }
                    (Kind::Integer { min, max }, Value::Integer(x)) => x >= min && x <= max,
                    (Kind::Bool, Value::Bool(_)) => true,
                    _ => false,
                };
                assert!(
                    ok,
                    "case {case}: {name} = {value:?} accepted as {v:?} for {:?}",
                    s.kind
                );
                accepted += 1;
            }
            Err(reason) => {
                assert!(reason.contains(name), "case {case}: {name}: {reason}");
                refused += 1;
            }
        }
    }
    println!("parameter requests: {accepted} accepted, {refused} refused with a reason");
}

/// Sequences of random requests, the accepted ones applied between the steps
/// of a small galaxy with every module: the run stays finite.
#[test]
fn accepted_changes_keep_the_run_finite() {
    let sets: Vec<String> = [
        "ic.n_per_type=300",
        "ic.relax_myr=0",
        "gravity.softening_kpc=1.0",
    ]
    .map(String::from)
    .to_vec();
    let cfg = Config::load(Path::new("config/sb_galaxy.toml"), &sets).unwrap();
    let mut r = Pcg64::seed_from_u64(4);
    let mut applied = 0;
    for case in 0..8 {
        let mut runner =
            Runner::new(baryon::setup::simulation(&cfg).unwrap(), 1).with_parameters_of(&cfg);
        let tx = runner.commands();
        for _ in 0..6 {
            let s = SPECS[r.random_range(0..SPECS.len())];
            // Draws around the declared range, its ends included.
            let value = match s.kind {
                Kind::Double { min, max } => {
                    let x: f64 = [0.0, 1.0, r.random_range(-0.5..1.5)][r.random_range(0..3)];
                    Value::Double(min + x * (max.min(1e6) - min))
                }
                Kind::Integer { min, max } => Value::Integer(
                    r.random_range(min..=max.min(min + 10_000)) + r.random_range(-1..=1),
                ),
                Kind::Bool => Value::Bool(r.random()),
            };
            if s.name == "run.paused" {
                continue; // a paused run takes no step
            }
            if let Ok(v) = validate(&cfg, s.name, value) {
                tx.send(Change {
                    name: s.name.to_string(),
                    value: v,
                })
                .unwrap();
                applied += 1;
            }
            runner.tick().unwrap();
            let p = &runner.sim.particles;
            assert!(
                p.pos.iter().chain(&p.vel).all(|x| x.is_finite()),
                "case {case}: non-finite state"
            );
        }
    }
    println!("{applied} changes applied between steps");
}
