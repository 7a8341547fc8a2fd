//! The flow's length: how far the deposit reaches from its vent, measured on the deposit
//! rather than on single particles.
//!
//! Reads: a [`Thickness`] (metres), the footprint threshold (metres), the DEM's grid and the
//! vent sites (map coordinates, metres). Returns: metres. The footprint is the nodes thicker
//! than the threshold; the flow is the part of it connected (through the eight neighbours
//! of each node) to a vent: for each vent the footprint node nearest to it and every node
//! joined to those. The length is the largest horizontal distance from such a node's centre
//! to its nearest vent. A particle that came to rest on its own away from the flow leaves
//! a patch of its own that is not counted (the report's `runout_m`, the farthest particle,
//! counts it).

use crate::deposit::Thickness;
use crate::terrain::Heightfield;

/// The flow length of `t` from `vents` (see the module docs); 0 without a footprint or vents.
///
/// ```
/// use lavascape::deposit::{Thickness, flow_length_m};
/// use lavascape::terrain::{GeoTransform, Heightfield, Window};
/// // A 10 x 1 grid of 2 m cells; lava on nodes 0-3 and a lone patch on node 8.
/// let dem = Heightfield::constant(1, 10, 0.0, GeoTransform::new(0.0, 2.0, 2.0, 2.0)?)?;
/// let mut values = vec![0.0; 10];
/// for c in [0, 1, 2, 3, 8] {
///     values[c] = 1.0;
/// }
/// let window = Window { col0: 0, row0: 0, cols: 10, rows: 1 };
/// let t = Thickness { window, values, volume_m3: 20.0, target_volume_m3: 20.0 };
/// // The vent at node 0's centre (1, 1): the flow reaches node 3's centre, 6 m away.
/// assert_eq!(flow_length_m(&t, 0.1, &dem, &[[1.0, 1.0]]), 6.0);
/// # Ok::<(), lavascape::Error>(())
/// ```
pub fn flow_length_m(t: &Thickness, threshold: f64, dem: &Heightfield, vents: &[[f64; 2]]) -> f64 {
    let w = t.window;
    let in_flow: Vec<bool> = t.values.iter().map(|&v| v > threshold).collect();
    let node_xy = |i: usize| dem.node_xy(w.col0 + i % w.cols, w.row0 + i / w.cols);
    let dist2 = |i: usize, v: &[f64; 2]| {
        let (x, y) = node_xy(i);
        (x - v[0]).powi(2) + (y - v[1]).powi(2)
    };
    // Each vent's nearest footprint node (the lowest index among equals): the seeds.
    let mut reached = vec![false; in_flow.len()];
    let mut stack: Vec<usize> = Vec::new();
    for v in vents {
        let nearest = (0..in_flow.len())
            .filter(|&i| in_flow[i])
            .min_by(|&a, &b| dist2(a, v).total_cmp(&dist2(b, v)));
        if let Some(i) = nearest
            && !reached[i]
        {
            reached[i] = true;
            stack.push(i);
        }
    }
    let mut longest2 = 0.0f64;
    while let Some(i) = stack.pop() {
        let nearest_vent2 = vents
            .iter()
            .map(|v| dist2(i, v))
            .fold(f64::INFINITY, f64::min);
        longest2 = longest2.max(nearest_vent2);
        let (c, r) = (i % w.cols, i / w.cols);
        for dr in -1i64..=1 {
            for dc in -1i64..=1 {
                let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                if nc < 0 || nr < 0 || nc >= w.cols as i64 || nr >= w.rows as i64 {
                    continue;
                }
                let j = nr as usize * w.cols + nc as usize;
                if in_flow[j] && !reached[j] {
                    reached[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    longest2.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deposit::tests::thickness;
    use crate::terrain::GeoTransform;

    fn grid(cols: usize, rows: usize, cell: f64) -> Heightfield {
        let origin_y = rows as f64 * cell;
        Heightfield::constant(
            rows,
            cols,
            0.0,
            GeoTransform::new(0.0, origin_y, cell, cell).expect("transform"),
        )
        .expect("grid")
    }

    #[test]
    fn a_lone_patch_does_not_count_and_a_diagonal_link_does() {
        let dem = grid(20, 20, 5.0);
        let vent = dem.node_xy(2, 2);
        let vent = [vent.0, vent.1];
        // A flow from (2, 2) east to (9, 2), then one node diagonally to (10, 3).
        let mut lava: Vec<(usize, usize)> = (2..=9).map(|c| (c, 2)).collect();
        lava.push((10, 3));
        // A lone patch far away at (18, 18).
        lava.push((18, 18));
        let t = thickness(20, 20, &lava);
        let expected = (8.0f64 * 8.0 + 1.0).sqrt() * 5.0;
        let got = flow_length_m(&t, 0.1, &dem, &[vent]);
        assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
        // Thinner than the threshold: no footprint, no length.
        assert_eq!(flow_length_m(&t, 0.6, &dem, &[vent]), 0.0);
    }

    #[test]
    fn each_vent_seeds_its_flow_and_distances_go_to_the_nearest_vent() {
        let dem = grid(30, 5, 2.0);
        // Two flows along row 2: nodes 0-5 and 20-29; vents at nodes 0 and 20.
        let lava: Vec<(usize, usize)> = (0..=5).chain(20..30).map(|c| (c, 2)).collect();
        let t = thickness(30, 5, &lava);
        let v = |c| {
            let (x, y) = dem.node_xy(c, 2);
            [x, y]
        };
        // From node 0 alone: only the first flow, 5 nodes = 10 m.
        assert!((flow_length_m(&t, 0.1, &dem, &[v(0)]) - 10.0).abs() < 1e-9);
        // With a vent at node 20 as well: the second flow, 9 nodes = 18 m from its vent.
        assert!((flow_length_m(&t, 0.1, &dem, &[v(0), v(20)]) - 18.0).abs() < 1e-9);
        // A vent off the footprint seeds the nearest node (node 5 from node 12): the first
        // flow's far end, node 0, is 12 nodes = 24 m from it.
        assert!((flow_length_m(&t, 0.1, &dem, &[v(12)]) - 24.0).abs() < 1e-9);
    }
}
