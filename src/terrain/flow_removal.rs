//! Removing a mapped lava flow from a post-eruption DEM: the surface under the flow is
//! reconstructed by Laplace (harmonic) interpolation from the heights around it.
//!
//! Reads: a post-eruption heightfield (m) and a mask on the same grid (a cell is flow where
//! the mask's value is > 0.5). Returns: the pre-eruption heightfield (m) and the flow's
//! thickness statistics. The input heightfield is not changed.
//!
//! Inside the mask the reconstructed surface z solves the discrete Laplace equation
//! (d2z/dx2 + d2z/dy2 = 0, with the grid's own cell width and height), with the post-eruption
//! heights outside the mask as boundary values and no flux across the DEM's edge or nodata.
//! A harmonic surface reproduces any plane exactly and has no extremum inside the mask, so it
//! neither digs a pit of the flow's shape nor builds a hill; it cannot know about valleys the
//! flow filled completely. Solved by successive over-relaxation in a fixed order
//! (deterministic), to a change below 1e-5 m per sweep.
//!
//! ```
//! use lavascape::terrain::{GeoTransform, Heightfield, Crs, flow_removal};
//! let t = GeoTransform::new(0.0, 10.0, 1.0, 1.0).unwrap();
//! // A plane z = 2 x + 100 with a 3 m thick flow on cells 3..6 x 3..6.
//! let (mut z, mut m) = (vec![0f32; 100], vec![0f32; 100]);
//! for r in 0..10 { for c in 0..10 {
//!     let flow = (3..6).contains(&r) && (3..6).contains(&c);
//!     z[r * 10 + c] = 2.0 * c as f32 + 100.0 + if flow { 3.0 } else { 0.0 };
//!     m[r * 10 + c] = if flow { 1.0 } else { 0.0 };
//! }}
//! let post = Heightfield::new(10, 10, z, t, Crs::default(), None).unwrap();
//! let mask = Heightfield::new(10, 10, m, t, Crs::default(), None).unwrap();
//! let removed = flow_removal::remove_flow(&post, &mask).unwrap();
//! assert!((removed.pre.get(4, 4).unwrap() - 108.0).abs() < 1e-3);
//! assert!((removed.mean_thickness_m - 3.0).abs() < 1e-3);
//! ```

use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// What [`remove_flow`] returns.
#[derive(Clone, Debug)]
pub struct RemovedFlow {
    /// The reconstructed pre-eruption surface (m); equal to the input outside the mask.
    pub pre: Heightfield,
    /// Post minus pre (m), 0 outside the mask (negative where the flow surface lies below the
    /// interpolated one, which a thin flow in a depression can give).
    pub thickness: Heightfield,
    /// Cells in the mask (valid heights only).
    pub cells: usize,
    /// Area of the mask (m^2, map units squared).
    pub area_m2: f64,
    /// Sum of thickness x cell area over the mask (m^3).
    pub volume_m3: f64,
    pub mean_thickness_m: f64,
    pub max_thickness_m: f64,
    /// Sweeps the relaxation took.
    pub sweeps: usize,
}

const TOLERANCE_M: f64 = 1e-5;
const MAX_SWEEPS: usize = 200_000;

/// Reconstructs the surface under the flow that `mask` maps on `post`'s grid.
pub fn remove_flow(post: &Heightfield, mask: &Heightfield) -> Result<RemovedFlow> {
    let (rows, cols) = (post.rows(), post.cols());
    if mask.rows() != rows || mask.cols() != cols {
        return Err(Error::invalid(format!(
            "the mask is {} x {} cells and the DEM {cols} x {rows}; they must be on the same grid",
            mask.cols(),
            mask.rows()
        )));
    }
    let idx = |c: usize, r: usize| r * cols + c;
    let in_flow: Vec<bool> = (0..rows * cols)
        .map(|i| {
            let (c, r) = (i % cols, i / cols);
            post.is_valid(c, r) && mask.get(c, r).is_some_and(|v| v > 0.5)
        })
        .collect();
    let cells = in_flow.iter().filter(|&&f| f).count();
    if cells == 0 {
        return Err(Error::invalid(
            "the mask marks no cell of the DEM as lava (values > 0.5)",
        ));
    }
    if !(0..rows * cols).any(|i| !in_flow[i] && post.is_valid(i % cols, i / cols)) {
        return Err(Error::invalid(
            "the mask covers every valid cell of the DEM: there is no terrain around the flow to interpolate from",
        ));
    }
    let t = &post.transform;
    let (wx, wy) = (
        1.0 / (t.cell_width * t.cell_width),
        1.0 / (t.cell_height * t.cell_height),
    );
    let mut z: Vec<f64> = post
        .values()
        .iter()
        .map(|&v| if v.is_nan() { f64::NAN } else { v as f64 })
        .collect();
    // Start from the post-eruption heights; the relaxation converges from anywhere.
    let flow_cells: Vec<usize> = (0..rows * cols).filter(|&i| in_flow[i]).collect();
    let omega = 2.0 / (1.0 + (std::f64::consts::PI / rows.max(cols) as f64).sin());
    let mut sweeps = 0;
    loop {
        sweeps += 1;
        let mut change: f64 = 0.0;
        for &i in &flow_cells {
            let (c, r) = (i % cols, i / cols);
            let (mut sum, mut weight) = (0.0, 0.0);
            let mut add = |j: usize, w: f64| {
                if !z[j].is_nan() {
                    sum += w * z[j];
                    weight += w;
                }
            };
            if c > 0 {
                add(idx(c - 1, r), wx);
            }
            if c + 1 < cols {
                add(idx(c + 1, r), wx);
            }
            if r > 0 {
                add(idx(c, r - 1), wy);
            }
            if r + 1 < rows {
                add(idx(c, r + 1), wy);
            }
            if weight == 0.0 {
                continue;
            }
            let new = z[i] + omega * (sum / weight - z[i]);
            change = change.max((new - z[i]).abs());
            z[i] = new;
        }
        if change < TOLERANCE_M {
            break;
        }
        if sweeps >= MAX_SWEEPS {
            return Err(Error::invalid(format!(
                "the interpolation under the flow did not settle in {MAX_SWEEPS} sweeps (last change {change:.2e} m); is part of the flow cut off from the terrain around it by nodata?"
            )));
        }
    }
    let area = t.cell_width * t.cell_height;
    let (mut volume, mut max_t) = (0.0, f64::NEG_INFINITY);
    for &i in &flow_cells {
        let d = post.values()[i] as f64 - z[i];
        volume += d * area;
        max_t = max_t.max(d);
    }
    let pre = post.raster_like(|c, r| z[idx(c, r)] as f32)?;
    let thickness = post.raster_like(|c, r| {
        let i = idx(c, r);
        if in_flow[i] {
            (post.values()[i] as f64 - z[i]) as f32
        } else {
            0.0
        }
    })?;
    Ok(RemovedFlow {
        pre,
        thickness,
        cells,
        area_m2: cells as f64 * area,
        volume_m3: volume,
        mean_thickness_m: volume / (cells as f64 * area),
        max_thickness_m: max_t,
        sweeps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{Crs, GeoTransform};

    fn grid(cols: usize, rows: usize, f: impl Fn(usize, usize) -> f32) -> Vec<f32> {
        (0..rows * cols).map(|i| f(i % cols, i / cols)).collect()
    }

    /// A tilted plane in non-square cells under a Gaussian mound: the plane comes back and
    /// the volume is the mound's.
    #[test]
    fn recovers_a_plane_under_a_mound_with_rectangular_cells() {
        let (cols, rows) = (60, 40);
        let t = GeoTransform::new(1000.0, 5000.0, 24.0, 31.0).unwrap();
        let plane = |c: usize, r: usize| 1800.0 + 0.05 * c as f64 * 24.0 - 0.02 * r as f64 * 31.0;
        let mound = |c: usize, r: usize| {
            let (dx, dy) = ((c as f64 - 30.0) * 24.0, (r as f64 - 20.0) * 31.0);
            let d2 = dx * dx + dy * dy;
            if d2 < 200.0f64.powi(2) {
                10.0 * (-d2 / (2.0 * 80.0f64.powi(2))).exp()
            } else {
                0.0
            }
        };
        let post = Heightfield::new(
            rows,
            cols,
            grid(cols, rows, |c, r| (plane(c, r) + mound(c, r)) as f32),
            t,
            Crs::default(),
            None,
        )
        .unwrap();
        let mask = Heightfield::new(
            rows,
            cols,
            grid(cols, rows, |c, r| if mound(c, r) > 0.0 { 1.0 } else { 0.0 }),
            t,
            Crs::default(),
            None,
        )
        .unwrap();
        let out = remove_flow(&post, &mask).unwrap();
        let mut worst: f64 = 0.0;
        let mut expected_volume = 0.0;
        for r in 0..rows {
            for c in 0..cols {
                // Outside the mound (cut at 200 m) the heights are the plane's: a harmonic
                // surface through them is the plane.
                worst = worst.max((out.pre.get(c, r).unwrap() - plane(c, r)).abs());
                expected_volume += mound(c, r) * 24.0 * 31.0;
            }
        }
        assert!(worst < 0.01, "plane error {worst}");
        assert!(
            (out.volume_m3 - expected_volume).abs() < 1e-3 * expected_volume,
            "{} vs {expected_volume}",
            out.volume_m3
        );
        assert!(post.get(30, 20).unwrap() > out.pre.get(30, 20).unwrap() + 9.9);
    }

    /// A DEM whose nodata value is 0: the zero thickness outside the flow is data, not
    /// nodata, and the DEM's own nodata cells stay nodata in both outputs.
    #[test]
    fn a_nodata_value_of_zero_does_not_swallow_zero_thickness() {
        let t = GeoTransform::new(0.0, 5.0, 1.0, 1.0).unwrap();
        let mut z = vec![10f32; 25];
        z[0] = 0.0; // nodata
        z[12] = 13.0; // the flow, on the centre cell
        let post = Heightfield::new(5, 5, z, t, Crs::default(), Some(0.0)).unwrap();
        let mut m = vec![0f32; 25];
        m[12] = 1.0;
        let mask = Heightfield::new(5, 5, m, t, Crs::default(), None).unwrap();
        let out = remove_flow(&post, &mask).unwrap();
        assert_eq!(out.thickness.get(3, 3), Some(0.0));
        assert!((out.thickness.get(2, 2).unwrap() - 3.0).abs() < 1e-3);
        assert_eq!(out.thickness.get(0, 0), None);
        assert_eq!(out.pre.get(0, 0), None);
        assert_eq!(out.thickness.nodata_count(), 1);
        assert_eq!(out.thickness.nodata_value, Some(0.0));
    }

    #[test]
    fn refuses_masks_that_leave_nothing_to_interpolate_from() {
        let t = GeoTransform::new(0.0, 3.0, 1.0, 1.0).unwrap();
        let post = Heightfield::constant(3, 3, 5.0, t).unwrap();
        let all = Heightfield::constant(3, 3, 1.0, t).unwrap();
        let none = Heightfield::constant(3, 3, 0.0, t).unwrap();
        let small = Heightfield::constant(2, 3, 1.0, t).unwrap();
        assert!(remove_flow(&post, &all).is_err());
        assert!(remove_flow(&post, &none).is_err());
        assert!(remove_flow(&post, &small).is_err());
    }
}
