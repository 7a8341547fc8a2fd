//! Where a drafted scene's vent goes: the crater by the DEM's summit (a priority flood finds
//! the closed depressions), else the summit; and the DEM's other summits by prominence, each
//! with the deepest closed depression near its top, for a vent elsewhere.
//!
//! Reads: a loaded DEM (metres). Writes: nothing.

use crate::terrain::Heightfield;
pub(super) use crate::terrain::fill::fill_levels;
use crate::terrain::summits::Summits;

/// A summit of the DEM other than the one whose ground the vent is on, for a vent elsewhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OtherSummit {
    /// Map x, y and its height, m.
    pub at: [f64; 3],
    /// How far it stands above its key saddle, m ([`crate::terrain::summits`]).
    pub prominence: f64,
    /// The floor of the deepest closed depression on its ground whose brim lies within a
    /// quarter of its prominence of its top (a crater, or a pit of the DEM): map x, y and its
    /// depth below the brim, m; None where none is a metre deep.
    pub depression: Option<[f64; 3]>,
}

/// The most other summits a draft lists.
pub const OTHER_SUMMITS: usize = 3;

/// The summit: the highest valid cell at least a twentieth of the grid from its edges (any
/// valid cell where none is), as (col, row).
pub(super) fn summit(dem: &Heightfield) -> Option<(usize, usize)> {
    let (cols, rows) = (dem.cols(), dem.rows());
    let highest = |margin_c: usize, margin_r: usize| {
        let mut best: Option<(usize, usize, f64)> = None;
        for r in margin_r..rows.saturating_sub(margin_r) {
            for c in margin_c..cols.saturating_sub(margin_c) {
                if let Some(z) = dem.get(c, r)
                    && best.is_none_or(|(_, _, b)| z > b)
                {
                    best = Some((c, r, z));
                }
            }
        }
        best.map(|(c, r, _)| (c, r))
    };
    highest(cols / 20, rows / 20).or_else(|| highest(0, 0))
}

/// How deep each cell lies below its [`fill_levels`] level: 0 outside closed depressions,
/// NaN on nodata.
#[cfg(test)]
fn depression_depths(dem: &Heightfield) -> Vec<f64> {
    fill_levels(dem)
        .iter()
        .zip(dem.values())
        .map(|(&l, &h)| l as f64 - h as f64)
        .collect()
}

/// How deep a closed depression by the summit must be to be the draft's crater: a fiftieth
/// of the DEM's relief (m); None on a DEM without data.
pub(super) fn crater_depth_min(dem: &Heightfield) -> Option<f64> {
    dem.min_max().map(|(min, max)| (max - min) / 50.0)
}

/// The crater by the summit: the deepest point of the closed depressions whose brim (the
/// level they spill at) lies within a quarter of the DEM's relief of its top, where one is
/// deeper than [`crater_depth_min`]; as (col, row, depth). A basin low on the flanks is no
/// crater.
pub(super) fn crater(dem: &Heightfield, levels: &[f32]) -> Option<(usize, usize, f64)> {
    let (min, max) = dem.min_max()?;
    let relief = max - min;
    let depth_min = crater_depth_min(dem)?;
    let mut best: Option<(usize, usize, f64)> = None;
    for r in 0..dem.rows() {
        for c in 0..dem.cols() {
            let Some(z) = dem.get(c, r) else { continue };
            let d = levels[r * dem.cols() + c] as f64 - z;
            if d > best.map_or(depth_min, |b| b.2) && z + d >= max - relief / 4.0 {
                best = Some((c, r, d));
            }
        }
    }
    best
}

/// The DEM's main summits ([`Summits::main`]: a tenth of its relief prominent at least, a
/// twentieth of the grid from its edges as [`summit`] asks) but the one whose ground the
/// vent at node `vent` is on, the most prominent first, each with the deepest closed depression on its
/// ground near its top ([`OtherSummit::depression`]).
pub(super) fn other_summits(
    dem: &Heightfield,
    levels: &[f32],
    vent: (usize, usize),
) -> Vec<OtherSummit> {
    let Some((min, max)) = dem.min_max() else {
        return Vec::new();
    };
    let summits = Summits::of(dem);
    let vents_own = summits.owner(vent.0, vent.1);
    let (cols, rows) = (dem.cols(), dem.rows());
    let listed: Vec<usize> = summits
        .main(max - min)
        .filter(|&k| Some(k) != vents_own)
        .take(OTHER_SUMMITS)
        .collect();
    // Each listed summit's deepest depression near its top, in one pass over the DEM.
    let mut deepest: Vec<Option<(usize, usize, f64)>> = vec![None; listed.len()];
    for r in 0..rows {
        for c in 0..cols {
            let Some(z) = dem.get(c, r) else { continue };
            let Some(slot) = summits
                .owner(c, r)
                .and_then(|o| listed.iter().position(|&k| k == o))
            else {
                continue;
            };
            let s = summits.list[listed[slot]];
            let brim = levels[r * cols + c] as f64;
            let depth = brim - z;
            if depth >= 1.0
                && brim >= s.height - s.prominence / 4.0
                && deepest[slot].is_none_or(|(_, _, d)| depth > d)
            {
                deepest[slot] = Some((c, r, depth));
            }
        }
    }
    listed
        .iter()
        .zip(deepest)
        .map(|(&k, d)| {
            let s = summits.list[k];
            let (x, y) = dem.node_xy(s.col, s.row);
            OtherSummit {
                at: [x, y, s.height],
                prominence: s.prominence,
                depression: d.map(|(c, r, depth)| {
                    let (x, y) = dem.node_xy(c, r);
                    [x, y, depth]
                }),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(z: Vec<f32>, n: usize) -> Heightfield {
        let t = crate::terrain::georef::GeoTransform::new(0.0, n as f64, 1.0, 1.0).unwrap();
        Heightfield::new(n, n, z, t, crate::terrain::Crs::default(), None).unwrap()
    }

    #[test]
    fn a_crater_holds_water_to_its_rim_and_a_cone_none() {
        // A cone of 21 x 21 cells, 10 m high at its centre, and one with a crater inside a
        // rim of radius 3, its floor 3 m below the rim.
        let n = 21;
        let cone = |c: usize, r: usize| {
            let d = ((c as f64 - 10.0).powi(2) + (r as f64 - 10.0).powi(2)).sqrt();
            10.0 - d
        };
        let plain: Vec<f32> = (0..n * n).map(|k| cone(k % n, k / n) as f32).collect();
        let depths = depression_depths(&grid(plain.clone(), n));
        assert!(depths.iter().all(|&d| d == 0.0), "a cone drains everywhere");
        let flat = grid(plain.clone(), n);
        assert_eq!(crater(&flat, &fill_levels(&flat)), None);
        let rim = 10.0 - 3.0;
        let cratered: Vec<f32> = (0..n * n)
            .map(|k| {
                let (c, r) = (k % n, k / n);
                let d = ((c as f64 - 10.0).powi(2) + (r as f64 - 10.0).powi(2)).sqrt();
                if d < 3.0 { rim - 3.0 + d } else { cone(c, r) }
            } as f32)
            .collect();
        let dem = grid(cratered, n);
        let depths = depression_depths(&dem);
        // The floor fills to the lowest level at which water from it reaches the DEM's
        // edge through cells no higher (found here by trying every cell's height in turn).
        let z = dem.values();
        let reaches_edge = |level: f32| {
            let mut seen = vec![false; n * n];
            let mut todo = vec![10 * n + 10];
            seen[10 * n + 10] = true;
            while let Some(k) = todo.pop() {
                let (c, r) = (k % n, k / n);
                if c == 0 || r == 0 || c == n - 1 || r == n - 1 {
                    return true;
                }
                for m in [
                    k - 1,
                    k + 1,
                    k - n,
                    k + n,
                    k - n - 1,
                    k - n + 1,
                    k + n - 1,
                    k + n + 1,
                ] {
                    if !seen[m] && z[m] <= level {
                        seen[m] = true;
                        todo.push(m);
                    }
                }
            }
            false
        };
        let mut levels = z.to_vec();
        levels.sort_by(f32::total_cmp);
        let spill = levels
            .into_iter()
            .find(|&l| reaches_edge(l))
            .expect("a level that drains") as f64;
        let floor = z[10 * n + 10] as f64;
        assert!((depths[10 * n + 10] - (spill - floor)).abs() < 1e-6);
        assert!(spill > rim - 1.0, "{spill}");
        let (c, r, depth) = crater(&dem, &fill_levels(&dem)).expect("a crater");
        assert_eq!((c, r), (10, 10));
        assert!(depth > 2.0, "{depth}");
        // Nodata is an outlet: a crater with a hole in its data drains into it, the floor
        // only as deep as the cell between it and the hole is high (1 m).
        let mut holed = dem.values().to_vec();
        holed[10 * n + 12] = f32::NAN;
        let depths = depression_depths(&grid(holed, n));
        assert_eq!(depths[10 * n + 11], 0.0);
        assert_eq!(depths[10 * n + 10], 1.0);
        assert!(depths[10 * n + 12].is_nan());
    }

    /// Two cones, 100 m at (20, 20) and 60 m at (60, 25), the lower with a crater 3 nodes
    /// wide at its top, too low on the DEM's relief to be the draft's crater: the draft's vent
    /// is the higher summit, and the lower one is listed, with its crater's floor, as vent
    /// lines that read back; with the vent in that crater the higher one is listed instead.
    #[test]
    fn the_other_summits_are_listed_with_their_craters() {
        let (cols, rows) = (80, 45);
        let dist = |c: usize, r: usize, cx: f64, cy: f64| {
            ((c as f64 - cx).powi(2) + (r as f64 - cy).powi(2)).sqrt()
        };
        let z: Vec<f32> = (0..cols * rows)
            .map(|k| {
                let (c, r) = (k % cols, k / cols);
                let a = 100.0 - 4.0 * dist(c, r, 20.0, 20.0);
                let d = dist(c, r, 60.0, 25.0);
                let b = if d < 3.0 { 49.5 + d } else { 60.0 - 2.5 * d };
                a.max(b).max(0.0) as f32
            })
            .collect();
        let t = crate::terrain::georef::GeoTransform::new(1000.0, 2000.0, 10.0, 10.0).unwrap();
        let dem = Heightfield::new(rows, cols, z, t, crate::terrain::Crs::default(), None).unwrap();
        let levels = fill_levels(&dem);
        assert_eq!(crater(&dem, &levels), None);
        assert_eq!(summit(&dem), Some((20, 20)));
        let others = other_summits(&dem, &levels, (20, 20));
        assert_eq!(others.len(), 1, "{others:?}");
        let b = others[0];
        // Its summit: the crater's rim, the highest node of the lower cone.
        let rim = (0..cols * rows)
            .filter(|&k| dist(k % cols, k / cols, 60.0, 25.0) < 10.0)
            .max_by(|&i, &j| dem.values()[i].total_cmp(&dem.values()[j]).then(j.cmp(&i)))
            .expect("a node");
        let (x, y) = dem.node_xy(rim % cols, rim / cols);
        assert_eq!(b.at, [x, y, dem.values()[rim] as f64]);
        assert!(
            b.prominence > 20.0 && b.prominence < 52.5,
            "{}",
            b.prominence
        );
        let (fx, fy) = dem.node_xy(60, 25);
        let floor_depth = depression_depths(&dem)[25 * cols + 60];
        assert!(floor_depth > 1.0, "{floor_depth}");
        assert_eq!(b.depression, Some([fx, fy, floor_depth]));
        // The draft's comments give both as vent lines that read back as TOML.
        let d = crate::campaign::scene::draft(
            "dem.tif",
            &dem,
            &Default::default(),
            "out/x",
            &Default::default(),
        )
        .expect("a draft");
        assert_eq!(d.other_summits, others);
        let vents: Vec<[f64; 2]> = d
            .toml
            .lines()
            .filter_map(|l| l.strip_prefix("# vent = "))
            .map(|l| {
                let v: toml::Value = toml::from_str(&format!("v = {l}")).expect("TOML");
                let a = v["v"].as_array().expect("an array");
                [a[0].as_float().expect("x"), a[1].as_float().expect("y")]
            })
            .collect();
        assert_eq!(vents, vec![[x, y], [fx, fy]]);
        // With the vent in the lower cone's crater, the higher cone is the other summit.
        let from_crater = other_summits(&dem, &levels, (60, 25));
        assert_eq!(from_crater.len(), 1);
        assert_eq!(
            from_crater[0].at,
            [dem.node_xy(20, 20).0, dem.node_xy(20, 20).1, 100.0]
        );
        assert_eq!(from_crater[0].depression, None);
    }
}
