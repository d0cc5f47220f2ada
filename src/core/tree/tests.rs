//! The tree against direct sums, its own serial build and its saved layouts.

use super::*;
use glam::DVec3;
use rand::{Rng, SeedableRng};

fn cloud(n: usize, seed: u64) -> (Vec<DVec3>, Vec<f64>) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let pos = (0..n)
        .map(|_| DVec3::new(rng.random(), rng.random(), rng.random()))
        .collect();
    let mass = (0..n).map(|_| rng.random_range(0.5..1.5)).collect();
    (pos, mass)
}

/// The cells cut in parallel are the serial cut's, index for index, and
/// the per-cell largest h of the super-group pass is the plain maximum
/// over each cell's particles.
#[test]
fn parallel_cut_is_the_serial_cut() {
    // A clustered cloud: deep, uneven subtrees.
    let (mut pos, mass) = cloud(30_000, 7);
    for (k, x) in pos.iter_mut().enumerate() {
        if k % 3 == 0 {
            *x = DVec3::splat(0.5) + (*x - DVec3::splat(0.5)) * 0.01;
        }
    }
    let shape = TreeShape::default();
    let tree = Tree::build(&pos, &mass, shape);
    for parallel in [64, 1000, usize::MAX] {
        let mut t = tree.clone();
        t.cut(shape, parallel);
        let key = |n: &Node| (n.first, n.count, n.child, n.next);
        assert_eq!(t.nodes.len(), tree.nodes.len(), "parallel {parallel}");
        assert!(t.nodes.iter().map(key).eq(tree.nodes.iter().map(key)));
        assert_eq!(t.groups, tree.groups);
        assert_eq!(t.supers, tree.supers);
    }
    let h: Vec<f64> = (0..tree.len())
        .map(|k| ((k * 7919) % 1000) as f64)
        .collect();
    let hmax = super::cell_h_max(&tree, &h);
    for (n, m) in tree.nodes.iter().zip(&hmax) {
        let r = n.first as usize..(n.first + n.count) as usize;
        assert_eq!(*m, h[r].iter().copied().fold(0.0, f64::max));
    }
}

/// Every node's moments equal those summed directly over its particles, groups
/// tile the particle range in order, and skip pointers close every subtree.
#[test]
fn moments_match_direct_sums_over_cells() {
    let (pos, mass) = cloud(3000, 1);
    let tree = Tree::build(&pos, &mass, TreeShape::default());
    assert_exact(&tree);
}

/// After the particles moved (most a little, some across the volume) and
/// changed mass, a refitted tree's moments and boxes are again the direct
/// sums over its cells, the cells keep their particles, and the tree
/// rebuilt from its layout (as a checkpoint restores it) is the same tree.
#[test]
fn refitted_tree_is_exact_and_restores_from_its_layout() {
    let (pos, mass) = cloud(3000, 2);
    let mut tree = Tree::build(&pos, &mass, TreeShape::default());
    let cells: Vec<(u32, u32)> = tree.nodes.iter().map(|n| (n.first, n.count)).collect();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let moved: Vec<DVec3> = pos
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let step = if i % 100 == 0 { 0.8 } else { 0.01 };
            x + step * DVec3::new(rng.random(), rng.random(), rng.random())
        })
        .collect();
    let mass2: Vec<f64> = mass
        .iter()
        .map(|m| m * rng.random_range(0.5..1.0))
        .collect();
    tree.refit(&moved, &mass2);
    assert_exact(&tree);
    let after: Vec<(u32, u32)> = tree.nodes.iter().map(|n| (n.first, n.count)).collect();
    assert_eq!(cells, after);
    for (k, &i) in tree.order.iter().enumerate() {
        assert_eq!(tree.pos[k], moved[i as usize]);
    }
    let restored = Tree::from_layout(
        &tree.layout(),
        &moved,
        &mass2,
        TreeShape::default(),
        Moments::Multipoles,
    );
    assert_eq!(restored.groups, tree.groups);
    assert_eq!(restored.supers, tree.supers);
    for (a, b) in restored.nodes.iter().zip(&tree.nodes) {
        assert_eq!(
            (a.com, a.mass, a.quad, a.spread, a.lo, a.hi),
            (b.com, b.mass, b.quad, b.spread, b.lo, b.hi)
        );
        assert_eq!(
            (a.first, a.count, a.child, a.next),
            (b.first, b.count, b.child, b.next)
        );
    }
}

/// A boxes-only tree (the gas tree's) has the multipole tree's cells,
/// masses and bounding boxes, each box the tight box of its particles
/// (a direct min/max), built, refitted to moved particles and restored
/// from its layout.
#[test]
fn boxes_only_tree_has_the_multipole_trees_cells_and_boxes() {
    let (pos, mass) = cloud(3000, 8);
    let shape = TreeShape::GAS;
    let same = |a: &Tree, b: &Tree| {
        assert_eq!(a.nodes.len(), b.nodes.len());
        assert_eq!((&a.groups, &a.supers), (&b.groups, &b.supers));
        for (x, y) in a.nodes.iter().zip(&b.nodes) {
            assert_eq!(
                (x.first, x.count, x.child, x.next, x.lo, x.hi),
                (y.first, y.count, y.child, y.next, y.lo, y.hi)
            );
            assert!((x.mass - y.mass).abs() <= 1e-12 * y.mass);
        }
    };
    let tight = |t: &Tree| {
        for n in &t.nodes {
            let r = n.first as usize..(n.first + n.count) as usize;
            let lo = t.pos[r.clone()]
                .iter()
                .fold(DVec3::INFINITY, |a, &x| a.min(x));
            let hi = t.pos[r].iter().fold(DVec3::NEG_INFINITY, |a, &x| a.max(x));
            assert_eq!((n.lo, n.hi), (lo, hi));
            assert_eq!(n.com, 0.5 * (lo + hi));
        }
        assert!(t.walk.is_empty());
    };
    let mut boxes = Tree::build_as(&pos, &mass, shape, Moments::Boxes);
    let mut full = Tree::build(&pos, &mass, shape);
    same(&boxes, &full);
    tight(&boxes);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let moved: Vec<DVec3> = pos
        .iter()
        .map(|&x| x + 0.05 * DVec3::new(rng.random(), rng.random(), rng.random()))
        .collect();
    boxes.refit(&moved, &mass);
    full.refit(&moved, &mass);
    same(&boxes, &full);
    tight(&boxes);
    let restored = Tree::from_layout(&boxes.layout(), &moved, &mass, shape, Moments::Boxes);
    same(&restored, &full);
    tight(&restored);
}

/// Particles inserted beside their parents (a star born where its gas
/// is, the mass shared), in two rounds with moves between and a parent
/// born to twice: the refitted tree is exact over its cells (moments,
/// boxes, groups tiling the order), each child sits in its parent's leaf,
/// every particle is held once, and the tree restored from the layout
/// (as a checkpoint restores it) is the same tree.
#[test]
fn births_join_their_parents_cells_and_restore_from_the_layout() {
    let (mut pos, mut mass) = cloud(3000, 5);
    let shape = TreeShape {
        rebuild_fraction: 1.0,
        ..TreeShape::default()
    };
    let mut kept = KeptTree::default();
    kept.update(&pos, &mass, shape, 0);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(6);
    for (round, parents) in [
        (0..3000).step_by(97).collect::<Vec<_>>(),
        vec![5, 97, 97, 1200, 2999],
    ]
    .into_iter()
    .enumerate()
    {
        for x in pos.iter_mut() {
            *x += 0.01 * DVec3::new(rng.random(), rng.random(), rng.random());
        }
        let births: Vec<(usize, usize)> = parents
            .iter()
            .map(|&parent| {
                pos.push(pos[parent]);
                mass.push(0.25 * mass[parent]);
                mass[parent] *= 0.75;
                (pos.len() - 1, parent)
            })
            .collect();
        kept.insert_beside(&births);
        kept.update(&pos, &mass, shape, 10);
        assert_eq!(
            (kept.builds, kept.refits),
            (1, round as u64 + 1),
            "refitted, not rebuilt"
        );
        let tree = kept.tree.as_ref().unwrap();
        assert_exact(tree);
        let mut seen = tree.order.clone();
        seen.sort_unstable();
        assert!(
            seen.iter().enumerate().all(|(k, &i)| k == i as usize),
            "round {round}"
        );
        let leaf_of = |k: u32| {
            tree.nodes
                .iter()
                .position(|n| n.child == NONE && n.first <= k && k < n.first + n.count)
        };
        for &(new, parent) in &births {
            let (a, b) = (tree.slot[new], tree.slot[parent]);
            assert_eq!(
                leaf_of(a),
                leaf_of(b),
                "round {round}: {new} beside {parent}"
            );
        }
        let restored = Tree::from_layout(&tree.layout(), &pos, &mass, shape, tree.moments);
        assert_eq!(restored.groups, tree.groups);
        assert_eq!(restored.supers, tree.supers);
        assert_eq!(restored.order, tree.order);
        for (a, b) in restored.nodes.iter().zip(&tree.nodes) {
            assert_eq!(
                (a.first, a.count, a.child, a.next, a.com, a.mass, a.quad),
                (b.first, b.count, b.child, b.next, b.com, b.mass, b.quad)
            );
        }
    }
    assert_eq!(kept.tree.unwrap().inserted.len(), 31 + 5);
}

/// A kept tree is rebuilt when the particle count changes or the forces
/// since its build pass the fraction, and refitted otherwise.
#[test]
fn kept_tree_rebuilds_by_the_fraction() {
    let (pos, mass) = cloud(1000, 4);
    let shape = TreeShape {
        rebuild_fraction: 0.1,
        ..TreeShape::default()
    };
    let mut kept = KeptTree::default();
    kept.update(&pos, &mass, shape, 1000);
    assert_eq!((kept.builds, kept.refits), (1, 0));
    for _ in 0..4 {
        kept.update(&pos, &mass, shape, 20);
    }
    assert_eq!((kept.builds, kept.refits, kept.since_build), (1, 4, 80));
    kept.update(&pos, &mass, shape, 30); // 80 + 30 > 100
    assert_eq!((kept.builds, kept.since_build), (2, 0));
    kept.update(&pos[..999], &mass[..999], shape, 1);
    assert_eq!(kept.builds, 3);
}

/// Every node's moments and box are the direct sums over its particles, the
/// groups tile the particle range in order, skip pointers close every subtree.
fn assert_exact(tree: &Tree) {
    for node in &tree.nodes {
        let r = node.first as usize..(node.first + node.count) as usize;
        let m: f64 = tree.mass[r.clone()].iter().sum();
        let com = r.clone().map(|k| tree.pos[k] * tree.mass[k]).sum::<DVec3>() / m;
        let (mut q, mut spread) = ([0.0; 6], 0.0);
        for k in r.clone() {
            add_point_quadrupole(&mut q, tree.pos[k] - com, tree.mass[k]);
            spread += tree.mass[k] * (tree.pos[k] - com).length_squared();
        }
        assert!((node.mass - m).abs() < 1e-12 * m);
        assert!((node.com - com).length() < 1e-12);
        for (a, b) in node.quad.iter().zip(q) {
            assert!((a - b).abs() < 1e-10 * m, "{a} {b}");
        }
        assert!(
            (node.spread - spread).abs() < 1e-10 * m,
            "{} {spread}",
            node.spread
        );
        for k in r {
            assert!(tree.pos[k].cmpge(node.lo).all() && tree.pos[k].cmple(node.hi).all());
        }
    }
    for cells in [&tree.groups, &tree.supers] {
        let mut expect = 0;
        for &g in cells {
            let node = &tree.nodes[g as usize];
            assert_eq!(node.first as usize, expect);
            expect += node.count as usize;
        }
        assert_eq!(expect, tree.len());
    }
    for &s in &tree.supers {
        let node = &tree.nodes[s as usize];
        let inside: u32 = tree
            .groups_in(s)
            .iter()
            .map(|&g| tree.nodes[g as usize].count)
            .sum();
        assert_eq!(inside, node.count, "a super-group holds whole groups");
    }
    assert_eq!(tree.nodes[0].next as usize, tree.nodes.len());
}

/// Identical positions (which no octree level can separate) end in one leaf.
#[test]
fn coincident_particles_build() {
    let pos = vec![DVec3::ONE; 100];
    let mass = vec![1.0; 100];
    let tree = Tree::build(&pos, &mass, TreeShape::default());
    assert_eq!(tree.nodes[0].count, 100);
    assert_eq!(tree.groups.len(), 1);
}
