//! The data term of the deposit fit: particle volumes spread onto the DEM's nodes.
//!
//! Reads: particle positions (map coordinates, metres), the volume each stands for (m^3)
//! and its width (the spacing, metres), and the DEM's grid and nodata. Returns: a window of
//! nodes and a target thickness (metres) over it.

use crate::terrain::{Heightfield, Window};

/// The nodes one particle's volume goes to along one axis of the grid, and their weights.
#[derive(Default)]
struct AxisShare {
    nodes: Vec<(usize, f64)>,
    /// Whether the weights are those of a particle wider than a cell (and so are
    /// normalised over the valid nodes they reach); else the two bilinear weights.
    wide: bool,
}

impl AxisShare {
    /// The weights along an axis of `n` nodes for a particle at grid coordinate `g` (nodes at
    /// the integers, `0 <= g <= n - 1`) that is `width` cells wide: a tent `1 - |k - g| / h`
    /// at node k, of half-width h = `max(width - 1, 1)` cells.
    ///
    /// Up to two cells wide, the bilinear (cloud-in-cell) weights of the two nodes around
    /// it: a tent one cell wide either side, as far as such a particle reaches. Wider, the
    /// tent widens with it, one cell less than its width either side (the two agree at two
    /// cells): its weights add up to about h, and are normalised.
    fn set(&mut self, g: f64, width: f64, n: usize) {
        self.nodes.clear();
        let half = width - 1.0;
        self.wide = half > 1.0;
        if !self.wide {
            let a = (g.floor() as usize).min(n.saturating_sub(2));
            let f = g - a as f64;
            self.nodes.push((a, 1.0 - f));
            self.nodes.push(((a + 1).min(n - 1), f));
            return;
        }
        let first = (g - half).floor().max(0.0) as usize;
        let last = ((g + half).ceil() as usize).min(n - 1);
        for k in first..=last {
            let w = 1.0 - (k as f64 - g).abs() / half;
            if w > 0.0 {
                self.nodes.push((k, w));
            }
        }
    }
}

/// Target thickness per node from particle volumes. A particle is `width_m` wide (its
/// spacing). Where that is at most two cells, its volume goes to the four nodes around it
/// by bilinear (cloud-in-cell) weights; on a DEM finer than that, to the nodes within its
/// width less a cell by a tent as wide (normalised over the valid nodes among them), so
/// that its volume lies on the ground it stands on instead of piling into four nodes
/// (which stacked (c/d)^2 / 4 times its height on each for particles of c and cells of d:
/// 77 times for 0.7 m particles on 0.04 m cells). Returns the window of nodes touched (grown by
/// `margin` nodes, clipped to the grid), the target thickness over it, and the volume that
/// landed on valid nodes. Particles outside the node hull or next to nodata are skipped
/// (their volume is not in the total).
///
/// ```
/// use lavascape::deposit::splat;
/// use lavascape::terrain::synthetic;
///
/// // 1 m cells: a 1 m^3 particle 5 m wide, a tent 4 m wide either side, 1/16 m under it,
/// // over the 7 x 7 nodes within 4 m of it.
/// let dem = synthetic::plane(40, 1.0, 0.0)?;
/// let (window, target, volume) = splat(&dem, &[[20.5, 20.5]], 1.0, 5.0, 0).expect("on the grid");
/// assert_eq!((window.cols, window.rows), (7, 7));
/// assert!((target.iter().sum::<f64>() - 1.0).abs() < 1e-12 && volume == 1.0);
/// assert!((target[3 * 7 + 3] - 1.0 / 16.0).abs() < 1e-12);
/// # Ok::<(), lavascape::Error>(())
/// ```
pub fn splat(
    dem: &Heightfield,
    xy: &[[f64; 2]],
    volume_m3: f64,
    width_m: f64,
    margin: usize,
) -> Option<(Window, Vec<f64>, f64)> {
    let (cols, rows) = (dem.cols(), dem.rows());
    let area = dem.transform.cell_width * dem.transform.cell_height;
    let width_x = width_m / dem.transform.cell_width;
    let width_y = width_m / dem.transform.cell_height;
    let (mut ax, mut ay) = (AxisShare::default(), AxisShare::default());
    // The nodes of a particle with their share of its volume (none where it is skipped).
    let mut shares = |p: &[f64; 2], out: &mut Vec<(usize, usize, f64)>| {
        out.clear();
        // Outside the node hull or next to nodata: where the DEM has no bilinear height.
        if dem.height_at(p[0], p[1]).is_none() {
            return;
        }
        let (gc, gr) = dem.map_to_grid(p[0], p[1]);
        ax.set(gc, width_x, cols);
        ay.set(gr, width_y, rows);
        for &(r, wy) in &ay.nodes {
            for &(c, wx) in &ax.nodes {
                let w = wx * wy;
                if w > 0.0 && dem.is_valid(c, r) {
                    out.push((c, r, w));
                }
            }
        }
        if ax.wide || ay.wide {
            let sum: f64 = out.iter().map(|s| s.2).sum();
            out.iter_mut().for_each(|s| s.2 /= sum);
        }
    };
    // First the window, then the volumes into it.
    let mut nodes = Vec::new();
    let (mut c0, mut r0, mut c1, mut r1) = (usize::MAX, usize::MAX, 0, 0);
    for p in xy {
        shares(p, &mut nodes);
        for &(c, r, _) in &nodes {
            (c0, r0, c1, r1) = (c0.min(c), r0.min(r), c1.max(c), r1.max(r));
        }
    }
    if c0 == usize::MAX {
        return None;
    }
    let c0 = c0.saturating_sub(margin);
    let r0 = r0.saturating_sub(margin);
    let c1 = (c1 + margin).min(cols - 1);
    let r1 = (r1 + margin).min(rows - 1);
    let window = Window {
        col0: c0,
        row0: r0,
        cols: c1 - c0 + 1,
        rows: r1 - r0 + 1,
    };
    let mut target = vec![0.0; window.cols * window.rows];
    let mut total = 0.0;
    for p in xy {
        shares(p, &mut nodes);
        if nodes.is_empty() {
            continue;
        }
        for &(c, r, w) in &nodes {
            target[(r - r0) * window.cols + (c - c0)] += w * volume_m3 / area;
        }
        total += volume_m3;
    }
    Some((window, target, total))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{Crs, GeoTransform};

    fn grid(n: usize, cell: f64, nodata: &[(usize, usize)]) -> Heightfield {
        let mut z = vec![0.0f32; n * n];
        for &(c, r) in nodata {
            z[r * n + c] = f32::NAN;
        }
        let t = GeoTransform::new(0.0, n as f64 * cell, cell, cell).expect("transform");
        Heightfield::new(n, n, z, t, Crs::local_metres("test"), None).expect("grid")
    }

    #[test]
    fn a_particle_no_wider_than_a_cell_goes_to_its_four_nodes_bilinearly() {
        let dem = grid(10, 1.0, &[]);
        // Node (c, r) sits at the centre of cell (c, r): x = c + 0.5, y = 10 - r - 0.5.
        let (w, t, v) = splat(&dem, &[[3.75, 10.0 - 5.5 - 0.25]], 2.0, 1.0, 0).expect("on");
        assert_eq!((w.col0, w.row0, w.cols, w.rows), (3, 5, 2, 2));
        assert_eq!(v, 2.0);
        let want = [0.75 * 0.75, 0.25 * 0.75, 0.75 * 0.25, 0.25 * 0.25].map(|x| x * 2.0);
        for (got, want) in t.iter().zip(want) {
            assert!((got - want).abs() < 1e-12, "{got} {want}");
        }
    }

    #[test]
    fn a_wide_particle_covers_its_width_and_keeps_its_volume() {
        let dem = grid(60, 0.25, &[]);
        // A 2.25 m particle at a node: 9 cells wide, a tent over the 15 x 15 nodes within 2 m.
        let (x, y) = (30.0 * 0.25 + 0.125, 15.0 - 30.0 * 0.25 - 0.125);
        let (w, t, v) = splat(&dem, &[[x, y]], 8.0, 2.25, 1).expect("on");
        assert_eq!((w.col0, w.cols, w.row0, w.rows), (22, 17, 22, 17));
        let thick = |c: usize, r: usize| t[(r - 22) * 17 + (c - 22)];
        // 8 m^3, 2 m thick under it (as a 2 m cell would hold it); half that 1 m away along an
        // axis, a quarter 1 m away along both; nothing 2 m away.
        assert!((thick(30, 30) - 2.0).abs() < 1e-12);
        assert!((thick(34, 30) - 1.0).abs() < 1e-12);
        assert!((thick(26, 34) - 0.5).abs() < 1e-12);
        assert!(thick(37, 30) > 0.0);
        assert_eq!(thick(38, 30), 0.0);
        assert!((t.iter().sum::<f64>() * 0.0625 - 8.0).abs() < 1e-12 && v == 8.0);
    }

    #[test]
    fn a_wide_particle_by_the_edge_or_nodata_keeps_its_volume_on_valid_nodes() {
        let holes: Vec<(usize, usize)> = (0..20).map(|r| (12, r)).collect();
        let dem = grid(20, 0.5, &holes);
        // At node (10, 10), 3 m wide (6 cells, a tent of 5): reaches columns 6..=14 over the
        // nodata column 12.
        let (x, y) = (10.0 * 0.5 + 0.25, 10.0 - 10.0 * 0.5 - 0.25);
        let (w, t, v) = splat(&dem, &[[x, y], [0.3, 5.1]], 1.0, 3.0, 0).expect("on");
        assert_eq!(v, 2.0);
        assert!((t.iter().sum::<f64>() * 0.25 - 2.0).abs() < 1e-12);
        assert!(w.col0 <= 12 && w.col0 + w.cols > 12);
        for r in 0..w.rows {
            assert_eq!(
                t[r * w.cols + 12 - w.col0],
                0.0,
                "nothing on the nodata column"
            );
        }
        // Next to nodata: skipped, nothing counted.
        let by_hole = [11.4 * 0.5 + 0.25, 5.0];
        assert!(splat(&dem, &[by_hole], 1.0, 3.0, 0).is_none());
    }
}
