//! A DEM's summits by topographic prominence: how far each stands above the lowest point on
//! the way from it to higher ground (its key saddle). A DEM of several volcanoes (an SRTM
//! tile, an island) has one summit of high prominence each; the bumps of a flank have
//! little.
//!
//! Reads: a [`Heightfield`] (metres). Writes: nothing; returns the summits and, per node,
//! the summit whose ground it is (the one it was reached from when the DEM is flooded from
//! the top down, [`Summits::owner`]).
//!
//! The sweep: nodes from the highest down (ties by node index), 8 neighbours; a node with no
//! neighbour reached yet starts a new summit's ground; one between the grounds of several
//! joins them into the ground of the highest summit among them, and each lower summit's key
//! saddle is that node. A DEM of more than [`MAX_SWEEP_NODES`] nodes is swept over the
//! maxima of k x k blocks (the fewest k that fit), each summit then put on the highest node
//! of its block: a saddle is then a block's highest node, up to a block's relief high.

use crate::terrain::Heightfield;
use crate::terrain::heightfield::neighbours_8;

/// The most nodes swept at the DEM's own resolution (2,048 x 2,048; 12 bytes a node).
pub const MAX_SWEEP_NODES: usize = 2048 * 2048;

/// A summit: the highest node of its ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summit {
    pub col: usize,
    pub row: usize,
    /// Its height, m.
    pub height: f64,
    /// Its height above its key saddle (m); for the highest summit of a connected piece of
    /// the DEM, above that piece's lowest node.
    pub prominence: f64,
}

/// The summits of a DEM and the ground of each.
#[derive(Clone, Debug)]
pub struct Summits {
    /// Every summit, the most prominent first (ties by height, then by node index).
    pub list: Vec<Summit>,
    /// Per node of the swept grid, the index in `list` of the summit whose ground it is
    /// (`u32::MAX` at nodata).
    owner: Vec<u32>,
    /// The block side k of the swept grid (1: the DEM's own nodes).
    block: usize,
    /// The swept grid's columns.
    swept_cols: usize,
    /// The DEM's columns and rows.
    cols: usize,
    rows: usize,
}

impl Summits {
    /// The summits of `dem`, swept at its resolution up to [`MAX_SWEEP_NODES`] nodes.
    pub fn of(dem: &Heightfield) -> Summits {
        Self::with_max_nodes(dem, MAX_SWEEP_NODES)
    }

    /// [`Summits::of`] with another node budget (tests).
    fn with_max_nodes(dem: &Heightfield, max_nodes: usize) -> Summits {
        let (cols, rows) = (dem.cols(), dem.rows());
        let mut block = 1;
        while cols.div_ceil(block) * rows.div_ceil(block) > max_nodes {
            block += 1;
        }
        let (bc, br) = (cols.div_ceil(block), rows.div_ceil(block));
        // The swept grid: the DEM, or its blocks' maxima with the node holding each (`at`,
        // empty where the swept grid is the DEM's own).
        let z = dem.values();
        let (heights, at): (Vec<f32>, Vec<usize>) = if block == 1 {
            (z.to_vec(), Vec::new())
        } else {
            (0..bc * br)
                .map(|b| {
                    let (c0, r0) = ((b % bc) * block, (b / bc) * block);
                    let mut best = (f32::NAN, r0 * cols + c0);
                    for r in r0..(r0 + block).min(rows) {
                        for c in c0..(c0 + block).min(cols) {
                            let h = z[r * cols + c];
                            if !h.is_nan() && (best.0.is_nan() || h > best.0) {
                                best = (h, r * cols + c);
                            }
                        }
                    }
                    best
                })
                .unzip()
        };
        let (peaks, owner) = sweep(bc, br, &heights);
        let mut list: Vec<Summit> = peaks
            .iter()
            .map(|p| {
                let k = if block == 1 { p.node } else { at[p.node] };
                Summit {
                    col: k % cols,
                    row: k / cols,
                    height: heights[p.node] as f64,
                    prominence: p.prominence,
                }
            })
            .collect();
        // The most prominent first; the sweep's own order (height, then index) breaks ties.
        let mut order: Vec<usize> = (0..list.len()).collect();
        order.sort_by(|&a, &b| {
            list[b]
                .prominence
                .total_cmp(&list[a].prominence)
                .then(a.cmp(&b))
        });
        let mut rank = vec![0u32; list.len()];
        for (r, &k) in order.iter().enumerate() {
            rank[k] = r as u32;
        }
        list = order.iter().map(|&k| list[k]).collect();
        let owner = owner
            .into_iter()
            .map(|o| if o == u32::MAX { o } else { rank[o as usize] })
            .collect();
        Summits {
            list,
            owner,
            block,
            swept_cols: bc,
            cols,
            rows,
        }
    }

    /// The indices in [`Summits::list`] of the DEM's main summits, the most prominent first:
    /// those a tenth of the DEM's relief prominent at least (`relief`, m) and a twentieth of
    /// the grid from its edges (a hill cut by the DEM's edge is no summit).
    pub fn main(&self, relief: f64) -> impl Iterator<Item = usize> {
        let (cols, rows) = (self.cols, self.rows);
        let inside = move |c: usize, r: usize| {
            (cols / 20..cols - cols / 20).contains(&c) && (rows / 20..rows - rows / 20).contains(&r)
        };
        self.list
            .iter()
            .enumerate()
            .filter(move |(_, s)| s.prominence >= relief / 10.0 && inside(s.col, s.row))
            .map(|(k, _)| k)
    }

    /// The index in [`Summits::list`] of the summit whose ground node (col, row) of the DEM
    /// is; None at nodata or off the grid.
    pub fn owner(&self, col: usize, row: usize) -> Option<usize> {
        if col >= self.cols || row >= self.rows {
            return None;
        }
        let o = self.owner[(row / self.block) * self.swept_cols + col / self.block];
        (o != u32::MAX).then_some(o as usize)
    }
}

/// A summit of the sweep: its node and prominence.
struct Peak {
    node: usize,
    prominence: f64,
}

/// The sweep of the module docs over a grid of `cols` x `rows` heights (NaN: nodata): the
/// summits in the order they were reached (the highest first) and each node's summit.
fn sweep(cols: usize, rows: usize, z: &[f32]) -> (Vec<Peak>, Vec<u32>) {
    let mut order: Vec<u32> = (0..z.len() as u32)
        .filter(|&k| !z[k as usize].is_nan())
        .collect();
    order.sort_unstable_by(|&a, &b| z[b as usize].total_cmp(&z[a as usize]).then(a.cmp(&b)));
    // Union-find over the nodes reached; each root holds its ground's summit (an index in
    // `peaks`, which are reached highest first, so the lower index is the higher summit).
    const NONE: u32 = u32::MAX;
    let mut parent = vec![NONE; z.len()];
    let mut summit_of_root = vec![NONE; z.len()];
    let mut owner = vec![NONE; z.len()];
    let mut peaks: Vec<Peak> = Vec::new();
    let mut lowest: Vec<f32> = Vec::new();
    fn root(parent: &mut [u32], mut k: u32) -> u32 {
        let mut r = k;
        while parent[r as usize] != r {
            r = parent[r as usize];
        }
        while parent[k as usize] != r {
            let next = parent[k as usize];
            parent[k as usize] = r;
            k = next;
        }
        r
    }
    let mut roots: Vec<u32> = Vec::with_capacity(8);
    for &k in &order {
        roots.clear();
        for n in neighbours_8(cols, rows, k as usize) {
            if parent[n] != NONE {
                let rt = root(&mut parent, n as u32);
                if !roots.contains(&rt) {
                    roots.push(rt);
                }
            }
        }
        let h = z[k as usize];
        let Some(&winner) = roots.iter().min_by_key(|&&rt| summit_of_root[rt as usize]) else {
            parent[k as usize] = k;
            summit_of_root[k as usize] = peaks.len() as u32;
            owner[k as usize] = peaks.len() as u32;
            peaks.push(Peak {
                node: k as usize,
                prominence: f64::NAN,
            });
            lowest.push(h);
            continue;
        };
        let top = summit_of_root[winner as usize];
        for &rt in &roots {
            if rt != winner {
                // A lower summit's ground meets higher ground here: its key saddle.
                let s = summit_of_root[rt as usize] as usize;
                peaks[s].prominence = z[peaks[s].node] as f64 - h as f64;
                parent[rt as usize] = winner;
            }
        }
        parent[k as usize] = winner;
        owner[k as usize] = top;
        lowest[top as usize] = h;
    }
    // The highest summit of each connected piece never met higher ground: its prominence is
    // its height above the piece's lowest node.
    for (s, p) in peaks.iter_mut().enumerate() {
        if p.prominence.is_nan() {
            p.prominence = z[p.node] as f64 - lowest[s] as f64;
        }
    }
    (peaks, owner)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(z: Vec<f32>, cols: usize, rows: usize) -> Heightfield {
        let t = crate::terrain::georef::GeoTransform::new(0.0, rows as f64, 1.0, 1.0).unwrap();
        Heightfield::new(rows, cols, z, t, crate::terrain::Crs::default(), None).unwrap()
    }

    /// Two cones on a plain, 100 m at (20, 20) and 60 m at (60, 25), their feet meeting:
    /// the lower one's prominence is its height above the lowest level at which its ground
    /// joins the higher one's (found here by trying every node's height in turn, flooding
    /// from its summit through nodes no lower), and every node belongs to the summit of its
    /// own side of that saddle.
    #[test]
    fn the_lower_of_two_cones_stands_above_their_saddle() {
        let (cols, rows) = (80, 45);
        let cone = |c: usize, r: usize, (cx, cy, h, s): (f64, f64, f64, f64)| {
            let d = ((c as f64 - cx).powi(2) + (r as f64 - cy).powi(2)).sqrt();
            (h - s * d).max(0.0)
        };
        let (a, b) = ((20.0, 20.0, 100.0, 4.0), (60.0, 25.0, 60.0, 2.5));
        let z: Vec<f32> = (0..cols * rows)
            .map(|k| {
                let (c, r) = (k % cols, k / cols);
                // A tilt of the plain, at most a millimetre: its nodes are not all at 0 m.
                (cone(c, r, a).max(cone(c, r, b)) + 0.001 * (c + cols * r) as f64 / 3600.0) as f32
            })
            .collect();
        let dem = grid(z.clone(), cols, rows);
        let s = Summits::of(&dem);
        let top = s.list[0];
        assert_eq!((top.col, top.row), (20, 20));
        let second = s.list[1];
        assert_eq!((second.col, second.row), (60, 25));
        // The saddle by brute force: the highest level at which the lower summit's ground,
        // flooded through nodes at or above it, does not reach a node higher than its summit.
        let from = 25 * cols + 60;
        let reaches_higher = |level: f32| {
            let mut seen = vec![false; z.len()];
            let mut todo = vec![from];
            seen[from] = true;
            while let Some(k) = todo.pop() {
                if z[k] > z[from] {
                    return true;
                }
                let (c, r) = (k % cols, k / cols);
                for nr in r.saturating_sub(1)..=(r + 1).min(rows - 1) {
                    for nc in c.saturating_sub(1)..=(c + 1).min(cols - 1) {
                        let n = nr * cols + nc;
                        if !seen[n] && z[n] >= level {
                            seen[n] = true;
                            todo.push(n);
                        }
                    }
                }
            }
            false
        };
        let mut levels = z.clone();
        levels.sort_by(|a, b| b.total_cmp(a));
        let saddle = levels
            .into_iter()
            .find(|&l| reaches_higher(l))
            .expect("a saddle");
        assert_eq!(second.prominence, z[from] as f64 - saddle as f64);
        assert!(second.prominence > 20.0 && second.prominence < 60.0);
        // The highest summit stands above the DEM's lowest node.
        let min = z.iter().cloned().fold(f32::INFINITY, f32::min);
        assert_eq!(top.prominence, z[20 * cols + 20] as f64 - min as f64);
        // Each summit's cone is its ground, above the saddle.
        for (c, r, owner) in [(20, 20, 0), (30, 20, 0), (60, 25, 1), (55, 25, 1)] {
            assert_eq!(s.owner(c, r), Some(owner), "({c}, {r})");
        }
        // Swept over blocks of 4 x 4 nodes: the same two summits on the same nodes, their
        // prominence within a block's relief (the steeper slope over a block's diagonal).
        let coarse = Summits::with_max_nodes(&dem, 300);
        assert_eq!(coarse.block, 4);
        assert_eq!((coarse.list[0].col, coarse.list[0].row), (20, 20));
        assert_eq!((coarse.list[1].col, coarse.list[1].row), (60, 25));
        assert!((coarse.list[1].prominence - second.prominence).abs() <= 4.0 * 3.0 * 2f64.sqrt());
        assert_eq!(coarse.owner(61, 26), Some(1));
    }

    /// Nodata splits a DEM into pieces, each with a highest summit of its own; nodata nodes
    /// belong to none.
    #[test]
    fn each_piece_of_data_has_its_own_summit() {
        let (cols, rows) = (9, 3);
        let mut z: Vec<f32> = (0..cols * rows)
            .map(|k| [1.0, 2.0, 3.0, 2.0, 0.0, 1.0, 5.0, 1.0, 0.5][k % cols])
            .collect();
        for r in 0..rows {
            z[r * cols + 4] = f32::NAN;
        }
        let s = Summits::of(&grid(z, cols, rows));
        assert_eq!(s.list.len(), 2);
        assert_eq!(
            (s.list[0].col, s.list[0].height, s.list[0].prominence),
            (6, 5.0, 4.5)
        );
        assert_eq!(
            (s.list[1].col, s.list[1].height, s.list[1].prominence),
            (2, 3.0, 2.0)
        );
        assert_eq!(s.owner(4, 1), None);
        assert_eq!(s.owner(9, 0), None, "off the grid");
        assert_eq!(s.owner(0, 2), Some(1));
    }
}
