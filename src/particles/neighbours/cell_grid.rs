//! The cell grid: a uniform grid of cells at least `R` wide over the particles' bounding
//! box, built by a counting sort (the order it returns puts the particles into cell order),
//! and the scans of the 27 cells around a point.

use crate::particles::team::Team;

/// Particles per task of the parallel parts of [`CellGrid::build_on`].
const KEY_CHUNK: usize = 8192;

/// A uniform grid of cells at least `R` wide over the particles.
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// `start[c]..start[c + 1]` are the (sorted) particles of cell c.
    pub(super) start: Vec<u32>,
}

impl CellGrid {
    /// Builds the grid for `pos` with cells of at least `radius`, and returns the order that
    /// sorts the particles by cell (stable: equal cells keep their order).
    pub fn build(pos: &[[f64; 3]], radius: f64) -> (CellGrid, Vec<u32>) {
        CellGrid::build_on(pos, radius, &Team::new(1))
    }

    /// [`CellGrid::build`] with the bounding box and the cell keys computed on `team` (the
    /// same grid and order for any thread count: minima, maxima and keys are exact).
    pub fn build_on(pos: &[[f64; 3]], radius: f64, team: &Team) -> (CellGrid, Vec<u32>) {
        let n = pos.len();
        if n == 0 {
            return (CellGrid::default(), Vec::new());
        }
        let chunks: Vec<&[[f64; 3]]> = pos.chunks(KEY_CHUNK).collect();
        let boxes = team.map(chunks.len(), |c| {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for p in chunks[c] {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            (lo, hi)
        });
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for (l, h) in boxes {
            for k in 0..3 {
                lo[k] = lo[k].min(l[k]);
                hi[k] = hi[k].max(h[k]);
            }
        }
        // Grow the cells when the box would need far more cells than particles.
        let budget = 4 * n + 65_536;
        let mut cell = radius;
        let dims = loop {
            let d =
                [0, 1, 2].map(|k| (((hi[k] - lo[k]) / cell).floor() as usize).saturating_add(1));
            if d[0].saturating_mul(d[1]).saturating_mul(d[2]) <= budget {
                break d;
            }
            cell *= 2.0;
        };
        let mut grid = CellGrid {
            origin: lo,
            cell,
            dims,
            start: Vec::new(),
        };
        let mut keys = vec![0u32; n];
        let tasks: Vec<&mut [u32]> = keys.chunks_mut(KEY_CHUNK).collect();
        team.map_items(tasks, |c, out| {
            for (o, p) in out.iter_mut().zip(chunks[c]) {
                *o = grid.key(p) as u32;
            }
        });
        // A counting sort: counts per cell, their running sums (the end of each cell), then
        // the particles placed from the last one down, each cell's end moving to its start.
        let cells = dims[0] * dims[1] * dims[2];
        let mut start = vec![0u32; cells + 1];
        for &k in &keys {
            start[k as usize] += 1;
        }
        for c in 1..cells {
            start[c] += start[c - 1];
        }
        start[cells] = n as u32;
        let mut order = vec![0u32; n];
        for (i, &k) in keys.iter().enumerate().rev() {
            let s = &mut start[k as usize];
            *s -= 1;
            order[*s as usize] = i as u32;
        }
        grid.start = start;
        (grid, order)
    }

    #[inline]
    fn coords(&self, p: &[f64; 3]) -> [usize; 3] {
        // Truncation is floor here: negative values are clamped to 0 first (and the cast
        // inlines, where `floor` is a libm call on baseline x86-64; through i64, one
        // instruction there, where the cast to usize takes a dozen).
        let axis = |k: usize| {
            let c = (p[k] - self.origin[k]) / self.cell;
            (c.max(0.0) as i64 as usize).min(self.dims[k] - 1)
        };
        [axis(0), axis(1), axis(2)]
    }

    /// The grid of the particles `keep` flags (`keep[i]` for every particle in the grid's
    /// order), in the same order: each cell's range only shifts.
    pub(super) fn retain(&mut self, keep: &[bool]) {
        let mut kept_before = Vec::with_capacity(keep.len() + 1);
        let mut k = 0u32;
        kept_before.push(0);
        for &kept in keep {
            k += kept as u32;
            kept_before.push(k);
        }
        for s in &mut self.start {
            *s = kept_before[*s as usize];
        }
    }

    fn key(&self, p: &[f64; 3]) -> usize {
        let c = self.coords(p);
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Calls `f(j)` for every particle index j in the cells that overlap the box
    /// `lo..=hi` (x, y only; all heights).
    pub fn for_each_in_box(&self, lo: [f64; 2], hi: [f64; 2], mut f: impl FnMut(usize)) {
        if self.start.is_empty() {
            return;
        }
        let a = self.coords(&[lo[0], lo[1], self.origin[2]]);
        let b = self.coords(&[hi[0], hi[1], self.origin[2]]);
        for z in 0..self.dims[2] {
            for y in a[1]..=b[1] {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let s = self.start[row + a[0]] as usize;
                let e = self.start[row + b[0] + 1] as usize;
                for j in s..e {
                    f(j);
                }
            }
        }
    }

    /// Calls `f(j)` for every particle index j (in sorted order) in the 27 cells around `p`.
    /// Indices refer to the particle arrays *after* they were permuted by `build`'s order.
    #[inline]
    pub fn for_each_near(&self, p: &[f64; 3], mut f: impl FnMut(usize)) {
        self.for_each_row_near(p, |row| row.for_each(&mut f));
    }

    /// Calls `f(js)` for the 9 rows of 3 cells around `p`: each row's particles are one
    /// index range (cells are numbered along x).
    #[inline]
    pub fn for_each_row_near(&self, p: &[f64; 3], mut f: impl FnMut(std::ops::Range<usize>)) {
        if self.start.is_empty() {
            return;
        }
        let c = self.coords(p);
        let range = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        let (x0, x1) = (c[0].saturating_sub(1), (c[0] + 1).min(self.dims[0] - 1));
        for z in range(2) {
            for y in range(1) {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let s = self.start[row + x0] as usize;
                let e = self.start[row + x1 + 1] as usize;
                if s < e {
                    f(s..e);
                }
            }
        }
    }
}

impl CellGrid {
    /// [`CellGrid::for_each_row_near`] without the rows whose y-z band lies farther than
    /// `reach` from `p` (a corner row often does: about one row in ten), and each row without
    /// its end cells where they lie farther than `reach`: what is left holds every particle
    /// within `reach` of `p`, in the same order. `reach` must not exceed the cell size.
    #[inline(always)]
    pub fn for_each_row_within(
        &self,
        p: &[f64; 3],
        reach: f64,
        mut f: impl FnMut(std::ops::Range<usize>),
    ) {
        if self.start.is_empty() {
            return;
        }
        let c = self.coords(p);
        // A lower bound of the distance from p to the band of cells `k` along an axis (0
        // for p's own cell, also where p lies outside the grid and was clamped to it).
        let gap = |axis: usize, k: usize| -> f64 {
            let lo = self.origin[axis] + k as i64 as f64 * self.cell;
            let hi = lo + self.cell;
            if k < c[axis] {
                (p[axis] - hi).max(0.0)
            } else if k > c[axis] {
                (lo - p[axis]).max(0.0)
            } else {
                0.0
            }
        };
        // A margin far above the rounding of the coordinates: skipping is exact.
        let limit = reach * reach * (1.0 + 1e-9) + 1e-12;
        let range = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        let (x0, x1) = (c[0].saturating_sub(1), (c[0] + 1).min(self.dims[0] - 1));
        let (gx0, gx1) = (gap(0, x0), gap(0, x1));
        let (gx0, gx1) = (gx0 * gx0, gx1 * gx1);
        for z in range(2) {
            let gz = gap(2, z);
            for y in range(1) {
                let gy = gap(1, y);
                let band = gy * gy + gz * gz;
                if band > limit {
                    continue;
                }
                // The row's end cells only where the sphere reaches into them.
                let x0 = x0 + (gx0 + band > limit) as usize;
                let x1 = x1 - (gx1 + band > limit) as usize;
                let row = self.dims[0] * (y + self.dims[1] * z);
                let s = self.start[row + x0] as usize;
                let e = self.start[row + x1 + 1] as usize;
                if s < e {
                    f(s..e);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The counting sort on a team gives the serial grid and order, and that order is a
    /// stable sort by cell: over several tasks' worth of points, many per cell, some at the
    /// same place.
    #[test]
    fn the_sort_is_stable_by_cell_and_the_same_on_any_team() {
        let mut unit = crate::particles::unit_stream(0x9e37_79b9_7f4a_7c15u64);
        let mut pos: Vec<[f64; 3]> = (0..3 * KEY_CHUNK + 77)
            .map(|_| [unit() * 40.0 - 7.0, unit() * 25.0 + 1000.0, unit() * 6.0])
            .collect();
        for k in 0..50 {
            pos[7 * k + 3] = pos[11 * k];
        }
        let (a, order) = CellGrid::build(&pos, 1.5);
        let (b, order_b) = CellGrid::build_on(&pos, 1.5, &Team::new(2));
        assert_eq!(order, order_b);
        assert_eq!((a.origin, a.cell, a.dims), (b.origin, b.cell, b.dims));
        assert_eq!(a.start, b.start);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert!(seen.iter().enumerate().all(|(k, &i)| i as usize == k));
        let cells = a.dims.iter().product::<usize>();
        assert_eq!(a.start.len(), cells + 1);
        assert_eq!(a.start[cells] as usize, pos.len());
        for c in 0..cells {
            for &i in &order[a.start[c] as usize..a.start[c + 1] as usize] {
                assert_eq!(a.key(&pos[i as usize]), c);
            }
        }
        for w in order.windows(2) {
            let (ka, kb) = (a.key(&pos[w[0] as usize]), a.key(&pos[w[1] as usize]));
            assert!(ka < kb || (ka == kb && w[0] < w[1]), "not stable at {w:?}");
        }
    }
}
