//! The deposit stage: solid lava particles become a thickness on the DEM grid.
//!
//! Reads: particle positions (map coordinates, metres), the volume each stands for (m^3)
//! and their width (the spacing, metres), and the DEM (for its grid and nodata). Returns:
//! a [`Thickness`] (metres, per DEM node, over a window) that the campaign adds to the DEM;
//! nothing is modified here. [`deposit`] does it all.
//!
//! Data term: each particle's volume is spread over the DEM nodes under it ([`splat`]: the
//! four around it by bilinear, cloud-in-cell, weights where a particle is at most two cells
//! wide, a tent as wide as it less a cell on a finer DEM), giving a target thickness per
//! node (volume / cell area). The fit ([`fit`]) then finds the smooth, non-negative
//! thickness closest to it with exactly the particles' volume, zero outside the footprint
//! plus a margin: on the DEM's own nodes, or on every k-th node of a DEM with eight or more
//! cells to a particle, interpolated back ([`fit_stride`]).

pub mod fit;
mod fit_grid;
mod flow_length;
mod splat;

pub use fit::{FitOptions, FitSolver};
pub use fit_grid::{deposit, fit_stride};
pub use flow_length::flow_length_m;
pub use splat::splat;

use serde::{Deserialize, Serialize};

use crate::terrain::{Heightfield, Window};

/// Where a deposit meets the end of its DEM ([`Thickness::edges_reached`]): one of the
/// grid's edges, or its nodata. Written lowercase ("north", ..., "nodata") in reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DemEnd {
    North,
    South,
    East,
    West,
    Nodata,
}

impl DemEnd {
    /// The lowercase name, as in reports.
    pub fn name(self) -> &'static str {
        match self {
            DemEnd::North => "north",
            DemEnd::South => "south",
            DemEnd::East => "east",
            DemEnd::West => "west",
            DemEnd::Nodata => "nodata",
        }
    }
}

/// A thickness (metres) over a window of a DEM grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Thickness {
    pub window: Window,
    /// Row-major over the window.
    pub values: Vec<f64>,
    /// Volume of the thickness, m^3.
    pub volume_m3: f64,
    /// Volume it was asked to hold, m^3.
    pub target_volume_m3: f64,
}

impl Thickness {
    /// A raster's values (metres, or a 0/1 mask) as a thickness over its whole grid, nodata
    /// as 0: to measure a mapped flow or a written thickness.tif as a deposit.
    pub fn of_raster(r: &Heightfield) -> Thickness {
        let values: Vec<f64> = r
            .values()
            .iter()
            .map(|&v| if v.is_nan() { 0.0 } else { v as f64 })
            .collect();
        let area = r.transform.cell_width * r.transform.cell_height;
        let volume_m3 = values.iter().sum::<f64>() * area;
        Thickness {
            window: Window {
                col0: 0,
                row0: 0,
                cols: r.cols(),
                rows: r.rows(),
            },
            values,
            volume_m3,
            target_volume_m3: volume_m3,
        }
    }

    /// Thickness at a DEM node (0 outside the window).
    pub fn at(&self, col: usize, row: usize) -> f64 {
        let w = &self.window;
        if col < w.col0 || row < w.row0 || col >= w.col0 + w.cols || row >= w.row0 + w.rows {
            return 0.0;
        }
        self.values[(row - w.row0) * w.cols + (col - w.col0)]
    }

    /// Largest thickness.
    pub fn max(&self) -> f64 {
        self.values.iter().copied().fold(0.0, f64::max)
    }

    /// Relative difference between the fitted and the asked volume.
    pub fn volume_error(&self) -> f64 {
        if self.target_volume_m3 > 0.0 {
            (self.volume_m3 - self.target_volume_m3).abs() / self.target_volume_m3
        } else {
            self.volume_m3.abs()
        }
    }

    /// Number of nodes thicker than `threshold` metres.
    pub fn footprint_nodes(&self, threshold: f64) -> usize {
        self.values.iter().filter(|&&t| t > threshold).count()
    }

    /// Number of footprint nodes (thicker than `threshold`) where `earlier`, a thickness
    /// row-major over the whole DEM `cols` nodes wide (the campaign's sum so far), is
    /// thicker than `threshold` too: where this deposit lies on earlier lava.
    ///
    /// ```
    /// use lavascape::deposit::Thickness;
    /// use lavascape::terrain::Window;
    /// // A 2 x 1 deposit at columns 1-2 of row 0 of a 3-column DEM.
    /// let t = Thickness {
    ///     window: Window { col0: 1, row0: 0, cols: 2, rows: 1 },
    ///     values: vec![0.5, 0.5],
    ///     volume_m3: 1.0,
    ///     target_volume_m3: 1.0,
    /// };
    /// let earlier = [0.0f32, 0.2, 0.0, 0.3, 0.3, 0.3];
    /// assert_eq!(t.footprint_nodes_over(0.1, &earlier, 3), 1);
    /// ```
    pub fn footprint_nodes_over(&self, threshold: f64, earlier: &[f32], cols: usize) -> usize {
        let w = &self.window;
        (0..w.rows)
            .flat_map(|r| (0..w.cols).map(move |c| (c, r)))
            .filter(|&(c, r)| {
                let at = (w.row0 + r) * cols + w.col0 + c;
                self.values[r * w.cols + c] > threshold
                    && earlier.get(at).is_some_and(|&e| e as f64 > threshold)
            })
            .count()
    }

    /// Where the footprint (nodes thicker than `threshold`) meets the end of `dem`, the
    /// grid this thickness is on: its north, south, east and west edges and its nodata, in
    /// that order. Lava carried past them leaves the run, so a deposit that reaches them
    /// may lack some of its lava.
    ///
    /// ```
    /// use lavascape::deposit::{DemEnd, Thickness};
    /// use lavascape::terrain::Window;
    /// let dem = lavascape::terrain::synthetic::plane(4, 1.0, 0.0).unwrap();
    /// // Lava on the last column of the second row: the grid's east edge.
    /// let t = Thickness {
    ///     window: Window { col0: 2, row0: 1, cols: 2, rows: 1 },
    ///     values: vec![0.0, 0.5],
    ///     volume_m3: 0.5,
    ///     target_volume_m3: 0.5,
    /// };
    /// assert_eq!(t.edges_reached(0.1, &dem), vec![DemEnd::East]);
    /// ```
    pub fn edges_reached(&self, threshold: f64, dem: &Heightfield) -> Vec<DemEnd> {
        let (cols, rows) = (dem.cols(), dem.rows());
        if cols < 2 || rows < 2 {
            return Vec::new();
        }
        // Row 0 is the north edge and column 0 the west one (GeoTransform: the origin is
        // the north-west corner, cells are positive in size).
        let (mut north, mut south, mut east, mut west, mut nodata) =
            (false, false, false, false, false);
        let w = &self.window;
        for r in 0..w.rows {
            for c in 0..w.cols {
                if self.values[r * w.cols + c] <= threshold {
                    continue;
                }
                let (col, row) = (w.col0 + c, w.row0 + r);
                north |= row == 0;
                south |= row + 1 == rows;
                west |= col == 0;
                east |= col + 1 == cols;
                let near = |dc: isize, dr: isize| {
                    let (cc, rr) = (col as isize + dc, row as isize + dr);
                    cc >= 0
                        && rr >= 0
                        && (cc as usize) < cols
                        && (rr as usize) < rows
                        && dem.get(cc as usize, rr as usize).is_none()
                };
                nodata |= near(-1, 0) || near(1, 0) || near(0, -1) || near(0, 1);
            }
        }
        [
            (north, DemEnd::North),
            (south, DemEnd::South),
            (east, DemEnd::East),
            (west, DemEnd::West),
            (nodata, DemEnd::Nodata),
        ]
        .into_iter()
        .filter_map(|(reached, end)| reached.then_some(end))
        .collect()
    }

    /// `dem` plus this thickness (nodata stays nodata).
    pub fn apply_to(&self, dem: &Heightfield) -> crate::Result<Heightfield> {
        let mut out = dem.clone();
        let w = self.window;
        for r in 0..w.rows {
            for c in 0..w.cols {
                let t = self.values[r * w.cols + c];
                if t != 0.0
                    && let Some(z) = dem.get(w.col0 + c, w.row0 + r)
                {
                    out.set(w.col0 + c, w.row0 + r, z + t)?;
                }
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{Crs, GeoTransform};

    /// A thickness of 0.5 m at the nodes `lava` of a `cols` x `rows` grid, 0 elsewhere.
    pub(super) fn thickness(cols: usize, rows: usize, lava: &[(usize, usize)]) -> Thickness {
        let mut values = vec![0.0; cols * rows];
        for &(c, r) in lava {
            values[r * cols + c] = 0.5;
        }
        Thickness {
            window: Window {
                col0: 0,
                row0: 0,
                cols,
                rows,
            },
            values,
            volume_m3: 1.0,
            target_volume_m3: 1.0,
        }
    }

    /// A 5 x 5 grid (rows north first, as GeoTIFF and ASCII grids have them) with one
    /// nodata node at (2, 2).
    fn dem() -> Heightfield {
        let mut z = vec![0.0f32; 25];
        z[2 * 5 + 2] = -9999.0;
        let t = GeoTransform::new(100.0, 205.0, 1.0, 1.0).expect("transform");
        Heightfield::new(5, 5, z, t, Crs::local_metres("test"), Some(-9999.0)).expect("dem")
    }

    #[test]
    fn the_edges_a_deposit_reaches_are_named_and_nodata_counts() {
        let d = dem();
        assert!(d.node_xy(0, 0).1 > d.node_xy(0, 4).1, "row 0 is north");
        let t = thickness(5, 5, &[(0, 0)]);
        assert_eq!(t.edges_reached(0.25, &d), vec![DemEnd::North, DemEnd::West]);
        let t = thickness(5, 5, &[(4, 4)]);
        assert_eq!(t.edges_reached(0.25, &d), vec![DemEnd::South, DemEnd::East]);
        // Next to the nodata node, inside the grid.
        let t = thickness(5, 5, &[(2, 1)]);
        assert_eq!(t.edges_reached(0.25, &d), vec![DemEnd::Nodata]);
        // Inside, clear of both; and a thickness under the threshold is no footprint.
        assert!(
            thickness(5, 5, &[(1, 1)])
                .edges_reached(0.25, &d)
                .is_empty()
        );
        assert!(
            thickness(5, 5, &[(0, 0)])
                .edges_reached(0.75, &d)
                .is_empty()
        );
    }
}
