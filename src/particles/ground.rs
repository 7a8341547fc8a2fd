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

    /// A plane of 0.1 m cells with every node up to 0.4 m up or down (a hash of its
    /// indices), under a lattice every 0.5 m: read by window means the ground sees the
    /// DEM's 5 x 5 means (by default its own heights), and its
    /// lattice points lie within 0.2 m of the plane (the DEM's own heights there stray by up
    /// to 0.4 m), on the same node hull; a DEM as coarse as the lattice is read as it is.
    #[test]
    fn bumps_finer_than_the_lattice_are_averaged() {
        let hash = |c: usize, r: usize| {
            let mut h = ((c as u64) << 32 | r as u64).wrapping_mul(0x9e3779b97f4a7c15);
            h = (h ^ (h >> 29)).wrapping_mul(0xbf58476d1ce4e5b9);
            h ^= h >> 32;
            (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (n, cell, base) = (400, 0.1, 50.0);
        let clean = synthetic::plane(n, cell, base).expect("dem");
        let rough = clean
            .raster_like(|c, r| (base + 0.4 * hash(c, r)) as f32)
            .expect("dem");
        assert!(
            GroundModel::new(rough.clone(), 1.0, 0.5)
                .smoothed()
                .is_none()
        );
        let mut g = GroundModel::new(rough.clone(), 1.0, 0.5).reading(GroundHeights::WindowMeans);
        assert!(g.smoothed().is_some());
        let (mut worst_ground, mut worst_dem, mut sum, mut count) = (0.0f64, 0.0f64, 0.0, 0);
        for j in 2..78 {
            for i in 2..78 {
                let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
                let z = g.surface(x, y).expect("on the DEM");
                worst_ground = worst_ground.max((z - base).abs());
                let (mx, my) = g.to_map(x, y);
                let point = rough.height_at(mx, my).expect("on the DEM");
                worst_dem = worst_dem.max((point - base).abs());
                sum += z - base;
                count += 1;
            }
        }
        eprintln!("ground within {worst_ground:.3} m of the plane, the DEM {worst_dem:.3} m");
        assert!(worst_ground < 0.2, "the ground strays {worst_ground:.3} m");
        assert!(
            worst_dem > 0.3,
            "the DEM strays {worst_dem:.3} m at the lattice points"
        );
        assert!((sum / count as f64).abs() < 0.01);
        // The lattice points themselves: the ground particles sit on the means too.
        let p = [20.0, 20.0, base + 0.5];
        g.ensure_tiles(std::iter::once(&p), 1.2);
        let mut found = 0;
        g.for_each_within(&p, 1.2, |d, _| {
            found += 1;
            assert!(
                (p[2] - d[2] - base).abs() < 0.2,
                "a ground particle at {}",
                p[2] - d[2]
            );
        });
        assert!(found > 10);
        // Where the ground is: the DEM's node hull, at any smoothing.
        for (x, y) in [(0.05, 0.05), (39.95, 39.95), (0.049, 20.0), (20.0, 39.951)] {
            let (mx, my) = g.to_map(x, y);
            assert_eq!(
                g.surface(x, y).is_some(),
                rough.height_at(mx, my).is_some(),
                "({x}, {y})"
            );
        }
        // Cells wider than half a lattice spacing: the DEM as it is.
        let means = GroundHeights::WindowMeans;
        let reads = |l: f64| GroundModel::new(clean.clone(), l, 0.5).reading(means);
        assert!(reads(0.39).smoothed().is_none());
        assert!(reads(0.4).smoothed().is_some());
        assert_eq!("window-means".parse(), Ok(means));
        assert_eq!(means.name().parse(), Ok(means));
        assert_eq!("points".parse(), Ok(GroundHeights::Points));
        assert!("means".parse::<GroundHeights>().is_err());
    }

    /// A DEM with no lava near costs its heightfield and an index of a few bytes per tile:
    /// here under 2 % of the DEM's own bytes (0.8 %; with the tiles inline in the index it
    /// was 28 %), and one tile built adds its 4 KiB of heights.
    #[test]
    fn a_large_dem_costs_its_heightfield_and_a_small_index() {
        let size = 2000;
        let mut g = GroundModel::new(synthetic::plane(size, 1.0, 0.0).expect("dem"), 1.0, 0.5);
        let dem_bytes = size * size * std::mem::size_of::<f32>();
        let empty = g.cache_bytes();
        assert!(
            empty * 50 < dem_bytes,
            "index {empty} B for a {dem_bytes} B DEM"
        );
        g.ensure_tiles(std::iter::once(&[10.0, 10.0, 0.5]), 0.2);
        assert_eq!(g.tiles_built(), 1);
        let one = g.cache_bytes() - empty;
        assert!((4096..4096 + 512).contains(&one), "one tile: {one} B");
    }

    /// The nearest ground particle within `r` of `p` (infinity if none), by a scan.
    fn nearest(g: &GroundModel, p: &[f64; 3], r: f64) -> f64 {
        let mut best = f64::INFINITY;
        g.for_each_within(p, r, |_, r2| best = best.min(r2.sqrt()));
        best
    }

    /// On flat ground the clear height is the surface plus the clearance, bit for bit (where
    /// emission always put new lava); on a 45-degree slope that height is inside the ground
    /// particles upslope, and the clear height lies just outside all of them.
    #[test]
    fn clear_height_keeps_new_lava_outside_the_ground_particles() {
        let clearance = 0.9;
        let mut flat = GroundModel::new(synthetic::plane(40, 1.0, 12.0).expect("dem"), 1.0, 0.5);
        for (x, y) in [(20.0, 20.0), (20.25, 19.7), (7.3, 30.1)] {
            let z0 = flat.surface(x, y).expect("inside") + clearance;
            assert_eq!(flat.clear_height(x, y, z0, clearance), z0, "({x}, {y})");
        }
        let mut steep = GroundModel::new(synthetic::incline(40, 1.0, 45.0).expect("dem"), 1.0, 0.5);
        for (x, y) in [(20.0, 20.0), (20.25, 19.7), (7.3, 30.1)] {
            let z0 = steep.surface(x, y).expect("inside") + clearance;
            steep.ensure_tiles(std::iter::once(&[x, y, z0]), 2.0);
            let before = nearest(&steep, &[x, y, z0], 2.0);
            assert!(before < 0.75, "({x}, {y}): {before} from the ground at z0");
            let z = steep.clear_height(x, y, z0, clearance);
            let after = nearest(&steep, &[x, y, z], 2.0);
            assert!(
                (clearance..clearance + 1e-3).contains(&after),
                "({x}, {y}): {after} from the ground at z = {z}"
            );
        }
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
        // The lattice indices and r^2 of what a query visits, and of a scan of the whole
        // lattice (r^2 summed in the same order, from the same f32 heights).
        let visit = |g: &GroundModel, q: &[f64; 3]| {
            let mut v = Vec::new();
            g.for_each_within(q, 1.5, |d, r2| {
                assert_eq!(r2, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                let l = [q[0] - d[0], q[1] - d[1], q[2] - d[2]];
                let s = g.surface(l[0], l[1]).expect("inside");
                assert!((l[2] - s).abs() < 1e-5, "ground particle on the surface");
                let h = g.spacing;
                let (i, j) = ((l[0] / h).round() as usize, (l[1] / h).round() as usize);
                assert!((l[0] - i as f64 * h).abs() < 1e-9, "on the lattice");
                v.push((j, i, r2.to_bits()));
            });
            v
        };
        let brute = |g: &GroundModel, q: &[f64; 3]| {
            let mut v = Vec::new();
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let (lx, ly) = (i as f64 * g.spacing, j as f64 * g.spacing);
                    let Some(lz) = g.surface(lx, ly) else {
                        continue;
                    };
                    let d = [q[0] - lx, q[1] - ly, q[2] - lz as f32 as f64];
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    if r2 < 1.5 * 1.5 {
                        v.push((j, i, r2.to_bits()));
                    }
                }
            }
            v
        };
        let near = visit(&g, &p);
        assert!(
            near.len() > 20,
            "0.5 above the incline: {} points",
            near.len()
        );
        assert_eq!(near, brute(&g, &p));
        // Far above the ground (a particle on top of a thick flow) the box is skipped.
        assert!(visit(&g, &[p[0], p[1], p[2] + 5.0]).is_empty());
        // Just within reach of a flat ground (1.49 above it, radius 1.5) the one lattice
        // point below is visited.
        let mut flat = GroundModel::new(synthetic::plane(100, 2.0, 10.0).expect("dem"), 2.0, 0.5);
        let low = [20.0, 30.0, 5.0 + 1.49];
        flat.ensure_tiles(std::iter::once(&low), 1.5);
        let hits = visit(&flat, &low);
        assert_eq!(hits.len(), 1);
        assert_eq!((hits[0].0, hits[0].1), (60, 40));
        let high = [p[0], p[1], p[2] - 0.5 + 1.4];
        let within = visit(&g, &high);
        assert!(!within.is_empty(), "some ground within reach");
        assert_eq!(
            within,
            brute(&g, &high),
            "the skip loses no point within the radius"
        );
        // Random points over the incline, at and above the surface: the points visited are
        // exactly those a scan of the whole lattice finds, with the same r^2.
        let mut unit = crate::particles::unit_stream(0x2545_f491_4f6c_dd1du64);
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
            // (Visited tile by tile, then row by row.)
            let mut near = visit(&g, &q);
            near.sort_unstable();
            assert_eq!(near, brute(&g, &q), "at {q:?}");
            found += near.len();
        }
        assert!(found > 300 * 5, "lattice points within reach: {found}");
        // A fine lattice (spacing 0.08: 38 columns in the box, past the stack buffer's 16).
        let mut fine = GroundModel::new(synthetic::incline(30, 2.0, 30.0).expect("dem"), 2.0, 0.08);
        for _ in 0..20 {
            let (x, y) = (5.0 + 20.0 * unit(), 5.0 + 20.0 * unit());
            let q = [x, y, fine.surface(x, y).expect("inside") + 1.6 * unit()];
            fine.ensure_tiles(std::iter::once(&q), 1.5);
            let mut near = visit(&fine, &q);
            near.sort_unstable();
            assert!(!near.is_empty());
            assert_eq!(near, brute(&fine, &q), "fine lattice at {q:?}");
        }
        // Model <-> map.
        let (mx, my) = g.to_map(1.0, 2.0);
        assert_eq!(g.from_map(mx, my), (1.0, 2.0));
    }
}
