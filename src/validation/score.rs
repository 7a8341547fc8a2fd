//! Scoring a simulated footprint against a mapped one.
//!
//! Reads: two rasters (metres or 0/1 masks) with their georeferencing. Returns: a [`Score`].
//! A cell is lava where its value is above the raster's threshold. The comparison runs on
//! the *real* raster's grid: when the simulated raster's grid differs, each real cell takes
//! the value of the simulated cell nearest its centre (nearest neighbour: a mask must not be
//! blurred), and real cells outside the simulated raster count as "no lava" there. Real
//! nodata cells are not compared (unknown); simulated nodata counts as no lava.
//!
//! Indices (TP, FP, FN: cells lava in both, in the simulation only, in the map only):
//! - Jaccard = TP / (TP + FP + FN), which is also the fitting index of Q-LavHA (Mossoux et
//!   al. 2016, intersection over union of the two areas);
//! - Dice (F1) = 2 TP / (2 TP + FP + FN);
//! - sensitivity = TP / (TP + FN) (share of the mapped flow reached);
//! - precision = TP / (TP + FP) (share of the simulated flow that is right);
//! - Q-LavHA-style underestimation FN / (TP + FN) and overestimation FP / (TP + FN), both
//!   relative to the mapped area.

use serde::Serialize;

use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// Lava thresholds: a cell is lava where its value is strictly greater.
#[derive(Clone, Copy, Debug)]
pub struct ScoreOptions {
    pub sim_threshold: f64,
    pub real_threshold: f64,
}

impl Default for ScoreOptions {
    fn default() -> Self {
        ScoreOptions {
            sim_threshold: 0.0,
            real_threshold: 0.0,
        }
    }
}

/// The comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Score {
    pub true_positive: u64,
    pub false_positive: u64,
    pub false_negative: u64,
    pub true_negative: u64,
    /// Real cells compared (not nodata).
    pub cells_compared: u64,
    pub cell_area_m2: f64,
    pub sim_area_m2: f64,
    pub real_area_m2: f64,
    pub overlap_area_m2: f64,
    pub jaccard: f64,
    pub dice: f64,
    pub sensitivity: f64,
    pub precision: f64,
    pub underestimation: f64,
    pub overestimation: f64,
    /// The simulated raster was resampled onto the real one's grid.
    pub resampled: bool,
}

fn same_grid(a: &Heightfield, b: &Heightfield) -> bool {
    let (ta, tb) = (&a.transform, &b.transform);
    let tol = 1e-9 * ta.cell_width.abs().max(1.0);
    a.cols() == b.cols()
        && a.rows() == b.rows()
        && (ta.origin_x - tb.origin_x).abs() < tol
        && (ta.origin_y - tb.origin_y).abs() < tol
        && (ta.cell_width - tb.cell_width).abs() < tol
        && (ta.cell_height - tb.cell_height).abs() < tol
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// Scores `sim` against `real`. Refuses rasters in different known CRSs (reproject one
/// first, e.g. `gdalwarp -t_srs`).
pub fn score(sim: &Heightfield, real: &Heightfield, opts: &ScoreOptions) -> Result<Score> {
    if let (Some(a), Some(b)) = (sim.crs.epsg, real.crs.epsg)
        && a != b
    {
        return Err(Error::invalid(format!(
            "the simulated raster is in EPSG:{a} and the mapped one in EPSG:{b}; reproject one (gdalwarp -t_srs EPSG:{b})"
        )));
    }
    let same = same_grid(sim, real);
    let (mut tp, mut fp, mut fnn, mut tn) = (0u64, 0u64, 0u64, 0u64);
    for row in 0..real.rows() {
        for col in 0..real.cols() {
            let Some(r) = real.get(col, row) else {
                continue;
            };
            let s = if same {
                sim.get(col, row)
            } else {
                let (x, y) = real.node_xy(col, row);
                let (gc, gr) = sim.map_to_grid(x, y);
                let (c, rr) = (gc.round(), gr.round());
                if c >= 0.0 && rr >= 0.0 && (c as usize) < sim.cols() && (rr as usize) < sim.rows()
                {
                    sim.get(c as usize, rr as usize)
                } else {
                    None
                }
            };
            let is_sim = s.is_some_and(|v| v > opts.sim_threshold);
            let is_real = r > opts.real_threshold;
            match (is_sim, is_real) {
                (true, true) => tp += 1,
                (true, false) => fp += 1,
                (false, true) => fnn += 1,
                (false, false) => tn += 1,
            }
        }
    }
    let cell = real.transform.cell_width.abs() * real.transform.cell_height.abs();
    Ok(Score {
        true_positive: tp,
        false_positive: fp,
        false_negative: fnn,
        true_negative: tn,
        cells_compared: tp + fp + fnn + tn,
        cell_area_m2: cell,
        sim_area_m2: (tp + fp) as f64 * cell,
        real_area_m2: (tp + fnn) as f64 * cell,
        overlap_area_m2: tp as f64 * cell,
        jaccard: ratio(tp, tp + fp + fnn),
        dice: ratio(2 * tp, 2 * tp + fp + fnn),
        sensitivity: ratio(tp, tp + fnn),
        precision: ratio(tp, tp + fp),
        underestimation: ratio(fnn, tp + fnn),
        overestimation: ratio(fp, tp + fnn),
        resampled: !same,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::GeoTransform;

    fn raster(
        cols: usize,
        rows: usize,
        x0: f64,
        y0: f64,
        cell: f64,
        lava: impl Fn(f64, f64) -> bool,
    ) -> Heightfield {
        let t = GeoTransform::new(x0, y0, cell, cell).expect("transform");
        let mut h = Heightfield::constant(rows, cols, 0.0, t).expect("raster");
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = h.node_xy(c, r);
                if lava(x, y) {
                    h.set(c, r, 1.0).expect("set");
                }
            }
        }
        h
    }

    #[test]
    fn known_overlap_on_the_same_grid() {
        // 10 x 10 cells of 2 m; real lava in columns x < 10 m (5 columns), simulated in
        // x < 14 m (7 columns): TP 50, FP 20, FN 0, TN 30.
        let real = raster(10, 10, 0.0, 20.0, 2.0, |x, _| x < 10.0);
        let sim = raster(10, 10, 0.0, 20.0, 2.0, |x, _| x < 14.0);
        let s = score(&sim, &real, &ScoreOptions::default()).expect("score");
        assert_eq!(
            (
                s.true_positive,
                s.false_positive,
                s.false_negative,
                s.true_negative
            ),
            (50, 20, 0, 30)
        );
        assert!(!s.resampled);
        assert_eq!(s.jaccard, 50.0 / 70.0);
        assert_eq!(s.dice, 100.0 / 120.0);
        assert_eq!((s.sensitivity, s.precision), (1.0, 50.0 / 70.0));
        assert_eq!((s.underestimation, s.overestimation), (0.0, 20.0 / 50.0));
        assert_eq!(
            (s.real_area_m2, s.sim_area_m2, s.overlap_area_m2),
            (200.0, 280.0, 200.0)
        );
    }

    #[test]
    fn a_finer_offset_simulation_is_resampled_onto_the_real_grid() {
        // Real: 4 x 4 cells of 10 m from (100, 140); lava in the west half (x < 120).
        let real = raster(4, 4, 100.0, 140.0, 10.0, |x, _| x < 120.0);
        // Simulated: 1 m cells over a larger area, lava for x < 125: real cell centres at
        // x = 105, 115 (lava in both) and 125 (simulated only? no: 125 is not < 125) -> the
        // simulation covers exactly the real lava.
        let sim = raster(80, 80, 90.0, 150.0, 1.0, |x, _| x < 125.0);
        let s = score(&sim, &real, &ScoreOptions::default()).expect("score");
        assert!(s.resampled);
        assert_eq!(
            (s.true_positive, s.false_positive, s.false_negative),
            (8, 0, 0)
        );
        assert_eq!(s.jaccard, 1.0);
        // A simulation that misses the south row and is shifted one cell east.
        let sim2 = raster(80, 80, 90.0, 150.0, 1.0, |x, y| {
            (110.0..130.0).contains(&x) && y > 110.0
        });
        let s2 = score(&sim2, &real, &ScoreOptions::default()).expect("score");
        // Real lava: columns 0-1, rows 0-3 (8). Sim: columns 1-2, rows 0-2 (6). Overlap:
        // column 1, rows 0-2 (3).
        assert_eq!(
            (s2.true_positive, s2.false_positive, s2.false_negative),
            (3, 3, 5)
        );
        assert_eq!(s2.jaccard, 3.0 / 11.0);
    }

    #[test]
    fn nodata_is_skipped_and_thresholds_apply() {
        let t = GeoTransform::new(0.0, 1.0, 1.0, 1.0).expect("transform");
        let crs = crate::terrain::Crs::default();
        let real =
            Heightfield::new(1, 3, vec![1.0, f32::NAN, 1.0], t, crs.clone(), None).expect("real");
        let sim = Heightfield::new(1, 3, vec![0.4, 0.9, 0.6], t, crs, None).expect("sim");
        let s = score(
            &sim,
            &real,
            &ScoreOptions {
                sim_threshold: 0.5,
                real_threshold: 0.0,
            },
        )
        .expect("score");
        assert_eq!(s.cells_compared, 2, "the nodata cell is not compared");
        assert_eq!((s.true_positive, s.false_negative), (1, 1));
    }

    #[test]
    fn different_crs_are_refused() {
        let mut a = raster(2, 2, 0.0, 2.0, 1.0, |_, _| true);
        let mut b = a.clone();
        a.crs = crate::terrain::Crs::from_epsg(32610);
        b.crs = crate::terrain::Crs::from_epsg(32740);
        let e = score(&a, &b, &ScoreOptions::default()).expect_err("refused");
        assert!(e.to_string().contains("EPSG:32610") && e.to_string().contains("gdalwarp"));
    }
}
