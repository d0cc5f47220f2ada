//! The types the local and the remote walks share: what a walk counted, the
//! old accelerations it reads, the forces it returns, and a group's request
//! to another rank.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// What a gravity walk counted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WalkStats {
    /// Target particles evaluated.
    pub targets: u64,
    /// Target–cell (multipole) interactions.
    pub node_interactions: u64,
    /// Target–particle interactions.
    pub particle_interactions: u64,
}

impl WalkStats {
    /// All interactions evaluated.
    pub fn interactions(&self) -> u64 {
        self.node_interactions + self.particle_interactions
    }
}

impl std::ops::AddAssign for WalkStats {
    fn add_assign(&mut self, o: Self) {
        self.targets += o.targets;
        self.node_interactions += o.node_interactions;
        self.particle_interactions += o.particle_interactions;
    }
}

/// The old acceleration |a| of particle i [internal units], for the relative criterion.
pub type OldAcc<'a> = dyn Fn(usize) -> f64 + Sync + 'a;

/// What [`gravity_at_with`] computed: forces (as [`gravity_at`]) and the
/// interactions of each, in the same order.
#[derive(Default)]
pub struct Forces {
    /// (particle index, [a_x, a_y, a_z, φ]).
    pub forces: Vec<(u32, [f64; 4])>,
    /// Interactions evaluated for each on this rank.
    pub costs: Vec<u32>,
}
/// A group's request to another rank, as sent.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Export {
    /// Centre the coordinates of the lists are taken from [kpc].
    pub centre: [f64; 3],
    /// The group's box [kpc].
    pub lo: [f64; 3],
    /// See `lo`.
    pub hi: [f64; 3],
    /// The group's smallest old acceleration (the relative criterion's scale).
    pub amin: f64,
    /// The owner's cells to open.
    pub roots: Vec<u32>,
    /// Target positions [kpc].
    pub targets: Vec<[f64; 3]>,
}

/// An export and where its results go.
#[derive(Clone, Debug)]
pub struct PendingExport {
    /// The rank it goes to.
    pub rank: usize,
    /// What is sent.
    pub export: Export,
    /// Index in the walk's results of its first target (the others follow).
    pub first: u32,
}

impl PendingExport {
    /// An export to `rank` of the group (centre, box lo, box hi, amin), the
    /// owner's cells `roots`, and its targets' positions, whose results start
    /// at `first`.
    pub(super) fn new(
        rank: usize,
        (centre, lo, hi, amin): (DVec3, DVec3, DVec3, f64),
        roots: Vec<u32>,
        targets: impl Iterator<Item = DVec3>,
        first: u32,
    ) -> Self {
        Self {
            rank,
            export: Export {
                centre: centre.to_array(),
                lo: lo.to_array(),
                hi: hi.to_array(),
                amin,
                roots,
                targets: targets.map(|t| t.to_array()).collect(),
            },
            first,
        }
    }
}
