//! Where an ensemble's members erupt when the vent's place is uncertain (`ensemble
//! --vent-spread M`): member 0 at the scene's vents, the others moved by offsets spread
//! evenly over a disc of radius M metres (a sunflower pattern: no random numbers, the same
//! offsets on every machine), so that the inundation map is that of a vent anywhere in it.
//!
//! Reads: a scene and its terrain's grid (for `vent_cell`). Returns: the member's scene.

use crate::campaign::Scene;
use crate::terrain::GeoTransform;

/// The golden angle, radians: consecutive points of the pattern turn by it.
const GOLDEN_ANGLE: f64 = 2.399_963_229_728_653;

/// Member k's vent offset (east, north) in metres: (0, 0) for member 0; for k = 1..n-1 the
/// k-th of n - 1 points spread evenly over the disc of radius `spread_m` (point k at radius
/// `spread_m * sqrt((k - 0.5) / (n - 1))`, turned by k golden angles).
///
/// ```
/// use lavascape::campaign::ensemble::vent_offset;
/// assert_eq!(vent_offset(0, 8, 50.0), [0.0, 0.0]);
/// for k in 1..8 {
///     let [e, n] = vent_offset(k, 8, 50.0);
///     assert!(e.hypot(n) < 50.0 && e.hypot(n) > 0.0);
/// }
/// assert_eq!(vent_offset(3, 8, 0.0), [0.0, 0.0]);
/// ```
pub fn vent_offset(k: usize, members: usize, spread_m: f64) -> [f64; 2] {
    if k == 0 || members < 2 || spread_m == 0.0 {
        return [0.0, 0.0];
    }
    let r = spread_m * ((k as f64 - 0.5) / (members - 1) as f64).sqrt();
    let a = k as f64 * GOLDEN_ANGLE;
    [r * a.cos(), r * a.sin()]
}

/// `scene` with every vent moved `offset` metres (east, north): point vents, each of a
/// vent list, both ends of a fissure; a `vent_cell` becomes the map point of the cell's
/// centre on `grid`, moved. The move is written into the scene's source, so a checkpoint
/// of one member does not resume another. The scene itself where the offset is zero.
pub fn moved(scene: &Scene, grid: &GeoTransform, offset: [f64; 2]) -> Scene {
    if offset == [0.0, 0.0] {
        return scene.clone();
    }
    let shift = |p: [f64; 2]| [p[0] + offset[0], p[1] + offset[1]];
    let mut s = scene.clone();
    for e in &mut s.eruption {
        if let Some(c) = e.vent_cell.take() {
            let (x, y) = grid.cell_center(c[0], c[1]);
            e.vent = Some([x, y]);
        }
        e.vent = e.vent.map(shift);
        if let Some(vs) = &mut e.vents {
            for v in vs.iter_mut() {
                *v = shift(*v);
            }
        }
        e.fissure = e.fissure.map(|[a, b]| [shift(a), shift(b)]);
    }
    s.source.push_str(&format!(
        "\n# vents moved ({:e}, {:e}) m (ensemble member)",
        offset[0], offset[1]
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_offsets_cover_the_disc_evenly_and_differ() {
        let n = 33;
        let pts: Vec<[f64; 2]> = (1..n).map(|k| vent_offset(k, n, 10.0)).collect();
        for (i, p) in pts.iter().enumerate() {
            assert!(p[0].hypot(p[1]) <= 10.0, "{p:?}");
            for q in &pts[i + 1..] {
                assert!((p[0] - q[0]).hypot(p[1] - q[1]) > 0.5, "{p:?} {q:?}");
            }
        }
        // Evenly over the area: as many points within half the radius as a quarter of them.
        let inner = pts.iter().filter(|p| p[0].hypot(p[1]) < 5.0).count();
        assert_eq!(inner, 8);
        // Every quadrant gets a share.
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            let q = pts
                .iter()
                .filter(|p| p[0] * sx > 0.0 && p[1] * sy > 0.0)
                .count();
            assert!((5..=11).contains(&q), "{q} in quadrant ({sx}, {sy})");
        }
    }

    #[test]
    fn every_kind_of_vent_moves_and_a_cell_becomes_its_map_point() {
        let scene = Scene::from_toml(
            "[terrain]\nsynthetic = \"plane\"\nsize = 20\n\
             [[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n\
             [[eruption]]\nvent = [3.0, 4.0]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n\
             [[eruption]]\nvents = [[1.0, 2.0], [6.0, 7.0]]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n\
             [[eruption]]\nfissure = [[2.0, 2.0], [8.0, 3.0]]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
            std::path::Path::new("."),
        )
        .expect("scene");
        let grid = GeoTransform {
            origin_x: 100.0,
            origin_y: 200.0,
            cell_width: 2.0,
            cell_height: 2.0,
        };
        assert_eq!(moved(&scene, &grid, [0.0, 0.0]).source, scene.source);
        let m = moved(&scene, &grid, [1.5, -0.5]);
        let e = &m.eruption;
        assert_eq!(e[0].vent_cell, None);
        // The cell (5, 5)'s centre is (100 + 5.5 x 2, 200 - 5.5 x 2).
        assert_eq!(e[0].vent, Some([112.5, 188.5]));
        assert_eq!(e[1].vent, Some([4.5, 3.5]));
        assert_eq!(e[2].vents, Some(vec![[2.5, 1.5], [7.5, 6.5]]));
        assert_eq!(e[3].fissure, Some([[3.5, 1.5], [9.5, 2.5]]));
        assert!(m.source.contains("vents moved"), "{}", m.source);
    }
}
