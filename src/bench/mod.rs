//! The benchmark suites (`baryon bench ...`): error against run time for each
//! accuracy knob, and the cost of the step and of the outputs. Each suite's
//! module holds its measurement and its driver (`run`), which writes its tables
//! through [`Table`] into `out/bench` unless told otherwise.

pub mod branching;
pub mod convergence;
pub mod cooling;
pub mod galaxy;
pub mod gravity;
pub mod hydro;
#[cfg(all(feature = "ros2", feature = "mcap", feature = "rerun"))]
pub mod live;
#[cfg(feature = "mpi")]
pub mod scaling;
pub mod starformation;
pub mod steps;

use std::io::Write;
use std::path::{Path, PathBuf};

/// `mpirun` for K ranks on this machine only: shared memory and loopback
/// TCP (the tests' and `bench scaling`'s), root allowed, more ranks than
/// cores allowed, no binding.
pub fn mpirun(k: usize) -> std::process::Command {
    let mut c = std::process::Command::new("mpirun");
    c.args([
        "--oversubscribe",
        "--allow-run-as-root",
        "-np",
        &k.to_string(),
    ])
    .args([
        "--mca",
        "btl",
        "self,vader,tcp",
        "--mca",
        "btl_tcp_if_include",
        "lo",
    ])
    .args(["--mca", "oob_tcp_if_include", "lo", "--bind-to", "none"]);
    c
}

/// Where the benches write by default (the committed `reports/bench` only when asked).
pub const DEFAULT_OUT: &str = "out/bench";

/// A benchmark table: a CSV file created with its header, each row printed and written.
pub struct Table {
    file: std::io::BufWriter<std::fs::File>,
    /// The file written.
    pub path: PathBuf,
}

impl Table {
    /// Creates `dir/name` (and `dir`) holding `header`; prints the header too
    /// when `echo`.
    pub fn create(dir: &Path, name: &str, header: &str, echo: bool) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join(name);
        let mut file = std::io::BufWriter::new(std::fs::File::create(&path)?);
        writeln!(file, "{header}")?;
        if echo {
            println!("{header}");
        }
        Ok(Self { file, path })
    }

    /// Prints and writes one row.
    pub fn row(&mut self, line: &str) -> std::io::Result<()> {
        println!("{line}");
        writeln!(self.file, "{line}")
    }

    /// A sink for a suite that reports rows as it goes: each row printed and
    /// written; the first write error is kept and returned by `result`.
    pub fn sink(&mut self) -> Sink<'_> {
        Sink {
            table: self,
            failed: Ok(()),
        }
    }

    /// Writes one row without printing it.
    pub fn write(&mut self, line: &str) -> std::io::Result<()> {
        writeln!(self.file, "{line}")
    }

    /// Flushes the file and says where it is.
    pub fn close(mut self) -> std::io::Result<PathBuf> {
        self.file.flush()?;
        Ok(self.path)
    }
}

/// Rows reported by a suite as it goes, into a [`Table`].
pub struct Sink<'a> {
    table: &'a mut Table,
    failed: std::io::Result<()>,
}

impl Sink<'_> {
    /// Prints and writes one row (nothing after a failed write).
    pub fn row(&mut self, line: &str) {
        if self.failed.is_ok() {
            self.failed = self.table.row(line);
        }
    }

    /// The first write error, if any.
    pub fn result(self) -> std::io::Result<()> {
        self.failed
    }
}

/// The repository's root when this build's source tree is still where it was
/// built, else the current folder: where `config/` and `scripts/` are looked up.
pub fn root() -> PathBuf {
    let built = Path::new(env!("CARGO_MANIFEST_DIR"));
    if built.join("config").is_dir() {
        built.to_path_buf()
    } else {
        PathBuf::from(".")
    }
}

/// A scene file of `config/` (e.g. `sb_galaxy.toml`), found wherever the bench is run from.
pub fn scene(name: &str) -> PathBuf {
    let here = Path::new("config").join(name);
    if here.exists() {
        here
    } else {
        root().join("config").join(name)
    }
}

/// The project's Python (its `.venv`, else `python3`) and a script of `scripts/`.
pub fn python_script(name: &str) -> (PathBuf, PathBuf) {
    let venv = root().join(".venv/bin/python");
    let py = if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    };
    (py, root().join("scripts").join(name))
}

/// A configuration error as an I/O error (for the drivers' one error type).
pub(crate) fn config_error(e: crate::config::ConfigError) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string())
}

/// `baryon bench all`: every suite at a size that takes about 20 minutes on 2
/// cores, tables in `out`, then `out/report/accuracy.md` with the work-precision
/// plots (scripts/accuracy_report.py).
pub fn all(out: &Path) -> std::io::Result<()> {
    let started = std::time::Instant::now();
    let mut times: Vec<(String, f64)> = Vec::new();
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &str, times: &mut Vec<(String, f64)>| {
        times.push((name.to_string(), clock.elapsed().as_secs_f64()));
        eprintln!(
            "bench all: {name} done in {:.0} s",
            clock.elapsed().as_secs_f64()
        );
        clock = std::time::Instant::now();
    };
    gravity::run(
        vec![10_000, 100_000],
        2000,
        out,
        crate::core::tree::TreeShape::GRAVITY,
    )?;
    lap("gravity", &mut times);
    hydro::run(out)?;
    lap("hydro", &mut times);
    cooling::run(out)?;
    lap("cooling", &mut times);
    starformation::run(out)?;
    lap("star formation", &mut times);
    convergence::run_scan(3000, 20.0, out)?;
    lap("galaxy convergence", &mut times);
    let report = PathBuf::from("out/report");
    std::fs::create_dir_all(&report)?;
    let (python, script) = python_script("accuracy_report.py");
    let status = std::process::Command::new(&python)
        .arg(&script)
        .arg(out)
        .arg(report.join("accuracy.md"))
        .status();
    match status {
        Ok(s) if s.success() => {}
        other => {
            return Err(std::io::Error::other(format!(
                "scripts/accuracy_report.py failed ({other:?}); the tables are in {}",
                out.display()
            )))
        }
    }
    let summary: Vec<String> = times.iter().map(|(n, t)| format!("{n} {t:.0} s")).collect();
    println!(
        "bench all: {} in {:.1} min; out/report/accuracy.md",
        summary.join(", "),
        started.elapsed().as_secs_f64() / 60.0
    );
    Ok(())
}
