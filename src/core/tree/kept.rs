//! The tree kept between steps: when to rebuild it, refit it, or take new
//! stars in without a rebuild, and its layout in the checkpoint.

use super::{Moments, Tree, TreeLayout, TreeShape};
use glam::DVec3;

/// A tree kept between steps: rebuilt when its particles changed or enough of
/// them were updated, refitted to the new positions otherwise.
#[derive(Clone, Debug, Default)]
pub struct KeptTree {
    /// The tree (`None` before the first step or after [`KeptTree::invalidate`]).
    pub tree: Option<Tree>,
    /// Forces computed on it since its build (particle count).
    pub since_build: u64,
    /// Builds so far.
    pub builds: u64,
    /// Refits so far.
    pub refits: u64,
    /// What its cells hold.
    pub moments: Moments,
}

impl KeptTree {
    /// The tree over `pos`, `mass` for a step that computes `n_active` forces:
    /// a fresh build when there is none, the particle count changed, or the
    /// forces since the last build plus these reach `shape.rebuild_fraction`
    /// of the particles; otherwise the same cells refitted.
    pub fn update(
        &mut self,
        pos: &[DVec3],
        mass: &[f64],
        shape: TreeShape,
        n_active: usize,
    ) -> &Tree {
        let n = pos.len();
        let limit = shape.rebuild_fraction * n as f64;
        let rebuild = match &self.tree {
            None => true,
            Some(t) => t.len() != n || (self.since_build + n_active as u64) as f64 > limit,
        };
        if rebuild {
            self.tree = Some(Tree::build_as(pos, mass, shape, self.moments));
            self.since_build = 0;
            self.builds += 1;
        } else {
            self.tree.as_mut().expect("kept tree").refit(pos, mass);
            self.since_build += n_active as u64;
            self.refits += 1;
        }
        self.tree.as_ref().expect("kept tree")
    }

    /// Forgets the tree: the next update builds one.
    pub fn invalidate(&mut self) {
        self.tree = None;
    }

    /// Places new particles beside their parents in the kept tree (see
    /// [`Tree::insert_beside`]): star formation need not rebuild it.
    pub fn insert_beside(&mut self, births: &[(usize, usize)]) {
        if let Some(t) = &mut self.tree {
            t.insert_beside(births);
        }
    }

    /// Renumbers the kept tree's particles after a permutation of their arrays
    /// (`new_of_old[i]`: the new index of old particle i).
    pub fn renumber(&mut self, new_of_old: &[usize]) {
        if let Some(t) = &mut self.tree {
            t.renumber(new_of_old);
        }
    }

    /// What a checkpoint keeps: the layout and the count since the build.
    pub fn saved(&self) -> Option<(TreeLayout, u64)> {
        self.tree.as_ref().map(|t| (t.layout(), self.since_build))
    }

    /// The kept tree of a checkpoint, refitted to `pos`, `mass` (the next
    /// update refits it again, as the run that wrote the checkpoint would).
    pub fn restored(
        saved: Option<&(TreeLayout, u64)>,
        pos: &[DVec3],
        mass: &[f64],
        shape: TreeShape,
        moments: Moments,
    ) -> Self {
        match saved {
            Some((layout, since)) if layout.order.len() == pos.len() => Self {
                tree: Some(Tree::from_layout(layout, pos, mass, shape, moments)),
                since_build: *since,
                ..Self::of(moments)
            },
            _ => Self::of(moments),
        }
    }

    /// An empty kept tree whose cells will hold `moments`.
    pub fn of(moments: Moments) -> Self {
        Self {
            moments,
            ..Self::default()
        }
    }
}
