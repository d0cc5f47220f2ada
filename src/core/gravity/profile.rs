//! Profiling of the walk (single-threaded): list building against list
//! evaluation, and the lists' composition.

use super::criterion::Opening;
use super::kernels::FlushDenormals;
use super::walk::Walker;
use crate::core::tree::Tree;
use glam::DVec3;

/// Single-threaded split of a full tree-gravity pass into list building and list
/// evaluation: returns (walk seconds, evaluation seconds, interactions).
#[doc(hidden)]
pub fn profile_split(tree: &Tree, opening: Opening, support_h: f64) -> (f64, f64, u64) {
    let mut w = Walker::default();
    let mut out = vec![[0.0f64; 4]; 4096];
    let (mut tw, mut te, mut ni) = (0.0, 0.0, 0u64);
    for_each_group_lists(
        tree,
        opening,
        support_h,
        &mut w,
        |w, targets, centre, dt| {
            tw += dt;
            let t1 = std::time::Instant::now();
            w.lists.pad();
            let _ftz = FlushDenormals::new();
            for &k in targets {
                out[k as usize % 4096] = w.eval(tree.pos[k as usize] - centre, support_h, true);
            }
            te += t1.elapsed().as_secs_f64();
            let l = &w.lists;
            ni += (w.shared_terms()
                + l.cells[0].len()
                + l.soft[0].len()
                + l.near[0].len()
                + l.far[0].len()) as u64
                * targets.len() as u64;
        },
    );
    std::hint::black_box(&out);
    (tw, te, ni)
}

/// Builds every group's lists of a full pass (every particle a target) and
/// hands them to `f` with the group's targets, the super-group centre and the
/// seconds spent building.
pub(crate) fn for_each_group_lists(
    tree: &Tree,
    opening: Opening,
    h: f64,
    w: &mut Walker,
    mut f: impl FnMut(&mut Walker, &[u32], DVec3, f64),
) {
    let all: Vec<u32> = (0..tree.len() as u32).collect();
    for &s in &tree.supers {
        let sn = &tree.nodes[s as usize];
        let end = sn.first + sn.count;
        let mine = tree.groups_in(s);
        let centre = 0.5 * (sn.lo + sn.hi);
        let t0 = std::time::Instant::now();
        w.prepare(
            tree,
            s,
            &all[sn.first as usize..end as usize],
            opening,
            h,
            None,
        );
        let mut dt = t0.elapsed().as_secs_f64();
        for &g in mine {
            let gn = &tree.nodes[g as usize];
            let targets = &all[gn.first as usize..(gn.first + gn.count) as usize];
            let t0 = std::time::Instant::now();
            w.group_lists(tree, g, targets, centre, opening, h, None);
            dt += t0.elapsed().as_secs_f64();
            f(w, targets, centre, dt);
            dt = 0.0;
        }
    }
}

/// Interaction-list lengths of a full pass, summed over the targets: (cells,
/// softened ones included; near particles within the softening of the group;
/// far particles).
#[doc(hidden)]
pub fn list_composition(tree: &Tree, opening: Opening, support_h: f64) -> (u64, u64, u64) {
    let mut w = Walker::default();
    let (mut c, mut nn, mut f) = (0u64, 0u64, 0u64);
    for_each_group_lists(tree, opening, support_h, &mut w, |w, targets, _, _| {
        let k = targets.len() as u64;
        c += (w.shared_terms() + w.lists.cells[0].len() + w.lists.soft[0].len()) as u64 * k;
        nn += w.lists.near[0].len() as u64 * k;
        f += w.lists.far[0].len() as u64 * k;
    });
    (c, nn, f)
}
