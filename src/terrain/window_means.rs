//! A DEM averaged at a coarser scale: the surface a body wider than several cells rests on.
//!
//! Reads: a [`Heightfield`] (metres). Writes: a new, coarser one (metres, the same CRS):
//! node (I, J) lies on the input's node (I kx, J ky) and holds the mean of the input's valid
//! nodes within kx / 2 columns and ky / 2 rows of it (a box of 2 (k / 2) + 1 nodes a side).
//! The grid reaches one node past the input's last where the steps do not divide it, that
//! node averaging around the input's last node, so the coarse node hull covers the input's.
//! The particles' ground uses it where the DEM is finer than the ground lattice
//! (`particles::ground`): sampled at its lattice points, a lidar grid's every bump under a
//! point would be a bump of the ground, and the bumps between points would not be seen.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::terrain::{GeoTransform, Heightfield};

/// The window means of `dem` every `kx` columns and `ky` rows (both at least 1; 1 and 1
/// give the same heights). A node whose window holds no valid node is nodata.
///
/// ```
/// use lavascape::terrain::{GeoTransform, Heightfield, Crs, window_means::window_means};
/// // 5 x 5 nodes of 1 m, a 10 m spike in the middle of a plane at 100 m.
/// let mut z = vec![100.0f32; 25];
/// z[12] = 110.0;
/// let t = GeoTransform::new(0.0, 5.0, 1.0, 1.0).unwrap();
/// let dem = Heightfield::new(5, 5, z, t, Crs::default(), None).unwrap();
/// let coarse = window_means(&dem, 2, 2).unwrap();
/// assert_eq!((coarse.cols(), coarse.rows()), (3, 3));
/// // The middle node's 3 x 3 window holds the spike: 100 + 10 / 9.
/// assert!((coarse.get(1, 1).unwrap() - (100.0 + 10.0 / 9.0)).abs() < 1e-4);
/// // Node (1, 1) lies where the input's node (2, 2) does.
/// assert_eq!(coarse.node_xy(1, 1), dem.node_xy(2, 2));
/// ```
pub fn window_means(dem: &Heightfield, kx: usize, ky: usize) -> Result<Heightfield> {
    let (cols, rows) = (dem.cols(), dem.rows());
    let z = dem.values();
    let out = over_windows(cols, rows, kx, ky, |r0, r1, c0, c1| {
        let (mut sum, mut n) = (0.0f64, 0u32);
        for r in r0..=r1 {
            for &v in &z[r * cols + c0..=r * cols + c1] {
                if !v.is_nan() {
                    sum += v as f64;
                    n += 1;
                }
            }
        }
        if n > 0 {
            (sum / n as f64) as f32
        } else {
            f32::NAN
        }
    })?;
    let t = &dem.transform;
    let transform = GeoTransform::new(
        t.origin_x + 0.5 * t.cell_width * (1.0 - kx as f64),
        t.origin_y - 0.5 * t.cell_height * (1.0 - ky as f64),
        t.cell_width * kx as f64,
        t.cell_height * ky as f64,
    )?;
    let (out_cols, out_rows) = coarse_size(cols, rows, kx, ky);
    Heightfield::new(
        out_rows,
        out_cols,
        out,
        transform,
        dem.crs.clone(),
        dem.nodata_value,
    )
}

/// The columns and rows of [`window_means`]' grid every `kx`, `ky` nodes of a `cols` x
/// `rows` grid (at least one node each way, steps at least 1).
pub fn coarse_size(cols: usize, rows: usize, kx: usize, ky: usize) -> (usize, usize) {
    (
        cols.saturating_sub(1).div_ceil(kx.max(1)) + 1,
        rows.saturating_sub(1).div_ceil(ky.max(1)) + 1,
    )
}

/// The steps k of [`window_means`] that bring `dem` to at most `max_side` nodes along
/// either side: 1 where it fits (`max_side` at least 2).
pub fn steps_to_fit(dem: &Heightfield, max_side: usize) -> usize {
    let side = dem.cols().max(dem.rows());
    if side > max_side {
        (side - 1).div_ceil(max_side.max(2) - 1)
    } else {
        1
    }
}

/// `dem` itself where it has at most `max_side` nodes along either side, else its window
/// means every k nodes, the fewest k that fit ([`steps_to_fit`]).
pub fn fitted(dem: &Heightfield, max_side: usize) -> Result<std::borrow::Cow<'_, Heightfield>> {
    Ok(match steps_to_fit(dem, max_side) {
        1 => std::borrow::Cow::Borrowed(dem),
        k => std::borrow::Cow::Owned(window_means(dem, k, k)?),
    })
}

/// The largest valid value of `values` (row-major, `cols` x `rows`, NaN for nodata) in the
/// windows of [`window_means`], on its grid: a layer over a DEM (a thickness) where a
/// feature narrower than a window should stay as strong.
pub fn window_maxima(
    values: &[f32],
    cols: usize,
    rows: usize,
    kx: usize,
    ky: usize,
) -> Result<Vec<f32>> {
    if values.len() != cols * rows {
        return Err(Error::invalid(format!(
            "{} values given for a {cols} x {rows} grid",
            values.len()
        )));
    }
    over_windows(cols, rows, kx, ky, |r0, r1, c0, c1| {
        let mut best = f32::NAN;
        for r in r0..=r1 {
            for &v in &values[r * cols + c0..=r * cols + c1] {
                // NaN loses to any number in f32::max.
                best = best.max(v);
            }
        }
        best
    })
}

/// `window(r0, r1, c0, c1)` (inclusive input rows and columns) for each node of the coarse
/// grid, rows of it in parallel.
fn over_windows(
    cols: usize,
    rows: usize,
    kx: usize,
    ky: usize,
    window: impl Fn(usize, usize, usize, usize) -> f32 + Sync,
) -> Result<Vec<f32>> {
    if kx == 0 || ky == 0 || cols == 0 || rows == 0 {
        return Err(Error::invalid(format!(
            "a coarser grid needs steps of at least 1 node over at least one node, got {kx} x \
             {ky} over {cols} x {rows}"
        )));
    }
    let (out_cols, out_rows) = coarse_size(cols, rows, kx, ky);
    let (hx, hy) = (kx / 2, ky / 2);
    let mut out = vec![f32::NAN; out_cols * out_rows];
    out.par_chunks_mut(out_cols)
        .enumerate()
        .for_each(|(jj, row_out)| {
            let cr = (jj * ky).min(rows - 1);
            let (r0, r1) = (cr.saturating_sub(hy), (cr + hy).min(rows - 1));
            for (ii, o) in row_out.iter_mut().enumerate() {
                let cc = (ii * kx).min(cols - 1);
                *o = window(r0, r1, cc.saturating_sub(hx), (cc + hx).min(cols - 1));
            }
        });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::Crs;

    fn grid(cols: usize, rows: usize, f: impl Fn(usize, usize) -> f32) -> Heightfield {
        let z = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (c, r)))
            .map(|(c, r)| f(c, r))
            .collect();
        let t = GeoTransform::new(1000.0, 2000.0, 0.5, 0.25).expect("valid");
        Heightfield::new(rows, cols, z, t, Crs::default(), Some(-9999.0)).expect("valid")
    }

    #[test]
    fn a_plane_stays_the_plane_and_the_hull_covers_the_input() {
        // z = 2 x - 3 y + 7 in map units: a box mean of a plane is the plane at the centre,
        // but at the edges the clipped windows are off-centre.
        let dem = grid(23, 17, |c, r| {
            (2.0 * c as f64 * 0.5 - 3.0 * r as f64 * 0.25) as f32
        });
        let coarse = window_means(&dem, 4, 3).expect("means");
        assert_eq!((coarse.cols(), coarse.rows()), (7, 7));
        for jj in 1..coarse.rows() - 1 {
            for ii in 1..coarse.cols() - 1 {
                let (x, y) = coarse.node_xy(ii, jj);
                let fine = dem.height_at(x, y).expect("inside");
                let got = coarse.get(ii, jj).expect("valid");
                assert!((got - fine).abs() < 1e-4, "({ii}, {jj}): {got} vs {fine}");
            }
        }
        // Every point of the input's node hull has a coarse height.
        let (x0, y0) = dem.node_xy(0, 0);
        let (x1, y1) = dem.node_xy(22, 16);
        for (x, y) in [(x0, y0), (x1, y1), (x0, y1), (x1, y0)] {
            assert!(coarse.height_at(x, y).is_some(), "({x}, {y})");
        }
    }

    #[test]
    fn means_skip_nodata_and_an_empty_window_is_nodata() {
        // Nodata on the left half of a 12 x 6 grid, 5 m on the right.
        let dem = grid(12, 6, |c, _| if c < 6 { -9999.0 } else { 5.0 });
        let coarse = window_means(&dem, 3, 3).expect("means");
        assert!(coarse.get(0, 0).is_none());
        // Node 2 sits on column 6; its window 5..=7 holds two valid columns of 5 m.
        assert_eq!(coarse.get(2, 1), Some(5.0));
        assert_eq!(coarse.get(3, 1), Some(5.0));
    }

    #[test]
    fn noise_shrinks_by_the_window() {
        // +-1 m alternating per node (the worst aliasing): a 5 x 5 window mean of a
        // checkerboard is +-1/25.
        let dem = grid(40, 40, |c, r| if (c + r) % 2 == 0 { 1.0 } else { -1.0 });
        let coarse = window_means(&dem, 4, 4).expect("means");
        for jj in 1..coarse.rows() - 1 {
            for ii in 1..coarse.cols() - 1 {
                let v = coarse.get(ii, jj).expect("valid");
                assert!((v.abs() - 1.0 / 25.0).abs() < 1e-6, "({ii}, {jj}): {v}");
            }
        }
        assert!(window_means(&dem, 0, 1).is_err());
    }

    #[test]
    fn a_dem_is_fitted_to_a_side_by_the_fewest_steps() {
        let dem = grid(9000, 20, |c, _| c as f32);
        assert_eq!(steps_to_fit(&dem, 9000), 1);
        assert!(matches!(
            fitted(&dem, 9000),
            Ok(std::borrow::Cow::Borrowed(_))
        ));
        for max_side in [2, 3, 50, 4096, 8999] {
            let k = steps_to_fit(&dem, max_side);
            let f = fitted(&dem, max_side).expect("fitted");
            assert!(f.cols() <= max_side, "{max_side}: {} columns", f.cols());
            assert_eq!((f.cols(), f.rows()), coarse_size(9000, 20, k, k));
            // One step fewer would not fit.
            assert!(
                coarse_size(9000, 20, k - 1, k - 1).0 > max_side,
                "{max_side}: k = {k}"
            );
        }
        assert_eq!(steps_to_fit(&dem, 4096), 3);
    }

    #[test]
    fn maxima_keep_a_line_one_node_wide() {
        // A line of 3 m one node wide down column 7 of a 20 x 10 grid of zeros, nodata in
        // row 0: every coarse node whose window reaches column 7 holds 3.
        let mut v = vec![0.0f32; 200];
        for r in 0..10 {
            v[r * 20 + 7] = 3.0;
        }
        for c in v.iter_mut().take(20) {
            *c = f32::NAN;
        }
        let m = window_maxima(&v, 20, 10, 4, 4).expect("maxima");
        assert_eq!(m.len(), 6 * 4);
        for jj in 0..4 {
            // Node 2 sits on column 8, its window 6..=10.
            assert_eq!(m[jj * 6 + 2], 3.0, "row {jj}");
            assert_eq!(m[jj * 6 + 1], 0.0, "row {jj}");
        }
        assert!(window_maxima(&v, 20, 9, 4, 4).is_err());
    }
}
