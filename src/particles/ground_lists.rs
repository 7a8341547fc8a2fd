//! Verlet lists of ground particles: for every fluid particle, the lattice points of the
//! ground within `R + skin` of where it was when the neighbour lists were built, so that a
//! step's ground pairs (eqs. 10, 11) read a short list instead of setting up a lattice box
//! per particle (the box set-up, not the points, was most of the ground's cost:
//! docs/performance.md).
//!
//! Reads: the [`GroundModel`]'s tiles (model units) and the particles' positions. The
//! ground does not move during an eruption, so a list holds every ground particle within
//! R of its particle for as long as the particle is within [`MAX_MOVE`] of the skin of
//! where the list was built (unlike a pair of lava particles, of which both move and so
//! each only half the skin; the rest of the skin is a margin far above rounding); a
//! particle past it, or without a list (woken since the build), is served by
//! [`GroundModel::for_each_within`]. Both give the same points in the same order with the
//! same offsets ([`GroundModel::offset`]), so the choice changes no bit.

use crate::particles::ground::{GroundModel, GroundPoint};
use crate::particles::team::Team;

/// The move since the build, as a fraction of the skin, up to which a list serves.
pub const MAX_MOVE: f64 = 0.9;

/// The slot of a particle without a list.
const NONE: u32 = u32::MAX;

/// One particle's list: where the particle was at the build, and its span of points.
#[derive(Clone, Copy, Debug)]
struct Entry {
    at: [f64; 3],
    start: u32,
    end: u32,
}

/// Per-particle ground particles within `R + skin`: spans of one point array, held only
/// for the particles that got a list (4 bytes for each of the others: solid lava).
#[derive(Clone, Debug, Default)]
pub struct GroundLists {
    /// Each particle's index into `entries`, or [`NONE`].
    slot: Vec<u32>,
    entries: Vec<Entry>,
    points: Vec<GroundPoint>,
    /// Squared displacement from an entry's `at` up to which its list serves queries.
    max_move2: f64,
    /// The largest radius a list serves.
    radius: f64,
}

impl GroundLists {
    /// The lists for particles at `pos` with `wants[i]`, holding the ground particles
    /// within `radius + skin`; they serve queries within `radius` for moves up to
    /// [`MAX_MOVE`] x skin.
    /// The tiles within `radius + skin` of those particles must have been ensured.
    pub fn build(
        ground: &GroundModel,
        pos: &[[f64; 3]],
        wants: &[bool],
        radius: f64,
        skin: f64,
        team: &Team,
    ) -> Self {
        const BLOCK: usize = 1024;
        let reach = radius + skin;
        // Fixed blocks joined in order: the same lists at any thread count.
        // Per block: (particle, entry relative to the block's points), the points.
        type Block = (Vec<(usize, Entry)>, Vec<GroundPoint>);
        let blocks: Vec<Block> = team.map(pos.len().div_ceil(BLOCK), |b| {
            let mut entries = Vec::new();
            let mut points = Vec::new();
            for i in b * BLOCK..((b + 1) * BLOCK).min(pos.len()) {
                let start = points.len() as u32;
                if wants[i] && ground.points_within(&pos[i], reach, &mut points) {
                    let end = points.len() as u32;
                    entries.push((
                        i,
                        Entry {
                            at: pos[i],
                            start,
                            end,
                        },
                    ));
                }
            }
            (entries, points)
        });
        let total: usize = blocks.iter().map(|(_, p)| p.len()).sum();
        if total >= u32::MAX as usize || pos.len() >= u32::MAX as usize {
            // Too many to index: every query takes the lattice.
            return GroundLists::default();
        }
        let mut slot = vec![NONE; pos.len()];
        let mut entries = Vec::with_capacity(blocks.iter().map(|(e, _)| e.len()).sum());
        let mut points = Vec::with_capacity(total);
        for (block_entries, pts) in blocks {
            let base = points.len() as u32;
            for (i, e) in block_entries {
                slot[i] = entries.len() as u32;
                entries.push(Entry {
                    start: base + e.start,
                    end: base + e.end,
                    ..e
                });
            }
            points.extend_from_slice(&pts);
        }
        GroundLists {
            slot,
            entries,
            points,
            max_move2: (MAX_MOVE * skin).powi(2),
            radius,
        }
    }

    /// Drops the particles with `keep[i] == false` (the particle arrays' `retain`).
    pub fn retain(&mut self, keep: &[bool]) {
        if keep.len() != self.slot.len() {
            *self = GroundLists::default();
            return;
        }
        let mut slot = Vec::with_capacity(self.slot.len());
        let mut entries = Vec::with_capacity(self.entries.len());
        let mut points = Vec::with_capacity(self.points.len());
        for (&s, _) in self.slot.iter().zip(keep).filter(|(_, k)| **k) {
            if s == NONE {
                slot.push(NONE);
                continue;
            }
            let e = self.entries[s as usize];
            let start = points.len() as u32;
            points.extend_from_slice(&self.points[e.start as usize..e.end as usize]);
            slot.push(entries.len() as u32);
            entries.push(Entry {
                start,
                end: points.len() as u32,
                ..e
            });
        }
        self.slot = slot;
        self.entries = entries;
        self.points = points;
    }

    /// Calls `f(d, r2)` for every ground particle q within `radius` of `p`, particle i's
    /// position, as [`GroundModel::for_each_within`] would (the same points, order and
    /// bits), and returns true; returns false without calling `f` where particle i's list
    /// does not serve (none, moved past [`MAX_MOVE`] x skin, or a larger radius).
    #[inline]
    pub fn for_each_within(
        &self,
        ground: &GroundModel,
        i: usize,
        p: &[f64; 3],
        radius: f64,
        mut f: impl FnMut([f64; 3], f64),
    ) -> bool {
        let Some(&e) = self.slot.get(i).and_then(|&s| self.entries.get(s as usize)) else {
            return false;
        };
        if radius > self.radius {
            return false;
        }
        let w = e.at;
        let m = [p[0] - w[0], p[1] - w[1], p[2] - w[2]];
        let moved2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
        if moved2.is_nan() || moved2 > self.max_move2 {
            return false;
        }
        let r2max = radius * radius;
        for q in &self.points[e.start as usize..e.end as usize] {
            let (d, r2) = ground.offset(p, q);
            if r2 < r2max {
                f(d, r2);
            }
        }
        true
    }

    /// Number of stored ground points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The ground as a step's gather queries it: particle i's list where it serves, else the
/// lattice.
#[derive(Clone, Copy)]
pub struct GroundQuery<'a> {
    pub model: &'a GroundModel,
    pub lists: &'a GroundLists,
}

impl GroundQuery<'_> {
    /// Calls `f(d, r2)` for every ground particle within `radius` of `p`, particle i's
    /// position ([`GroundModel::for_each_within`], whose points, order and bits these are).
    #[inline]
    pub fn for_each_within(
        &self,
        i: usize,
        p: &[f64; 3],
        radius: f64,
        mut f: impl FnMut([f64; 3], f64),
    ) {
        if !self.lists.for_each_within(self.model, i, p, radius, &mut f) {
            self.model.for_each_within(p, radius, f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::synthetic;

    /// What a query visits: (d, r2) bits in order.
    fn visits(f: impl FnOnce(&mut dyn FnMut([f64; 3], f64))) -> Vec<[u64; 4]> {
        let mut v = Vec::new();
        f(&mut |d, r2| {
            v.push([d[0].to_bits(), d[1].to_bits(), d[2].to_bits(), r2.to_bits()]);
        });
        v
    }

    /// Over a rough cone (heights off the lattice's exact values), particles at and above
    /// the surface, moved by up to [`MAX_MOVE`] x skin: the lists give the lattice query's
    /// points, order and bits; past it, without a list, or for a larger radius
    /// they refuse; after a retain they still serve the kept particles.
    #[test]
    fn lists_give_the_lattice_querys_points_order_and_bits() {
        let dem = synthetic::PaperCone {
            size: 60,
            height: 12.0,
            radius_cells: 25.0,
            crater_radius_cells: 6.0,
            ..Default::default()
        }
        .build()
        .expect("dem");
        let mut g = GroundModel::new(dem, 1.0, 0.5);
        let (r, skin) = (1.5, 0.3);
        let mut unit = crate::particles::unit_stream(0x9e37_79b9_7f4a_7c15u64);
        let pos: Vec<[f64; 3]> = (0..400)
            .map(|k| {
                let (x, y) = (10.0 + 40.0 * unit(), 10.0 + 40.0 * unit());
                // Every tenth on a lattice point, where points sit at exactly the radius.
                let (x, y) = if k % 10 == 0 {
                    ((x * 2.0).round() / 2.0, (y * 2.0).round() / 2.0)
                } else {
                    (x, y)
                };
                [x, y, g.surface(x, y).expect("inside") + 2.2 * unit()]
            })
            .collect();
        let wants: Vec<bool> = (0..pos.len()).map(|i| i % 7 != 3).collect();
        g.ensure_tiles(pos.iter(), r + skin);
        let lists = GroundLists::build(&g, &pos, &wants, r, skin, &Team::new(2));
        // An entry for each particle that wants a list, none for the others.
        assert_eq!(lists.entries.len(), wants.iter().filter(|w| **w).count());
        assert_eq!(
            lists.points.len(),
            GroundLists::build(&g, &pos, &wants, r, skin, &Team::new(1))
                .points
                .len()
        );
        let (mut served, mut found) = (0, 0);
        for (i, p0) in pos.iter().enumerate() {
            let a = unit() * std::f64::consts::TAU;
            let e = [a.cos() * 0.8, a.sin() * 0.8, 0.6 * (2.0 * unit() - 1.0)];
            let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            for s in [0.0, 0.5, 0.999 * MAX_MOVE] {
                let p = [0, 1, 2].map(|k| p0[k] + s * skin * e[k] / norm);
                g.ensure_tiles(std::iter::once(&p), r);
                let want = visits(|f| g.for_each_within(&p, r, f));
                let mut ok = false;
                let got = visits(|f| ok = lists.for_each_within(&g, i, &p, r, f));
                assert_eq!(ok, wants[i], "particle {i} moved {s} skin");
                if ok {
                    assert_eq!(got, want, "particle {i} moved {s} skin");
                    served += 1;
                    found += got.len();
                } else {
                    assert!(got.is_empty());
                }
            }
            let far = [p0[0] + 1.001 * MAX_MOVE * skin, p0[1], p0[2]];
            assert!(!lists.for_each_within(&g, i, &far, r, |_, _| ()));
            assert!(!lists.for_each_within(&g, i, p0, r + 0.01, |_, _| ()));
        }
        assert!(served > 900 && found > 5 * served, "{served} / {found}");
        // A NaN position is not served.
        assert!(!lists.for_each_within(&g, 0, &[f64::NAN; 3], r, |_, _| ()));
        // Retain: the kept particles keep their lists, renumbered.
        let keep: Vec<bool> = (0..pos.len()).map(|i| i % 3 != 0).collect();
        let mut kept = lists.clone();
        kept.retain(&keep);
        let old: Vec<usize> = (0..pos.len()).filter(|&i| keep[i]).collect();
        for (k, &i) in old.iter().enumerate() {
            let mut ok = false;
            let got = visits(|f| ok = kept.for_each_within(&g, k, &pos[i], r, f));
            assert_eq!(ok, wants[i]);
            if ok {
                assert_eq!(got, visits(|f| g.for_each_within(&pos[i], r, f)));
            }
        }
        assert!(kept.len() < lists.len());
        // A retain for other particles drops everything.
        kept.retain(&[true; 3]);
        assert!(kept.is_empty() && !kept.for_each_within(&g, 0, &pos[0], r, |_, _| ()));
    }
}
