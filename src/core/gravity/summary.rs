//! A rank's summary: the top cells of its tree with their multipoles, known
//! to every rank after one all-gather per force computation, and the walk of
//! a group's box over it.

use super::criterion::Criterion;
use super::lists::{push_multipole, Lists};
use crate::core::tree::{Tree, WalkNode, NONE};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A summary cell holds at most `max(SUMMARY_MIN, N / SUMMARY_CELLS)`
/// particles: a few hundred cells per rank, some tens of kB to all-gather.
const SUMMARY_CELLS: usize = 64;
/// See [`SUMMARY_CELLS`].
const SUMMARY_MIN: usize = 64;

/// One cell of a rank's summary.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct SummaryNode {
    /// Centre of mass [kpc].
    pub com: [f64; 3],
    /// Mass [1e10 M☉].
    pub mass: f64,
    /// Largest side of the particles' box [kpc].
    pub size: f64,
    /// Largest distance from the centre of mass to a box corner [kpc].
    pub rmax: f64,
    /// Quadrupole about the centre of mass, xx yy zz xy xz yz [1e10 M☉ kpc²].
    pub quad: [f64; 6],
    /// First child in the summary, or [`NONE`]: a cell only its owner can open.
    pub child: u32,
    /// Skip pointer in the summary.
    pub next: u32,
    /// The cell's index in its owner's tree.
    pub local: u32,
}

/// The top cells of one rank's tree, depth-first with skip pointers.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Summary {
    /// The owning rank.
    pub rank: usize,
    /// Its cells (empty when the rank has no particles).
    pub nodes: Vec<SummaryNode>,
}

impl Summary {
    /// The summary of `tree`, owned by `rank`: every cell with more than the
    /// summary limit of particles is opened, down to cells at or below it.
    pub fn of(tree: &Tree, rank: usize) -> Summary {
        let mut s = Summary {
            rank,
            nodes: Vec::new(),
        };
        if tree.nodes.is_empty() {
            return s;
        }
        let limit = SUMMARY_MIN.max(tree.len() / SUMMARY_CELLS);
        s.add(tree, 0, limit as u32);
        s
    }

    pub(crate) fn add(&mut self, tree: &Tree, n: usize, limit: u32) {
        let node = &tree.nodes[n];
        let at = self.nodes.len();
        self.nodes.push(SummaryNode {
            com: node.com.to_array(),
            mass: node.mass,
            size: node.size,
            rmax: node.rmax,
            quad: node.quad,
            child: NONE,
            next: 0,
            local: n as u32,
        });
        if !node.is_leaf() && node.count > limit {
            self.nodes[at].child = self.nodes.len() as u32;
            let mut c = node.child as usize;
            while c < node.next as usize {
                self.add(tree, c, limit);
                c = tree.nodes[c].next as usize;
            }
        }
        self.nodes[at].next = self.nodes.len() as u32;
    }

    /// Walks the summary for a group box [lo, hi]: the cells `crit` accepts go
    /// to the cell list (relative to `centre`); returns the owner's cells the
    /// group must open.
    pub(super) fn walk(
        &self,
        crit: &Criterion,
        lo: DVec3,
        hi: DVec3,
        centre: DVec3,
        lists: &mut Lists,
    ) -> Vec<u32> {
        let mut roots = Vec::new();
        let mut n = 0usize;
        while n < self.nodes.len() {
            let s = &self.nodes[n];
            let w = WalkNode {
                com: DVec3::from_array(s.com),
                mass: s.mass,
                size: s.size,
                rmax: s.rmax,
                child: s.child,
                next: s.next,
            };
            if s.mass == 0.0 {
                n = s.next as usize;
            } else if crit.accepts(&w, lo, hi) {
                push_multipole(lists, w.com, s.mass, &s.quad, centre);
                n = s.next as usize;
            } else if s.child != NONE {
                n = s.child as usize;
            } else {
                roots.push(s.local);
                n = s.next as usize;
            }
        }
        roots
    }
}
