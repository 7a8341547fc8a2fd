//! Tests of the ground model.

use super::*;
use crate::terrain::synthetic;

/// The truncating lattice range agrees with ceil / floor, and refuses what is empty or
/// not finite (a NaN position once made it the whole lattice).
#[test]
fn lattice_range_is_ceil_to_floor_clamped() {
    let g = GroundModel::new(synthetic::plane(20, 1.0, 0.0).expect("dem"), 1.0, 0.5);
    let n = 40;
    let mut x = -3.0f64;
    while x < 25.0 {
        for w in [0.0, 0.2, 0.5, 1.5, 3.0] {
            let (lo, hi) = (x, x + w);
            let a = (lo / 0.5).ceil().max(0.0);
            let b = (hi / 0.5).floor().min(n as f64 - 1.0);
            let want = (a <= b).then_some((a as usize, b as usize));
            assert_eq!(g.lattice_range(lo, hi, n), want, "{lo}..{hi}");
        }
        x += 0.05;
    }
    assert_eq!(g.lattice_range(f64::NAN, 1.0, n), None);
    assert_eq!(g.lattice_range(0.0, f64::NAN, n), None);
    assert_eq!(g.lattice_range(1e300, 1e301, n), None);
    assert_eq!(g.lattice_range(-1e301, 1e301, n), Some((0, n - 1)));
}

/// A plane of 0.1 m cells with every node up to 0.4 m up or down (a hash of its
/// indices), under a lattice every 0.5 m: read by window means the ground sees the
/// DEM's 5 x 5 means (by default its own heights), and its
/// lattice points lie within 0.2 m of the plane (the DEM's own heights there stray by up
/// to 0.4 m), on the same node hull; a DEM as coarse as the lattice is read as it is.
#[test]
fn bumps_finer_than_the_lattice_are_averaged() {
    let hash = |c: usize, r: usize| {
        let mut h = ((c as u64) << 32 | r as u64).wrapping_mul(0x9e3779b97f4a7c15);
        h = (h ^ (h >> 29)).wrapping_mul(0xbf58476d1ce4e5b9);
        h ^= h >> 32;
        (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (n, cell, base) = (400, 0.1, 50.0);
    let clean = synthetic::plane(n, cell, base).expect("dem");
    let rough = clean
        .raster_like(|c, r| (base + 0.4 * hash(c, r)) as f32)
        .expect("dem");
    assert!(
        GroundModel::new(rough.clone(), 1.0, 0.5)
            .smoothed()
            .is_none()
    );
    let mut g = GroundModel::new(rough.clone(), 1.0, 0.5).reading(GroundHeights::WindowMeans);
    assert!(g.smoothed().is_some());
    let (mut worst_ground, mut worst_dem, mut sum, mut count) = (0.0f64, 0.0f64, 0.0, 0);
    for j in 2..78 {
        for i in 2..78 {
            let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
            let z = g.surface(x, y).expect("on the DEM");
            worst_ground = worst_ground.max((z - base).abs());
            let (mx, my) = g.to_map(x, y);
            let point = rough.height_at(mx, my).expect("on the DEM");
            worst_dem = worst_dem.max((point - base).abs());
            sum += z - base;
            count += 1;
        }
    }
    eprintln!("ground within {worst_ground:.3} m of the plane, the DEM {worst_dem:.3} m");
    assert!(worst_ground < 0.2, "the ground strays {worst_ground:.3} m");
    assert!(
        worst_dem > 0.3,
        "the DEM strays {worst_dem:.3} m at the lattice points"
    );
    assert!((sum / count as f64).abs() < 0.01);
    // The lattice points themselves: the ground particles sit on the means too.
    let p = [20.0, 20.0, base + 0.5];
    g.ensure_tiles(std::iter::once(&p), 1.2);
    let mut found = 0;
    g.for_each_within(&p, 1.2, |d, _| {
        found += 1;
        assert!(
            (p[2] - d[2] - base).abs() < 0.2,
            "a ground particle at {}",
            p[2] - d[2]
        );
    });
    assert!(found > 10);
    // Where the ground is: the DEM's node hull, at any smoothing.
    for (x, y) in [(0.05, 0.05), (39.95, 39.95), (0.049, 20.0), (20.0, 39.951)] {
        let (mx, my) = g.to_map(x, y);
        assert_eq!(
            g.surface(x, y).is_some(),
            rough.height_at(mx, my).is_some(),
            "({x}, {y})"
        );
    }
    // Cells wider than half a lattice spacing: the DEM as it is.
    let means = GroundHeights::WindowMeans;
    let reads = |l: f64| GroundModel::new(clean.clone(), l, 0.5).reading(means);
    assert!(reads(0.39).smoothed().is_none());
    assert!(reads(0.4).smoothed().is_some());
    assert_eq!("window-means".parse(), Ok(means));
    assert_eq!(means.name().parse(), Ok(means));
    assert_eq!("points".parse(), Ok(GroundHeights::Points));
    assert!("means".parse::<GroundHeights>().is_err());
}

/// A DEM with no lava near costs its heightfield and an index of a few bytes per tile:
/// here under 2 % of the DEM's own bytes (0.8 %; with the tiles inline in the index it
/// was 28 %), and one tile built adds its 4 KiB of heights.
#[test]
fn a_large_dem_costs_its_heightfield_and_a_small_index() {
    let size = 2000;
    let mut g = GroundModel::new(synthetic::plane(size, 1.0, 0.0).expect("dem"), 1.0, 0.5);
    let dem_bytes = size * size * std::mem::size_of::<f32>();
    let empty = g.cache_bytes();
    assert!(
        empty * 50 < dem_bytes,
        "index {empty} B for a {dem_bytes} B DEM"
    );
    g.ensure_tiles(std::iter::once(&[10.0, 10.0, 0.5]), 0.2);
    assert_eq!(g.tiles_built(), 1);
    let one = g.cache_bytes() - empty;
    assert!((4096..4096 + 512).contains(&one), "one tile: {one} B");
}

/// The nearest ground particle within `r` of `p` (infinity if none), by a scan.
fn nearest(g: &GroundModel, p: &[f64; 3], r: f64) -> f64 {
    let mut best = f64::INFINITY;
    g.for_each_within(p, r, |_, r2| best = best.min(r2.sqrt()));
    best
}

/// On flat ground the clear height is the surface plus the clearance, bit for bit (where
/// emission always put new lava); on a 45-degree slope that height is inside the ground
/// particles upslope, and the clear height lies just outside all of them.
#[test]
fn clear_height_keeps_new_lava_outside_the_ground_particles() {
    let clearance = 0.9;
    let mut flat = GroundModel::new(synthetic::plane(40, 1.0, 12.0).expect("dem"), 1.0, 0.5);
    for (x, y) in [(20.0, 20.0), (20.25, 19.7), (7.3, 30.1)] {
        let z0 = flat.surface(x, y).expect("inside") + clearance;
        assert_eq!(flat.clear_height(x, y, z0, clearance), z0, "({x}, {y})");
    }
    let mut steep = GroundModel::new(synthetic::incline(40, 1.0, 45.0).expect("dem"), 1.0, 0.5);
    for (x, y) in [(20.0, 20.0), (20.25, 19.7), (7.3, 30.1)] {
        let z0 = steep.surface(x, y).expect("inside") + clearance;
        steep.ensure_tiles(std::iter::once(&[x, y, z0]), 2.0);
        let before = nearest(&steep, &[x, y, z0], 2.0);
        assert!(before < 0.75, "({x}, {y}): {before} from the ground at z0");
        let z = steep.clear_height(x, y, z0, clearance);
        let after = nearest(&steep, &[x, y, z], 2.0);
        assert!(
            (clearance..clearance + 1e-3).contains(&after),
            "({x}, {y}): {after} from the ground at z = {z}"
        );
    }
}

#[test]
fn lattice_sits_on_the_surface_and_is_lazy() {
    let dem = synthetic::incline(100, 2.0, 30.0).expect("dem");
    let mut g = GroundModel::new(dem, 2.0, 0.5);
    assert_eq!(g.tiles_built(), 0);
    let p = [20.0, 30.0, g.surface(20.0, 30.0).expect("inside") + 0.5];
    g.ensure_tiles(std::iter::once(&p), 1.5);
    assert!(
        g.tiles_built() <= 4,
        "only tiles near the particle: {}",
        g.tiles_built()
    );
    // The lattice indices and r^2 of what a query visits, and of a scan of the whole
    // lattice (r^2 summed in the same order, from the same f32 heights).
    let visit = |g: &GroundModel, q: &[f64; 3]| {
        let mut v = Vec::new();
        g.for_each_within(q, 1.5, |d, r2| {
            assert_eq!(r2, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            let l = [q[0] - d[0], q[1] - d[1], q[2] - d[2]];
            let s = g.surface(l[0], l[1]).expect("inside");
            assert!((l[2] - s).abs() < 1e-5, "ground particle on the surface");
            let h = g.spacing;
            let (i, j) = ((l[0] / h).round() as usize, (l[1] / h).round() as usize);
            assert!((l[0] - i as f64 * h).abs() < 1e-9, "on the lattice");
            v.push((j, i, r2.to_bits()));
        });
        v
    };
    let brute = |g: &GroundModel, q: &[f64; 3]| {
        let mut v = Vec::new();
        for j in 0..g.ny {
            for i in 0..g.nx {
                let (lx, ly) = (i as f64 * g.spacing, j as f64 * g.spacing);
                let Some(lz) = g.surface(lx, ly) else {
                    continue;
                };
                let d = [q[0] - lx, q[1] - ly, q[2] - lz as f32 as f64];
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 < 1.5 * 1.5 {
                    v.push((j, i, r2.to_bits()));
                }
            }
        }
        v
    };
    let near = visit(&g, &p);
    assert!(
        near.len() > 20,
        "0.5 above the incline: {} points",
        near.len()
    );
    assert_eq!(near, brute(&g, &p));
    // Far above the ground (a particle on top of a thick flow) the box is skipped.
    assert!(visit(&g, &[p[0], p[1], p[2] + 5.0]).is_empty());
    // Just within reach of a flat ground (1.49 above it, radius 1.5) the one lattice
    // point below is visited.
    let mut flat = GroundModel::new(synthetic::plane(100, 2.0, 10.0).expect("dem"), 2.0, 0.5);
    let low = [20.0, 30.0, 5.0 + 1.49];
    flat.ensure_tiles(std::iter::once(&low), 1.5);
    let hits = visit(&flat, &low);
    assert_eq!(hits.len(), 1);
    assert_eq!((hits[0].0, hits[0].1), (60, 40));
    let high = [p[0], p[1], p[2] - 0.5 + 1.4];
    let within = visit(&g, &high);
    assert!(!within.is_empty(), "some ground within reach");
    assert_eq!(
        within,
        brute(&g, &high),
        "the skip loses no point within the radius"
    );
    // Random points over the incline, at and above the surface: the points visited are
    // exactly those a scan of the whole lattice finds, with the same r^2.
    let mut unit = crate::particles::unit_stream(0x2545_f491_4f6c_dd1du64);
    let mut found = 0;
    for k in 0..300 {
        let (x, y) = (5.0 + 40.0 * unit(), 5.0 + 40.0 * unit());
        // Every tenth on a lattice point, where points sit at exactly the radius.
        let (x, y) = if k % 10 == 0 {
            ((x * 2.0).round() / 2.0, (y * 2.0).round() / 2.0)
        } else {
            (x, y)
        };
        let q = [x, y, g.surface(x, y).expect("inside") + 1.6 * unit()];
        g.ensure_tiles(std::iter::once(&q), 1.5);
        // (Visited tile by tile, then row by row.)
        let mut near = visit(&g, &q);
        near.sort_unstable();
        assert_eq!(near, brute(&g, &q), "at {q:?}");
        found += near.len();
    }
    assert!(found > 300 * 5, "lattice points within reach: {found}");
    // A fine lattice (spacing 0.08: 38 columns in the box, past the stack buffer's 16).
    let mut fine = GroundModel::new(synthetic::incline(30, 2.0, 30.0).expect("dem"), 2.0, 0.08);
    for _ in 0..20 {
        let (x, y) = (5.0 + 20.0 * unit(), 5.0 + 20.0 * unit());
        let q = [x, y, fine.surface(x, y).expect("inside") + 1.6 * unit()];
        fine.ensure_tiles(std::iter::once(&q), 1.5);
        let mut near = visit(&fine, &q);
        near.sort_unstable();
        assert!(!near.is_empty());
        assert_eq!(near, brute(&fine, &q), "fine lattice at {q:?}");
    }
    // Model <-> map.
    let (mx, my) = g.to_map(1.0, 2.0);
    assert_eq!(g.from_map(mx, my), (1.0, 2.0));
}
