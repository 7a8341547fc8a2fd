//! The ground: the terrain surface in model units, and the paper's virtual ground particles
//! (section 2.4) placed lazily on a lattice over it.
//!
//! Reads: a [`Heightfield`] (metres). Model units: one model length is `length_m` metres, and
//! model (x, y) = (map x - left edge, map y - bottom edge) / `length_m`. Ground particles sit
//! on the bilinear surface at the lattice points (i s, j s), s = `GroundParams::spacing`;
//! they are computed in tiles of 32 x 32 only where lava comes near ("model only what a scene
//! requires"), so a large DEM costs memory for the heightfield alone.

use rayon::prelude::*;

use crate::particles::team::Team;
use crate::terrain::Heightfield;

const TILE: usize = 32;
/// Lattice points per side of a block, the unit of the height skip in `for_each_near`.
const BLOCK: usize = 4;
const BLOCKS: usize = TILE / BLOCK;

struct Tile {
    /// Lattice heights (model units), NaN where the DEM has no data.
    h: Vec<f32>,
    /// Highest lattice point of the tile.
    max: f32,
    /// Highest lattice point of each BLOCK x BLOCK block (-inf where all are nodata), so
    /// that a particle far above the ground (most of a thick flow) skips its lattice box in
    /// a few comparisons.
    block_max: [f32; BLOCKS * BLOCKS],
}

/// The terrain as the particles see it.
pub struct GroundModel {
    dem: Heightfield,
    length_m: f64,
    left: f64,
    bottom: f64,
    spacing: f64,
    nx: usize,
    ny: usize,
    tiles_x: usize,
    tiles: Vec<Option<Tile>>,
    /// Highest valid elevation, model units.
    top: f64,
}

impl GroundModel {
    /// The ground of `dem` for particles of `length_m` metres per model length, with ground
    /// particles every `spacing` model lengths.
    pub fn new(dem: Heightfield, length_m: f64, spacing: f64) -> Self {
        let (left, bottom, right, top_edge) = dem.bounds();
        let nx = ((right - left) / length_m / spacing).floor() as usize + 1;
        let ny = ((top_edge - bottom) / length_m / spacing).floor() as usize + 1;
        let tiles_x = nx.div_ceil(TILE);
        let tiles_y = ny.div_ceil(TILE);
        let top = dem.min_max().map_or(0.0, |m| m.1) / length_m;
        GroundModel {
            dem,
            length_m,
            left,
            bottom,
            spacing,
            nx,
            ny,
            tiles_x,
            tiles: (0..tiles_x * tiles_y).map(|_| None).collect(),
            top,
        }
    }

    pub fn dem(&self) -> &Heightfield {
        &self.dem
    }

    /// Metres per model length.
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Highest terrain point, model units.
    pub fn top(&self) -> f64 {
        self.top
    }

    /// Map coordinates of a model point.
    pub fn to_map(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.left + x * self.length_m,
            self.bottom + y * self.length_m,
        )
    }

    /// Model coordinates of a map point.
    pub fn from_map(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.left) / self.length_m,
            (y - self.bottom) / self.length_m,
        )
    }

    /// Surface height (model units) under a model point; `None` off the DEM or at nodata.
    pub fn surface(&self, x: f64, y: f64) -> Option<f64> {
        let (mx, my) = self.to_map(x, y);
        self.dem.height_at(mx, my).map(|z| z / self.length_m)
    }

    /// Upward unit normal under a model point.
    pub fn normal(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        let (mx, my) = self.to_map(x, y);
        self.dem.normal_at(mx, my)
    }

    /// The lattice indices in `lo..=hi` (one axis, model units), clamped to `0..n`; `None`
    /// when empty or not finite. Ceil and floor by truncation (for non-negative values):
    /// `f64::floor` is a libm call on baseline x86-64, and this runs per particle per step.
    #[inline]
    fn lattice_range(&self, lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
        let (lo, hi) = (lo / self.spacing, hi / self.spacing);
        if !(hi >= 0.0 && lo <= hi && n > 0 && lo <= (n - 1) as f64) {
            return None;
        }
        let a = if lo > 0.0 {
            let t = lo as usize;
            t + ((t as f64) < lo) as usize
        } else {
            0
        };
        let b = (hi as usize).min(n - 1);
        (a <= b).then_some((a, b))
    }

    /// The lattice index ranges (i, then j) of the box `p +- radius` in x and y, clamped to
    /// the lattice; None where it holds no lattice point.
    fn lattice_box(&self, p: &[f64; 3], radius: f64) -> Option<((usize, usize), (usize, usize))> {
        Some((
            self.lattice_range(p[0] - radius, p[0] + radius, self.nx)?,
            self.lattice_range(p[1] - radius, p[1] + radius, self.ny)?,
        ))
    }

    /// Makes sure the tiles that lattice points within `radius` of `points` need exist.
    /// Serial bookkeeping, parallel filling; tiles are pure functions of the DEM.
    pub fn ensure_tiles<'a>(&mut self, points: impl Iterator<Item = &'a [f64; 3]>, radius: f64) {
        let mut missing = Vec::new();
        for p in points {
            self.add_missing(p, radius, &mut missing);
        }
        self.build_tiles(&missing);
    }

    /// [`GroundModel::ensure_tiles`] for the points `pos[i]` with `which(i)`, looked up on
    /// `team` (a rebuild passes every fluid particle).
    pub fn ensure_tiles_on(
        &mut self,
        pos: &[[f64; 3]],
        which: impl Fn(usize) -> bool + Sync,
        radius: f64,
        team: &Team,
    ) {
        let c = crate::particles::stepper::LIGHT_CHUNK;
        let found = team.map(pos.len().div_ceil(c), |k| {
            let mut missing = Vec::new();
            for i in k * c..((k + 1) * c).min(pos.len()) {
                if which(i) {
                    self.add_missing(&pos[i], radius, &mut missing);
                }
            }
            missing
        });
        let mut missing: Vec<usize> = found.concat();
        missing.sort_unstable();
        missing.dedup();
        self.build_tiles(&missing);
    }

    /// Adds to `missing` the tiles not built yet that lattice points within `radius` of `p`
    /// lie in.
    #[inline]
    fn add_missing(&self, p: &[f64; 3], radius: f64, missing: &mut Vec<usize>) {
        let Some(((i0, i1), (j0, j1))) = self.lattice_box(p, radius) else {
            return;
        };
        for tj in j0 / TILE..=j1 / TILE {
            for ti in i0 / TILE..=i1 / TILE {
                let t = tj * self.tiles_x + ti;
                if self.tiles[t].is_none() && !missing.contains(&t) {
                    missing.push(t);
                }
            }
        }
    }

    fn build_tiles(&mut self, missing: &[usize]) {
        if missing.is_empty() {
            return;
        }
        let built: Vec<(usize, Tile)> = missing
            .par_iter()
            .map(|&t| (t, self.build_tile(t)))
            .collect();
        for (t, tile) in built {
            self.tiles[t] = Some(tile);
        }
    }

    fn build_tile(&self, t: usize) -> Tile {
        let (ti, tj) = (t % self.tiles_x, t / self.tiles_x);
        let mut h = vec![f32::NAN; TILE * TILE];
        let mut max = f32::NEG_INFINITY;
        let mut block_max = [f32::NEG_INFINITY; BLOCKS * BLOCKS];
        for b in 0..TILE {
            for a in 0..TILE {
                let (i, j) = (ti * TILE + a, tj * TILE + b);
                if i >= self.nx || j >= self.ny {
                    continue;
                }
                if let Some(z) = self.surface(i as f64 * self.spacing, j as f64 * self.spacing) {
                    h[b * TILE + a] = z as f32;
                    max = max.max(z as f32);
                    let k = (b / BLOCK) * BLOCKS + a / BLOCK;
                    block_max[k] = block_max[k].max(z as f32);
                }
            }
        }
        Tile { h, max, block_max }
    }

    /// Drops every cached tile (after the DEM changed).
    pub fn replace_dem(&mut self, dem: Heightfield) {
        *self = GroundModel::new(dem, self.length_m, self.spacing);
    }

    /// Calls `f(ground particle position)` for every ground particle within `radius` of
    /// `p` (3-D distance test left to the caller; this visits the lattice box, in rows, and
    /// may visit points farther than `radius`). Tiles must have been ensured. The part of the
    /// box in a tile is skipped when every lattice block it overlaps lies more than `radius`
    /// below `p` (with a margin far above rounding), so that skipping changes no result.
    #[inline]
    pub fn for_each_near(&self, p: &[f64; 3], radius: f64, mut f: impl FnMut([f64; 3])) {
        let floor = p[2] - radius - 1e-9 * (1.0 + p[2].abs() + radius);
        let Some(((i0, i1), (j0, j1))) = self.lattice_box(p, radius) else {
            return;
        };
        for tj in j0 / TILE..=j1 / TILE {
            for ti in i0 / TILE..=i1 / TILE {
                let Some(tile) = &self.tiles[tj * self.tiles_x + ti] else {
                    continue;
                };
                if (tile.max as f64) < floor {
                    continue;
                }
                let (a0, a1) = (i0.max(ti * TILE), i1.min(ti * TILE + TILE - 1));
                let (b0, b1) = (j0.max(tj * TILE), j1.min(tj * TILE + TILE - 1));
                let (ba, bb) = ((a0 - ti * TILE) / BLOCK, (a1 - ti * TILE) / BLOCK);
                let (ca, cb) = ((b0 - tj * TILE) / BLOCK, (b1 - tj * TILE) / BLOCK);
                let all_below = (ca..=cb).all(|c| {
                    tile.block_max[c * BLOCKS + ba..=c * BLOCKS + bb]
                        .iter()
                        .all(|&m| (m as f64) < floor)
                });
                if all_below {
                    continue;
                }
                for j in b0..=b1 {
                    for i in a0..=a1 {
                        let z = tile.h[(j - tj * TILE) * TILE + (i - ti * TILE)];
                        if !z.is_nan() {
                            f([i as f64 * self.spacing, j as f64 * self.spacing, z as f64]);
                        }
                    }
                }
            }
        }
    }

    /// Number of tiles built so far (for "only what the scene needs" checks).
    pub fn tiles_built(&self) -> usize {
        self.tiles.iter().filter(|t| t.is_some()).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::synthetic;

    /// The truncating lattice range agrees with ceil / floor, and refuses what is empty or
    /// not finite (a NaN position once made it the whole lattice).
    #[test]
    fn lattice_range_is_ceil_to_floor_clamped() {
        let g = GroundModel::new(synthetic::plane(20, 1.0, 0.0).expect("dem"), 1.0, 0.5);
        let n = 40;
        let mut x = -3.0f64;
        while x < 25.0 {
            for w in [0.0, 0.2, 0.5, 1.5, 3.0] {
                let (lo, hi) = (x, x + w);
                let a = (lo / 0.5).ceil().max(0.0);
                let b = (hi / 0.5).floor().min(n as f64 - 1.0);
                let want = (a <= b).then_some((a as usize, b as usize));
                assert_eq!(g.lattice_range(lo, hi, n), want, "{lo}..{hi}");
            }
            x += 0.05;
        }
        assert_eq!(g.lattice_range(f64::NAN, 1.0, n), None);
        assert_eq!(g.lattice_range(0.0, f64::NAN, n), None);
        assert_eq!(g.lattice_range(1e300, 1e301, n), None);
        assert_eq!(g.lattice_range(-1e301, 1e301, n), Some((0, n - 1)));
    }

    #[test]
    fn lattice_sits_on_the_surface_and_is_lazy() {
        let dem = synthetic::incline(100, 2.0, 30.0).expect("dem");
        let mut g = GroundModel::new(dem, 2.0, 0.5);
        assert_eq!(g.tiles_built(), 0);
        let p = [20.0, 30.0, g.surface(20.0, 30.0).expect("inside") + 0.5];
        g.ensure_tiles(std::iter::once(&p), 1.5);
        assert!(
            g.tiles_built() <= 4,
            "only tiles near the particle: {}",
            g.tiles_built()
        );
        let mut n = 0;
        g.for_each_near(&p, 1.5, |q| {
            let s = g.surface(q[0], q[1]).expect("inside");
            assert!((q[2] - s).abs() < 1e-5, "ground particle on the surface");
            assert!((q[0] - p[0]).abs() <= 1.5 && (q[1] - p[1]).abs() <= 1.5);
            n += 1;
        });
        assert_eq!(n, 7 * 7, "a 3 x 3 box at spacing 0.5 holds 7 x 7 points");
        // Far above the ground (a particle on top of a thick flow) the box is skipped; just
        // within reach, every lattice point within the radius is still visited.
        let mut far = 0;
        g.for_each_near(&[p[0], p[1], p[2] + 5.0], 1.5, |_| far += 1);
        assert_eq!(far, 0);
        // Just within reach of a flat ground (1.49 above it, radius 1.5) the one lattice
        // point below is visited, and on the 30-degree incline every point within reach.
        let mut flat = GroundModel::new(synthetic::plane(100, 2.0, 10.0).expect("dem"), 2.0, 0.5);
        let low = [20.0, 30.0, 5.0 + 1.49];
        flat.ensure_tiles(std::iter::once(&low), 1.5);
        let mut hits = Vec::new();
        flat.for_each_near(&low, 1.5, |q| {
            if (0..3).map(|k| (q[k] - low[k]).powi(2)).sum::<f64>() < 1.5 * 1.5 {
                hits.push(q);
            }
        });
        assert_eq!(hits, vec![[20.0, 30.0, 5.0]]);
        let high = [p[0], p[1], p[2] - 0.5 + 1.4];
        let mut within = 0;
        g.for_each_near(&high, 1.5, |q| {
            within += ((0..3).map(|k| (q[k] - high[k]).powi(2)).sum::<f64>() < 1.5 * 1.5) as usize;
        });
        let mut brute = 0;
        for j in 0..g.ny {
            for i in 0..g.nx {
                let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
                let Some(z) = g.surface(x, y) else { continue };
                let z = z as f32 as f64;
                let d2 = (x - high[0]).powi(2) + (y - high[1]).powi(2) + (z - high[2]).powi(2);
                brute += (d2 < 1.5 * 1.5) as usize;
            }
        }
        assert!(brute > 0, "some ground within reach");
        assert_eq!(within, brute, "the skip loses no point within the radius");
        // Random points over the incline, at and above the surface: the points visited that
        // lie within the radius (the caller's test) are exactly those a scan of the whole
        // lattice finds.
        let mut unit = crate::particles::unit_stream(0x2545_f491_4f6c_dd1du64);
        let r2 = 1.5 * 1.5;
        let d2 = |a: &[f64; 3], b: &[f64; 3]| {
            let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        };
        let mut found = 0;
        for k in 0..300 {
            let (x, y) = (5.0 + 40.0 * unit(), 5.0 + 40.0 * unit());
            // Every tenth on a lattice point, where points sit at exactly the radius.
            let (x, y) = if k % 10 == 0 {
                ((x * 2.0).round() / 2.0, (y * 2.0).round() / 2.0)
            } else {
                (x, y)
            };
            let q = [x, y, g.surface(x, y).expect("inside") + 1.6 * unit()];
            g.ensure_tiles(std::iter::once(&q), 1.5);
            let mut near = Vec::new();
            g.for_each_near(&q, 1.5, |l| {
                if d2(&l, &q) < r2 {
                    near.push(l);
                }
            });
            let mut brute = Vec::new();
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let (lx, ly) = (i as f64 * 0.5, j as f64 * 0.5);
                    let Some(lz) = g.surface(lx, ly) else {
                        continue;
                    };
                    let l = [lx, ly, lz as f32 as f64];
                    if d2(&l, &q) < r2 {
                        brute.push(l);
                    }
                }
            }
            let key = |l: &[f64; 3]| (l[1].to_bits(), l[0].to_bits());
            near.sort_by_key(key);
            brute.sort_by_key(key);
            assert_eq!(near, brute, "at {q:?}");
            found += near.len();
        }
        assert!(found > 300 * 5, "lattice points within reach: {found}");
        // Model <-> map.
        let (mx, my) = g.to_map(1.0, 2.0);
        assert_eq!(g.from_map(mx, my), (1.0, 2.0));
    }
}
