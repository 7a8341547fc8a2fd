//! The ground: the terrain surface in model units, and the paper's virtual ground particles
//! (section 2.4) placed lazily on a lattice over it.
//!
//! Reads: a [`Heightfield`] (metres). Model units: one model length is `length_m` metres, and
//! model (x, y) = (map x - left edge, map y - bottom edge) / `length_m`. Ground particles sit
//! on the bilinear surface at the lattice points (i s, j s), s = `GroundParams::spacing`;
//! they are computed in tiles of 32 x 32 only where lava comes near ("model only what a scene
//! requires"), so a large DEM costs memory for the heightfield alone.
//!
//! [`GroundHeights::WindowMeans`] (`[model] ground_heights = "window-means"`; the default
//! is the DEM's own bilinear heights) reads a DEM with two or more cells to a lattice
//! spacing (a lidar grid under particles of metres) through its means over windows of about
//! a lattice spacing ([`crate::terrain::window_means`]): the ground particles and a
//! particle's surface are heights of that smoothed surface, not point samples of bumps
//! smaller than a particle (which alias: where a lattice point lands decides which bump the
//! lava feels), at the price of smoothing relief a lattice spacing or two across too. Where
//! the ground is, the DEM's own node hull and nodata decide either way; coarser DEMs are
//! read as they are.

use rayon::prelude::*;

use crate::particles::team::Team;
use crate::terrain::Heightfield;
use crate::terrain::window_means::window_means;

/// How the ground reads a DEM finer than its lattice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GroundHeights {
    /// The DEM's bilinear heights at the lattice points and under each particle.
    #[default]
    Points,
    /// The DEM's window means ([`smoothing_steps`]) where it has two or more cells to a
    /// lattice spacing, else its bilinear heights.
    WindowMeans,
}

impl GroundHeights {
    /// The scene's word for it.
    pub fn name(self) -> &'static str {
        match self {
            GroundHeights::Points => "points",
            GroundHeights::WindowMeans => "window-means",
        }
    }
}

impl std::str::FromStr for GroundHeights {
    type Err = ();
    fn from_str(s: &str) -> std::result::Result<Self, ()> {
        match s {
            "points" => Ok(GroundHeights::Points),
            "window-means" => Ok(GroundHeights::WindowMeans),
            _ => Err(()),
        }
    }
}

/// The window means' steps (columns, rows) for a lattice spacing of `spacing_m` metres over
/// `dem`: the whole cells in a spacing, along each axis; `None` where no axis has two.
pub fn smoothing_steps(dem: &Heightfield, spacing_m: f64) -> Option<(usize, usize)> {
    let t = &dem.transform;
    let steps = |cell: f64| ((spacing_m / cell) * (1.0 + 1e-9)).floor().max(1.0) as usize;
    let (kx, ky) = (steps(t.cell_width), steps(t.cell_height));
    (kx >= 2 || ky >= 2).then_some((kx, ky))
}

const TILE: usize = 32;
/// Lattice points per side of a block, the unit of the height skip in `for_each_within`.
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

/// One ground particle: its lattice indices (x = i s, y = j s) and height (model units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundPoint {
    pub i: u32,
    pub j: u32,
    pub z: f32,
}

/// The terrain as the particles see it.
pub struct GroundModel {
    dem: Heightfield,
    /// How the DEM is read ([`GroundModel::reading`]).
    heights: GroundHeights,
    /// With [`GroundHeights::WindowMeans`], the DEM's window means at the lattice's scale
    /// where the DEM has two or more cells to a lattice spacing; the heights the particles
    /// see.
    smoothed: Option<Heightfield>,
    length_m: f64,
    left: f64,
    bottom: f64,
    spacing: f64,
    nx: usize,
    ny: usize,
    tiles_x: usize,
    /// One slot per tile of the whole lattice, boxed: an empty slot is one pointer (8
    /// bytes), so a large DEM's index stays small beside the DEM itself (a `Tile` inline is
    /// 288 bytes: 107 MiB of slots for a 10,000 x 10,000 DEM at lattice spacing 0.5).
    tiles: Vec<Option<Box<Tile>>>,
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
            heights: GroundHeights::Points,
            smoothed: None,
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

    /// The ground reading the DEM by `heights` (a new model reads its bilinear heights).
    pub fn reading(mut self, heights: GroundHeights) -> Self {
        self.heights = heights;
        self.smoothed = match heights {
            GroundHeights::Points => None,
            GroundHeights::WindowMeans => smoothing_steps(&self.dem, self.length_m * self.spacing)
                .and_then(|(kx, ky)| window_means(&self.dem, kx, ky).ok()),
        };
        self.tiles.iter_mut().for_each(|t| *t = None);
        self
    }

    /// The DEM as read (what the deposit is fitted on and the outputs are written over).
    pub fn dem(&self) -> &Heightfield {
        &self.dem
    }

    /// The DEM's window means the particles see, where the DEM is finer than the lattice.
    pub fn smoothed(&self) -> Option<&Heightfield> {
        self.smoothed.as_ref()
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
        let z = self.dem.height_at(mx, my)?;
        let z = match &self.smoothed {
            Some(s) => s.height_at(mx, my).unwrap_or(z),
            None => z,
        };
        Some(z / self.length_m)
    }

    /// Upward unit normal under a model point (of the surface [`GroundModel::surface`] gives).
    pub fn normal(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        let (mx, my) = self.to_map(x, y);
        let n = self.dem.normal_at(mx, my)?;
        match &self.smoothed {
            Some(s) => Some(s.normal_at(mx, my).unwrap_or(n)),
            None => Some(n),
        }
    }

    /// The lattice indices in `lo..=hi` (one axis, model units), clamped to `0..n`; `None`
    /// when empty or not finite. Ceil and floor by truncation of values clamped to
    /// `0..=n - 1` (`f64::floor` is a libm call on baseline x86-64, and this runs per
    /// particle per step), through `i64`: a conversion between `f64` and `usize` takes a
    /// dozen instructions there, one with `i64` one.
    #[inline]
    fn lattice_range(&self, lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
        let (lo, hi) = (lo / self.spacing, hi / self.spacing);
        let last = n.checked_sub(1)? as i64 as f64;
        if !(hi >= 0.0 && lo <= hi && lo <= last) {
            return None;
        }
        let lo = lo.max(0.0);
        let t = lo as i64;
        let a = t + ((t as f64) < lo) as i64;
        let b = hi.min(last) as i64;
        (a <= b).then_some((a as usize, b as usize))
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
        let built: Vec<(usize, Box<Tile>)> = missing
            .par_iter()
            .map(|&t| (t, Box::new(self.build_tile(t))))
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

    /// The lowest height z >= `z0` (model units) at which no ground particle lies within
    /// `clearance` of (x, y, z): where new lava can start outside the ground's repulsive
    /// core. Above a lattice point on flat ground that is `z0` itself when `z0` is the
    /// surface plus `clearance`; on a slope steeper than about 17 degrees the lattice points
    /// upslope are nearer than the one below, and a particle placed `clearance` above the
    /// surface would start inside them and be shot out. Builds the tiles it needs.
    pub fn clear_height(&mut self, x: f64, y: f64, z0: f64, clearance: f64) -> f64 {
        let c2 = clearance * clearance;
        let mut z = z0;
        // Each pass lifts z above every point it found; a lift can bring in higher points
        // only, so this settles in a pass or two (the cap is a guard).
        for _ in 0..16 {
            let p = [x, y, z];
            self.ensure_tiles(std::iter::once(&p), clearance);
            let mut need = z;
            self.for_each_within(&p, clearance, |d, _| {
                let top = (z - d[2]) + (c2 - (d[0] * d[0] + d[1] * d[1])).max(0.0).sqrt();
                need = need.max(top);
            });
            // The lattice heights are f32: a point `clearance` straight below z may round
            // a little nearer; that is not a point to clear.
            let tolerance = 1e-6 * (1.0 + z.abs());
            if need <= z + tolerance {
                break;
            }
            z = need + tolerance;
        }
        z
    }

    /// Drops every cached tile (after the DEM changed).
    pub fn replace_dem(&mut self, dem: Heightfield) {
        *self = GroundModel::new(dem, self.length_m, self.spacing).reading(self.heights);
    }

    /// Calls `f(d, r2)` for every ground particle q within `radius` of `p` (r2 = |d|^2 <
    /// radius^2, d = p - q, summed as (dx^2 + dy^2) + dz^2), tile by tile, row by row.
    /// Tiles must have been ensured. The part of the box in a tile is skipped when every
    /// lattice block it overlaps lies more than `radius` below `p` (with a margin far above
    /// rounding), so that skipping changes no result. The x offsets and their squares are
    /// computed once per column of the box, the y ones once per row.
    #[inline]
    pub fn for_each_within(&self, p: &[f64; 3], radius: f64, mut f: impl FnMut([f64; 3], f64)) {
        self.visit_within(p, radius, |_, d, r2| f(d, r2));
    }

    /// [`GroundModel::for_each_within`] with each point as well: `f(q, d, r2)`.
    #[inline(always)]
    fn visit_within(
        &self,
        p: &[f64; 3],
        radius: f64,
        mut f: impl FnMut(GroundPoint, [f64; 3], f64),
    ) {
        let floor = p[2] - radius - 1e-9 * (1.0 + p[2].abs() + radius);
        let Some(((i0, i1), (j0, j1))) = self.lattice_box(p, radius) else {
            return;
        };
        let r2max = radius * radius;
        // Column offsets of the box: on the stack for any box of up to 16 columns (7 at the
        // paper's R = 1.5 and spacing 0.5; 64 were zeroed by a `memset` call per particle),
        // filled when the first tile is not skipped: most particles of a thick flow skip.
        let width = i1 - i0 + 1;
        let mut stack = [[0.0f64; 2]; 16];
        let mut heap = Vec::new();
        let cols: &mut [[f64; 2]] = if width <= stack.len() {
            &mut stack[..width]
        } else {
            heap.resize(width, [0.0; 2]);
            &mut heap
        };
        let mut filled = false;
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
                if !filled {
                    for (k, c) in cols.iter_mut().enumerate() {
                        let dx = p[0] - (i0 + k) as i64 as f64 * self.spacing;
                        *c = [dx, dx * dx];
                    }
                    filled = true;
                }
                let row_cols = &cols[a0 - i0..=a1 - i0];
                for j in b0..=b1 {
                    let dy = p[1] - j as i64 as f64 * self.spacing;
                    let dy2 = dy * dy;
                    let start = (j - tj * TILE) * TILE + (a0 - ti * TILE);
                    let heights = &tile.h[start..start + row_cols.len()];
                    for (k, (&[dx, dx2], &z)) in row_cols.iter().zip(heights).enumerate() {
                        // A nodata point (NaN height) fails the test.
                        let dz = p[2] - z as f64;
                        let r2 = dx2 + dy2 + dz * dz;
                        if r2 < r2max {
                            // (Indices below u32::MAX: `points_within` checks the lattice.)
                            let q = GroundPoint {
                                i: (a0 + k) as u32,
                                j: j as u32,
                                z,
                            };
                            f(q, [dx, dy, dz], r2);
                        }
                    }
                }
            }
        }
    }

    /// Appends the lattice points of the ground particles within `radius` of `p`, in the
    /// order [`GroundModel::for_each_within`] visits them (tile by tile, row by row): what a
    /// [`GroundLists`](crate::particles::ground_lists::GroundLists) entry holds. Tiles must
    /// have been ensured.
    /// False (and `out` as it was) where the lattice's indices do not fit a `u32`.
    pub fn points_within(&self, p: &[f64; 3], radius: f64, out: &mut Vec<GroundPoint>) -> bool {
        if self.nx > u32::MAX as usize || self.ny > u32::MAX as usize {
            return false;
        }
        self.visit_within(p, radius, |q, _, _| out.push(q));
        true
    }

    /// The offset `p - q` of lattice point `q` and its square, with the bits of
    /// [`GroundModel::for_each_within`]'s.
    #[inline]
    pub fn offset(&self, p: &[f64; 3], q: &GroundPoint) -> ([f64; 3], f64) {
        let dx = p[0] - q.i as i64 as f64 * self.spacing;
        let dy = p[1] - q.j as i64 as f64 * self.spacing;
        let dz = p[2] - q.z as f64;
        ([dx, dy, dz], dx * dx + dy * dy + dz * dz)
    }

    /// The lattice spacing s of the ground particles (model lengths): point (i, j) lies at
    /// x = i s, y = j s.
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// Whether every lattice index fits an `i32` (below 2^31 points per side).
    pub fn indices_fit_i32(&self) -> bool {
        self.nx <= i32::MAX as usize && self.ny <= i32::MAX as usize
    }

    /// Number of tiles built so far (for "only what the scene needs" checks).
    pub fn tiles_built(&self) -> usize {
        self.tiles.iter().filter(|t| t.is_some()).count()
    }

    /// Bytes held besides the DEM: the tile index and the tiles built so far.
    pub fn cache_bytes(&self) -> usize {
        let tile = std::mem::size_of::<Tile>() + TILE * TILE * std::mem::size_of::<f32>();
        self.tiles.capacity() * std::mem::size_of::<Option<Box<Tile>>>() + self.tiles_built() * tile
    }
}

#[cfg(test)]
mod tests;
