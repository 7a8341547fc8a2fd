//! Particles that have moved more than half the skin since the Verlet lists were built
//! ("escaped"), handled without a rebuild.
//!
//! The paper's flow does not move as a whole: a few dozen fast particles use up the skin
//! while the rest creep (on its 120,000-unit state, 16 fluid particles past half the skin
//! after 6.7 steps, 64 after 10, 256 after 22; docs/performance_history.md). A pair whose two
//! particles have each moved at most half the skin is in the lists (it was within R + skin
//! at the build if it is within R now). So the lists stay valid while at most
//! [`MAX_ESCAPED`] particles have moved farther, and each step
//! [`VerletLists::patch_escaped`] gives
//! - every escaped particle a fresh list: the particles of the build's grid within reach of
//!   where it is now (a particle that has moved at most half the skin is still found from
//!   its build position), and every other escaped particle;
//! - every particle with a list near an escaped one that lacks it in its list, its list plus
//!   those escaped particles.
//!
//! The patched lists live in an overlay of this step only; every list still holds each of
//! its candidates once, in ascending order after the build's list: the same patches
//! whatever grid found them, so a run resumed from a checkpoint patches as the original did.

use super::{CellGrid, OVERLAY, VerletLists};
use crate::particles::team::Team;

/// The most escaped particles the lists are patched for before a rebuild is cheaper.
pub const MAX_ESCAPED: usize = 64;

impl VerletLists {
    /// The particles (ascending) that have moved more than half the skin since the build,
    /// or None when the particles are not those of the build or one that `wants` a list
    /// has none.
    pub fn escaped_for(
        &self,
        pos: &[[f64; 3]],
        wants: impl Fn(usize) -> bool + Sync,
        team: &Team,
    ) -> Option<Vec<u32>> {
        if pos.len() != self.built_at.len() || self.span.len() != pos.len() {
            return None;
        }
        let half2 = self.escape_distance2();
        let c = crate::particles::stepper::LIGHT_CHUNK;
        let tasks = team.map(pos.len().div_ceil(c), |k| {
            let mut out = Vec::new();
            for i in k * c..((k + 1) * c).min(pos.len()) {
                if !self.wanted[i] && wants(i) {
                    return None;
                }
                let (p, q) = (pos[i], self.built_at[i]);
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > half2 {
                    out.push(i as u32);
                }
            }
            Some(out)
        });
        tasks
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .map(|v| v.concat())
    }

    /// Patches this step's lists for the `escaped` particles (ascending, at most
    /// [`MAX_ESCAPED`], found by [`VerletLists::escaped_for`] or the step's pass) at the
    /// current positions `pos` (see the module docs); replaces the last step's patches.
    pub fn patch_escaped(&mut self, pos: &[[f64; 3]], escaped: &[u32]) {
        self.unpatch();
        if escaped.is_empty() {
            return;
        }
        if self.grid.is_none() && self.any_order_grid.is_none() {
            self.any_order_grid = Some(CellGrid::build(&self.built_at, self.reach));
        }
        let (grid, order) = match (&self.grid, &self.any_order_grid) {
            (Some(g), _) => (g, None),
            (None, Some((g, o))) => (g, Some(o.as_slice())),
            (None, None) => return,
        };
        let is_escaped = |j: u32| escaped.binary_search(&j).is_ok();
        let reach2 = self.reach * self.reach;
        let within = |p: &[f64; 3], q: &[f64; 3]| {
            let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach2
        };
        let mut fresh: Vec<(u32, Vec<u32>)> = Vec::new();
        // (particle, escaped particle it lacks)
        let mut extra: Vec<(u32, u32)> = Vec::new();
        for &e in escaped {
            let p = pos[e as usize];
            // Every particle that has moved at most half the skin and is within R of p now
            // was within R + skin / 2 of it at the build.
            let mut near = Vec::new();
            grid.for_each_row_within(&p, self.reach, |row| {
                for k in row {
                    let j = order.map_or(k, |o| o[k] as usize);
                    if within(&p, &self.built_at[j]) && !is_escaped(j as u32) {
                        near.push(j as u32);
                    }
                }
            });
            near.sort_unstable();
            for &j in &near {
                let j_list = self.of(j as usize);
                if self.wanted[j as usize] && j_list.binary_search(&e).is_err() {
                    extra.push((j, e));
                }
            }
            if self.wanted[e as usize] {
                near.extend(
                    escaped
                        .iter()
                        .copied()
                        .filter(|&f| f != e && within(&p, &pos[f as usize])),
                );
                fresh.push((e, near));
            }
        }
        extra.sort_unstable();
        let mut k = 0;
        while k < extra.len() {
            let j = extra[k].0;
            let start = self.overlay.len() as u32;
            let [a, b] = self.span[j as usize];
            self.overlay
                .extend_from_slice(&self.idx[a as usize..b as usize]);
            while k < extra.len() && extra[k].0 == j {
                self.overlay.push(extra[k].1);
                k += 1;
            }
            self.patched.push((j, [a, b]));
            self.span[j as usize] = [start | OVERLAY, self.overlay.len() as u32];
        }
        for (e, list) in fresh {
            let start = self.overlay.len() as u32;
            self.overlay.extend_from_slice(&list);
            self.patched.push((e, self.span[e as usize]));
            self.span[e as usize] = [start | OVERLAY, self.overlay.len() as u32];
        }
    }

    /// Drops the last [`VerletLists::patch_escaped`]'s patches.
    pub fn unpatch(&mut self) {
        for (i, span) in self.patched.drain(..) {
            self.span[i as usize] = span;
        }
        self.overlay.clear();
    }
}
