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

use crate::particles::forces;
use crate::particles::ground::GroundModel;
use crate::particles::heat;
use crate::particles::neighbours::CellGrid;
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
}

/// Per-particle results of the gather.
#[derive(Clone, Copy, Default)]
struct Gather {
    force: [f64; 3],
    vsum: [f64; 3],
    damping: f64,
    dtemp: f64,
    stiffness: f64,
    occupied: u8,
    contact: bool,
    /// Largest repulsive pair force from a solid neighbour, and that neighbour.
    solid_push: f64,
    solid_j: u32,
}

/// A unit vector for two particles at the same point, from their ids: deterministic, and
/// opposite for the two members of the pair.
fn coincident_direction(id_i: u64, id_j: u64) -> [f64; 3] {
    let (a, b) = if id_i < id_j {
        (id_i, id_j)
    } else {
        (id_j, id_i)
    };
    let mut z = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.rotate_left(29);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    let u = (z >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
    let sign = if id_i < id_j { 1.0 } else { -1.0 };
    [sign * u.cos(), sign * u.sin(), 0.0]
}

/// What a checkpoint needs to continue a simulation bit for bit (the ground is rebuilt
/// from the DEM, the neighbour grid from the particles).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimState {
    pub particles: Particles,
    pub time: f64,
    pub counters: Counters,
    pub dt_next: f64,
}

/// The simulation state of one eruption.
pub struct Simulation {
    pub params: ModelParams,
    pub solid: SolidParams,
    pub ground: GroundModel,
    pub particles: Particles,
    pub time: f64,
    pub counters: Counters,
    pub dt_mode: TimeStep,
    dt_next: f64,
    grid: CellGrid,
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
            dt_next: 0.1,
            grid: CellGrid::default(),
        }
    }

    /// The state to save in a checkpoint.
    pub fn snapshot(&self) -> SimState {
        SimState {
            particles: self.particles.clone(),
            time: self.time,
            counters: self.counters.clone(),
            dt_next: self.dt_next,
        }
    }

    /// Continues from a saved state.
    pub fn restore(&mut self, state: SimState) {
        self.particles = state.particles;
        self.time = state.time;
        self.counters = state.counters;
        self.dt_next = state.dt_next;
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
            let reach = self.params.r_cut;
            let p = &self.particles;
            self.ground.ensure_tiles(
                p.pos
                    .iter()
                    .zip(&p.phase)
                    .filter(|(_, ph)| **ph == Phase::Fluid)
                    .map(|(x, _)| x),
                reach,
            );
            let (grid, order) = CellGrid::build(&self.particles.pos, reach);
            self.particles.permute(&order);
            self.grid = grid;
            let sums = self.gather();
            self.integrate(&sums, dt);
            self.wake(&sums);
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
        let p = &self.params;
        let parts = &self.particles;
        let grid = &self.grid;
        let ground = &self.ground;
        let r2max = p.r_cut * p.r_cut;
        (0..parts.len())
            .into_par_iter()
            .map(|i| {
                let mut g = Gather::default();
                if parts.phase[i] == Phase::Solid {
                    return g;
                }
                let xi = parts.pos[i];
                let ti = parts.temp[i];
                grid.for_each_near(&xi, |j| {
                    if j == i {
                        return;
                    }
                    let xj = parts.pos[j];
                    let d = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    if r2 >= r2max {
                        return;
                    }
                    let r = r2.sqrt();
                    let e = if r > 1e-12 {
                        [d[0] / r, d[1] / r, d[2] / r]
                    } else {
                        coincident_direction(parts.id[i], parts.id[j])
                    };
                    let tj = parts.temp[j];
                    let t_ij = forces::pair_temperature(ti, tj);
                    let k2 = forces::cohesion_k2(p, t_ij);
                    let fd = forces::pressure(p, r, k2);
                    let w = forces::weight(p, r);
                    let kw = forces::viscosity_kv(p, t_ij) * w;
                    let vj = parts.vel[j];
                    for k in 0..3 {
                        g.force[k] += fd * e[k];
                        g.vsum[k] += kw * vj[k];
                    }
                    g.damping += kw;
                    g.dtemp += heat::conduction(p.k_h, ti, tj, w);
                    g.stiffness += forces::pressure_stiffness(p, r, k2);
                    g.occupied |= 1 << heat::octant(-d[0], -d[1], -d[2]);
                    if parts.phase[j] == Phase::Solid && fd > g.solid_push {
                        g.solid_push = fd;
                        g.solid_j = j as u32;
                    }
                });
                let gp = &p.ground;
                ground.for_each_near(&xi, p.r_cut, |q| {
                    let d = [xi[0] - q[0], xi[1] - q[1], xi[2] - q[2]];
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    if r2 >= r2max {
                        return;
                    }
                    let r = r2.sqrt();
                    g.occupied |= 1 << heat::octant(-d[0], -d[1], -d[2]);
                    if r < gp.r_g {
                        g.contact = true;
                    }
                    if r < gp.r0 {
                        let e = if r > 1e-12 {
                            [d[0] / r, d[1] / r, d[2] / r]
                        } else {
                            [0.0, 0.0, 1.0]
                        };
                        let f = forces::ground_pressure(p.c, gp, r, ti);
                        for k in 0..3 {
                            g.force[k] += f * e[k];
                        }
                        g.stiffness += forces::ground_stiffness(p.c, gp, r, ti);
                    }
                });
                if g.contact {
                    g.damping += forces::ground_viscosity_kv(gp, ti);
                    g.dtemp += heat::ground_cooling(gp.k_hg, ti);
                }
                g.dtemp += heat::air_cooling(p.k_ha, heat::exposed_octants(g.occupied), ti);
                g
            })
            .collect()
    }

    fn integrate(&mut self, sums: &[Gather], dt: f64) {
        let p = &self.params;
        let (m, gz) = (p.m, -p.g);
        let vcap = 0.5 * p.c / dt;
        let (k_ha, k_hg) = (p.k_ha, p.ground.k_hg);
        let parts = &mut self.particles;
        let clamps: u64 = parts
            .pos
            .par_iter_mut()
            .zip(parts.vel.par_iter_mut())
            .zip(parts.temp.par_iter_mut())
            .zip(
                parts
                    .exposed
                    .par_iter_mut()
                    .zip(parts.contact.par_iter_mut()),
            )
            .zip(parts.phase.par_iter().zip(sums.par_iter()))
            .map(|((((x, v), t), (exposed, contact)), (phase, g))| {
                if *phase == Phase::Solid {
                    // Frozen in place; it still cools to air and ground at its last exposure.
                    let mut dtemp = heat::air_cooling(k_ha, *exposed as u32, *t);
                    if *contact {
                        dtemp += heat::ground_cooling(k_hg, *t);
                    }
                    *t = (*t + dt * dtemp).max(0.0);
                    return 0;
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
                clamped as u64
            })
            .sum();
        self.counters.speed_clamps += clamps;
    }

    /// Crust breaking (phenomenon 6): a solid particle pushed harder than `wake_force` by a
    /// fluid neighbour becomes fluid again. Serial, in index order: deterministic.
    fn wake(&mut self, sums: &[Gather]) {
        for (i, g) in sums.iter().enumerate() {
            if self.particles.phase[i] == Phase::Fluid && g.solid_push > self.solid.wake_force {
                let j = g.solid_j as usize;
                if self.particles.phase[j] == Phase::Solid {
                    self.particles.phase[j] = Phase::Fluid;
                    self.particles.slow_steps[j] = 0;
                    self.counters.woken += 1;
                }
            }
        }
    }

    fn constrain_and_solidify(&mut self) {
        let escape = self.ground.top() + 1000.0 * self.params.c;
        let n = self.particles.len();
        let mut keep = vec![true; n];
        let mut removed = false;
        for (i, k) in keep.iter_mut().enumerate() {
            let parts = &mut self.particles;
            let x = parts.pos[i];
            let v = parts.vel[i];
            if !(x.iter().chain(v.iter()).all(|c| c.is_finite()) && parts.temp[i].is_finite()) {
                self.counters.nonfinite_events += 1;
                *k = false;
                removed = true;
                continue;
            }
            let Some(h) = self.ground.surface(x[0], x[1]) else {
                self.counters.lost += 1;
                *k = false;
                removed = true;
                continue;
            };
            if x[2] > escape {
                self.counters.lost += 1;
                *k = false;
                removed = true;
                continue;
            }
            if x[2] < h {
                parts.pos[i][2] = h;
                if let Some(nrm) = self.ground.normal(x[0], x[1]) {
                    let vn = v[0] * nrm[0] + v[1] * nrm[1] + v[2] * nrm[2];
                    if vn < 0.0 {
                        for c in 0..3 {
                            parts.vel[i][c] -= vn * nrm[c];
                        }
                    }
                }
            }
            if parts.pos[i][2] < h - 1e-9 {
                self.counters.below_ground += 1;
            }
            if parts.phase[i] == Phase::Fluid {
                let v = parts.vel[i];
                let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                self.counters.max_speed = self.counters.max_speed.max(speed);
                if parts.temp[i] < self.solid.temperature && speed < self.solid.speed {
                    parts.slow_steps[i] += 1;
                    if parts.slow_steps[i] >= self.solid.steps {
                        parts.phase[i] = Phase::Solid;
                        parts.vel[i] = [0.0; 3];
                        self.counters.solidified += 1;
                    }
                } else {
                    parts.slow_steps[i] = 0;
                }
            }
        }
        if removed {
            self.particles.retain(&keep);
        }
    }

    fn control_dt(&mut self, sums: &[Gather]) {
        if self.dt_mode != TimeStep::Auto {
            return;
        }
        let parts = &self.particles;
        // sums were gathered before removals; use the stiffness maximum over all of them.
        let k_max = sums.iter().map(|g| g.stiffness).fold(0.0, f64::max);
        let v_max = parts
            .vel
            .iter()
            .zip(&parts.phase)
            .filter(|(_, ph)| **ph == Phase::Fluid)
            .map(|(v, _)| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .fold(0.0, f64::max);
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
    }
}
