//! Scoring a simulated footprint against a mapped one.
//!
//! Reads: two rasters (metres or 0/1 masks) with their georeferencing. Returns: a [`Score`].
//! A cell is lava where its value is above the raster's threshold. The comparison runs on
//! the *real* raster's grid: when the simulated raster's grid differs, each real cell takes
//! the value of the simulated cell nearest its centre (nearest neighbour: a mask must not be
//! blurred), and real cells outside the simulated raster count as "no lava" there (the score
//! counts the mapped lava among them, [`Score::real_lava_outside_sim`]). Real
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

use crate::deposit::Thickness;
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

impl ScoreOptions {
    /// Refuses a threshold that is not a number (NaN would score every cell as no lava, an
    /// infinite one too, or every cell as lava), naming its flag.
    ///
    /// ```
    /// use lavascape::validation::score::ScoreOptions;
    /// assert!(ScoreOptions::default().check().is_ok());
    /// let nan = ScoreOptions { sim_threshold: f64::NAN, ..Default::default() };
    /// assert!(nan.check().unwrap_err().to_string().starts_with("--sim-threshold NaN"));
    /// ```
    pub fn check(&self) -> Result<()> {
        for (flag, value) in [
            ("--sim-threshold", self.sim_threshold),
            ("--real-threshold", self.real_threshold),
        ] {
            if !value.is_finite() {
                return Err(Error::invalid(format!(
                    "{flag} {value}: a cell is lava where its value exceeds the threshold, which must be a number (0, the default, for a thickness or a 0/1 mask)"
                )));
            }
        }
        Ok(())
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
    /// Mapped lava cells whose centre lies off the simulated raster (counted in
    /// `false_negative`: a run on that terrain could not have reached them).
    pub real_lava_outside_sim: u64,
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

/// Per-cell agreement on the real raster's grid (row-major).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Agreement {
    /// Real nodata: not compared.
    Unknown,
    Neither,
    Both,
    SimOnly,
    RealOnly,
}

/// How far the simulated and the mapped lava reach from their vent, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FlowLengths {
    pub sim_m: f64,
    pub real_m: f64,
}

/// The flow lengths of `sim` and `real` from `vents` (map coordinates, metres): on each
/// raster's own grid, its lava cells (above its threshold) connected to a vent, and the
/// farthest of them ([`crate::deposit::flow_length_m`]).
pub fn flow_lengths(
    sim: &Heightfield,
    real: &Heightfield,
    opts: &ScoreOptions,
    vents: &[[f64; 2]],
) -> FlowLengths {
    let of = |r: &Heightfield, threshold: f64| {
        crate::deposit::flow_length_m(&Thickness::of_raster(r), threshold, r, vents)
    };
    FlowLengths {
        sim_m: of(sim, opts.sim_threshold),
        real_m: of(real, opts.real_threshold),
    }
}

/// Scores `sim` against `real`. Refuses rasters in different known CRSs (reproject one
/// first, e.g. `gdalwarp -t_srs`).
pub fn score(sim: &Heightfield, real: &Heightfield, opts: &ScoreOptions) -> Result<Score> {
    score_cells(sim, real, opts).map(|(s, _)| s)
}

/// [`score`] and the agreement of every cell of the real grid.
pub fn score_cells(
    sim: &Heightfield,
    real: &Heightfield,
    opts: &ScoreOptions,
) -> Result<(Score, Vec<Agreement>)> {
    opts.check()?;
    if let (Some(a), Some(b)) = (sim.crs.epsg, real.crs.epsg)
        && a != b
    {
        return Err(Error::invalid(format!(
            "the simulated raster is in EPSG:{a} and the mapped one in EPSG:{b}; reproject one (gdalwarp -t_srs EPSG:{b})"
        )));
    }
    let same = same_grid(sim, real);
    let (mut tp, mut fp, mut fnn, mut tn) = (0u64, 0u64, 0u64, 0u64);
    // Real cells whose centre lies on the simulated raster: none means the two do not
    // overlap at all (another place, or another CRS), which no score describes.
    let mut covered = 0u64;
    let mut real_outside = 0u64;
    let mut cells = vec![Agreement::Unknown; real.rows() * real.cols()];
    for row in 0..real.rows() {
        for col in 0..real.cols() {
            let Some(r) = real.get(col, row) else {
                continue;
            };
            let cell = &mut cells[row * real.cols() + col];
            let (s, on_sim) = if same {
                (sim.get(col, row), true)
            } else {
                let (x, y) = real.node_xy(col, row);
                match sim.nearest_node(x, y) {
                    Some((c, rr)) => {
                        covered += 1;
                        (sim.get(c, rr), true)
                    }
                    None => (None, false),
                }
            };
            let is_sim = s.is_some_and(|v| v > opts.sim_threshold);
            let is_real = r > opts.real_threshold;
            if is_real && !on_sim {
                real_outside += 1;
            }
            *cell = match (is_sim, is_real) {
                (true, true) => {
                    tp += 1;
                    Agreement::Both
                }
                (true, false) => {
                    fp += 1;
                    Agreement::SimOnly
                }
                (false, true) => {
                    fnn += 1;
                    Agreement::RealOnly
                }
                (false, false) => {
                    tn += 1;
                    Agreement::Neither
                }
            };
        }
    }
    if !same && covered == 0 && tp + fp + fnn + tn > 0 {
        let b = |h: &Heightfield| {
            let (x0, y0, x1, y1) = h.bounds();
            format!("x {x0:.1}..{x1:.1}, y {y0:.1}..{y1:.1}")
        };
        return Err(Error::invalid(format!(
            "the rasters do not overlap: the simulated one covers {}, the mapped one {}; score a run on the mapped flow's terrain, in the same CRS",
            b(sim),
            b(real)
        )));
    }
    let cell = real.transform.cell_width.abs() * real.transform.cell_height.abs();
    let score = Score {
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
        real_lava_outside_sim: real_outside,
    };
    Ok((score, cells))
}

/// Colours of [`agreement_map`]: both, simulated only, mapped only, neither, unknown.
pub const AGREEMENT_COLOURS: [[u8; 3]; 5] = [
    [40, 170, 70],
    [240, 140, 30],
    [50, 100, 220],
    [235, 235, 235],
    [255, 255, 255],
];

/// A picture of the agreement, cropped to the lava cells with a margin of 10 cells, each
/// cell a square of pixels (the largest that keeps the image within `max_width`, at least
/// 1): green both, orange simulated only, blue mapped only.
pub fn agreement_map(cells: &[Agreement], cols: usize, max_width: u32) -> image::RgbImage {
    let rows = cells.len() / cols.max(1);
    let lava = |a: &Agreement| {
        matches!(
            a,
            Agreement::Both | Agreement::SimOnly | Agreement::RealOnly
        )
    };
    let (mut c0, mut c1, mut r0, mut r1) = (cols, 0, rows, 0);
    for (k, a) in cells.iter().enumerate() {
        if lava(a) {
            let (c, r) = (k % cols, k / cols);
            (c0, c1, r0, r1) = (c0.min(c), c1.max(c), r0.min(r), r1.max(r));
        }
    }
    if c0 > c1 {
        (c0, c1, r0, r1) = (0, cols.saturating_sub(1), 0, rows.saturating_sub(1));
    }
    let (c0, r0) = (c0.saturating_sub(10), r0.saturating_sub(10));
    let (c1, r1) = ((c1 + 10).min(cols - 1), (r1 + 10).min(rows - 1));
    let scale = (max_width / (c1 - c0 + 1) as u32).max(1);
    let (w, h) = ((c1 - c0 + 1) as u32 * scale, (r1 - r0 + 1) as u32 * scale);
    image::RgbImage::from_fn(w, h, |x, y| {
        let (c, r) = (c0 + (x / scale) as usize, r0 + (y / scale) as usize);
        let colour = match cells[r * cols + c] {
            Agreement::Both => AGREEMENT_COLOURS[0],
            Agreement::SimOnly => AGREEMENT_COLOURS[1],
            Agreement::RealOnly => AGREEMENT_COLOURS[2],
            Agreement::Neither => AGREEMENT_COLOURS[3],
            Agreement::Unknown => AGREEMENT_COLOURS[4],
        };
        image::Rgb(colour)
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
    fn the_agreement_map_paints_each_class() {
        let real = raster(30, 30, 0.0, 30.0, 1.0, |x, _| x < 15.0 && x > 12.0);
        let sim = raster(30, 30, 0.0, 30.0, 1.0, |x, _| x < 14.0 && x > 11.0);
        let (s, cells) = score_cells(&sim, &real, &ScoreOptions::default()).expect("score");
        // Real columns at x = 12.5, 13.5, 14.5; simulated at 11.5, 12.5, 13.5.
        assert_eq!(
            (s.true_positive, s.false_positive, s.false_negative),
            (60, 30, 30)
        );
        let img = agreement_map(&cells, 30, 60);
        let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
        // 4 pixels per cell.
        assert_eq!(count(AGREEMENT_COLOURS[0]), 240);
        assert_eq!(count(AGREEMENT_COLOURS[1]), 120);
        assert_eq!(count(AGREEMENT_COLOURS[2]), 120);
    }

    #[test]
    fn rasters_that_do_not_overlap_are_refused() {
        let real = raster(4, 4, 0.0, 4.0, 1.0, |x, _| x < 2.0);
        let far = raster(4, 4, 1000.0, 4.0, 1.0, |_, _| true);
        let e = score(&far, &real, &ScoreOptions::default()).expect_err("refused");
        assert!(e.to_string().contains("do not overlap"), "{e}");
        // One real cell's centre on the simulated raster is enough to compare.
        let edge = raster(4, 4, 3.0, 4.0, 1.0, |_, _| true);
        let s = score(&edge, &real, &ScoreOptions::default()).expect("overlaps");
        assert_eq!((s.true_positive, s.false_positive), (0, 4));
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
