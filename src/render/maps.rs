//! 2-D maps: hillshade, and the deposits of a campaign each in its own colour.
//!
//! Reads: heightfields (metres) and per-eruption thickness grids. Returns: RGB images; the
//! caller writes them (atomically, see [`crate::dem::atomic`]).

use std::borrow::Cow;

use image::RgbImage;
use rayon::prelude::*;

use crate::error::Result;
use crate::render::legend;
use crate::terrain::Heightfield;
use crate::terrain::window_means::{fitted, steps_to_fit, window_maxima};

/// The most nodes a map draws along either side (a 4096 x 4096 map is 48 MiB of pixels;
/// a 10,000 x 10,000 DEM's took 5 s to encode as PNG, on one thread, per map).
pub const MAX_MAP_SIDE: usize = 4096;

/// The grid a map is drawn on: the DEM itself, a node a block of `scale` x `scale` pixels
/// (about 1,200 pixels a side for a small DEM), or, for a DEM of more than
/// [`MAX_MAP_SIDE`] nodes a side, its window means every k nodes, the fewest that fit
/// ([`crate::terrain::window_means`]), a node a pixel. A layer on the DEM's nodes (a thickness, a
/// fraction) is drawn through its window maxima, so that lava narrower than k nodes still
/// shows.
pub struct MapGrid<'a> {
    dem: Cow<'a, Heightfield>,
    layers: MapLayers,
    /// The grid's hillshade, computed once for all the maps drawn on it.
    shade: std::sync::OnceLock<Vec<f32>>,
}

/// How a layer on a DEM's nodes goes onto the grid of its maps ([`MapGrid::layer`]), without
/// the grid's heights.
#[derive(Clone, Copy, Debug)]
pub struct MapLayers {
    /// Nodes of the DEM per node of the map's grid.
    k: usize,
    /// The DEM's columns and rows.
    source_cols: usize,
    source_rows: usize,
}

impl MapLayers {
    /// For the maps of `dem` (or of any DEM of its size).
    pub fn of(dem: &Heightfield) -> Self {
        MapLayers {
            k: steps_to_fit(dem, MAX_MAP_SIDE),
            source_cols: dem.cols(),
            source_rows: dem.rows(),
        }
    }

    /// `values` (one per node of the DEM) on the map's grid: themselves, or past
    /// [`MAX_MAP_SIDE`] nodes a side their window maxima.
    pub fn layer<'b>(&self, values: &'b [f32]) -> Result<Cow<'b, [f32]>> {
        if self.k == 1 {
            return Ok(Cow::Borrowed(values));
        }
        Ok(Cow::Owned(window_maxima(
            values,
            self.source_cols,
            self.source_rows,
            self.k,
            self.k,
        )?))
    }
}

impl<'a> MapGrid<'a> {
    pub fn new(dem: &'a Heightfield) -> Result<Self> {
        Ok(MapGrid {
            dem: fitted(dem, MAX_MAP_SIDE)?,
            layers: MapLayers::of(dem),
            shade: std::sync::OnceLock::new(),
        })
    }

    /// The [`hillshade`] of [`MapGrid::dem`], computed on first use.
    pub fn shade(&self) -> &[f32] {
        self.shade.get_or_init(|| hillshade(&self.dem))
    }

    /// The heights the map is drawn over.
    pub fn dem(&self) -> &Heightfield {
        &self.dem
    }

    /// Pixels per node a side.
    pub fn scale(&self) -> u32 {
        (1200 / self.dem.cols().max(self.dem.rows())).clamp(1, 4) as u32
    }

    /// `values` (one per node of the DEM) on the map's grid ([`MapLayers::layer`]).
    pub fn layer<'b>(&self, values: &'b [f32]) -> Result<Cow<'b, [f32]>> {
        self.layers.layer(values)
    }
}

/// What the deposit map colours, gathered eruption by eruption ([`ThickestDeposit::add`], in
/// eruption order): per node of the map's grid the eruption that laid the most lava there,
/// thicker than a threshold (the later of equals). Two numbers a node, however many eruptions.
#[derive(Clone, Debug)]
pub struct ThickestDeposit {
    layers: MapLayers,
    threshold: f32,
    /// Per node of the map's grid the eruption (from 0), [`ThickestDeposit::NONE`] where none
    /// is thicker than the threshold; empty until the first eruption is added.
    eruption: Vec<u32>,
    /// That eruption's thickness there, metres.
    thickness: Vec<f32>,
    eruptions: usize,
}

impl ThickestDeposit {
    /// No eruption's lava at a node.
    pub const NONE: u32 = u32::MAX;

    /// For the maps of `dem`, lava thicker than `threshold` metres.
    pub fn new(dem: &Heightfield, threshold: f32) -> Self {
        ThickestDeposit {
            layers: MapLayers::of(dem),
            threshold,
            eruption: Vec::new(),
            thickness: Vec::new(),
            eruptions: 0,
        }
    }

    /// Adds the next eruption's thickness, metres, one value per node of the DEM (NaN as
    /// none: it loses every window maximum and every comparison).
    pub fn add(&mut self, thickness: &[f32]) -> Result<()> {
        let layer = self.layers.layer(thickness)?;
        if self.eruption.is_empty() {
            self.eruption = vec![Self::NONE; layer.len()];
            self.thickness = vec![f32::NEG_INFINITY; layer.len()];
        }
        let e = self.eruptions as u32;
        for ((d, best), who) in layer
            .iter()
            .zip(self.thickness.iter_mut())
            .zip(self.eruption.iter_mut())
        {
            if *d > self.threshold && *d >= *best {
                (*best, *who) = (*d, e);
            }
        }
        self.eruptions += 1;
        Ok(())
    }

    /// The eruptions added.
    pub fn eruptions(&self) -> usize {
        self.eruptions
    }

    /// The eruption (from 0) whose lava is the thickest at node `k` of the map's grid.
    pub fn at(&self, k: usize) -> Option<usize> {
        self.eruption
            .get(k)
            .filter(|e| **e != Self::NONE)
            .map(|e| *e as usize)
    }
}

/// Colours for eruptions 1, 2, ... (repeating).
pub const ERUPTION_COLOURS: [[u8; 3]; 8] = [
    [230, 60, 30],
    [40, 120, 230],
    [250, 190, 20],
    [150, 60, 200],
    [30, 180, 90],
    [240, 110, 180],
    [20, 200, 210],
    [140, 90, 40],
];

/// Hillshade in [0, 1] per node (sun from the north-west, 45 degrees up; GDAL's default),
/// with central differences; nodata nodes are NaN.
pub fn hillshade(dem: &Heightfield) -> Vec<f32> {
    let (w, h) = (dem.cols(), dem.rows());
    let (dx, dy) = (dem.transform.cell_width, dem.transform.cell_height);
    let (az, alt) = (315f64.to_radians(), 45f64.to_radians());
    let mut out = vec![f32::NAN; w * h];
    // Rows in parallel: each node's shade depends on the DEM alone.
    out.par_chunks_mut(w).enumerate().for_each(|(r, row)| {
        for (c, cell) in row.iter_mut().enumerate() {
            let Some(z) = dem.get(c, r) else { continue };
            let at = |cc: usize, rr: usize| dem.get(cc, rr).unwrap_or(z);
            let (c0, c1) = (c.saturating_sub(1), (c + 1).min(w - 1));
            let (r0, r1) = (r.saturating_sub(1), (r + 1).min(h - 1));
            let gx = (at(c1, r) - at(c0, r)) / (((c1 - c0).max(1)) as f64 * dx);
            // Rows grow south: north-positive gradient is minus the row derivative.
            let gy = -(at(c, r1) - at(c, r0)) / (((r1 - r0).max(1)) as f64 * dy);
            let slope = (gx * gx + gy * gy).sqrt().atan();
            let aspect = (-gx).atan2(-gy); // direction the slope faces, from north, clockwise
            let v = alt.sin() * slope.cos() + alt.cos() * slope.sin() * (az - aspect).cos();
            *cell = v.clamp(0.0, 1.0) as f32;
        }
    });
    out
}

/// The hillshade `shade` of `dem` (a map's grid) with each node painted in the colour of the
/// eruption that laid the most lava there (`deposits`, on the same grid); nodata is white.
/// Each node becomes a `scale` x `scale` block of pixels.
pub fn deposit_map(
    dem: &Heightfield,
    shade: &[f32],
    deposits: &ThickestDeposit,
    scale: u32,
) -> RgbImage {
    let img = node_image(dem, scale.max(1), |k| {
        let s = shade[k];
        if s.is_nan() {
            return [255, 255, 255];
        }
        let g = grey(s)[0];
        match deposits.at(k) {
            Some(e) => on_shade(ERUPTION_COLOURS[e % ERUPTION_COLOURS.len()], g),
            None => [g, g, g],
        }
    });
    crate::render::legend::with_key(&img, &eruption_key(deposits.eruptions()))
}

/// An eruption's colour over hillshade grey `g`.
fn on_shade(colour: [u8; 3], g: u8) -> [u8; 3] {
    colour.map(|v| (0.65 * v as f32 + 0.35 * g as f32) as u8)
}

/// The deposit map's key: each colour over mid-grey hillshade, labelled with the eruptions
/// it stands for ("ERUPTION 2", or "ERUPTIONS 1, 9, 17" once the colours repeat; past three
/// numbers the last is followed by "...").
fn eruption_key(eruptions: usize) -> Vec<([u8; 3], String)> {
    let n = ERUPTION_COLOURS.len();
    (0..eruptions.min(n))
        .map(|k| {
            let numbers: Vec<String> = (k..eruptions)
                .step_by(n)
                .map(|e| (e + 1).to_string())
                .collect();
            let label = match numbers.as_slice() {
                [one] => format!("ERUPTION {one}"),
                [first @ .., _] if numbers.len() > 3 => {
                    format!("ERUPTIONS {} ...", first[..3].join(", "))
                }
                many => format!("ERUPTIONS {}", many.join(", ")),
            };
            (on_shade(ERUPTION_COLOURS[k], 140), label)
        })
        .collect()
}

fn grey(s: f32) -> [u8; 3] {
    if s.is_nan() {
        [255, 255, 255]
    } else {
        let g = (40.0 + 200.0 * s) as u8;
        [g, g, g]
    }
}

fn blend(c: [u8; 3], under: [u8; 3], a: f32) -> [u8; 3] {
    [0, 1, 2].map(|k| (a * c[k] as f32 + (1.0 - a) * under[k] as f32) as u8)
}

/// Paints a node-sized block per node with `pixel(k)`, rows of pixels in parallel.
fn node_image(dem: &Heightfield, scale: u32, pixel: impl Fn(usize) -> [u8; 3] + Sync) -> RgbImage {
    let (w, h) = (dem.cols() as u32, dem.rows() as u32);
    let mut img = RgbImage::new(w * scale, h * scale);
    let row_bytes = 3 * (w * scale) as usize;
    let cols = dem.cols();
    img.par_chunks_mut(row_bytes)
        .enumerate()
        .for_each(|(y, row)| {
            let first = (y / scale as usize) * cols;
            for (x, px) in row.chunks_exact_mut(3).enumerate() {
                px.copy_from_slice(&pixel(first + x / scale as usize));
            }
        });
    img
}

/// The DEM over its hillshade `shade` with elevations in a ramp, and a colour bar in metres.
pub fn elevation_map(dem: &Heightfield, shade: &[f32], scale: u32) -> RgbImage {
    let (lo, hi) = dem.min_max().unwrap_or((0.0, 1.0));
    let span = (hi - lo).max(1e-9);
    let img = node_image(dem, scale, |k| {
        let z = dem.values()[k];
        if z.is_nan() {
            return [255, 255, 255];
        }
        blend(
            legend::ramp(((z as f64 - lo) / span) as f32),
            grey(shade[k]),
            0.55,
        )
    });
    legend::with_colour_bar(&img, lo, hi, "m", legend::ramp)
}

/// Thickness (metres) in a ramp over the hillshade `shade` of `dem` (zero left bare), with a
/// colour bar.
pub fn thickness_map(
    dem: &Heightfield,
    shade: &[f32],
    thickness: &[f32],
    threshold: f32,
    scale: u32,
) -> RgbImage {
    let hi = thickness
        .iter()
        .copied()
        .filter(|v| !v.is_nan())
        .fold(0.0f32, f32::max)
        .max(1e-6);
    let img = ramp_over_shade(dem, shade, scale, |k| {
        let t = thickness[k];
        (t > threshold).then_some(t / hi)
    });
    legend::with_colour_bar(&img, 0.0, hi as f64, "m", legend::ramp)
}

/// A fraction per node (0-1: an ensemble's share of members covering it) in the ramp over
/// the hillshade `shade` of `dem`, zero left bare, with a colour bar from 0 to 1.
pub fn fraction_map(dem: &Heightfield, shade: &[f32], fraction: &[f32], scale: u32) -> RgbImage {
    let img = ramp_over_shade(dem, shade, scale, |k| {
        let f = fraction[k];
        (f > 0.0).then_some(f)
    });
    legend::with_colour_bar(&img, 0.0, 1.0, "", legend::ramp)
}

/// Node k in the ramp at `value(k)` (0-1) over the hillshade `shade` of `dem`, or the bare
/// hillshade where `value` gives None.
fn ramp_over_shade(
    dem: &Heightfield,
    shade: &[f32],
    scale: u32,
    value: impl Fn(usize) -> Option<f32> + Sync,
) -> RgbImage {
    node_image(dem, scale, |k| match value(k) {
        Some(v) => blend(legend::ramp(v), grey(shade[k]), 0.85),
        None => grey(shade[k]),
    })
}

/// The footprint (thickness above `threshold`) in red over the hillshade `shade` of `dem`.
pub fn footprint_map(
    dem: &Heightfield,
    shade: &[f32],
    thickness: &[f32],
    threshold: f32,
    scale: u32,
) -> RgbImage {
    node_image(dem, scale, |k| {
        let g = grey(shade[k]);
        if thickness[k] > threshold {
            blend([220, 30, 20], g, 0.6)
        } else {
            g
        }
    })
}

/// The temperature of the top-most particle over each node (eq. 12 colours) over the
/// hillshade, with a colour bar of temperatures. A particle covers the nodes within
/// `radius_m` of it, and the node nearest it where none is (particles smaller than a cell):
/// on a DEM finer than the particles each shows as a disc, not a dot. Only the nodes under
/// particles are held (a 10,000 x 10,000 DEM's grid of them took 1.6 GB).
pub fn surface_temperature_map(
    dem: &Heightfield,
    shade: &[f32],
    pos: &[[f64; 3]],
    temp: &[f64],
    t_max: f64,
    radius_m: f64,
    scale: u32,
) -> RgbImage {
    let (cols, rows) = (dem.cols(), dem.rows());
    let rx = radius_m / dem.transform.cell_width;
    let ry = radius_m / dem.transform.cell_height;
    let mut top: std::collections::HashMap<usize, (f64, f64)> = Default::default();
    for (p, &t) in pos.iter().zip(temp) {
        let (gc, gr) = dem.map_to_grid(p[0], p[1]);
        let mut cover = |c: f64, r: f64| {
            if c >= 0.0 && r >= 0.0 && (c as usize) < cols && (r as usize) < rows {
                let k = r as usize * cols + c as usize;
                let e = top.entry(k).or_insert((f64::NEG_INFINITY, 0.0));
                if p[2] > e.0 {
                    *e = (p[2], t);
                }
            }
        };
        let (nc, nr) = (gc.round(), gr.round());
        cover(nc, nr);
        if rx >= 0.5 || ry >= 0.5 {
            let span = |g: f64, h: f64| (g - h).ceil() as i64..=(g + h).floor() as i64;
            for r in span(gr, ry).map(|r| r as f64) {
                for c in span(gc, rx).map(|c| c as f64) {
                    let inside = ((c - gc) / rx).powi(2) + ((r - gr) / ry).powi(2) <= 1.0;
                    if inside && (c, r) != (nc, nr) {
                        cover(c, r);
                    }
                }
            }
        }
    }
    let lava =
        |t: f32| crate::render::colour::to_bytes(crate::render::colour::lava_colour(t as f64, 1.0));
    let img = node_image(dem, scale, |k| match top.get(&k) {
        Some(&(z, t)) if z.is_finite() => lava((t / t_max) as f32),
        _ => grey(shade[k]),
    });
    legend::with_colour_bar(&img, 0.0, t_max, "", lava)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::synthetic;

    #[test]
    fn slopes_facing_the_sun_are_brighter() {
        // An incline falling east faces east: away from a north-west sun, so darker than flat.
        let flat = hillshade(&synthetic::plane(5, 1.0, 0.0).expect("dem"));
        let east = hillshade(&synthetic::incline(5, 1.0, 30.0).expect("dem"));
        assert!((flat[12] - 45f32.to_radians().sin()).abs() < 1e-6);
        assert!(east[12] < flat[12]);
    }

    #[test]
    fn a_particle_covers_the_nodes_within_its_radius_and_a_small_one_its_nearest() {
        // 0.1 m cells: a particle of radius 0.5 m at a node covers the nodes within 5 cells;
        // one of 0.04 m, smaller than a cell, its nearest node alone.
        let dem = synthetic::plane(40, 0.1, 0.0).expect("dem");
        let (x, y) = dem.node_xy(20, 20);
        let lava_pixels = |radius: f64, pos: &[[f64; 3]], temp: &[f64]| {
            let img = surface_temperature_map(&dem, &hillshade(&dem), pos, temp, 1000.0, radius, 1);
            (0..40 * 40)
                .filter(|&k| {
                    let p = img.get_pixel((k % 40) as u32, (k / 40) as u32).0;
                    p[0] as i32 - p[2] as i32 > 60
                })
                .count()
        };
        // Nodes within 5 cells of a node: 81 (the lattice points of a disc of radius 5).
        assert_eq!(lava_pixels(0.5, &[[x, y, 1.0]], &[900.0]), 81);
        assert_eq!(lava_pixels(0.04, &[[x + 0.03, y, 1.0]], &[900.0]), 1);
    }

    #[test]
    fn each_node_shows_the_eruption_that_laid_most_there() {
        let dem = synthetic::plane(4, 1.0, 0.0).expect("dem");
        let mut a = vec![0.0; 16];
        let mut b = vec![0.0; 16];
        a[5] = 1.0;
        b[5] = 2.0;
        a[6] = 1.0;
        b[6] = 0.5;
        // Nodata in the later eruption's raster takes nothing from the earlier one's lava.
        a[9] = 1.0;
        b[9] = f32::NAN;
        let mut deposits = ThickestDeposit::new(&dem, 0.01);
        deposits.add(&a).expect("a");
        deposits.add(&b).expect("b");
        let img = deposit_map(&dem, &hillshade(&dem), &deposits, 2);
        // The 8 x 8 map and its key to the right: 3 + 8 (swatch) + 3 + 40 ("ERUPTION 1") +
        // 3 pixels wide, two rows of 12 below a margin of 4 high.
        assert_eq!(img.dimensions(), (8 + 57, 28));
        let blend = |c: [u8; 3], g: u8| c.map(|v| (0.65 * v as f32 + 0.35 * g as f32) as u8);
        let g = (40.0 + 200.0 * 45f32.to_radians().sin()) as u8;
        assert_eq!(
            img.get_pixel(2, 2).0,
            blend(ERUPTION_COLOURS[1], g),
            "node 5: eruption 2 laid more"
        );
        assert_eq!(
            img.get_pixel(4, 2).0,
            blend(ERUPTION_COLOURS[0], g),
            "node 6: eruption 1 laid more"
        );
        assert_eq!(
            img.get_pixel(2, 4).0,
            blend(ERUPTION_COLOURS[0], g),
            "node 9: eruption 1's lava, eruption 2's nodata"
        );
        assert_eq!(img.get_pixel(0, 0).0, [g, g, g], "bare ground");
        // The key's swatches, eruption 1 above eruption 2.
        assert_eq!(img.get_pixel(12, 5).0, blend(ERUPTION_COLOURS[0], 140));
        assert_eq!(img.get_pixel(12, 17).0, blend(ERUPTION_COLOURS[1], 140));
    }

    #[test]
    fn the_key_names_the_eruptions_of_each_colour() {
        let labels = |n| -> Vec<String> { eruption_key(n).into_iter().map(|e| e.1).collect() };
        assert_eq!(labels(2), ["ERUPTION 1", "ERUPTION 2"]);
        let seventeen = labels(17);
        assert_eq!(seventeen.len(), ERUPTION_COLOURS.len());
        assert_eq!(seventeen[0], "ERUPTIONS 1, 9, 17");
        assert_eq!(seventeen[1], "ERUPTIONS 2, 10");
        assert_eq!(labels(40)[0], "ERUPTIONS 1, 9, 17 ...");
        assert!(labels(0).is_empty());
    }

    #[test]
    fn a_fraction_map_ramps_the_covered_nodes_and_leaves_the_rest_bare() {
        let dem = synthetic::plane(4, 1.0, 0.0).expect("dem");
        let mut f = vec![0.0f32; 16];
        f[5] = 1.0;
        f[6] = 0.25;
        let img = fraction_map(&dem, &hillshade(&dem), &f, 2);
        let g = (40.0 + 200.0 * 45f32.to_radians().sin()) as u8;
        let blended = |t: f32| blend(legend::ramp(t), [g, g, g], 0.85);
        assert_eq!(img.get_pixel(2, 2).0, blended(1.0), "every member");
        assert_eq!(img.get_pixel(4, 2).0, blended(0.25), "a quarter of them");
        assert_ne!(blended(1.0), blended(0.25));
        assert_eq!(img.get_pixel(0, 0).0, [g, g, g], "no member");
        // The colour bar to the right of the 8 x 8 map.
        assert!(img.width() > 8);
    }

    /// A DEM of 9,000 x 20 nodes is drawn through every third node (3,001 pixels wide, the
    /// map of a smaller one through its own nodes at 4 pixels each), and a flow one node
    /// wide still shows on it.
    #[test]
    fn a_map_of_a_large_dem_is_at_most_max_map_side_wide_and_keeps_a_thin_flow() {
        let t = crate::terrain::GeoTransform::new(0.0, 20.0, 1.0, 1.0).expect("transform");
        let dem = Heightfield::constant(20, 9000, 10.0, t).expect("dem");
        let grid = MapGrid::new(&dem).expect("grid");
        assert_eq!(
            (grid.dem().cols(), grid.dem().rows(), grid.scale()),
            (3001, 8, 1)
        );
        assert!((grid.dem().get(100, 3).expect("valid") - 10.0).abs() < 1e-6);
        let mut thickness = vec![0.0f32; 20 * 9000];
        for r in 0..20 {
            thickness[r * 9000 + 4001] = 2.0;
        }
        let on_grid = grid.layer(&thickness).expect("layer");
        let img = footprint_map(grid.dem(), grid.shade(), &on_grid, 0.5, grid.scale());
        assert_eq!((img.width(), img.height()), (3001, 8));
        let g = grey(hillshade(grid.dem())[0]);
        // Column 4001 is in the window of map node 1334 (DEM column 4002).
        assert_eq!(img.get_pixel(1334, 4).0, blend([220, 30, 20], g, 0.6));
        assert_eq!(img.get_pixel(1330, 4).0, g);
        let small = synthetic::plane(200, 1.0, 5.0).expect("dem");
        let grid = MapGrid::new(&small).expect("grid");
        assert_eq!((grid.dem().cols(), grid.scale()), (200, 4));
        assert!(matches!(
            grid.layer(&thickness[..40_000]).expect("layer"),
            Cow::Borrowed(_)
        ));
    }
}
