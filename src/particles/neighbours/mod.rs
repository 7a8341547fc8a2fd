//! Neighbour search: a uniform cell grid over the particles' bounding box, built by a
//! counting sort (`cell_grid.rs`); the particle arrays are then reordered into cell order,
//! so every gather reads memory nearly in sequence and the result does not depend on thread
//! count.
//!
//! [`VerletLists`] keep, for every fluid particle, the particles within `R + skin` (in
//! ascending index order); a pair whose particles have each moved at most half the skin
//! since the build is in them, and the few particles that have moved farther ("escaped",
//! `escaped.rs`) get patched lists each step, so the grid, the reordering and the 27-cell
//! scan happen only when more than [`MAX_ESCAPED`] have (every 10 steps on the paper's
//! run instead of every 4), and the per-step gather visits about 1.7 candidates per real
//! neighbour instead of 6.5.

mod cell_grid;
mod escaped;
mod scan;

pub use cell_grid::CellGrid;
pub use escaped::MAX_ESCAPED;
use scan::{keep_within, scan_candidates};

use crate::particles::state::retain_flagged;
use crate::particles::team::Team;

/// Per-particle neighbour candidates within `R + skin`: the spans of one index array.
#[derive(Clone, Debug, Default)]
pub struct VerletLists {
    /// `span[i][0]..span[i][1]` index `idx` for particle i (empty for particles without a
    /// list: solid ones).
    span: Vec<[u32; 2]>,
    idx: Vec<u32>,
    /// Positions when the lists were built, and the grid over them in the particles' order
    /// (for lists added later); None once particles were removed or the lists were rebuilt
    /// for particles out of cell order.
    built_at: Vec<[f64; 3]>,
    grid: Option<CellGrid>,
    /// Which particles got a list.
    wanted: Vec<bool>,
    reach: f64,
    skin: f64,
    /// This step's lists of the particles near escaped ones ([`escaped`]): a span with
    /// [`OVERLAY`] set indexes `overlay` instead of `idx`.
    overlay: Vec<u32>,
    /// The particles whose span points into `overlay`, with their own spans.
    patched: Vec<(u32, [u32; 2])>,
    /// Where `grid` is None: a grid over `built_at` and the order it sorts them in, made
    /// when escaped particles first need one.
    any_order_grid: Option<(CellGrid, Vec<u32>)>,
}

/// The flag of a span into [`VerletLists::overlay`].
const OVERLAY: u32 = 1 << 31;

impl VerletLists {
    /// Builds the lists for particles `pos` (already in cell order for `grid`, whose cells
    /// are at least `radius + skin` wide); only particles with `wants[i]` get a list. The
    /// grid is kept for [`VerletLists::add_list`].
    pub fn build(
        grid: CellGrid,
        pos: &[[f64; 3]],
        wants: &[bool],
        radius: f64,
        skin: f64,
        team: &Team,
    ) -> Self {
        let reach = radius + skin;
        // Fixed blocks of particles (not one Vec per particle), joined in order: the same
        // lists for any thread count.
        const BLOCK: usize = 1024;
        let blocks: Vec<(Vec<u32>, Vec<u32>)> = team.map(pos.len().div_ceil(BLOCK), |b| {
            let range = b * BLOCK..((b + 1) * BLOCK).min(pos.len());
            let mut counts = Vec::with_capacity(range.len());
            let mut idx = Vec::new();
            for i in range {
                let before = idx.len();
                if wants[i] {
                    scan_candidates(&grid, pos, i, reach, &mut idx);
                }
                counts.push((idx.len() - before) as u32);
            }
            (counts, idx)
        });
        let mut span = Vec::with_capacity(pos.len());
        let mut total = 0u32;
        for (counts, _) in &blocks {
            for &c in counts {
                span.push([total, total + c]);
                total += c;
            }
        }
        let mut idx = Vec::with_capacity(total as usize);
        for (_, l) in blocks {
            idx.extend_from_slice(&l);
        }
        VerletLists {
            span,
            idx,
            built_at: pos.to_vec(),
            grid: Some(grid),
            wanted: wants.to_vec(),
            reach,
            skin,
            ..VerletLists::default()
        }
    }

    /// Gives particle i the list the last build would have given it had it wanted one
    /// (a solid particle woken since: it has not moved since the build, so the lists stay
    /// valid under the same skin rule, and the next rebuild is not brought forward). Does
    /// nothing if it has a list.
    pub fn add_list(&mut self, i: usize) {
        if self.wanted[i] {
            return;
        }
        let at = self.idx.len() as u32;
        match &self.grid {
            Some(grid) => scan_candidates(grid, &self.built_at, i, self.reach, &mut self.idx),
            // Every particle, in index order: the same list, at the cost of one distance per
            // particle (a wake, until the next rebuild brings the grid back).
            None => {
                let all = 0..self.built_at.len();
                let p = self.built_at[i];
                keep_within(&self.built_at, p, i, all, self.reach, &mut self.idx);
            }
        }
        self.span[i] = [at, self.idx.len() as u32];
        self.wanted[i] = true;
    }

    /// The lists for particles in any order (a resumed state whose particles are no longer
    /// in the cell order of a grid over them, because particles were removed after the
    /// build): built in cell order and mapped back, each list ascending. The same lists as
    /// [`VerletLists::build`] makes for particles in cell order: every particle within
    /// `radius + skin`, ascending.
    pub fn build_any_order(
        pos: &[[f64; 3]],
        wants: &[bool],
        radius: f64,
        skin: f64,
        team: &Team,
    ) -> Self {
        let (grid, order) = CellGrid::build(pos, radius + skin);
        if order.iter().enumerate().all(|(k, &i)| k == i as usize) {
            return VerletLists::build(grid, pos, wants, radius, skin, team);
        }
        let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        let sorted_wants: Vec<bool> = order.iter().map(|&i| wants[i as usize]).collect();
        let in_order = VerletLists::build(grid, &sorted, &sorted_wants, radius, skin, team);
        let mut slot = vec![0u32; pos.len()];
        for (k, &i) in order.iter().enumerate() {
            slot[i as usize] = k as u32;
        }
        let mut span = Vec::with_capacity(pos.len());
        let mut idx = Vec::with_capacity(in_order.idx.len());
        for &k in &slot {
            let at = idx.len();
            idx.extend(in_order.of(k as usize).iter().map(|&kk| order[kk as usize]));
            idx[at..].sort_unstable();
            span.push([at as u32, idx.len() as u32]);
        }
        VerletLists {
            span,
            idx,
            built_at: pos.to_vec(),
            grid: None,
            wanted: wants.to_vec(),
            reach: in_order.reach,
            skin,
            ..VerletLists::default()
        }
    }

    /// Drops the particles with `keep[i] == false` and renumbers the rest (the particle
    /// arrays' `retain`): the lists stay the ones a build over the kept particles would make,
    /// so losing a particle off the grid does not force a rebuild (the paper's run loses
    /// 84,000 of them).
    pub fn retain(&mut self, keep: &[bool]) {
        self.unpatch();
        let mut new_index = vec![u32::MAX; keep.len()];
        let mut n = 0u32;
        for (slot, &k) in new_index.iter_mut().zip(keep) {
            if k {
                *slot = n;
                n += 1;
            }
        }
        let mut span = Vec::with_capacity(n as usize);
        let mut idx = Vec::with_capacity(self.idx.len());
        for i in (0..keep.len()).filter(|&i| keep[i]) {
            let at = idx.len() as u32;
            idx.extend(
                self.of(i)
                    .iter()
                    .map(|&j| new_index[j as usize])
                    .filter(|&j| j != u32::MAX),
            );
            span.push([at, idx.len() as u32]);
        }
        self.span = span;
        self.idx = idx;
        retain_flagged(&mut self.built_at, keep);
        retain_flagged(&mut self.wanted, keep);
        self.any_order_grid = None;
        // The kept particles stay in the grid's order: each cell's range only shifts.
        if let Some(grid) = &mut self.grid {
            grid.retain(keep);
        }
    }

    /// The candidates of particle i.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        let [a, b] = self.span[i];
        if a & OVERLAY != 0 {
            &self.overlay[(a & !OVERLAY) as usize..b as usize]
        } else {
            &self.idx[a as usize..b as usize]
        }
    }

    /// Whether the lists still hold every pair within the radius they were built for, once
    /// patched for the particles that have moved more than half the skin
    /// ([`VerletLists::escaped_for`], [`VerletLists::valid_given`]).
    pub fn valid_for(
        &self,
        pos: &[[f64; 3]],
        wants: impl Fn(usize) -> bool + Sync,
        team: &Team,
    ) -> bool {
        self.valid_given(pos.len(), self.escaped_for(pos, wants, team).as_deref())
    }

    /// Whether lists for `n` particles stay valid with `escaped` (ascending) the particles
    /// that have moved more than half the skin since the build (None: a particle that wants
    /// a list has none): the same particles and at most [`MAX_ESCAPED`] escaped, whose
    /// lists [`VerletLists::patch_escaped`] then patches.
    /// A pair of particles that have both moved at most half the skin was within
    /// `R + skin` at the build if it is within R now, so it is in the lists.
    pub fn valid_given(&self, n: usize, escaped: Option<&[u32]>) -> bool {
        n == self.built_at.len()
            && self.span.len() == n
            && escaped.is_some_and(|e| e.len() <= MAX_ESCAPED)
    }

    /// The squared displacement since the build past which a particle has escaped: half the
    /// skin, squared.
    pub fn escape_distance2(&self) -> f64 {
        0.25 * self.skin * self.skin
    }

    /// Positions the lists were built at (saved in checkpoints so that a resumed run rebuilds
    /// the very same lists).
    pub fn built_at(&self) -> &[[f64; 3]] {
        &self.built_at
    }

    /// Which particles have a list.
    pub fn wanted(&self) -> &[bool] {
        &self.wanted
    }

    /// Number of stored candidates.
    pub fn len(&self) -> usize {
        self.idx.len()
    }

    pub fn is_empty(&self) -> bool {
        self.idx.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic scatter of `n` points in the box `0..size`, and the generator for
    /// more pseudo-random numbers in [0, 1).
    pub(super) fn scatter(
        seed: u64,
        n: usize,
        size: [f64; 3],
    ) -> (Vec<[f64; 3]>, impl FnMut() -> f64) {
        let mut s = seed;
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pos = (0..n)
            .map(|_| [next() * size[0], next() * size[1], next() * size[2]])
            .collect();
        (pos, next)
    }

    #[test]
    fn finds_exactly_the_pairs_a_brute_force_finds() {
        // A deterministic scatter of 500 points in a 10 x 10 x 4 box.
        let (pos, _) = scatter(12345, 500, [10.0, 10.0, 4.0]);
        let r = 1.5;
        let (grid, order) = CellGrid::build(&pos, r);
        let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        let (mut visited_within, mut visited_all) = (0usize, 0usize);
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
            // The pruned rows hold the same pairs, in the same order as the full scan's.
            let mut within = Vec::new();
            grid.for_each_row_within(p, r, |row| {
                for j in row {
                    visited_within += 1;
                    let d2 = (0..3).map(|k| (p[k] - sorted[j][k]).powi(2)).sum::<f64>();
                    if j != i && d2 < r * r {
                        within.push(j);
                    }
                }
            });
            grid.for_each_near(p, |_| visited_all += 1);
            assert_eq!(within, found, "particle {i}");
        }
        assert!(
            visited_within < visited_all * 95 / 100,
            "corner rows skipped: {visited_within} of {visited_all} candidates"
        );
    }

    #[test]
    fn verlet_lists_hold_every_pair_until_two_displacements_add_up_to_the_skin() {
        let (pos, mut next) = scatter(777, 400, [8.0, 8.0, 3.0]);
        let (r, skin) = (1.5, 0.3);
        let (grid, order) = CellGrid::build(&pos, r + skin);
        let mut sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        let wants = vec![true; sorted.len()];
        let lists = VerletLists::build(grid, &sorted, &wants, r, skin, &Team::new(2));
        // Move every particle by just under skin / 2 in a pseudo-random direction.
        for p in sorted.iter_mut() {
            let a = next() * std::f64::consts::TAU;
            p[0] += 0.149 * a.cos();
            p[1] += 0.149 * a.sin();
        }
        assert!(lists.valid_for(&sorted, |_| true, &Team::new(2)));
        for i in 0..sorted.len() {
            let mut brute: Vec<u32> = (0..sorted.len())
                .filter(|&j| {
                    j != i
                        && (0..3)
                            .map(|k| (sorted[i][k] - sorted[j][k]).powi(2))
                            .sum::<f64>()
                            < r * r
                })
                .map(|j| j as u32)
                .collect();
            brute.retain(|j| !lists.of(i).contains(j));
            assert!(brute.is_empty(), "particle {i} misses {brute:?}");
        }
        sorted[7][2] += 0.2;
        assert_eq!(
            lists.escaped_for(&sorted, |_| true, &Team::new(2)),
            Some(vec![7]),
            "a move past skin / 2 escapes"
        );
    }

    /// Every pair within R that the (patched) lists of `wants` miss, and any list that holds
    /// a candidate twice.
    fn missed(
        lists: &VerletLists,
        pos: &[[f64; 3]],
        wants: &[bool],
        r: f64,
    ) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in (0..pos.len()).filter(|&i| wants[i]) {
            let list = lists.of(i);
            let mut sorted = list.to_vec();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(
                sorted.len(),
                list.len(),
                "particle {i} holds a candidate twice"
            );
            for j in 0..pos.len() {
                let d2: f64 = (0..3).map(|k| (pos[i][k] - pos[j][k]).powi(2)).sum();
                if j != i && d2 < r * r && !list.contains(&(j as u32)) {
                    out.push((i, j));
                }
            }
        }
        out
    }

    /// Particles that move far past the skin while the rest creep: patched, the lists hold
    /// every pair within R, also after particles are removed; unpatched they are the
    /// build's again; one escaped particle too many invalidates.
    #[test]
    fn patched_lists_hold_every_pair_with_escaped_particles() {
        let (pos, mut next) = scatter(4242, 500, [9.0, 9.0, 3.0]);
        let (r, skin) = (1.5, 0.3);
        let (grid, order) = CellGrid::build(&pos, r + skin);
        let mut now: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        // Every fifth particle has no list (solid), as in a flow over its crust.
        let wants: Vec<bool> = (0..now.len()).map(|i| i % 5 != 0).collect();
        let team = Team::new(2);
        let mut lists = VerletLists::build(grid, &now, &wants, r, skin, &team);
        let built: Vec<Vec<u32>> = (0..now.len()).map(|i| lists.of(i).to_vec()).collect();
        let mut fast = Vec::new();
        for (i, p) in now.iter_mut().enumerate() {
            let a = next() * std::f64::consts::TAU;
            let b = next() * std::f64::consts::PI - std::f64::consts::FRAC_PI_2;
            // 24 particles move 0.2 to 2.4 (up to 8 skins), the rest at most half the skin.
            let len = if i % 21 == 3 {
                fast.push(i as u32);
                0.2 + 2.2 * next()
            } else {
                0.149 * next()
            };
            p[0] += len * a.cos() * b.cos();
            p[1] += len * a.sin() * b.cos();
            p[2] += len * b.sin();
        }
        let escaped = lists.escaped_for(&now, |i| wants[i], &team);
        assert_eq!(escaped.as_deref(), Some(&fast[..]));
        assert!(lists.valid_given(now.len(), Some(&fast)));
        assert!(
            !missed(&lists, &now, &wants, r).is_empty(),
            "unpatched lists miss pairs"
        );
        lists.patch_escaped(&now, &fast);
        assert_eq!(missed(&lists, &now, &wants, r), vec![]);
        lists.unpatch();
        assert!((0..now.len()).all(|i| lists.of(i) == &built[i][..]));
        // Removing particles keeps the grid: the patch still finds every pair.
        let keep: Vec<bool> = (0..now.len()).map(|i| i % 7 != 1).collect();
        lists.retain(&keep);
        let now: Vec<[f64; 3]> = now
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        let wants: Vec<bool> = wants
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(w, _)| *w)
            .collect();
        let escaped = lists
            .escaped_for(&now, |i| wants[i], &team)
            .expect("lists hold");
        assert_eq!(
            escaped.len(),
            fast.iter().filter(|&&i| keep[i as usize]).count()
        );
        assert!(lists.valid_given(now.len(), Some(&escaped)));
        lists.patch_escaped(&now, &escaped);
        assert_eq!(missed(&lists, &now, &wants, r), vec![]);
        let too_many: Vec<u32> = (0..=MAX_ESCAPED as u32).collect();
        assert!(!lists.valid_given(now.len(), Some(&too_many)));
    }

    /// A list added after the build (a woken solid particle) is the one the build would
    /// have made, and the lists then count as valid for the new fluid particle.
    #[test]
    fn an_added_list_is_the_one_a_build_would_make() {
        let (pos, _) = scatter(4242, 300, [6.0, 6.0, 3.0]);
        let (r, skin) = (1.5, 0.3);
        let (grid, order) = CellGrid::build(&pos, r + skin);
        let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        let all = VerletLists::build(
            grid.clone(),
            &sorted,
            &vec![true; sorted.len()],
            r,
            skin,
            &Team::new(2),
        );
        let mut wants: Vec<bool> = (0..sorted.len()).map(|i| i % 3 != 0).collect();
        let mut lists = VerletLists::build(grid, &sorted, &wants, r, skin, &Team::new(2));
        let k = 150;
        assert!(!wants[k] && lists.of(k).is_empty());
        assert!(!lists.valid_for(&sorted, |i| i == k || wants[i], &Team::new(2)));
        lists.add_list(k);
        wants[k] = true;
        assert!(!lists.of(k).is_empty());
        assert_eq!(lists.of(k), all.of(k));
        for i in (0..sorted.len()).filter(|&i| wants[i]) {
            assert_eq!(lists.of(i), all.of(i), "particle {i}");
        }
        assert!(lists.valid_for(&sorted, |i| wants[i], &Team::new(2)));
        let n = lists.len();
        lists.add_list(k);
        assert_eq!(lists.len(), n, "a second call adds nothing");
    }

    /// After particles are removed, the lists are the ones a build over the rest makes, and
    /// a list added then (without the grid) too; so are lists built for particles out of
    /// cell order.
    #[test]
    fn removing_particles_keeps_the_lists_a_build_would_make() {
        let (pos, _) = scatter(5150, 300, [6.0, 6.0, 3.0]);
        let (r, skin) = (1.5, 0.3);
        let (grid, order) = CellGrid::build(&pos, r + skin);
        let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
        let wants: Vec<bool> = (0..sorted.len()).map(|i| i % 4 != 1).collect();
        let mut lists = VerletLists::build(grid, &sorted, &wants, r, skin, &Team::new(2));
        let keep: Vec<bool> = (0..sorted.len()).map(|i| i % 7 != 3).collect();
        lists.retain(&keep);
        let rest: Vec<[f64; 3]> = (0..sorted.len())
            .filter(|&i| keep[i])
            .map(|i| sorted[i])
            .collect();
        let mut rest_wants: Vec<bool> = (0..sorted.len())
            .filter(|&i| keep[i])
            .map(|i| wants[i])
            .collect();
        let fresh =
            VerletLists::build_any_order(&rest, &vec![true; rest.len()], r, skin, &Team::new(2));
        for i in (0..rest.len()).filter(|&i| rest_wants[i]) {
            assert_eq!(lists.of(i), fresh.of(i), "particle {i}");
        }
        assert!(lists.valid_for(&rest, |i| rest_wants[i], &Team::new(2)));
        let k = (0..rest.len())
            .find(|&i| !rest_wants[i])
            .expect("one without a list");
        lists.add_list(k);
        rest_wants[k] = true;
        assert_eq!(lists.of(k), fresh.of(k));
        // Out of cell order: the same lists as a brute-force search, ascending.
        for i in 0..rest.len() {
            let brute: Vec<u32> = (0..rest.len())
                .filter(|&j| {
                    j != i
                        && (0..3)
                            .map(|c| (rest[i][c] - rest[j][c]).powi(2))
                            .sum::<f64>()
                            < (r + skin).powi(2)
                })
                .map(|j| j as u32)
                .collect();
            assert_eq!(fresh.of(i), &brute[..], "particle {i}");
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
