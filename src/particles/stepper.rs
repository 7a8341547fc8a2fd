//! One time step of the lava model: neighbour gather (forces of eqs. 1-7 and 11, heat of
//! eqs. 8-10), semi-implicit integration, the ground constraint, solidification and waking.
//!
//! Scheme (MODEL.md section 5 explains why the obvious one fails):
//! - Viscosity is integrated **implicitly per particle** (Jacobi form): with D_i the sum of
//!   the particle's viscous coefficients (lava pairs k_v w_ij, plus k_vg on ground contact),
//!   `v' = (v + dt/m (F + m g + sum_j k_v w_ij v_j)) / (1 + dt D_i / m)`. The update matrix
//!   has spectral radius <= 1 for any dt, so cold, stiff lava cannot gain energy.
//! - Positions follow with the new velocity (symplectic Euler).
//! - dt = "auto": `dt = min(0.5, 1 / omega_max, 0.25 c / v_max)`, floored at 0.01, where
//!   omega_max^2 = max_i sum_j |f_d'(r_ij)| / m over fluid particles (lava and ground
//!   pairs), from the previous step. A fixed dt is used as given.
//! - Whatever dt, a particle moves at most half a spacing per step: speeds are clamped to
//!   0.5 c / dt (counted in `speed_clamps`); this keeps the paper's dt = 1 bounded.
//! - No particle ends a step below the terrain: it is put back on the surface and loses its
//!   velocity into the ground.

use rayon::prelude::*;

use crate::particles::dormant::Dormant;
use crate::particles::gather::{self, Gather, PairKernel};
use crate::particles::ground::GroundModel;
use crate::particles::heat;
use crate::particles::neighbours::{CellGrid, VerletLists};
use crate::particles::params::{ModelParams, SolidParams};
use crate::particles::state::{Particles, Phase};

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
/// Particles per parallel task at least: below a few thousand particles, splitting the
/// per-step loops over threads costs more than it saves.
pub(crate) const MIN_CHUNK: usize = 128;
/// The same for loops that do a few dozen operations per particle (the dt maxima, the list
/// check), and the chunk of the integration and the ground constraint, which run a plain
/// loop per chunk: below this, waking a second thread costs more than the loop (measured on
/// the paper scene, docs/performance.md). The split never changes a result: every loop is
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
/// are rebuilt once a particle has moved skin / 2 (benchmarked in docs/performance.md).
pub const SKIN_FRACTION: f64 = 0.3;

/// Default [`Simulation::dormant_batch`].
pub const DORMANT_BATCH: usize = 1024;

/// The simulation state of one eruption.
pub struct Simulation {
    pub params: ModelParams,
    pub solid: SolidParams,
    pub ground: GroundModel,
    pub particles: Particles,
    pub time: f64,
    pub counters: Counters,
    pub dt_mode: TimeStep,
    /// How the lava pair laws are evaluated (default exact).
    pub kernel: PairKernel,
    dt_next: f64,
    lists: VerletLists,
    /// Particles were added, removed or woken: rebuild the lists at the next step.
    lists_dirty: bool,
    /// Solid particles out of the flow's reach, out of the per-step work.
    dormant: Dormant,
    /// Set idle solid particles aside once at least this many (and an eighth of the dormant
    /// store, so re-sorting the store stays amortised) are idle.
    pub dormant_batch: usize,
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
            lists_dirty: true,
            dormant: Dormant::default(),
            dormant_batch: DORMANT_BATCH,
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

    /// Continues from a saved state.
    pub fn restore(&mut self, state: SimState) {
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
            self.lists = VerletLists::build_any_order(&at, &wanted, self.params.r_cut, self.skin());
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

    /// Rebuilds the cell order and the neighbour lists when particles changed or moved more
    /// than half the skin since the last build.
    fn refresh_lists(&mut self) {
        let parts = &self.particles;
        if !self.lists_dirty
            && self
                .lists
                .valid_for(&parts.pos, |i| parts.phase[i] == Phase::Fluid)
        {
            return;
        }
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
            let near = self.dormant.near(&fluid);
            if !near.is_empty() {
                let back = self.dormant.take(&near, self.time, k_ha, k_hg);
                self.particles.append(back);
            }
        }
        self.build_lists(reach);
        // Solid lava out of every fluid particle's reach is set aside, in batches: each
        // batch re-sorts the dormant store, so a batch is at least an eighth of it.
        let n = self.particles.len();
        let mut active = vec![false; n];
        for i in 0..n {
            if self.particles.phase[i] == Phase::Fluid {
                active[i] = true;
                for &j in self.lists.of(i) {
                    active[j as usize] = true;
                }
            }
        }
        let idle = active.iter().filter(|a| !**a).count();
        if idle > 0 && idle >= self.dormant_batch.max(self.dormant.len() / 8) {
            let out = self.particles.split_off_where(&active);
            self.dormant.add(out, self.time, reach);
            self.build_lists(reach);
        }
        self.lists_dirty = false;
        self.counters.list_builds += 1;
    }

    fn build_lists(&mut self, reach: f64) {
        let parts = &self.particles;
        self.ground.ensure_tiles(
            parts
                .pos
                .iter()
                .zip(&parts.phase)
                .filter(|(_, ph)| **ph == Phase::Fluid)
                .map(|(x, _)| x),
            reach,
        );
        let (grid, order) = CellGrid::build(&self.particles.pos, reach);
        self.particles.permute(&order);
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
        if n > 0 {
            self.refresh_lists();
            let sums = self.gather();
            let pushed = self.integrate(&sums, dt);
            self.wake(&pushed);
            self.constrain_and_solidify();
            self.control_dt(&sums);
        }
        self.time += dt;
        let c = &mut self.counters;
        c.steps += 1;
        c.dt_min = c.dt_min.min(dt);
        c.dt_max = c.dt_max.max(dt);
        dt
    }

    fn gather(&self) -> Vec<Gather> {
        gather::gather(
            &self.params,
            &self.particles,
            &self.lists,
            &self.ground,
            self.kernel,
        )
    }

    /// Integrates every particle and returns the solid neighbours that fluid particles pushed
    /// harder than `wake_force`, in the fluid particles' index order (found here,
    /// in the parallel pass, so that no serial pass over the particles stands between the
    /// integration and the ground constraint: a worker left idle for more than about 20 us
    /// falls asleep and takes 50-140 us to wake on the 2-core build machine).
    fn integrate(&mut self, sums: &[Gather], dt: f64) -> Vec<u32> {
        let p = &self.params;
        let wake_force = self.solid.wake_force;
        let (m, gz) = (p.m, -p.g);
        let vcap = 0.5 * p.c / dt;
        let (k_ha, k_hg) = (p.k_ha, p.ground.k_hg);
        let parts = &mut self.particles;
        // In chunks: a plain loop per chunk (a six-way zip of per-item parallel iterators
        // cost more than the loop body).
        let (clamps, pushed): (u64, Vec<u32>) = parts
            .pos
            .par_chunks_mut(LIGHT_CHUNK)
            .zip(parts.vel.par_chunks_mut(LIGHT_CHUNK))
            .zip(parts.temp.par_chunks_mut(LIGHT_CHUNK))
            .zip(
                parts
                    .exposed
                    .par_chunks_mut(LIGHT_CHUNK)
                    .zip(parts.contact.par_chunks_mut(LIGHT_CHUNK)),
            )
            .zip(
                parts
                    .phase
                    .par_chunks(LIGHT_CHUNK)
                    .zip(sums.par_chunks(LIGHT_CHUNK)),
            )
            .map(|((((xs, vs), ts), (es, cs)), (phs, gs))| {
                let mut clamps = 0;
                let mut pushed = Vec::new();
                let items = xs.iter_mut().zip(vs).zip(ts).zip(es.iter_mut().zip(cs));
                for ((((x, v), t), (exposed, contact)), (phase, g)) in items.zip(phs.iter().zip(gs))
                {
                    if *phase == Phase::Solid {
                        // Frozen in place; it still cools to air and ground at its last
                        // exposure.
                        let mut dtemp = heat::air_cooling(k_ha, *exposed as u32, *t);
                        if *contact {
                            dtemp += heat::ground_cooling(k_hg, *t);
                        }
                        *t = (*t + dt * dtemp).max(0.0);
                        continue;
                    }
                    let denom = 1.0 + dt * g.damping / m;
                    let ext = [0.0, 0.0, m * gz];
                    let mut nv = [0.0; 3];
                    for k in 0..3 {
                        nv[k] = (v[k] + dt / m * (g.force[k] + ext[k] + g.vsum[k])) / denom;
                    }
                    let speed = (nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]).sqrt();
                    let clamped = speed > vcap;
                    if clamped {
                        let s = vcap / speed;
                        nv = nv.map(|c| c * s);
                    }
                    for k in 0..3 {
                        x[k] += dt * nv[k];
                    }
                    *v = nv;
                    *t = (*t + dt * g.dtemp).max(0.0);
                    *exposed = heat::exposed_octants(g.occupied) as u8;
                    *contact = g.contact;
                    clamps += clamped as u64;
                    if g.solid_push > wake_force {
                        pushed.push(g.solid_j);
                    }
                }
                (clamps, pushed)
            })
            .reduce(
                || (0, Vec::new()),
                |(ca, mut pa), (cb, pb)| {
                    pa.extend(pb);
                    (ca + cb, pa)
                },
            );
        self.counters.speed_clamps += clamps;
        pushed
    }

    /// Crust breaking (phenomenon 6): a solid particle pushed harder than `wake_force` by a
    /// fluid neighbour becomes fluid again. Serial, in index order: deterministic. The woken
    /// particle gets the list the last build would have given it (it has not moved since:
    /// solid particles are frozen), so a wake does not force a rebuild (the paper's run has
    /// 746,000 wakes in 2 million steps; 15 % fewer rebuilds on its 270,000-unit state).
    /// `pushed`: the solid particles pushed harder than `wake_force`, in the order of the
    /// fluid particles that pushed them (from [`Simulation::integrate`]).
    fn wake(&mut self, pushed: &[u32]) {
        for &j in pushed {
            let j = j as usize;
            if self.particles.phase[j] == Phase::Solid {
                self.particles.phase[j] = Phase::Fluid;
                self.particles.slow_steps[j] = 0;
                self.counters.woken += 1;
                if !self.lists_dirty {
                    let reach = self.reach();
                    let at = &self.particles.pos[j];
                    self.ground.ensure_tiles(std::iter::once(at), reach);
                    self.lists.add_list(j);
                }
            }
        }
    }

    /// The ground constraint and solidification, per particle in parallel; the counters are
    /// summed afterwards (integer sums and a max: the same for any thread count).
    fn constrain_and_solidify(&mut self) {
        #[derive(Default)]
        struct Tally {
            nonfinite: u64,
            lost: u64,
            below: u64,
            solidified: u64,
            max_speed: f64,
        }
        let escape = self.ground.top() + 1000.0 * self.params.c;
        let ground = &self.ground;
        let solid = &self.solid;
        let parts = &mut self.particles;
        let mut keep = vec![true; parts.len()];
        let tally = parts
            .pos
            .par_chunks_mut(LIGHT_CHUNK)
            .zip(parts.vel.par_chunks_mut(LIGHT_CHUNK))
            .zip(parts.temp.par_chunks(LIGHT_CHUNK))
            .zip(
                parts
                    .phase
                    .par_chunks_mut(LIGHT_CHUNK)
                    .zip(parts.slow_steps.par_chunks_mut(LIGHT_CHUNK)),
            )
            .zip(keep.par_chunks_mut(LIGHT_CHUNK))
            .map(|((((xs, vs), temps), (phs, slows)), ks)| {
                let mut t = Tally::default();
                let items = xs
                    .iter_mut()
                    .zip(vs)
                    .zip(temps)
                    .zip(phs.iter_mut().zip(slows));
                for ((((x, v), temp), (phase, slow)), k) in items.zip(ks) {
                    if *phase == Phase::Solid {
                        // Frozen: it stays where it froze, on or above the terrain.
                        continue;
                    }
                    if !(x.iter().chain(v.iter()).all(|c| c.is_finite()) && temp.is_finite()) {
                        t.nonfinite += 1;
                        *k = false;
                        continue;
                    }
                    let Some(h) = ground.surface(x[0], x[1]) else {
                        t.lost += 1;
                        *k = false;
                        continue;
                    };
                    if x[2] > escape {
                        t.lost += 1;
                        *k = false;
                        continue;
                    }
                    if x[2] < h {
                        x[2] = h;
                        if let Some(nrm) = ground.normal(x[0], x[1]) {
                            let vn = v[0] * nrm[0] + v[1] * nrm[1] + v[2] * nrm[2];
                            if vn < 0.0 {
                                for c in 0..3 {
                                    v[c] -= vn * nrm[c];
                                }
                            }
                        }
                    }
                    if x[2] < h - 1e-9 {
                        t.below += 1;
                    }
                    let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    t.max_speed = t.max_speed.max(speed);
                    if *temp < solid.temperature && speed < solid.speed {
                        *slow += 1;
                        if *slow >= solid.steps {
                            *phase = Phase::Solid;
                            *v = [0.0; 3];
                            t.solidified += 1;
                        }
                    } else {
                        *slow = 0;
                    }
                }
                t
            })
            .reduce(Tally::default, |a, b| Tally {
                nonfinite: a.nonfinite + b.nonfinite,
                lost: a.lost + b.lost,
                below: a.below + b.below,
                solidified: a.solidified + b.solidified,
                max_speed: a.max_speed.max(b.max_speed),
            });
        let c = &mut self.counters;
        c.nonfinite_events += tally.nonfinite;
        c.lost += tally.lost;
        c.below_ground += tally.below;
        c.solidified += tally.solidified;
        c.max_speed = c.max_speed.max(tally.max_speed);
        if tally.nonfinite + tally.lost > 0 {
            self.particles.retain(&keep);
            if !self.lists_dirty {
                self.lists.retain(&keep);
            }
        }
    }

    fn control_dt(&mut self, sums: &[Gather]) {
        if self.dt_mode != TimeStep::Auto {
            return;
        }
        let parts = &self.particles;
        // sums were gathered before removals; use the stiffness maximum over all of them.
        let k_max = sums
            .par_iter()
            .with_min_len(LIGHT_CHUNK)
            .map(|g| g.stiffness)
            .reduce(|| 0.0, f64::max);
        let v_max = parts
            .vel
            .par_iter()
            .zip(parts.phase.par_iter())
            .with_min_len(LIGHT_CHUNK)
            .filter(|(_, ph)| **ph == Phase::Fluid)
            .map(|(v, _)| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .reduce(|| 0.0, f64::max);
        let omega = (k_max / self.params.m).sqrt();
        let mut dt = STABLE_DT;
        if omega > 0.0 {
            dt = dt.min(1.0 / omega);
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
    }
}
