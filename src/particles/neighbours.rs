//! Neighbour search: a uniform cell grid over the particles' bounding box, rebuilt each step
//! by a counting sort. The particle arrays are then reordered into cell order, so every
//! gather reads memory nearly in sequence and the result does not depend on thread count.

/// A uniform grid of cells at least `R` wide over the particles.
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// `start[c]..start[c + 1]` are the (sorted) particles of cell c.
    start: Vec<u32>,
}

impl CellGrid {
    /// Builds the grid for `pos` with cells of at least `radius`, and returns the order that
    /// sorts the particles by cell (stable: equal cells keep their order).
    pub fn build(pos: &[[f64; 3]], radius: f64) -> (CellGrid, Vec<u32>) {
        let n = pos.len();
        if n == 0 {
            return (CellGrid::default(), Vec::new());
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pos {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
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
            start: vec![0; dims[0] * dims[1] * dims[2] + 1],
        };
        let keys: Vec<u32> = pos.iter().map(|p| grid.key(p) as u32).collect();
        for &k in &keys {
            grid.start[k as usize + 1] += 1;
        }
        for c in 1..grid.start.len() {
            grid.start[c] += grid.start[c - 1];
        }
        let mut fill = grid.start.clone();
        let mut order = vec![0u32; n];
        for (i, &k) in keys.iter().enumerate() {
            order[fill[k as usize] as usize] = i as u32;
            fill[k as usize] += 1;
        }
        (grid, order)
    }

    fn coords(&self, p: &[f64; 3]) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let c = ((p[k] - self.origin[k]) / self.cell).floor();
            (c.max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    fn key(&self, p: &[f64; 3]) -> usize {
        let c = self.coords(p);
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Calls `f(j)` for every particle index j (in sorted order) in the 27 cells around `p`.
    /// Indices refer to the particle arrays *after* they were permuted by `build`'s order.
    #[inline]
    pub fn for_each_near(&self, p: &[f64; 3], mut f: impl FnMut(usize)) {
        if self.start.is_empty() {
            return;
        }
        let c = self.coords(p);
        let range = |k: usize| c[k].saturating_sub(1)..=(c[k] + 1).min(self.dims[k] - 1);
        for z in range(2) {
            for y in range(1) {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let (x0, x1) = (c[0].saturating_sub(1), (c[0] + 1).min(self.dims[0] - 1));
                let s = self.start[row + x0] as usize;
                let e = self.start[row + x1 + 1] as usize;
                for j in s..e {
                    f(j);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_exactly_the_pairs_a_brute_force_finds() {
        // A deterministic scatter of 500 points in a 10 x 10 x 4 box.
        let mut pos = Vec::new();
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..500 {
            pos.push([next() * 10.0, next() * 10.0, next() * 4.0]);
        }
        let r = 1.5;
        let (grid, order) = CellGrid::build(&pos, r);
        let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        for (i, p) in sorted.iter().enumerate() {
            let mut found = Vec::new();
            grid.for_each_near(p, |j| {
                let q = sorted[j];
                let d2 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>();
                if j != i && d2 < r * r {
                    found.push(j);
                }
            });
            let brute: Vec<usize> = (0..sorted.len())
                .filter(|&j| {
                    j != i && (0..3).map(|k| (p[k] - sorted[j][k]).powi(2)).sum::<f64>() < r * r
                })
                .collect();
            found.sort_unstable();
            assert_eq!(found, brute, "particle {i}");
        }
    }

    #[test]
    fn a_far_outlier_grows_cells_instead_of_memory() {
        let pos = vec![[0.0, 0.0, 0.0], [1.0e7, 1.0e7, 1.0e7]];
        let (grid, order) = CellGrid::build(&pos, 1.5);
        assert!(grid.start.len() <= 4 * 2 + 65_536 + 1);
        assert_eq!(order.len(), 2);
    }
}
