//! One time step of the lava model: neighbour gather (forces of eqs. 1-7 and 11, heat of
//! eqs. 8-10), semi-implicit integration, the ground constraint, solidification and waking.
//!
//! Scheme (MODEL.md section 5 explains why the obvious one fails):
//! - Viscosity is integrated **implicitly per particle** (Jacobi form): with D_i the sum of
//!   the particle's viscous coefficients (lava pairs k_v w_ij, plus k_vg on ground contact),
//!   `v' = (v + dt/m (F + m g + sum_j k_v w_ij v_j)) / (1 + dt D_i / m)`. The update matrix
//!   has spectral radius <= 1 for any dt, so cold, stiff lava cannot gain energy.
//! - Positions follow with the new velocity (symplectic Euler).
//! - dt = "auto": `dt = min(0.5, sqrt(2) / omega_max, 0.25 c / v_max)`, floored at 0.01,
//!   where omega_max^2 = max_i sum_j |f_d'(r_ij)| / m over fluid particles (lava and ground
//!   pairs), from the previous step. Gershgorin bounds the largest eigenvalue of the
//!   particles' stiffness matrix by twice the largest such sum (its radial terms; the
//!   transverse f / r ones, negative under compression, aside), so `dt omega <= 2`,
//!   symplectic Euler's limit, holds for any arrangement of neighbours; in the paper scene's
//!   states the eigenvalue is 0.58-0.63 of the sum (`examples/checkpoint_stats.rs`). A fixed
//!   dt is used as given.
//! - Whatever dt, a particle moves at most half a spacing per step: speeds are clamped to
//!   0.5 c / dt (counted in `speed_clamps`); this keeps the paper's dt = 1 bounded.
//! - No particle ends a step below the terrain: it is put back on the surface and loses its
//!   velocity into the ground.
//!
//! A step's stages ([`Simulation::step`]): refresh the neighbour lists where the last step
//! found them invalid (a rebuild makes the ground's lists too, `ground_lists`); the gather (`gather`: one parallel loop, and the fast kernel's f32
//! copy of T and v where a rebuild reordered the particles); one parallel pass over every
//! particle (`advance`: the integration, the constraint, solidification, and what the next
//! step needs); the wakes and removals, serial and in index order; the next dt.

use rayon::prelude::*;

use crate::particles::advance::{self, Advanced, ListsBuilt, StepInputs};
use crate::particles::dormant::Dormant;
use crate::particles::fast_pairs::TvCopy;
use crate::particles::gather::{self, Gather, PairKernel};
use crate::particles::ground::GroundModel;
use crate::particles::ground_lists::{Earlier, GroundLists, GroundQuery};
use crate::particles::neighbours::{CellGrid, VerletLists};
use crate::particles::params::{ModelParams, SolidParams};
use crate::particles::state::{Particles, Phase, retain_flagged};
use crate::particles::team::Team;

/// How dt is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeStep {
    /// The controller in the module docs.
    Auto,
    /// A fixed step, model time units.
    Fixed(f64),
}

/// The fixed dt above which lavascape warns: MODEL.md section 5 measured dt = 1 shooting
/// hot particles off and dt = 0.5 and 0.25 agreeing.
pub const STABLE_DT: f64 = 0.5;
const DT_FLOOR: f64 = 0.01;
/// Particles per task of the gather and of the pass after it (the same tasks: the pass's
/// task k reads the gather's task k). Small, because the fluid particles, which cost
/// nearly all of both, cluster in the cell order, and the last task of a loop leaves the
/// other threads idle; each thread takes the tasks of its own part of the arrays first
/// (`team`), so that it reads what it wrote the step before.
pub(crate) const TASK: usize = 128;
/// The same for loops that do a few dozen operations per particle (the dt maxima, the list
/// check), and the chunk of the integration and the ground constraint, which run a plain
/// loop per chunk: below this, waking a second thread costs more than the loop (measured on
/// the paper scene, docs/performance_history.md). The split never changes a result: every loop is
/// per particle, its reductions integer sums and maxima.
pub(crate) const LIGHT_CHUNK: usize = 4096;

/// Running totals of one simulation.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub steps: u64,
    pub lost: u64,
    pub nonfinite_events: u64,
    pub below_ground: u64,
    pub woken: u64,
    pub solidified: u64,
    pub speed_clamps: u64,
    pub max_speed: f64,
    pub dt_min: f64,
    pub dt_max: f64,
    /// Times the neighbour lists were rebuilt (a diagnostic of what the steps cost).
    pub list_builds: u64,
}

/// What a checkpoint needs to continue a simulation bit for bit (the ground is rebuilt
/// from the DEM, the neighbour lists from the positions they were built at).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimState {
    pub particles: Particles,
    pub time: f64,
    pub counters: Counters,
    pub dt_next: f64,
    /// Positions and list owners of the current neighbour lists; None when they are due for
    /// a rebuild anyway.
    pub lists_built_at: Option<(Vec<[f64; 3]>, Vec<bool>)>,
    /// Solid particles set aside (see [`crate::particles::dormant`]).
    pub dormant: Dormant,
}

/// Verlet skin as a fraction of the spacing c: lists hold neighbours within R + skin and
/// are rebuilt once more than `neighbours::MAX_ESCAPED` particles have moved skin / 2
/// (benchmarked in docs/performance.md).
pub const SKIN_FRACTION: f64 = 0.3;

/// Default [`Simulation::dormant_batch`].
pub const DORMANT_BATCH: usize = 1024;

/// The simulation state of one eruption.
pub struct Simulation {
    pub params: ModelParams,
    pub solid: SolidParams,
    pub ground: GroundModel,
    /// Read through [`Simulation::particles`]; changed only by the step, by
    /// [`Simulation::add_particle`] and through [`Simulation::particles_mut`].
    particles: Particles,
    pub time: f64,
    pub counters: Counters,
    pub dt_mode: TimeStep,
    /// How the lava pair laws are evaluated (default exact).
    pub kernel: PairKernel,
    dt_next: f64,
    lists: VerletLists,
    /// The ground particles near each fluid particle, built with `lists`.
    ground_lists: GroundLists,
    /// Particles were added, removed or woken: rebuild the lists at the next step.
    lists_dirty: bool,
    /// Solid particles out of the flow's reach, out of the per-step work.
    dormant: Dormant,
    /// Set idle solid particles aside once at least this many (and an eighth of the dormant
    /// store, so re-sorting the store stays amortised) are idle.
    pub dormant_batch: usize,
    /// What the last step's pass found for this one; None once the particles changed since.
    carry: Option<Carry>,
    /// The threads of the step's parallel loops (`--threads`, from the rayon pool that
    /// runs the first step).
    team: Team,
}

/// The indices `ids` (ascending) have after the particles with `keep[i] == false` are
/// removed; removed ones are dropped.
fn renumbered(ids: &[u32], keep: &[bool]) -> Vec<u32> {
    let mut out = Vec::with_capacity(ids.len());
    let (mut kept, mut next) = (0u32, 0);
    for (i, &k) in keep.iter().enumerate() {
        if next == ids.len() {
            break;
        }
        if ids[next] as usize == i {
            if k {
                out.push(kept);
            }
            next += 1;
        }
        kept += k as u32;
    }
    out
}

/// What a step's pass ([`advance::advance`]) finds for the next step, so that the next step
/// needs no parallel pass of its own before the gather.
struct Carry {
    /// The particles past half the skin ([`Advanced::escaped`]).
    escaped: Option<Vec<u32>>,
    /// T and v as f32 for the fast kernel, in the particles' order (empty for the exact one).
    tv: Vec<[f32; 4]>,
}

impl Simulation {
    pub fn new(
        params: ModelParams,
        solid: SolidParams,
        ground: GroundModel,
        dt_mode: TimeStep,
    ) -> Self {
        Simulation {
            params,
            solid,
            ground,
            particles: Particles::default(),
            time: 0.0,
            counters: Counters {
                dt_min: f64::INFINITY,
                ..Default::default()
            },
            dt_mode,
            kernel: PairKernel::Exact,
            dt_next: 0.1,
            lists: VerletLists::default(),
            ground_lists: GroundLists::default(),
            lists_dirty: true,
            dormant: Dormant::default(),
            dormant_batch: DORMANT_BATCH,
            carry: None,
            team: Team::for_current_pool(),
        }
    }

    /// The state to save in a checkpoint.
    pub fn snapshot(&self) -> SimState {
        SimState {
            particles: self.particles.clone(),
            time: self.time,
            counters: self.counters.clone(),
            dt_next: self.dt_next,
            lists_built_at: (!self.lists_dirty)
                .then(|| (self.lists.built_at().to_vec(), self.lists.wanted().to_vec())),
            dormant: self.dormant.clone(),
        }
    }

    /// The particles that take part in the steps (the dormant ones are not among them:
    /// [`Simulation::all_particles`] has every particle).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The particles, to change between steps (what the last step found for the next one
    /// is dropped: the next step checks the neighbour lists against the particles again).
    pub fn particles_mut(&mut self) -> &mut Particles {
        self.carry = None;
        &mut self.particles
    }

    /// Continues from a saved state.
    pub fn restore(&mut self, state: SimState) {
        self.carry = None;
        self.particles = state.particles;
        self.time = state.time;
        self.counters = state.counters;
        self.dt_next = state.dt_next;
        self.lists_dirty = true;
        self.dormant = state.dormant;
        if !self.dormant.particles.is_empty() {
            // Sorted when it was last built: the same grid comes back.
            self.dormant.reindex(self.reach());
        }
        if let Some((at, wanted)) = state.lists_built_at
            && at.len() == self.particles.len()
            && wanted.len() == at.len()
        {
            // The lists are every particle within reach of each one at these positions,
            // ascending: they come out the same whatever order the particles are in now.
            let reach = self.reach();
            self.ground.ensure_tiles(
                at.iter().zip(&wanted).filter(|(_, w)| **w).map(|(x, _)| x),
                reach,
            );
            self.lists = VerletLists::build_any_order(
                &at,
                &wanted,
                self.params.r_cut,
                self.skin(),
                &self.team,
            );
            self.ground_lists = GroundLists::build(
                &self.ground,
                &at,
                &wanted,
                self.params.r_cut,
                self.skin(),
                None,
                &self.team,
            );
            self.lists_dirty = false;
        }
    }

    fn skin(&self) -> f64 {
        SKIN_FRACTION * self.params.c
    }

    /// The lists' radius, R + skin.
    fn reach(&self) -> f64 {
        self.params.r_cut + self.skin()
    }

    /// Rebuilds the cell order and the neighbour lists when particles changed, or when more
    /// than [`MAX_ESCAPED`](crate::particles::neighbours::MAX_ESCAPED) particles have moved
    /// more than half the skin since the last
    /// build; otherwise patches the lists for those that have
    /// ([`VerletLists::patch_escaped`]).
    /// Returns the last step's f32 copy of T and v, current where it still holds (no
    /// rebuild).
    fn refresh_lists(&mut self, carry: Option<Carry>) -> TvCopy {
        // The copy holds where the last step's pass made it and the lists stand.
        let (carried, tv, current) = match carry {
            Some(c) => (Some(c.escaped), c.tv, true),
            None => (None, Vec::new(), false),
        };
        if !self.lists_dirty {
            let escaped = carried.unwrap_or_else(|| {
                let parts = &self.particles;
                let fluid = |i: usize| parts.phase[i] == Phase::Fluid;
                self.lists.escaped_for(&parts.pos, fluid, &self.team)
            });
            let n = self.particles.len();
            if let Some(e) = escaped.filter(|e| self.lists.valid_given(n, Some(e)))
                && self.patch_for_escaped(&e)
            {
                return TvCopy {
                    values: tv,
                    current,
                };
            }
        }
        let parts = &self.particles;
        let reach = self.reach();
        let (k_ha, k_hg) = (self.params.k_ha, self.params.ground.k_hg);
        // Solid lava the flow has come back to returns to the active set.
        if !self.dormant.is_empty() {
            let fluid: Vec<[f64; 3]> = parts
                .pos
                .iter()
                .zip(&parts.phase)
                .filter(|(_, ph)| **ph == Phase::Fluid)
                .map(|(x, _)| *x)
                .collect();
            let near = self.dormant.near(&fluid, &self.team);
            if !near.is_empty() {
                let back = self.dormant.take(&near, self.time, k_ha, k_hg);
                self.particles.append(back);
            }
        }
        self.build_lists(reach);
        // Solid lava out of every fluid particle's reach is set aside, in batches: each
        // batch re-sorts the dormant store, so a batch is at least an eighth of it.
        let active = self.active_particles();
        let idle = active.iter().filter(|a| !**a).count();
        if idle > 0 && idle >= self.dormant_batch.max(self.dormant.len() / 8) {
            let out = self.particles.split_off_where(&active);
            self.dormant.add(out, self.time, reach);
            // The ground lists follow the particles kept, for the build to copy from.
            self.ground_lists.retain(&active);
            self.build_lists(reach);
        }
        self.lists_dirty = false;
        self.counters.list_builds += 1;
        TvCopy {
            values: tv,
            current: false,
        }
    }

    /// Flags the fluid particles and every particle in a fluid particle's list, on the team
    /// (each flag is only ever set, so the result does not depend on who set it first).
    fn active_particles(&self) -> Vec<bool> {
        use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
        let (parts, n) = (&self.particles, self.particles.len());
        let active: Vec<AtomicBool> = (0..n).map(|_| AtomicBool::new(false)).collect();
        let c = LIGHT_CHUNK;
        self.team.run(n.div_ceil(c), &|k| {
            for i in k * c..((k + 1) * c).min(n) {
                if parts.phase[i] == Phase::Fluid {
                    active[i].store(true, Relaxed);
                    for &j in self.lists.of(i) {
                        active[j as usize].store(true, Relaxed);
                    }
                }
            }
        });
        active.into_iter().map(AtomicBool::into_inner).collect()
    }

    /// Patches the lists for the escaped particles `escaped` (see
    /// [`VerletLists::patch_escaped`]); false when solid lava that was set aside lies within
    /// reach of one of them, which needs a rebuild to return to the active set.
    fn patch_for_escaped(&mut self, escaped: &[u32]) -> bool {
        if !escaped.is_empty() {
            let parts = &self.particles;
            let fluid: Vec<[f64; 3]> = escaped
                .iter()
                .map(|&e| e as usize)
                .filter(|&e| parts.phase[e] == Phase::Fluid)
                .map(|e| parts.pos[e])
                .collect();
            if !self.dormant.is_empty() && !self.dormant.near(&fluid, &self.team).is_empty() {
                return false;
            }
            self.ground.ensure_tiles(fluid.iter(), self.reach());
        }
        // Also with none escaped: it drops the last step's patches.
        self.lists.patch_escaped(&self.particles.pos, escaped);
        true
    }

    fn build_lists(&mut self, reach: f64) {
        let parts = &self.particles;
        let fluid = |i: usize| parts.phase[i] == Phase::Fluid;
        self.ground
            .ensure_tiles_on(&parts.pos, fluid, reach, &self.team);
        let (grid, order) = CellGrid::build_on(&self.particles.pos, reach, &self.team);
        self.particles.permute_on(&order, &self.team);
        // The last build's ground lists, by the particles' indices before the permutation.
        let earlier = std::mem::take(&mut self.ground_lists);
        let wants: Vec<bool> = self
            .particles
            .phase
            .iter()
            .map(|p| *p == Phase::Fluid)
            .collect();
        self.lists = VerletLists::build(
            grid,
            &self.particles.pos,
            &wants,
            self.params.r_cut,
            self.skin(),
            &self.team,
        );
        self.ground_lists = GroundLists::build(
            &self.ground,
            &self.particles.pos,
            &wants,
            self.params.r_cut,
            self.skin(),
            Some(Earlier {
                lists: &earlier,
                old_of: &order,
            }),
            &self.team,
        );
    }

    /// Every particle, active and dormant (dormant ones cooled to the current time), in
    /// that order. Borrowed when nothing is dormant.
    pub fn all_particles(&self) -> std::borrow::Cow<'_, Particles> {
        if self.dormant.is_empty() {
            return std::borrow::Cow::Borrowed(&self.particles);
        }
        let mut all = self.particles.clone();
        all.append(
            self.dormant
                .snapshot_at(self.time, self.params.k_ha, self.params.ground.k_hg),
        );
        std::borrow::Cow::Owned(all)
    }

    /// Positions of every particle, active or dormant, whose (x, y) lies in the box.
    pub fn positions_in_box(&self, lo: [f64; 2], hi: [f64; 2]) -> Vec<[f64; 3]> {
        let mut out: Vec<[f64; 3]> = self
            .particles
            .pos
            .iter()
            .filter(|p| p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1])
            .copied()
            .collect();
        out.extend(self.dormant.positions_in_box(lo, hi));
        out
    }

    /// Number of particles, active and dormant.
    pub fn len(&self) -> usize {
        self.particles.len() + self.dormant.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Particles set aside as dormant (a diagnostic).
    pub fn dormant_count(&self) -> usize {
        self.dormant.len()
    }

    /// The dt the next step will take.
    pub fn next_dt(&self) -> f64 {
        match self.dt_mode {
            TimeStep::Auto => self.dt_next,
            TimeStep::Fixed(dt) => dt,
        }
    }

    /// Advances one step and returns the dt taken.
    pub fn step(&mut self) -> f64 {
        let dt = self.next_dt();
        let n = self.particles.len();
        let carry = self.carry.take();
        if self.team.threads() != rayon::current_num_threads() {
            self.team = Team::for_current_pool();
        }
        if n > 0 {
            let tv = self.refresh_lists(carry);
            let (sums, tv) = self.gather(tv);
            self.advance(&sums, dt, tv);
        }
        self.time += dt;
        let c = &mut self.counters;
        c.steps += 1;
        c.dt_min = c.dt_min.min(dt);
        c.dt_max = c.dt_max.max(dt);
        dt
    }

    /// The gather; `tv`: the fast kernel's f32 copy of T and v. Returns its buffer too.
    fn gather(&self, tv: TvCopy) -> (Vec<Vec<Gather>>, Vec<[f32; 4]>) {
        gather::gather(
            &self.params,
            &self.particles,
            &self.lists,
            GroundQuery::new(&self.ground, &self.ground_lists),
            self.kernel,
            tv,
            &self.team,
        )
    }

    /// The second half of the step ([`advance::advance`]: integration, the ground
    /// constraint and solidification in one parallel pass), then the wakes, the removals and
    /// the next dt.
    fn advance(&mut self, sums: &[Vec<Gather>], dt: f64, tv: Vec<[f32; 4]>) {
        let inputs = StepInputs {
            params: &self.params,
            solid: &self.solid,
            ground: &self.ground,
            dt,
            built: (!self.lists_dirty).then(|| ListsBuilt {
                at: self.lists.built_at(),
                wanted: self.lists.wanted(),
                escape2: self.lists.escape_distance2(),
            }),
            want_tv: self.kernel == PairKernel::Fast,
            team: &self.team,
        };
        let mut adv = advance::advance(&inputs, &mut self.particles, sums, tv);
        self.wake(&mut adv, dt);
        let (t, c) = (&adv.tally, &mut self.counters);
        c.speed_clamps += t.clamps;
        c.nonfinite_events += t.nonfinite;
        c.lost += t.lost;
        c.below_ground += t.below;
        c.solidified += t.solidified;
        c.max_speed = c.max_speed.max(t.max_speed);
        if t.nonfinite + t.lost > 0 {
            self.particles.retain(&adv.keep);
            if !self.lists_dirty {
                self.lists.retain(&adv.keep);
            }
            self.ground_lists.retain(&adv.keep);
            retain_flagged(&mut adv.tv, &adv.keep);
            if let Some(e) = &mut adv.escaped {
                *e = renumbered(e, &adv.keep);
            }
        }
        if self.dt_mode == TimeStep::Auto {
            self.control_dt(adv.k_max, adv.v_max);
        }
        self.carry = Some(Carry {
            escaped: adv.escaped,
            tv: adv.tv,
        });
    }

    /// Crust breaking (phenomenon 6): a solid particle pushed harder than `wake_force` by a
    /// fluid neighbour becomes fluid again. Serial, in the order of the fluid particles
    /// that pushed them: deterministic. The woken particle gets the list the last build
    /// would have given it (it has not moved since: solid particles are frozen), so a wake
    /// does not force a rebuild (the paper's run has 746,000 wakes in 2 million steps; 15 %
    /// fewer rebuilds on its 270,000-unit state). It then gets the ground constraint and
    /// the solidification count of a fluid particle, as if woken before the pass.
    fn wake(&mut self, adv: &mut Advanced, dt: f64) {
        let reach = self.reach();
        for &j in &adv.pushed {
            let j = j as usize;
            if self.particles.phase[j] != Phase::Solid {
                continue;
            }
            let parts = &mut self.particles;
            parts.phase[j] = Phase::Fluid;
            parts.slow_steps[j] = 0;
            self.counters.woken += 1;
            if !self.lists_dirty {
                self.ground
                    .ensure_tiles(std::iter::once(&parts.pos[j]), reach);
                self.lists.add_list(j);
            }
            let inputs = StepInputs {
                params: &self.params,
                solid: &self.solid,
                ground: &self.ground,
                dt,
                built: None,
                want_tv: false,
                team: &self.team,
            };
            let at = parts.pos[j];
            adv.keep[j] = advance::constrain(
                &inputs,
                &mut parts.pos[j],
                &mut parts.vel[j],
                parts.temp[j],
                &mut parts.phase[j],
                &mut parts.slow_steps[j],
                &mut adv.tally,
            );
            // Frozen on or above the terrain, a woken particle does not move here; were it
            // moved, the pass's list of escaped particles would not hold for it.
            if parts.pos[j] != at {
                adv.escaped = None;
            }
            if parts.phase[j] == Phase::Fluid {
                adv.v_max = adv.v_max.max(advance::norm(&parts.vel[j]));
            }
            if let Some(tv) = adv.tv.get_mut(j) {
                *tv = advance::f32_tv(parts.temp[j], &parts.vel[j], parts.phase[j]);
            }
        }
    }

    /// The next dt of `dt = "auto"` from the stiffness maximum over the step's gathers
    /// (taken before removals) and the largest fluid speed after it (the module docs).
    fn control_dt(&mut self, k_max: f64, v_max: f64) {
        let omega = (k_max / self.params.m).sqrt();
        let mut dt = STABLE_DT;
        if omega > 0.0 {
            dt = dt.min(std::f64::consts::SQRT_2 / omega);
        }
        if v_max > 0.0 {
            dt = dt.min(0.25 * self.params.c / v_max);
        }
        self.dt_next = dt.max(DT_FLOOR);
    }

    /// Directed lava-lava pairs closer than R (each unordered pair counts twice), over fluid
    /// particles as the gather sees them. A diagnostic for benchmarks: it rebuilds the grid.
    pub fn directed_pairs(&self) -> u64 {
        let (grid, order) = CellGrid::build(&self.particles.pos, self.params.r_cut);
        let pos: Vec<[f64; 3]> = order
            .iter()
            .map(|&i| self.particles.pos[i as usize])
            .collect();
        let fluid: Vec<bool> = order
            .iter()
            .map(|&i| self.particles.phase[i as usize] == Phase::Fluid)
            .collect();
        let r2 = self.params.r_cut * self.params.r_cut;
        (0..pos.len())
            .into_par_iter()
            .filter(|&i| fluid[i])
            .map(|i| {
                let mut n = 0u64;
                grid.for_each_near(&pos[i], |j| {
                    let d2: f64 = (0..3).map(|k| (pos[i][k] - pos[j][k]).powi(2)).sum();
                    if j != i && d2 < r2 {
                        n += 1;
                    }
                });
                n
            })
            .sum()
    }

    /// Adds a fluid particle at a model position.
    pub fn add_particle(&mut self, pos: [f64; 3], temp: f64, id: u64) {
        self.particles.push(pos, temp, id);
        self.lists_dirty = true;
        self.carry = None;
    }
}

#[cfg(test)]
mod tests;
