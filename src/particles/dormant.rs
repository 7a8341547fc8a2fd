//! Dormant particles: solid lava out of reach of every fluid particle, kept out of the
//! per-step work ("model only what a scene requires"), so a step costs what the flowing lava
//! costs however much solid lava lies around.
//!
//! A solid particle exchanges nothing with its neighbours (it does not gather) and cools at
//! its frozen exposure: dT/dt = -k T with k = (n/8) k_ha + (contact ? 1 : 0) k_hg (eqs. 9-10). A
//! dormant particle therefore only needs its temperature when it returns, and gets the exact
//! solution T exp(-k dt_elapsed) then; the stepper's explicit Euler step for the same law
//! differs by O((k dt)^2) per step: about 1e-9 relative at the paper's values, 2e-5 after
//! 10,000 model time units (tested below).
//!
//! The set has its own cell grid, built when particles are set aside; particles that return
//! to the active set are marked gone and dropped at the next rebuild.

use serde::{Deserialize, Serialize};

use crate::particles::neighbours::CellGrid;
use crate::particles::state::Particles;
use crate::particles::team::Team;

/// The dormant store.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Dormant {
    pub particles: Particles,
    /// Model time at which each was set aside.
    pub since: Vec<f64>,
    /// Returned to the active set (skipped until the next rebuild).
    pub gone: Vec<bool>,
    /// Entries marked gone (kept so that `len` costs nothing on the step loop's path).
    #[serde(skip)]
    gone_count: usize,
    #[serde(skip)]
    grid: Option<CellGrid>,
    #[serde(skip)]
    reach: f64,
}

impl PartialEq for Dormant {
    fn eq(&self, other: &Self) -> bool {
        self.particles == other.particles && self.since == other.since && self.gone == other.gone
    }
}

/// The cooling rate of a solid particle at its frozen exposure (eqs. 9-10 without T).
#[inline]
pub fn cooling_rate(k_ha: f64, k_hg: f64, exposed: u8, contact: bool) -> f64 {
    (exposed as f64 / 8.0) * k_ha + if contact { k_hg } else { 0.0 }
}

impl Dormant {
    /// Particles still dormant.
    pub fn len(&self) -> usize {
        self.gone.len() - self.gone_count
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adds particles (solid, at model time `now`) and rebuilds the grid for queries within
    /// `reach`; gone entries are dropped first.
    pub fn add(&mut self, incoming: Particles, now: f64, reach: f64) {
        let keep: Vec<bool> = self.gone.iter().map(|g| !g).collect();
        self.particles.retain(&keep);
        let mut k = keep.iter();
        self.since.retain(|_| *k.next().unwrap_or(&true));
        let n = incoming.len();
        self.particles.append(incoming);
        self.since.extend(std::iter::repeat_n(now, n));
        self.gone = vec![false; self.particles.len()];
        self.gone_count = 0;
        self.reindex(reach);
    }

    /// Sorts the store into cell order and builds its grid (also after a restore).
    pub fn reindex(&mut self, reach: f64) {
        let (grid, order) = CellGrid::build(&self.particles.pos, reach);
        if order.iter().enumerate().any(|(k, &i)| k != i as usize) {
            self.particles.permute(&order);
            self.since = order.iter().map(|&i| self.since[i as usize]).collect();
            self.gone = order.iter().map(|&i| self.gone[i as usize]).collect();
        }
        self.gone_count = self.gone.iter().filter(|g| **g).count();
        self.grid = Some(grid);
        self.reach = reach;
    }

    /// Indices (ascending) of dormant particles within `reach` of any of `points`.
    pub fn near(&self, points: &[[f64; 3]], team: &Team) -> Vec<usize> {
        let Some(grid) = &self.grid else {
            return Vec::new();
        };
        let r2 = self.reach * self.reach;
        let pos = &self.particles.pos;
        const TASK: usize = 256;
        let tasks = points.chunks(TASK).collect::<Vec<_>>();
        let mut found: Vec<usize> = team
            .map_items(tasks, |_, task| {
                let mut v = Vec::new();
                for p in task {
                    grid.for_each_row_within(p, self.reach, |row| {
                        for j in row {
                            let q = pos[j];
                            let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                            if !self.gone[j] && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2 {
                                v.push(j);
                            }
                        }
                    });
                }
                v
            })
            .concat();
        found.sort_unstable();
        found.dedup();
        found
    }

    /// Positions of the dormant particles whose (x, y) lies in the box.
    pub fn positions_in_box(&self, lo: [f64; 2], hi: [f64; 2]) -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        if let Some(grid) = &self.grid {
            grid.for_each_in_box(lo, hi, |j| {
                let p = self.particles.pos[j];
                if !self.gone[j] && p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1]
                {
                    out.push(p);
                }
            });
        }
        out
    }

    /// Copies of particles `idx` with their temperatures cooled from the time they were set
    /// aside to `now` at rates `k_ha`, `k_hg` (zero rates: the stored temperatures).
    fn cooled(
        &self,
        idx: impl Iterator<Item = usize>,
        now: f64,
        k_ha: f64,
        k_hg: f64,
    ) -> Particles {
        let p = &self.particles;
        let mut out = Particles::default();
        for i in idx {
            let k = cooling_rate(k_ha, k_hg, p.exposed[i], p.contact[i]);
            out.push_from(p, i);
            let last = out.len() - 1;
            out.temp[last] = p.temp[i] * (-k * (now - self.since[i])).exp();
        }
        out
    }

    fn live(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.gone.len()).filter(|&i| !self.gone[i])
    }

    /// Takes particles `idx` out (marking them gone) with their temperatures cooled to `now`.
    pub fn take(&mut self, idx: &[usize], now: f64, k_ha: f64, k_hg: f64) -> Particles {
        let out = self.cooled(idx.iter().copied(), now, k_ha, k_hg);
        for &i in idx {
            if !self.gone[i] {
                self.gone[i] = true;
                self.gone_count += 1;
            }
        }
        out
    }

    /// The dormant particles as they are at `now` (temperatures cooled), for outputs.
    pub fn snapshot_at(&self, now: f64, k_ha: f64, k_hg: f64) -> Particles {
        self.cooled(self.live(), now, k_ha, k_hg)
    }

    /// The dormant particles at the temperatures they had when set aside (for a reader
    /// without the scene's cooling rates, such as a checkpoint renderer).
    pub fn stored(&self) -> Particles {
        self.cooled(self.live(), 0.0, 0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Phase;

    fn solid(points: &[[f64; 3]]) -> Particles {
        let mut p = Particles::default();
        for (k, x) in points.iter().enumerate() {
            p.push(*x, 800.0, k as u64);
            p.phase[k] = Phase::Solid;
        }
        p
    }

    #[test]
    fn finds_only_particles_in_reach_and_cools_them_exactly() {
        let mut d = Dormant::default();
        d.add(
            solid(&[[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [10.0, 0.0, 0.0]]),
            100.0,
            1.8,
        );
        assert_eq!(d.len(), 3);
        let near = d.near(&[[4.0, 0.5, 0.0]], &Team::new(2));
        assert_eq!(near.len(), 1);
        assert_eq!(d.particles.pos[near[0]], [5.0, 0.0, 0.0]);
        let k = cooling_rate(8e-5, 1e-6, d.particles.exposed[near[0]], false);
        let back = d.take(&near, 1100.0, 8e-5, 1e-6);
        assert_eq!(back.len(), 1);
        assert!((back.temp[0] - 800.0 * (-k * 1000.0).exp()).abs() < 1e-9);
        assert_eq!(d.len(), 2);
        assert!(
            d.near(&[[4.0, 0.5, 0.0]], &Team::new(2)).is_empty(),
            "gone is gone"
        );
        assert_eq!(d.positions_in_box([-1.0, -1.0], [11.0, 1.0]).len(), 2);
        assert_eq!(
            d.positions_in_box([9.0, -1.0], [11.0, 1.0]),
            vec![[10.0, 0.0, 0.0]]
        );
        // The snapshot holds the two still dormant, cooled to the time asked.
        let s = d.snapshot_at(100.0, 8e-5, 1e-6);
        assert_eq!(s.len(), 2);
        assert!(s.temp.iter().all(|&t| t == 800.0));
        // Adding more drops the gone entry.
        d.add(solid(&[[20.0, 0.0, 0.0]]), 200.0, 1.8);
        assert_eq!((d.len(), d.particles.len()), (3, 3));
    }

    /// `near` finds what a test of every live dormant particle against every point finds:
    /// scattered particles, a seventh of them gone, points at random and at the reach from
    /// a stored particle (to the rounding of the coordinates), on one and two threads.
    #[test]
    fn near_finds_what_a_test_of_every_pair_finds() {
        let mut seed = 7u64;
        let mut unit = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let points: Vec<[f64; 3]> = (0..3000)
            .map(|_| [20.0 * unit(), 20.0 * unit(), 6.0 * unit()])
            .collect();
        let reach = 1.8;
        let mut d = Dormant::default();
        d.add(solid(&points), 0.0, reach);
        let gone: Vec<usize> = (0..d.particles.len()).step_by(7).collect();
        d.take(&gone, 0.0, 0.0, 0.0);
        let mut queries: Vec<[f64; 3]> = (0..150)
            .map(|_| [22.0 * unit() - 1.0, 22.0 * unit() - 1.0, 8.0 * unit() - 1.0])
            .collect();
        for k in 0..50 {
            let q = d.particles.pos[37 * k + 1];
            let a = k as f64 * 0.41;
            queries.push([
                q[0] + reach * a.cos() * 0.6,
                q[1] + reach * a.sin() * 0.6,
                q[2] + reach * 0.8,
            ]);
        }
        let want: Vec<usize> = (0..d.particles.len())
            .filter(|&j| {
                let q = d.particles.pos[j];
                !d.gone[j]
                    && queries.iter().any(|p| {
                        let e = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                        e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < reach * reach
                    })
            })
            .collect();
        assert!(
            want.len() > 200 && want.len() < d.len(),
            "{} of {} found",
            want.len(),
            d.len()
        );
        for threads in [1, 2] {
            assert_eq!(
                d.near(&queries, &Team::new(threads)),
                want,
                "{threads} threads"
            );
        }
    }

    #[test]
    fn euler_and_exact_cooling_agree_at_the_papers_rates() {
        let k = cooling_rate(8e-5, 1e-6, 8, true);
        let (mut t, dt) = (1000.0f64, 0.5);
        for _ in 0..20_000 {
            t += dt * (-k * t);
        }
        let exact = 1000.0 * (-k * 10_000.0).exp();
        assert!((t - exact).abs() / exact < 1e-4, "{t} vs {exact}");
    }
}
