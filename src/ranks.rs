//! The processes of a multi-process run (feature `mpi`): [`Comm`] over MPI
//! (rsmpi on Open MPI), started when baryon runs under `mpirun`.
//!
//! MPI is initialised with `MPI_THREAD_FUNNELED`: rayon's threads compute,
//! and only the thread that steps the simulation calls MPI. The byte
//! collectives are MPI's own `MPI_Allgatherv` and `MPI_Alltoallv`, each
//! preceded by the exchange of the counts.

use crate::core::domain::{Comm, Traffic};
use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::*;
use mpi::Count;
use std::sync::atomic::{AtomicU64, Ordering};

/// The world communicator of a run under `mpirun`.
pub struct MpiComm {
    world: SimpleCommunicator,
    rank: usize,
    size: usize,
    calls: AtomicU64,
    bytes: AtomicU64,
    nanos: AtomicU64,
    // Dropped last: finalises MPI.
    _universe: Universe,
}

impl std::fmt::Debug for MpiComm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "MpiComm(rank {} of {})", self.rank, self.size)
    }
}

// SAFETY: the communicator is a handle MPI owns; with MPI_THREAD_FUNNELED it
// is used from one thread at a time (the one that steps the run; the Comm
// contract says every call comes from it), which is all MPI requires.
unsafe impl Send for MpiComm {}
// SAFETY: as above; `&MpiComm` is only used by the stepping thread.
unsafe impl Sync for MpiComm {}

/// True when this process was started by `mpirun`/`mpiexec` (Open MPI's or
/// PMIx's environment), so that a plain `baryon run` never starts MPI.
pub fn under_mpirun() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"]
        .iter()
        .any(|v| std::env::var_os(v).is_some())
}

impl MpiComm {
    /// Initialises MPI (once per process); `None` when it cannot start.
    pub fn init() -> Option<Self> {
        let (universe, _level) = mpi::initialize_with_threading(mpi::Threading::Funneled)?;
        let world = universe.world();
        Some(Self {
            rank: world.rank() as usize,
            size: world.size() as usize,
            world,
            calls: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
            nanos: AtomicU64::new(0),
            _universe: universe,
        })
    }

    /// Counts one collective that sent `bytes` and started at `since`.
    fn count_call(&self, bytes: usize, since: std::time::Instant) {
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
        self.nanos
            .fetch_add(since.elapsed().as_nanos() as u64, Ordering::Relaxed);
    }

    /// Displacements of consecutive blocks of `counts`.
    fn displs(counts: &[Count]) -> Vec<Count> {
        counts
            .iter()
            .scan(0, |at, &c| {
                let d = *at;
                *at += c;
                Some(d)
            })
            .collect()
    }
}

/// A message length as MPI's count (messages here stay far below 2 GiB).
fn count(len: usize) -> Count {
    Count::try_from(len).expect("an MPI message over 2 GiB")
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn all_gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        let since = std::time::Instant::now();
        let mut counts = vec![0 as Count; self.size];
        self.world
            .all_gather_into(&count(mine.len()), &mut counts[..]);
        let displs = Self::displs(&counts);
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![0u8; total.max(1)];
        // Never an empty slice's address: Open MPI's MPI_IN_PLACE is the
        // address 1, where an empty Rust slice points (see `all_to_all`).
        let pad = [0u8];
        let send = if mine.is_empty() { &pad[..0] } else { mine };
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            self.world.all_gather_varcount_into(send, &mut part);
        }
        self.count_call(mine.len() * (self.size - 1), since);
        split(&buf, &counts, &displs)
    }

    fn all_to_all(&self, out: &[Vec<u8>]) -> Vec<Vec<u8>> {
        assert_eq!(out.len(), self.size, "one message per rank");
        let since = std::time::Instant::now();
        let send_counts: Vec<Count> = out.iter().map(|b| count(b.len())).collect();
        let mut recv_counts = vec![0 as Count; self.size];
        self.world
            .all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let send_displs = Self::displs(&send_counts);
        let recv_displs = Self::displs(&recv_counts);
        let mut flat: Vec<u8> = out.concat();
        let sent = flat.len() - out[self.rank].len();
        // Never an empty buffer: Open MPI's MPI_IN_PLACE is the address 1,
        // which is where an empty Rust vector points (the counts stay 0).
        if flat.is_empty() {
            flat.push(0);
        }
        let total: usize = recv_counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![0u8; total.max(1)];
        {
            let send = Partition::new(&flat[..], &send_counts[..], &send_displs[..]);
            let mut recv = PartitionMut::new(&mut buf[..], &recv_counts[..], &recv_displs[..]);
            self.world.all_to_all_varcount_into(&send, &mut recv);
        }
        self.count_call(sent, since);
        split(&buf, &recv_counts, &recv_displs)
    }

    fn abort(&self, message: &str, code: i32) -> ! {
        eprintln!("rank {}: {message}", self.rank);
        self.world.abort(code)
    }

    fn traffic(&self) -> Traffic {
        Traffic {
            calls: self.calls.load(Ordering::Relaxed),
            bytes_sent: self.bytes.load(Ordering::Relaxed),
            seconds: self.nanos.load(Ordering::Relaxed) as f64 * 1e-9,
        }
    }
}

/// The blocks of `buf` at `displs` of `counts` bytes.
fn split(buf: &[u8], counts: &[Count], displs: &[Count]) -> Vec<Vec<u8>> {
    counts
        .iter()
        .zip(displs)
        .map(|(&c, &d)| buf[d as usize..(d + c) as usize].to_vec())
        .collect()
}
