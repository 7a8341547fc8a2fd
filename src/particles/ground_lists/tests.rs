//! Tests of the ground lists: their points, order and bits against the lattice query's,
//! the copies a rebuild makes, and the octants and near points four at a time.

use super::*;
use crate::terrain::synthetic;

/// A rough cone (heights off the lattice's exact values) as ground, lattice spacing 0.5.
fn cone_ground() -> GroundModel {
    let dem = synthetic::PaperCone {
        size: 60,
        height: 12.0,
        radius_cells: 25.0,
        crater_radius_cells: 6.0,
        ..Default::default()
    }
    .build()
    .expect("dem");
    GroundModel::new(dem, 1.0, 0.5)
}

/// `n` particles over the cone's middle, from its surface up to `above` over it, every
/// `snap`-th (none for 0) moved to a lattice point's x and y; three draws of `unit` each.
fn particles_over(
    g: &GroundModel,
    n: usize,
    snap: usize,
    above: f64,
    unit: &mut impl FnMut() -> f64,
) -> Vec<[f64; 3]> {
    (0..n)
        .map(|k| {
            let (x, y) = (10.0 + 40.0 * unit(), 10.0 + 40.0 * unit());
            let (x, y) = if snap > 0 && k % snap == 0 {
                ((x * 2.0).round() / 2.0, (y * 2.0).round() / 2.0)
            } else {
                (x, y)
            };
            [x, y, g.surface(x, y).expect("inside") + above * unit()]
        })
        .collect()
}

/// What a query visits: (d, r2) bits in order.
fn visits(f: impl FnOnce(&mut dyn FnMut([f64; 3], f64))) -> Vec<[u64; 4]> {
    let mut v = Vec::new();
    f(&mut |d, r2| {
        v.push([d[0].to_bits(), d[1].to_bits(), d[2].to_bits(), r2.to_bits()]);
    });
    v
}

/// Over a rough cone (heights off the lattice's exact values), particles at and above
/// the surface, moved by up to [`MAX_MOVE`] x skin: the lists give the lattice query's
/// points, order and bits; past it, without a list, or for a larger radius
/// they refuse; after a retain they still serve the kept particles.
#[test]
fn lists_give_the_lattice_querys_points_order_and_bits() {
    let mut g = cone_ground();
    let (r, skin) = (1.5, 0.3);
    let mut unit = crate::particles::unit_stream(0x9e37_79b9_7f4a_7c15u64);
    // Every tenth on a lattice point, where points sit at exactly the radius.
    let pos = particles_over(&g, 400, 10, 2.2, &mut unit);
    let wants: Vec<bool> = (0..pos.len()).map(|i| i % 7 != 3).collect();
    g.ensure_tiles(pos.iter(), r + skin);
    let lists = GroundLists::build(&g, &pos, &wants, r, skin, None, &Team::new(2));
    // An entry for each particle that wants a list, none for the others.
    assert_eq!(lists.entries.len(), wants.iter().filter(|w| **w).count());
    assert_eq!(
        lists.points.len(),
        GroundLists::build(&g, &pos, &wants, r, skin, None, &Team::new(1))
            .points
            .len()
    );
    let (mut served, mut found) = (0, 0);
    for (i, p0) in pos.iter().enumerate() {
        let a = unit() * std::f64::consts::TAU;
        let e = [a.cos() * 0.8, a.sin() * 0.8, 0.6 * (2.0 * unit() - 1.0)];
        let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        for s in [0.0, 0.5, 0.999 * MAX_MOVE] {
            let p = [0, 1, 2].map(|k| p0[k] + s * skin * e[k] / norm);
            g.ensure_tiles(std::iter::once(&p), r);
            let want = visits(|f| g.for_each_within(&p, r, f));
            let mut ok = false;
            let got = visits(|f| ok = lists.for_each_within(&g, i, &p, r, f));
            assert_eq!(ok, wants[i], "particle {i} moved {s} skin");
            if ok {
                assert_eq!(got, want, "particle {i} moved {s} skin");
                served += 1;
                found += got.len();
            } else {
                assert!(got.is_empty());
            }
        }
        let far = [p0[0] + 1.001 * MAX_MOVE * skin, p0[1], p0[2]];
        assert!(!lists.for_each_within(&g, i, &far, r, |_, _| ()));
        assert!(!lists.for_each_within(&g, i, p0, r + 0.01, |_, _| ()));
    }
    assert!(served > 900 && found > 5 * served, "{served} / {found}");
    // A NaN position is not served.
    assert!(!lists.for_each_within(&g, 0, &[f64::NAN; 3], r, |_, _| ()));
    // Retain: the kept particles keep their lists, renumbered.
    let keep: Vec<bool> = (0..pos.len()).map(|i| i % 3 != 0).collect();
    let mut kept = lists.clone();
    kept.retain(&keep);
    let old: Vec<usize> = (0..pos.len()).filter(|&i| keep[i]).collect();
    for (k, &i) in old.iter().enumerate() {
        let mut ok = false;
        let got = visits(|f| ok = kept.for_each_within(&g, k, &pos[i], r, f));
        assert_eq!(ok, wants[i]);
        if ok {
            assert_eq!(got, visits(|f| g.for_each_within(&pos[i], r, f)));
        }
    }
    assert!(kept.len() < lists.len());
    // A retain for other particles drops everything.
    kept.retain(&[true; 3]);
    assert!(kept.is_empty() && !kept.for_each_within(&g, 0, &pos[0], r, |_, _| ()));
}

/// A build that copies the earlier lists of particles that have moved at most
/// [`REUSE_MOVE`] x skin (renumbered by a permutation) serves every query as the lattice
/// does, the copied lists up to [`MAX_MOVE`] x skin from where they were first built;
/// the particles that moved farther, and those without an earlier list, get new ones.
#[test]
fn a_build_copies_the_lists_of_particles_that_barely_moved() {
    let mut g = cone_ground();
    let (r, skin) = (1.5, 0.3);
    let mut unit = crate::particles::unit_stream(0x5851_f42d_4c95_7f2du64);
    let n = 300;
    let pos0 = particles_over(&g, n, 0, 1.5, &mut unit);
    let wants0: Vec<bool> = (0..n).map(|i| i % 11 != 5).collect();
    g.ensure_tiles(pos0.iter(), r + skin);
    let team = Team::new(2);
    let first = GroundLists::build(&g, &pos0, &wants0, r, skin, None, &team);
    // Moves of 0.15-0.75 skin along x, then a permutation: new k is old order[k].
    let shift = |i: usize| 0.15 * (1 + i % 5) as f64;
    let moved: Vec<[f64; 3]> = pos0
        .iter()
        .enumerate()
        .map(|(i, p)| [p[0] + shift(i) * skin, p[1], p[2]])
        .collect();
    let mut order: Vec<u32> = (0..n as u32).collect();
    for k in (1..n).rev() {
        order.swap(k, (unit() * (k + 1) as f64) as usize % (k + 1));
    }
    let pos: Vec<[f64; 3]> = order.iter().map(|&o| moved[o as usize]).collect();
    let wants: Vec<bool> = order.iter().map(|&o| o % 13 != 7).collect();
    g.ensure_tiles(pos.iter(), r + skin);
    let earlier = Earlier {
        lists: &first,
        old_of: &order,
    };
    let lists = GroundLists::build(&g, &pos, &wants, r, skin, Some(earlier), &team);
    let mut copied = 0;
    for (k, &o) in order.iter().enumerate() {
        let o = o as usize;
        let Some(e) = lists
            .slot
            .get(k)
            .and_then(|&s| lists.entries.get(s as usize))
        else {
            assert!(!wants[k]);
            continue;
        };
        let shift = shift(o);
        let copy = wants0[o] && shift <= REUSE_MOVE;
        assert_eq!(
            e.at == pos0[o],
            copy,
            "particle {k} (was {o}), moved {shift} skin"
        );
        assert_eq!(e.at == pos[k], !copy);
        copied += copy as usize;
        // Served as the lattice serves, up to MAX_MOVE from where the list was built.
        let room = MAX_MOVE - if copy { shift } else { 0.0 };
        for f in [0.0, 0.5, 0.99] {
            let p = [pos[k][0] + f * room * skin, pos[k][1], pos[k][2]];
            g.ensure_tiles(std::iter::once(&p), r);
            let mut ok = false;
            let got = visits(|v| ok = lists.for_each_within(&g, k, &p, r, v));
            assert!(ok, "particle {k} moved {f} of its room");
            assert_eq!(got, visits(|v| g.for_each_within(&p, r, v)));
        }
    }
    assert!(copied > 80 && copied < n - 100, "{copied} copied");
}

/// The octants and near points of a list, four at a time with AVX2 and one by one, are
/// those of the lattice query (mask, points, order and bits), over the rough cone of
/// the test above, for particles at and above the surface and moved within the skin;
/// and where a list does not serve the lattice gives them.
#[test]
fn octants_and_near_points_are_the_lattice_querys() {
    let mut g = cone_ground();
    let (r, skin, near2) = (1.5, 0.3, 1.15f64.powi(2));
    let mut unit = crate::particles::unit_stream(0x2545_f491_4f6c_dd1du64);
    // Every fifth on a lattice point: offsets of exactly 0 and +-0.5.
    let pos = particles_over(&g, 300, 5, 1.8, &mut unit);
    let wants: Vec<bool> = (0..pos.len()).map(|i| i % 9 != 4).collect();
    g.ensure_tiles(pos.iter(), r + skin);
    let lists = GroundLists::build(&g, &pos, &wants, r, skin, None, &Team::new(1));
    let lattice = |p: &[f64; 3]| {
        let mut occupied = 0u8;
        let near = visits(|f| {
            g.for_each_within(p, r, |d, r2| {
                occupied |= 1 << heat::octant(-d[0], -d[1], -d[2]);
                if r2 < near2 {
                    f(d, r2);
                }
            })
        });
        (occupied, near)
    };
    let (mut listed, mut nears, mut masks) = (0, 0, std::collections::BTreeSet::new());
    for (i, p0) in pos.iter().enumerate() {
        for s in [0.0, 0.4 * MAX_MOVE, 0.999 * MAX_MOVE] {
            let p = [p0[0] + s * skin, p0[1], p0[2] - 0.3 * s * skin];
            let want = lattice(&p);
            masks.insert(want.0);
            let mut ways = vec![false];
            if avx2_available() {
                ways.push(true);
            }
            for avx2 in ways {
                let q = GroundQuery {
                    model: &g,
                    lists: &lists,
                    avx2,
                };
                let mut occupied = 0;
                let got = visits(|f| occupied = q.octants_and_near(i, &p, r, near2, f));
                assert_eq!(
                    (occupied, &got),
                    (want.0, &want.1),
                    "particle {i}, avx2 {avx2}"
                );
            }
            listed += lists.serving(i, &p, r).is_some() as usize;
            nears += want.1.len();
        }
    }
    // Most queries come from lists (the moves of 0.999 x MAX_MOVE along (1, 0, -0.3) are
    // past it), many with near points, with several octant masks.
    assert!(
        listed > 500 && nears > 300 && masks.len() >= 4,
        "{listed} {nears} {masks:?}"
    );
}
