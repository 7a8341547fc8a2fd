//! The heightfield: a north-up grid of elevations in metres with its georeferencing.
//!
//! Reads: nothing (a value type). Units: elevations in metres, coordinates in the CRS's map
//! units (metres for projected CRSs). Nodata cells hold `NaN` in memory, so that a value that
//! should not be used cannot be used silently; [`Heightfield::nodata_value`] is the number
//! written for them on output.

use crate::error::{Error, Result};
use crate::terrain::georef::{Crs, GeoTransform};

/// Rows x cols elevations in metres, row 0 at the north edge.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Heightfield {
    rows: usize,
    cols: usize,
    /// Row-major elevations; `NaN` marks nodata.
    z: Vec<f32>,
    pub transform: GeoTransform,
    pub crs: Crs,
    /// The nodata value to write for masked cells (the input's, when it had one).
    pub nodata_value: Option<f64>,
}

/// A window of a heightfield in grid indices: columns `col0..col0+cols`, rows `row0..row0+rows`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    pub col0: usize,
    pub row0: usize,
    pub cols: usize,
    pub rows: usize,
}

impl Heightfield {
    /// A heightfield from row-major values; values equal to `nodata_value` or NaN become nodata.
    pub fn new(
        rows: usize,
        cols: usize,
        mut z: Vec<f32>,
        transform: GeoTransform,
        crs: Crs,
        nodata_value: Option<f64>,
    ) -> Result<Self> {
        if rows == 0 || cols == 0 {
            return Err(Error::invalid(format!(
                "a heightfield needs at least one cell, got {cols} x {rows}"
            )));
        }
        if rows.checked_mul(cols) != Some(z.len()) {
            return Err(Error::invalid(format!(
                "{} values given for a {cols} x {rows} grid",
                z.len()
            )));
        }
        if let Some(nd) = nodata_value {
            let nd32 = nd as f32;
            for v in &mut z {
                if *v == nd32 || (nd.is_nan() && v.is_nan()) {
                    *v = f32::NAN;
                }
            }
        }
        for v in &mut z {
            if v.is_infinite() {
                *v = f32::NAN;
            }
        }
        Ok(Heightfield {
            rows,
            cols,
            z,
            transform,
            crs,
            nodata_value,
        })
    }

    /// A flat heightfield of constant elevation, for tests and synthetic scenes.
    pub fn constant(rows: usize, cols: usize, z: f32, transform: GeoTransform) -> Result<Self> {
        Self::new(
            rows,
            cols,
            vec![z; rows * cols],
            transform,
            Crs::default(),
            None,
        )
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Row-major values, `NaN` at nodata.
    pub fn values(&self) -> &[f32] {
        &self.z
    }

    /// Elevation at a node, `None` outside the grid or at nodata.
    pub fn get(&self, col: usize, row: usize) -> Option<f64> {
        if col >= self.cols || row >= self.rows {
            return None;
        }
        let v = self.z[row * self.cols + col];
        (!v.is_nan()).then_some(v as f64)
    }

    /// Set the elevation of a valid node. Refuses nodata nodes and cells outside the grid:
    /// lavascape never writes into nodata silently.
    pub fn set(&mut self, col: usize, row: usize, value: f64) -> Result<()> {
        if col >= self.cols || row >= self.rows {
            return Err(Error::invalid(format!(
                "node ({col}, {row}) is outside the {} x {} grid",
                self.cols, self.rows
            )));
        }
        let slot = &mut self.z[row * self.cols + col];
        if slot.is_nan() {
            return Err(Error::invalid(format!("node ({col}, {row}) is nodata")));
        }
        if !value.is_finite() {
            return Err(Error::invalid(format!(
                "elevation {value} at ({col}, {row}) is not finite"
            )));
        }
        *slot = value as f32;
        Ok(())
    }

    /// A raster on this grid (same transform, CRS and nodata cells): `value(col, row)` at
    /// valid nodes, nodata elsewhere. The nodata value is this grid's (-9999 if it has none
    /// but needs one); values that happen to equal it are not turned into nodata.
    pub fn raster_like(&self, value: impl Fn(usize, usize) -> f32) -> Result<Heightfield> {
        let mut z = Vec::with_capacity(self.rows * self.cols);
        for r in 0..self.rows {
            for c in 0..self.cols {
                z.push(if self.is_valid(c, r) {
                    value(c, r)
                } else {
                    f32::NAN
                });
            }
        }
        let nodata = self
            .nodata_value
            .or_else(|| (self.nodata_count() > 0).then_some(-9999.0));
        let mut h = Heightfield::new(
            self.rows,
            self.cols,
            z,
            self.transform,
            self.crs.clone(),
            None,
        )?;
        h.nodata_value = nodata;
        Ok(h)
    }

    /// True where the node holds data.
    pub fn is_valid(&self, col: usize, row: usize) -> bool {
        self.get(col, row).is_some()
    }

    /// The nodata mask, row-major, `true` where a cell is nodata.
    pub fn nodata_mask(&self) -> Vec<bool> {
        self.z.iter().map(|v| v.is_nan()).collect()
    }

    /// The nodata value a file of this grid should carry: its own nodata value (or, where it
    /// has none but has nodata cells, NaN where the format allows one, else -9999), unless a
    /// valid cell holds that very value (a thickness of 0 over a DEM whose nodata is 0: a
    /// reader would take those cells for nodata); then the first of -9999, -32768 and f32's
    /// lowest that no valid cell holds. None where the grid has neither.
    ///
    /// ```
    /// use lavascape::terrain::{GeoTransform, Heightfield};
    /// let t = GeoTransform::new(0.0, 2.0, 1.0, 1.0).unwrap();
    /// let mut dem = Heightfield::constant(2, 2, 0.0, t).unwrap();
    /// assert_eq!(dem.nodata_to_write(true), None);
    /// dem.nodata_value = Some(0.0);
    /// assert_eq!(dem.nodata_to_write(true), Some(-9999.0));
    /// dem.nodata_value = Some(-1.0);
    /// assert_eq!(dem.nodata_to_write(false), Some(-1.0));
    /// ```
    pub fn nodata_to_write(&self, nan_allowed: bool) -> Option<f64> {
        let wanted = match self.nodata_value {
            Some(v) if v.is_nan() && !nan_allowed => -9999.0,
            Some(v) => v,
            None if self.nodata_count() > 0 => {
                if nan_allowed {
                    f64::NAN
                } else {
                    -9999.0
                }
            }
            None => return None,
        };
        let held = |v: f64| !v.is_nan() && self.z.contains(&(v as f32));
        if !held(wanted) {
            return Some(wanted);
        }
        [-9999.0, -32768.0, f64::from(f32::MIN)]
            .into_iter()
            .find(|&v| !held(v))
            .or(nan_allowed.then_some(f64::NAN))
            .or(Some(f64::from(f32::MIN)))
    }

    /// Number of nodata cells.
    pub fn nodata_count(&self) -> usize {
        self.z.iter().filter(|v| v.is_nan()).count()
    }

    /// Minimum and maximum over valid cells; `None` when every cell is nodata.
    pub fn min_max(&self) -> Option<(f64, f64)> {
        let mut it = self.z.iter().filter(|v| !v.is_nan());
        let first = *it.next()? as f64;
        Some(it.fold((first, first), |(lo, hi), &v| {
            (lo.min(v as f64), hi.max(v as f64))
        }))
    }

    /// Mean over valid cells.
    pub fn mean(&self) -> Option<f64> {
        let (sum, n) = self
            .z
            .iter()
            .filter(|v| !v.is_nan())
            .fold((0.0f64, 0usize), |(s, n), &v| (s + v as f64, n + 1));
        (n > 0).then(|| sum / n as f64)
    }

    /// The node (col, row) nearest a map point; None off the grid (more than half a cell
    /// past its edge nodes) or for a coordinate that is not finite.
    pub fn nearest_node(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (gc, gr) = self.map_to_grid(x, y);
        let (c, r) = (gc.round(), gr.round());
        (c >= 0.0 && r >= 0.0 && (c as usize) < self.cols && (r as usize) < self.rows)
            .then_some((c as usize, r as usize))
    }

    /// Map coordinates of node (`col`, `row`) (the cell centre).
    pub fn node_xy(&self, col: usize, row: usize) -> (f64, f64) {
        self.transform.cell_center(col as f64, row as f64)
    }

    /// Fractional node coordinates of a map point (integers are nodes).
    pub fn map_to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        self.transform.map_to_grid(x, y)
    }

    /// The four nodes around a map point and the bilinear weights, or `None` outside the
    /// node hull or next to nodata.
    fn bilinear_cell(&self, x: f64, y: f64) -> Option<(usize, usize, f64, f64, [f64; 4])> {
        let (gc, gr) = self.map_to_grid(x, y);
        // Conversions through i64 (one instruction on baseline x86-64; those between f64 and
        // usize take a dozen): this runs per particle per step.
        let max_c = (self.cols - 1) as i64 as f64;
        let max_r = (self.rows - 1) as i64 as f64;
        if !(gc >= 0.0 && gr >= 0.0 && gc <= max_c && gr <= max_r) {
            return None;
        }
        // gc, gr >= 0 here: truncation is floor (and inlines, where `floor` is a libm call).
        let c0 = (gc as i64 as usize).min(self.cols.saturating_sub(2));
        let r0 = (gr as i64 as usize).min(self.rows.saturating_sub(2));
        let c1 = (c0 + 1).min(self.cols - 1);
        let r1 = (r0 + 1).min(self.rows - 1);
        let z = [
            self.get(c0, r0)?,
            self.get(c1, r0)?,
            self.get(c0, r1)?,
            self.get(c1, r1)?,
        ];
        Some((c0, r0, gc - c0 as i64 as f64, gr - r0 as i64 as f64, z))
    }

    /// Bilinear elevation at a map point.
    pub fn height_at(&self, x: f64, y: f64) -> Option<f64> {
        let (_, _, fx, fy, z) = self.bilinear_cell(x, y)?;
        let top = z[0] + (z[1] - z[0]) * fx;
        let bottom = z[2] + (z[3] - z[2]) * fx;
        Some(top + (bottom - top) * fy)
    }

    /// Gradient (dz/dx, dz/dy) of the bilinear surface at a map point, with y pointing north.
    pub fn gradient_at(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (_, _, fx, fy, z) = self.bilinear_cell(x, y)?;
        let dz_dfx = (z[1] - z[0]) * (1.0 - fy) + (z[3] - z[2]) * fy;
        let dz_dfy = (z[2] - z[0]) * (1.0 - fx) + (z[3] - z[1]) * fx;
        // fx grows east by cell_width; fy grows south by cell_height.
        Some((
            dz_dfx / self.transform.cell_width,
            -dz_dfy / self.transform.cell_height,
        ))
    }

    /// Upward unit normal of the bilinear surface at a map point.
    pub fn normal_at(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        let (gx, gy) = self.gradient_at(x, y)?;
        let n = (gx * gx + gy * gy + 1.0).sqrt();
        Some([-gx / n, -gy / n, 1.0 / n])
    }

    /// A copy of a window of the grid, with its georeferencing moved to match.
    pub fn crop(&self, w: Window) -> Result<Heightfield> {
        if w.cols == 0 || w.rows == 0 || w.col0 + w.cols > self.cols || w.row0 + w.rows > self.rows
        {
            return Err(Error::invalid(format!(
                "window {}x{} at ({}, {}) does not fit in the {} x {} grid",
                w.cols, w.rows, w.col0, w.row0, self.cols, self.rows
            )));
        }
        let mut z = Vec::with_capacity(w.cols * w.rows);
        for r in w.row0..w.row0 + w.rows {
            let start = r * self.cols + w.col0;
            z.extend_from_slice(&self.z[start..start + w.cols]);
        }
        let t = &self.transform;
        let transform = GeoTransform {
            origin_x: t.origin_x + w.col0 as f64 * t.cell_width,
            origin_y: t.origin_y - w.row0 as f64 * t.cell_height,
            ..*t
        };
        Ok(Heightfield {
            rows: w.rows,
            cols: w.cols,
            z,
            transform,
            crs: self.crs.clone(),
            nodata_value: self.nodata_value,
        })
    }

    /// Map-coordinate bounds `(xmin, ymin, xmax, ymax)` of the outer cell edges.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let t = &self.transform;
        (
            t.origin_x,
            t.origin_y - self.rows as f64 * t.cell_height,
            t.origin_x + self.cols as f64 * t.cell_width,
            t.origin_y,
        )
    }
}

/// The up to 8 neighbours of node `k` on a grid of `cols` x `rows` nodes (row-major), row by
/// row.
#[inline]
pub(crate) fn neighbours_8(cols: usize, rows: usize, k: usize) -> impl Iterator<Item = usize> {
    let (c, r) = (k % cols, k / cols);
    let (c0, c1) = (c.saturating_sub(1), (c + 1).min(cols - 1));
    let (r0, r1) = (r.saturating_sub(1), (r + 1).min(rows - 1));
    (r0..=r1)
        .flat_map(move |nr| (c0..=c1).map(move |nc| nr * cols + nc))
        .filter(move |&n| n != k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Heightfield {
        // z = 2 x + 3 y on a 4 x 3 grid of 10 m cells, origin (100, 200) top-left.
        let t = GeoTransform::new(100.0, 200.0, 10.0, 10.0).expect("valid");
        let (rows, cols) = (3, 4);
        let mut z = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = t.cell_center(c as f64, r as f64);
                z.push((2.0 * x + 3.0 * y) as f32);
            }
        }
        Heightfield::new(rows, cols, z, t, Crs::default(), None).expect("valid")
    }

    #[test]
    fn bilinear_reproduces_a_plane_and_its_gradient() {
        let h = ramp();
        let (x, y) = (117.5, 182.0);
        let z = h.height_at(x, y).expect("inside");
        assert!((z - (2.0 * x + 3.0 * y)).abs() < 1e-3, "{z}");
        let (gx, gy) = h.gradient_at(x, y).expect("inside");
        assert!(
            (gx - 2.0).abs() < 1e-4 && (gy - 3.0).abs() < 1e-4,
            "{gx} {gy}"
        );
        let n = h.normal_at(x, y).expect("inside");
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-12 && n[0] < 0.0 && n[1] < 0.0 && n[2] > 0.0);
    }

    #[test]
    fn outside_the_node_hull_is_none() {
        let h = ramp();
        assert_eq!(h.height_at(101.0, 195.0), None); // west of the first node centre
        assert!(h.height_at(105.0, 195.0).is_some()); // exactly the first node
    }

    #[test]
    fn map_grid_round_trip() {
        let h = ramp();
        let (x, y) = h.node_xy(2, 1);
        assert_eq!((x, y), (125.0, 185.0));
        assert_eq!(h.map_to_grid(x, y), (2.0, 1.0));
    }

    /// The nearest node, up to half a cell past the edge nodes (the grid's cells), else none.
    #[test]
    fn the_nearest_node_is_that_of_the_cell() {
        let h = ramp();
        assert_eq!(h.nearest_node(125.0, 185.0), Some((2, 1)));
        assert_eq!(h.nearest_node(129.0, 181.0), Some((2, 1)));
        assert_eq!(h.nearest_node(101.0, 199.0), Some((0, 0)));
        assert_eq!(h.nearest_node(139.0, 171.0), Some((3, 2)));
        assert_eq!(h.nearest_node(99.0, 195.0), None);
        assert_eq!(h.nearest_node(141.0, 175.0), None);
        assert_eq!(h.nearest_node(125.0, 169.0), None);
        assert_eq!(h.nearest_node(f64::NAN, 185.0), None);
    }

    #[test]
    fn nodata_is_masked_and_refuses_writes() {
        let t = GeoTransform::new(0.0, 2.0, 1.0, 1.0).expect("valid");
        let mut h = Heightfield::new(
            2,
            2,
            vec![1.0, -9999.0, 3.0, 4.0],
            t,
            Crs::default(),
            Some(-9999.0),
        )
        .expect("valid");
        assert_eq!(h.nodata_count(), 1);
        assert_eq!(h.get(1, 0), None);
        assert!(h.set(1, 0, 5.0).is_err());
        assert!(h.set(5, 0, 5.0).is_err());
        assert_eq!(h.min_max(), Some((1.0, 4.0)));
        assert_eq!(h.height_at(0.9, 1.1), None, "bilinear next to nodata");
    }

    #[test]
    fn crop_moves_the_origin() {
        let h = ramp();
        let c = h
            .crop(Window {
                col0: 1,
                row0: 1,
                cols: 2,
                rows: 2,
            })
            .expect("fits");
        assert_eq!(c.transform.origin_x, 110.0);
        assert_eq!(c.transform.origin_y, 190.0);
        assert_eq!(c.get(0, 0), h.get(1, 1));
        assert!(
            h.crop(Window {
                col0: 3,
                row0: 0,
                cols: 2,
                rows: 1
            })
            .is_err()
        );
    }
}
