//! A depth-buffered software rasteriser: the terrain as Lambert-shaded triangles, lava
//! particles as emissive camera-facing disks. Parallel over bands of image rows (rayon);
//! every pixel is written by one band only, so the image does not depend on thread count.

use rayon::prelude::*;

use crate::render::camera::{Camera, Projected};
use crate::render::colour::lava_colour;
use crate::terrain::Heightfield;

const BAND: usize = 16;

/// Colour and depth per pixel.
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub colour: Vec<[f32; 3]>,
    pub depth: Vec<f32>,
}

impl Frame {
    /// A frame cleared to `background`, infinitely far.
    pub fn new(width: usize, height: usize, background: [f32; 3]) -> Frame {
        Frame {
            width,
            height,
            colour: vec![background; width * height],
            depth: vec![f32::INFINITY; width * height],
        }
    }

    /// The frame as an 8-bit RGB image.
    pub fn to_image(&self) -> image::RgbImage {
        let mut img = image::RgbImage::new(self.width as u32, self.height as u32);
        for (px, c) in img.pixels_mut().zip(&self.colour) {
            *px = image::Rgb(crate::render::colour::to_bytes(*c));
        }
        img
    }

    fn bands(
        &mut self,
    ) -> impl IndexedParallelIterator<Item = (usize, &mut [[f32; 3]], &mut [f32])> {
        let w = self.width;
        self.colour
            .par_chunks_mut(w * BAND)
            .zip(self.depth.par_chunks_mut(w * BAND))
            .enumerate()
            .map(|(b, (c, d))| (b * BAND, c, d))
    }
}

/// Terrain colour: a dark volcanic grey-brown, lighter with elevation, Lambert-lit from the
/// north-west and above, with some ambient light.
fn terrain_colour(normal: [f64; 3], t: f64) -> [f32; 3] {
    let l = [-0.5, 0.5, std::f64::consts::FRAC_1_SQRT_2];
    let ndl = (normal[0] * l[0] + normal[1] * l[1] + normal[2] * l[2]).max(0.0);
    let shade = 0.3 + 0.7 * ndl;
    let base = [0.42 + 0.25 * t, 0.38 + 0.22 * t, 0.33 + 0.18 * t];
    base.map(|b| (b * shade) as f32)
}

/// Grid nodes the terrain is drawn through: every `stride`-th one along an axis of `n`, and
/// the last.
fn strided(n: usize, stride: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).step_by(stride).collect();
    if n > 0 && v.last() != Some(&(n - 1)) {
        v.push(n - 1);
    }
    v
}

/// Draws the heightfield: two triangles per cell between valid nodes, through every
/// `stride`-th node of a DEM with more nodes than the frame has pixels (a 5,000 x 5,000 DEM
/// in a 1280 x 720 frame through every sixth: its cells would be smaller than a pixel),
/// shaded by the normal of the surface drawn. Each band of rows draws the triangles that
/// reach it, in the grid's order.
pub fn draw_terrain(frame: &mut Frame, cam: &Camera, dem: &Heightfield) {
    let (w, h) = (frame.width, frame.height);
    let nodes = dem.cols() as f64 * dem.rows() as f64;
    let stride = ((nodes / (w * h).max(1) as f64).sqrt().ceil() as usize).max(1);
    let (cs, rs) = (strided(dem.cols(), stride), strided(dem.rows(), stride));
    let (cols, rows) = (cs.len(), rs.len());
    let (lo, hi) = dem.min_max().unwrap_or((0.0, 1.0));
    let span = (hi - lo).max(1e-9);
    let normal = |c: usize, r: usize, x: f64, y: f64| {
        let fine = || dem.normal_at(x, y).unwrap_or([0.0, 0.0, 1.0]);
        if stride == 1 {
            return fine();
        }
        // Central differences over the drawn nodes around (c, r) (indices into cs, rs).
        let (ca, cb) = (cs[c.saturating_sub(1)], cs[(c + 1).min(cols - 1)]);
        let (ra, rb) = (rs[r.saturating_sub(1)], rs[(r + 1).min(rows - 1)]);
        let (cc, rr) = (cs[c], rs[r]);
        let (Some(za), Some(zb), Some(zn), Some(zs)) = (
            dem.get(ca, rr),
            dem.get(cb, rr),
            dem.get(cc, ra),
            dem.get(cc, rb),
        ) else {
            return fine();
        };
        let t = &dem.transform;
        let gx = (zb - za) / ((cb - ca).max(1) as f64 * t.cell_width);
        // Rows grow south.
        let gy = -(zs - zn) / ((rb - ra).max(1) as f64 * t.cell_height);
        let n = (gx * gx + gy * gy + 1.0).sqrt();
        [-gx / n, -gy / n, 1.0 / n]
    };
    let verts: Vec<Option<(Projected, [f32; 3])>> = (0..rows * cols)
        .into_par_iter()
        .map(|k| {
            let (c, r) = (k % cols, k / cols);
            let z = dem.get(cs[c], rs[r])?;
            let (x, y) = dem.node_xy(cs[c], rs[r]);
            cam.project([x, y, z])
                .map(|p| (p, terrain_colour(normal(c, r, x, y), (z - lo) / span)))
        })
        .collect();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let bands = h.div_ceil(BAND);
    if bands == 0 {
        return;
    }
    let mut in_band: Vec<Vec<u32>> = vec![Vec::new(); bands];
    for r in 0..rows.saturating_sub(1) {
        for c in 0..cols.saturating_sub(1) {
            let (a, b, d, e) = (
                r * cols + c,
                r * cols + c + 1,
                (r + 1) * cols + c,
                (r + 1) * cols + c + 1,
            );
            for t in [[a, b, d], [b, e, d]] {
                let (Some(p), Some(q), Some(s)) = (verts[t[0]], verts[t[1]], verts[t[2]]) else {
                    continue;
                };
                let (y_lo, y_hi) = (p.0.y.min(q.0.y).min(s.0.y), p.0.y.max(q.0.y).max(s.0.y));
                if !(y_hi >= 0.0 && y_lo < h as f64) {
                    continue;
                }
                let first = (y_lo.max(0.0) as usize) / BAND;
                let last = ((y_hi.ceil() as usize) / BAND).min(bands - 1);
                for band in &mut in_band[first..=last] {
                    band.push(tris.len() as u32);
                }
                tris.push(t.map(|k| k as u32));
            }
        }
    }
    frame.bands().for_each(|(y0, colour, depth)| {
        let y1 = (y0 + BAND).min(h);
        for &t in &in_band[y0 / BAND] {
            let v = tris[t as usize].map(|k| verts[k as usize]);
            if let [Some(a), Some(b), Some(c)] = v {
                fill_triangle([a, b, c], w, y0, y1, colour, depth);
            }
        }
    });
}

fn fill_triangle(
    v: [(Projected, [f32; 3]); 3],
    w: usize,
    y0: usize,
    y1: usize,
    colour: &mut [[f32; 3]],
    depth: &mut [f32],
) {
    let (p0, p1, p2) = (v[0].0, v[1].0, v[2].0);
    let miny = p0.y.min(p1.y).min(p2.y).floor().max(y0 as f64) as usize;
    let maxy = (p0.y.max(p1.y).max(p2.y).ceil() as i64).min(y1 as i64 - 1);
    if maxy < miny as i64 {
        return;
    }
    let minx = p0.x.min(p1.x).min(p2.x).floor().max(0.0) as usize;
    let maxx = (p0.x.max(p1.x).max(p2.x).ceil() as i64).min(w as i64 - 1);
    if maxx < minx as i64 {
        return;
    }
    let area = (p1.x - p0.x) * (p2.y - p0.y) - (p2.x - p0.x) * (p1.y - p0.y);
    if area.abs() < 1e-12 {
        return;
    }
    for py in miny..=maxy as usize {
        let sy = py as f64 + 0.5;
        for px in minx..=maxx as usize {
            let sx = px as f64 + 0.5;
            let w0 = ((p1.x - sx) * (p2.y - sy) - (p2.x - sx) * (p1.y - sy)) / area;
            let w1 = ((p2.x - sx) * (p0.y - sy) - (p0.x - sx) * (p2.y - sy)) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                continue;
            }
            let d = (w0 * p0.depth + w1 * p1.depth + w2 * p2.depth) as f32;
            let k = (py - y0) * w + px;
            if d < depth[k] {
                depth[k] = d;
                let c = [0, 1, 2]
                    .map(|i| w0 as f32 * v[0].1[i] + w1 as f32 * v[1].1[i] + w2 as f32 * v[2].1[i]);
                colour[k] = c;
            }
        }
    }
}

/// Draws particles (world positions in metres) as emissive disks of radius `radius_m`,
/// coloured by eq. 12. A disk sits at its sphere's front (depth - radius), so lava resting on
/// the terrain shows and lava behind a ridge does not.
pub fn draw_particles(
    frame: &mut Frame,
    cam: &Camera,
    pos: &[[f64; 3]],
    temp: &[f64],
    radius_m: f64,
    t_max: f64,
) {
    let disks: Vec<(Projected, f64, [f32; 3])> = pos
        .par_iter()
        .zip(temp.par_iter())
        .filter_map(|(p, &t)| {
            let q = cam.project(*p)?;
            Some((
                q,
                cam.radius_px(radius_m, q.depth).max(0.5),
                lava_colour(t, t_max),
            ))
        })
        .collect();
    let (w, h) = (frame.width, frame.height);
    frame.bands().for_each(|(y0, colour, depth)| {
        let y1 = (y0 + BAND).min(h);
        for (q, r, c) in &disks {
            let miny = (q.y - r).floor().max(y0 as f64) as i64;
            let maxy = ((q.y + r).ceil() as i64).min(y1 as i64 - 1);
            if maxy < miny {
                continue;
            }
            let minx = (q.x - r).floor().max(0.0) as i64;
            let maxx = ((q.x + r).ceil() as i64).min(w as i64 - 1);
            let d = (q.depth - radius_m) as f32;
            for py in miny..=maxy {
                for px in minx..=maxx {
                    let (dx, dy) = (px as f64 + 0.5 - q.x, py as f64 + 0.5 - q.y);
                    if dx * dx + dy * dy > r * r {
                        continue;
                    }
                    let k = (py as usize - y0) * w + px as usize;
                    if d < depth[k] {
                        depth[k] = d;
                        colour[k] = *c;
                    }
                }
            }
        }
    });
}
