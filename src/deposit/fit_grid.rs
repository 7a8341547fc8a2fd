//! The grid a deposit is fitted on, and the deposit of a set of particles on a DEM.
//!
//! Reads: particle positions (map coordinates, metres), the volume each stands for (m^3)
//! and their width (spacing, metres), and the DEM's grid and nodata. Returns: a
//! [`Thickness`] on the DEM's nodes; nothing is modified here.
//!
//! A DEM much finer than the particles (a lidar grid under particles of ten metres) holds
//! more nodes than the particles resolve: the fit there runs on every k-th node, k = the
//! largest with at least four of its cells to a particle, and its thickness is carried to
//! the DEM's nodes by bilinear interpolation, scaled to the particles' volume. On 13 m
//! particles over 1 m cells that is k = 3 and a ninth of the unknowns.

use crate::deposit::{FitSolver, Thickness, splat};
use crate::error::Result;
use crate::terrain::{GeoTransform, Heightfield, Window};

/// Cells of the fit grid to a particle's width at the least: finer than that, the fit runs
/// on every k-th node.
const CELLS_PER_PARTICLE: f64 = 4.0;

/// The stride of the fit grid on `dem` for particles `width_m` wide: the largest k whose
/// cells (k DEM cells wide) still fit four to a particle's width, or 1 (the DEM's own
/// nodes) where that is less than 2.
///
/// ```
/// use lavascape::deposit::fit_stride;
/// let dem = lavascape::terrain::synthetic::plane(100, 1.0, 0.0)?;
/// assert_eq!(fit_stride(&dem, 1.0), 1);
/// assert_eq!(fit_stride(&dem, 7.9), 1);
/// assert_eq!(fit_stride(&dem, 8.0), 2);
/// assert_eq!(fit_stride(&dem, 13.0), 3);
/// # Ok::<(), lavascape::Error>(())
/// ```
pub fn fit_stride(dem: &Heightfield, width_m: f64) -> usize {
    let cell = dem.transform.cell_width.max(dem.transform.cell_height);
    let k = (width_m / (CELLS_PER_PARTICLE * cell)).floor();
    if k.is_finite() && k >= 2.0 {
        // No coarser than the DEM allows two fit nodes along each side.
        let most = (dem.cols().min(dem.rows()).saturating_sub(1)).max(1);
        (k as usize).min(most)
    } else {
        1
    }
}

/// The deposit of particles at `xy` (map metres), each of `volume_m3` and `width_m` wide,
/// on `dem`: their volume spread onto the nodes ([`splat`]) and fitted ([`FitSolver`]), on
/// the DEM's own nodes or, where it is much finer than the particles, on every
/// [`fit_stride`]-th node and interpolated back. `None` when no particle lies on the DEM's
/// valid nodes.
pub fn deposit(
    dem: &Heightfield,
    xy: &[[f64; 2]],
    volume_m3: f64,
    width_m: f64,
    solver: &mut FitSolver,
) -> Result<Option<Thickness>> {
    let k = fit_stride(dem, width_m);
    if k == 1 {
        return match splat(dem, xy, volume_m3, width_m, 0) {
            Some((window, target, volume)) => Ok(Some(solver.fit(dem, window, &target, volume)?)),
            None => Ok(None),
        };
    }
    let coarse = every_kth_node(dem, k)?;
    // The same tent as on the DEM's own nodes (as wide as a particle less a DEM cell), which
    // splat makes as wide as the width it is given less a cell of this grid.
    let cell = dem.transform.cell_width.max(dem.transform.cell_height);
    let as_on_the_dem = width_m + (k - 1) as f64 * cell;
    let Some((window, target, volume)) = splat(&coarse, xy, volume_m3, as_on_the_dem, 0) else {
        return Ok(None);
    };
    // The same trade between data and smoothness as on the DEM's own nodes (on a surface of
    // the same curvature, a second difference over k cells is k^2 times one over a cell, its
    // square k^4 times; both terms lose the same k^2 nodes), and the same margin in metres,
    // a node at the least.
    let own = solver.options.clone();
    solver.options.smoothness = own.smoothness / (k as f64).powi(4);
    solver.options.margin = own.margin.div_ceil(k).max(1);
    let fitted = solver.fit(&coarse, window, &target, volume);
    solver.options = own;
    Ok(Some(interpolate(dem, k, &fitted?, volume)))
}

/// The DEM's every k-th node along rows and columns (node (i, j) is the DEM's (i k, j k)),
/// the last one of each past or at the DEM's last node, with the nodata of the DEM's node
/// nearest it; the heights are not used by the fit.
fn every_kth_node(dem: &Heightfield, k: usize) -> Result<Heightfield> {
    let cols = (dem.cols() - 1).div_ceil(k) + 1;
    let rows = (dem.rows() - 1).div_ceil(k) + 1;
    let mut z = Vec::with_capacity(cols * rows);
    for j in 0..rows {
        for i in 0..cols {
            let (c, r) = ((i * k).min(dem.cols() - 1), (j * k).min(dem.rows() - 1));
            z.push(if dem.is_valid(c, r) { 0.0 } else { f32::NAN });
        }
    }
    let t = &dem.transform;
    // Node i at the DEM's node i k: origin + (i k + 1/2) d = origin' + (i + 1/2) k d.
    let (kw, kh) = (k as f64 * t.cell_width, k as f64 * t.cell_height);
    let transform = GeoTransform::new(
        t.origin_x + 0.5 * (t.cell_width - kw),
        t.origin_y - 0.5 * (t.cell_height - kh),
        kw,
        kh,
    )?;
    Heightfield::new(rows, cols, z, transform, dem.crs.clone(), None)
}

/// The fit grid's thickness at the DEM's nodes under its window and up to the fit nodes
/// around it, bilinearly, 0 on nodata, scaled to `volume_m3`.
fn interpolate(dem: &Heightfield, k: usize, fitted: &Thickness, volume_m3: f64) -> Thickness {
    // The DEM's nodes between the fit nodes next to the window's and the window's own.
    let w = fitted.window;
    let col0 = (w.col0 * k).saturating_sub(k - 1);
    let row0 = (w.row0 * k).saturating_sub(k - 1);
    let col1 = ((w.col0 + w.cols) * k - 1).min(dem.cols() - 1);
    let row1 = ((w.row0 + w.rows) * k - 1).min(dem.rows() - 1);
    let window = Window {
        col0,
        row0,
        cols: col1 - col0 + 1,
        rows: row1 - row0 + 1,
    };
    let mut values = vec![0.0; window.cols * window.rows];
    for r in 0..window.rows {
        let fr = row0 + r;
        let (j, fy) = (fr / k, (fr % k) as f64 / k as f64);
        for c in 0..window.cols {
            let fc = col0 + c;
            if !dem.is_valid(fc, fr) {
                continue;
            }
            let (i, fx) = (fc / k, (fc % k) as f64 / k as f64);
            let top = fitted.at(i, j) * (1.0 - fx) + fitted.at(i + 1, j) * fx;
            let bottom = fitted.at(i, j + 1) * (1.0 - fx) + fitted.at(i + 1, j + 1) * fx;
            values[r * window.cols + c] = top * (1.0 - fy) + bottom * fy;
        }
    }
    let area = dem.transform.cell_width * dem.transform.cell_height;
    let sum: f64 = values.iter().sum();
    if sum > 0.0 {
        let s = volume_m3 / area / sum;
        values.iter_mut().for_each(|v| *v *= s);
    }
    Thickness {
        window,
        volume_m3: values.iter().sum::<f64>() * area,
        values,
        target_volume_m3: volume_m3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deposit::FitOptions;
    use crate::terrain::Crs;

    #[test]
    fn every_kth_node_sits_on_the_dem_nodes_and_keeps_their_nodata() {
        let mut z = vec![1.0f32; 11 * 7];
        z[6 * 11 + 3] = f32::NAN; // node (3, 6)
        let t = GeoTransform::new(500.0, 1000.0, 2.0, 3.0).expect("t");
        let dem = Heightfield::new(7, 11, z, t, Crs::local_metres("t"), None).expect("dem");
        let coarse = every_kth_node(&dem, 3).expect("coarse");
        // Columns 0, 3, 6, 9, 12 (past the last, 10); rows 0, 3, 6.
        assert_eq!((coarse.cols(), coarse.rows()), (5, 3));
        for (i, j) in [(0, 0), (1, 2), (3, 1)] {
            let a = coarse.node_xy(i, j);
            let b = dem.node_xy(3 * i, 3 * j);
            assert!(
                (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9,
                "{a:?} {b:?}"
            );
        }
        assert!(!coarse.is_valid(1, 2) && coarse.is_valid(0, 2) && coarse.is_valid(4, 2));
    }

    #[test]
    fn a_deposit_on_every_kth_node_keeps_the_volume_and_stays_off_nodata() {
        // 8 m particles on 1 m cells (k = 2), a heap of them by a nodata column.
        let mut z = vec![0.0f32; 80 * 80];
        for r in 0..80 {
            z[r * 80 + 45] = f32::NAN;
        }
        let t = GeoTransform::new(0.0, 80.0, 1.0, 1.0).expect("t");
        let dem = Heightfield::new(80, 80, z, t, Crs::local_metres("t"), None).expect("dem");
        let xy: Vec<[f64; 2]> = (0..40)
            .map(|n| [36.0 + (n % 5) as f64 * 2.0, 30.0 + (n / 5) as f64 * 2.0])
            .collect();
        let mut solver = FitSolver::new(FitOptions::default());
        let t = deposit(&dem, &xy, 3.0, 8.0, &mut solver)
            .expect("fit")
            .expect("on the DEM");
        assert!(
            t.volume_error() < 1e-12,
            "volume error {}",
            t.volume_error()
        );
        assert!((t.target_volume_m3 - 120.0).abs() < 1e-9);
        assert!(t.values.iter().all(|&v| v >= 0.0));
        for r in 0..80 {
            assert_eq!(t.at(45, r), 0.0, "lava on nodata at row {r}");
        }
    }
}
