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
    let (window, target, vol) = splat(&dem, &xy, v, 0).expect("particles on the grid");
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
    let (window, target, vol) = splat(&dem, &xy, v, 0).expect("splat");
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
