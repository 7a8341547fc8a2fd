//! The deposit fit recovers known surfaces and keeps its promises: volume, non-negativity,
//! zero outside the footprint, smoothness, symbolic reuse.

use lavascape::deposit::{FitOptions, FitSolver, splat};
use lavascape::terrain::synthetic;

/// Particles stacked on a lattice of spacing `s` so that their volume per area follows `h`.
fn particles_for(h: impl Fn(f64, f64) -> f64, extent: f64, s: f64, v: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let n = (extent / s) as usize;
    for j in 0..n {
        for i in 0..n {
            let (x, y) = ((i as f64 + 0.5) * s, (j as f64 + 0.5) * s);
            let k = (h(x, y) * s * s / v).round() as usize;
            out.extend(std::iter::repeat_n([x, y], k));
        }
    }
    out
}

fn roughness(w: usize, vals: &[f64]) -> f64 {
    let rows = vals.len() / w;
    let mut s = 0.0;
    for r in 0..rows {
        for c in 1..w - 1 {
            let k = r * w + c;
            s += (vals[k - 1] - 2.0 * vals[k] + vals[k + 1]).powi(2);
        }
    }
    s
}

#[test]
fn a_gaussian_mound_comes_back() {
    let dem = synthetic::plane(100, 1.0, 0.0).expect("dem");
    let (h0, sigma, cx, cy) = (3.0, 8.0, 50.0, 50.0);
    let mound = |x: f64, y: f64| {
        h0 * (-((x - cx).powi(2) + (y - cy).powi(2)) / (2.0 * sigma * sigma)).exp()
    };
    let v = 0.05;
    let xy = particles_for(
        |x, y| if mound(x, y) > 0.05 { mound(x, y) } else { 0.0 },
        100.0,
        0.5,
        v,
    );
    let (window, target, vol) = splat(&dem, &xy, v, 0.5, 0).expect("particles on the grid");
    let mut solver = FitSolver::new(FitOptions::default());
    let t = solver.fit(&dem, window, &target, vol).expect("fit");
    // RMSE against the planted mound over the window's nodes.
    let mut se = 0.0;
    let mut n = 0;
    for r in 0..window.rows {
        for c in 0..window.cols {
            let (x, y) = dem.node_xy(window.col0 + c, window.row0 + r);
            let m = mound(x, y);
            se += (t.values[r * window.cols + c] - if m > 0.05 { m } else { 0.0 }).powi(2);
            n += 1;
        }
    }
    let rmse = (se / n as f64).sqrt();
    eprintln!(
        "gaussian mound H={h0} sigma={sigma}: rmse {rmse:.4} m over {n} nodes, max {:.3}",
        t.max()
    );
    assert!(rmse < 0.03 * h0, "rmse {rmse}");
    assert!((t.max() - h0).abs() < 0.1 * h0, "peak {}", t.max());
    assert!(t.volume_error() < 1e-9, "volume error {}", t.volume_error());
}

#[test]
fn a_box_deposit_is_non_negative_smoother_and_zero_outside() {
    let dem = synthetic::plane(60, 2.0, 100.0).expect("dem");
    // A sharp-edged slab 2 m thick, 20 x 20 m, 0.5 m^3 particles.
    let v = 0.5;
    let xy = particles_for(
        |x, y| {
            if (20.0..40.0).contains(&x) && (60.0..80.0).contains(&y) {
                2.0
            } else {
                0.0
            }
        },
        120.0,
        1.0,
        v,
    );
    let (window, target, vol) = splat(&dem, &xy, v, 0.5, 0).expect("splat");
    let opts = FitOptions {
        smoothness: 4.0,
        margin: 2,
        ..Default::default()
    };
    let mut solver = FitSolver::new(opts);
    let t = solver.fit(&dem, window, &target, vol).expect("fit");
    assert!(t.values.iter().all(|&x| x >= 0.0), "no negative thickness");
    assert!(t.volume_error() < 1e-9, "volume error {}", t.volume_error());
    assert!(
        (t.volume_m3 - xy.len() as f64 * v).abs() < 1e-6,
        "all particle volume kept"
    );
    assert!(
        roughness(window.cols, &t.values) < 0.5 * roughness(window.cols, &target),
        "smoother than the data"
    );
    // Zero beyond the footprint plus margin: nodes more than 2 from any target node.
    for r in 0..window.rows {
        for c in 0..window.cols {
            let near = (r.saturating_sub(2)..=(r + 2).min(window.rows - 1)).any(|rr| {
                (c.saturating_sub(2)..=(c + 2).min(window.cols - 1))
                    .any(|cc| target[rr * window.cols + cc] > 0.0)
            });
            if !near {
                assert_eq!(t.values[r * window.cols + c], 0.0);
            }
        }
    }
    // The same pattern again reuses the symbolic factorisation.
    let reuses = solver.symbolic_reuses;
    let t2 = solver.fit(&dem, window, &target, vol).expect("fit again");
    assert!(solver.symbolic_reuses > reuses);
    assert_eq!(t2.values, t.values);
    // The DEM grows by exactly the thickness.
    let after = t.apply_to(&dem).expect("apply");
    let gained: f64 = after
        .values()
        .iter()
        .zip(dem.values())
        .map(|(a, b)| (a - b) as f64)
        .sum::<f64>()
        * 4.0;
    assert!(
        (gained - t.volume_m3).abs() / t.volume_m3 < 1e-4,
        "{gained} vs {}",
        t.volume_m3
    );
}

#[test]
fn particles_wider_than_the_cells_make_the_same_deposit_on_a_finer_dem() {
    // A heap of 2 m particles (a cone of columns, 4 m tall at its centre) on a plane of
    // 2 m cells and on one of 0.25 m cells: the same volume and footprint, and on the finer
    // grid the heap's top as planted (the coarser one smooths it), not one spike of a
    // particle's volume in four small cells at every particle (32 m each before).
    let (v, s) = (8.0, 2.0);
    let heap =
        |x: f64, y: f64| (4.0 - 0.25 * ((x - 60.0).powi(2) + (y - 60.0).powi(2)).sqrt()).max(0.0);
    let xy = particles_for(heap, 120.0, s, v);
    let fit = |cell: f64| {
        let dem = synthetic::plane((120.0 / cell) as usize, cell, 0.0).expect("dem");
        let (window, target, vol) = splat(&dem, &xy, v, s, 0).expect("on the grid");
        let t = FitSolver::new(FitOptions::default())
            .fit(&dem, window, &target, vol)
            .expect("fit");
        let area = cell * cell;
        let footprint = t.footprint_nodes(0.01 * s) as f64 * area;
        // The heap's height at its centre, as the mean over the nodes within 1.5 m of it.
        let (mut sum, mut n) = (0.0, 0);
        for r in 0..t.window.rows {
            for c in 0..t.window.cols {
                let (x, y) = dem.node_xy(t.window.col0 + c, t.window.row0 + r);
                if (x - 60.0).hypot(y - 60.0) < 1.5 {
                    sum += t.values[r * t.window.cols + c];
                    n += 1;
                }
            }
        }
        (t.volume_m3, t.max(), footprint, sum / n as f64)
    };
    let (v2, max2, area2, top2) = fit(2.0);
    let (v_fine, max_fine, area_fine, top_fine) = fit(0.25);
    eprintln!(
        "2 m: {v2:.1} m3 max {max2:.2} area {area2:.0} top {top2:.2}; 0.25 m: {v_fine:.1} max {max_fine:.2} area {area_fine:.0} top {top_fine:.2}"
    );
    let planted = xy.len() as f64 * v;
    assert!((v2 - planted).abs() < 1e-6 * planted && (v_fine - planted).abs() < 1e-6 * planted);
    // The columns stand on 2 m squares: their area is the heap's footprint.
    let mut columns: Vec<[u64; 2]> = xy.iter().map(|p| p.map(f64::to_bits)).collect();
    columns.dedup();
    let planted_area = columns.len() as f64 * s * s;
    // The tallest column: 2 particles of 8 m^3 on 4 m^2 by the centre.
    let tallest = columns
        .iter()
        .map(|c| xy.iter().filter(|p| p.map(f64::to_bits) == *c).count())
        .max()
        .expect("columns") as f64
        * v
        / (s * s);
    assert_eq!(tallest, 4.0);
    assert!(
        (top_fine - tallest).abs() < 0.05 * tallest && (top2 - tallest).abs() < 0.15 * tallest,
        "the heap's top: {top_fine:.2} m (0.25 m cells), {top2:.2} m (2 m cells), the columns {tallest} m"
    );
    assert!(
        max_fine < 1.1 * tallest,
        "the finer grid's highest node {max_fine:.2} m, the columns' {tallest} m"
    );
    for (cell, area) in [(2.0, area2), (0.25, area_fine)] {
        assert!(
            (area - planted_area).abs() < 0.3 * planted_area,
            "{cell} m cells: footprint {area:.0} against the columns' {planted_area:.0} m^2"
        );
    }
    assert!(
        (area_fine - area2).abs() < 0.08 * area2,
        "the finer grid's footprint {area_fine:.0} against the coarser's {area2:.0} m^2"
    );
}

#[test]
fn a_deposit_fitted_on_every_kth_node_of_a_fine_dem_matches_the_full_fit() {
    // 12 m particles (a heap of columns, 24 m tall at its centre) on 1 m cells: the fit runs
    // on every third node, a ninth of the unknowns, and gives the full fit's deposit.
    let (v, s) = (144.0 * 12.0 * 0.77, 12.0);
    let heap =
        |x: f64, y: f64| (24.0 - 0.4 * ((x - 120.0).powi(2) + (y - 110.0).powi(2)).sqrt()).max(0.0);
    let xy = particles_for(heap, 240.0, s, v);
    let dem = synthetic::plane(240, 1.0, 0.0).expect("dem");
    assert_eq!(lavascape::deposit::fit_stride(&dem, s), 3);
    let full = {
        let (window, target, vol) = splat(&dem, &xy, v, s, 0).expect("on the grid");
        FitSolver::new(FitOptions::default())
            .fit(&dem, window, &target, vol)
            .expect("fit")
    };
    let coarse = lavascape::deposit::deposit(&dem, &xy, v, s, &mut FitSolver::default())
        .expect("fit")
        .expect("on the grid");
    let planted = xy.len() as f64 * v;
    for t in [&full, &coarse] {
        assert!(
            (t.volume_m3 - planted).abs() < 1e-9 * planted,
            "{}",
            t.volume_m3
        );
        assert!(t.values.iter().all(|&x| x >= 0.0));
    }
    let (mut both, mut either, mut se) = (0, 0, 0.0);
    for r in 0..240 {
        for c in 0..240 {
            let (a, b) = (full.at(c, r), coarse.at(c, r));
            let (fa, fb) = (a > 0.12, b > 0.12);
            if fa || fb {
                either += 1;
                se += (a - b).powi(2);
            }
            if fa && fb {
                both += 1;
            }
        }
    }
    let jaccard = both as f64 / either as f64;
    let rmse = (se / either as f64).sqrt();
    let mean = full.volume_m3 / either as f64;
    eprintln!(
        "full {} nodes max {:.2}, every 3rd: max {:.2}; Jaccard {jaccard:.4}, RMSE {rmse:.3} m of a mean {mean:.2} m",
        full.values.len(),
        full.max(),
        coarse.max()
    );
    assert!(jaccard > 0.97, "footprint Jaccard {jaccard}");
    assert!(
        rmse < 0.03 * mean,
        "thickness RMSE {rmse} m against a mean {mean} m"
    );
    assert!((coarse.max() - full.max()).abs() < 0.03 * full.max());
}
