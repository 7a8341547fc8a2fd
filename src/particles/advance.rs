//! The second half of a step, after the gather: for every particle, the semi-implicit
//! integration, the ground constraint and solidification, and what the next step needs from
//! the new state, in **one** parallel pass (each parallel loop costs a fork and a join, and
//! on the 2-core build machine a worker left idle for 20+ us falls asleep and takes 50-140 us
//! to wake: docs/performance_history.md).
//!
//! Reads: the gather's sums, the particles, the ground, and the positions the Verlet lists
//! were built at. Writes: positions, velocities, temperatures, phases, exposure and contact
//! (model units), and returns the rest ([`Advanced`]): the solid particles pushed hard
//! enough to wake, which particles to remove, the counters, and for the next step the fast
//! kernel's f32 copy of T and v, the particles past half the lists' skin and the dt
//! controller's maxima. Every item is per particle and every reduction an integer sum, a
//! maximum or an in-order concatenation: the same for any thread count.
//!
//! The scheme (MODEL.md section 5 explains why the obvious one fails) is in
//! [`crate::particles::stepper`]'s module docs.

use crate::particles::gather::Gather;
use crate::particles::ground::GroundModel;
use crate::particles::heat;
use crate::particles::params::{ModelParams, SolidParams};
use crate::particles::state::{Particles, Phase};
use crate::particles::stepper::TASK;
use crate::particles::team::Team;

/// Particles per task: the gather's ([`TASK`]), so that task k reads the gather's task k.
/// Three tasks of 4096 on the paper run's 8,500 active particles left one of two threads
/// idle (2 threads, 120k-unit state: 1.41 ms per step with 4096, 1.33 with 1024 and 512;
/// docs/performance_history.md).
const CHUNK: usize = TASK;

/// What one step needs besides the particles.
pub(crate) struct StepInputs<'a> {
    pub params: &'a ModelParams,
    pub solid: &'a SolidParams,
    pub ground: &'a GroundModel,
    pub dt: f64,
    /// The current Verlet lists' build; None when they are due for a rebuild anyway.
    pub built: Option<ListsBuilt<'a>>,
    /// Whether to return the f32 copy of T and v (the fast kernel's).
    pub want_tv: bool,
    pub team: &'a Team,
}

/// What finding the particles past half the Verlet lists' skin needs.
#[derive(Clone, Copy)]
pub(crate) struct ListsBuilt<'a> {
    /// Positions the lists were built at.
    pub at: &'a [[f64; 3]],
    /// Which particles have a list.
    pub wanted: &'a [bool],
    /// The squared displacement past which a particle has escaped
    /// ([`crate::particles::neighbours::VerletLists::escape_distance2`]).
    pub escape2: f64,
}

/// Counts of one step's pass.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Tally {
    pub nonfinite: u64,
    pub lost: u64,
    pub below: u64,
    pub solidified: u64,
    pub clamps: u64,
    pub max_speed: f64,
}

impl Tally {
    fn merge(self, b: Tally) -> Tally {
        Tally {
            nonfinite: self.nonfinite + b.nonfinite,
            lost: self.lost + b.lost,
            below: self.below + b.below,
            solidified: self.solidified + b.solidified,
            clamps: self.clamps + b.clamps,
            max_speed: self.max_speed.max(b.max_speed),
        }
    }
}

/// What the pass returns besides the new state.
pub(crate) struct Advanced {
    pub tally: Tally,
    /// Solid particles pushed harder than the wake force, in the order of the fluid
    /// particles that pushed them.
    pub pushed: Vec<u32>,
    /// False for the particles to remove (left the DEM, flew off, or not finite).
    pub keep: Vec<bool>,
    /// The particles that have moved more than half the skin since the lists were built
    /// (ascending); None when a fluid particle has no list or there are no lists
    /// ([`crate::particles::neighbours::VerletLists::valid_given`] reads it).
    pub escaped: Option<Vec<u32>>,
    /// Largest stiffness sum (eqs. 3, 11: sum |f_d'|) over every particle's gather.
    pub k_max: f64,
    /// Largest speed of a fluid particle kept.
    pub v_max: f64,
    /// T and v of every particle as f32 (empty unless asked for).
    pub tv: Vec<[f32; 4]>,
}

/// One particle's slices of the parallel arrays.
struct Chunk<'a> {
    base: usize,
    pos: &'a mut [[f64; 3]],
    vel: &'a mut [[f64; 3]],
    temp: &'a mut [f64],
    exposed: &'a mut [u8],
    contact: &'a mut [bool],
    phase: &'a mut [Phase],
    slow: &'a mut [u32],
    keep: &'a mut [bool],
    tv: Option<&'a mut [[f32; 4]]>,
}

/// The pass over every particle (see the module docs).
/// `sums`: the gather's tasks ([`crate::particles::gather::gather`]), each holding its fluid
/// particles' results in order. `tv`: the buffer for the f32 copy of T and v (the one this
/// step's gather read: every entry is written here, so reusing it saves a zeroed allocation
/// of 16 bytes per particle per step, on one thread).
pub(crate) fn advance(
    s: &StepInputs,
    parts: &mut Particles,
    sums: &[Vec<Gather>],
    mut tv: Vec<[f32; 4]>,
) -> Advanced {
    let n = parts.len();
    let mut keep = vec![true; n];
    tv.resize(if s.want_tv { n } else { 0 }, [0.0f32; 4]);
    let built = s.built.filter(|b| b.at.len() == n && b.wanted.len() == n);
    let c = CHUNK;
    let mut tvs = tv.chunks_mut(c);
    let chunks: Vec<Chunk> = parts
        .pos
        .chunks_mut(c)
        .zip(parts.vel.chunks_mut(c))
        .zip(parts.temp.chunks_mut(c))
        .zip(parts.exposed.chunks_mut(c))
        .zip(parts.contact.chunks_mut(c))
        .zip(parts.phase.chunks_mut(c))
        .zip(parts.slow_steps.chunks_mut(c))
        .zip(keep.chunks_mut(c))
        .enumerate()
        .map(
            |(k, (((((((pos, vel), temp), exposed), contact), phase), slow), keep))| Chunk {
                base: k * c,
                pos,
                vel,
                temp,
                exposed,
                contact,
                phase,
                slow,
                keep,
                tv: tvs.next(),
            },
        )
        .collect();
    let outs = s
        .team
        .map_items(chunks, |k, ch| advance_chunk(s, ch, &sums[k], built));
    let mut adv = Advanced {
        tally: Tally::default(),
        pushed: Vec::new(),
        keep: Vec::new(),
        escaped: built.map(|_| Vec::new()),
        k_max: 0.0,
        v_max: 0.0,
        tv: Vec::new(),
    };
    for o in outs {
        adv.tally = adv.tally.merge(o.tally);
        adv.pushed.extend(o.pushed);
        adv.escaped = match (adv.escaped, o.escaped) {
            (Some(mut a), Some(b)) => {
                a.extend(b);
                Some(a)
            }
            _ => None,
        };
        adv.k_max = adv.k_max.max(o.k_max);
        adv.v_max = adv.v_max.max(o.v_max);
    }
    adv.keep = keep;
    adv.tv = tv;
    adv
}

struct ChunkOut {
    tally: Tally,
    pushed: Vec<u32>,
    escaped: Option<Vec<u32>>,
    k_max: f64,
    v_max: f64,
}

fn advance_chunk(
    s: &StepInputs,
    ch: Chunk,
    sums: &[Gather],
    built: Option<ListsBuilt>,
) -> ChunkOut {
    let wake_force = s.solid.wake_force;
    let mut out = ChunkOut {
        tally: Tally::default(),
        pushed: Vec::new(),
        escaped: None,
        k_max: 0.0,
        v_max: 0.0,
    };
    // Integration, then the constraint: two tight loops over the chunk (one loop doing both
    // per particle ran slower at 1 thread).
    // The gather's results, one per fluid particle of the chunk, in order (the phases have
    // not changed since the gather).
    debug_assert_eq!(
        sums.len(),
        ch.phase.iter().filter(|&&ph| ph == Phase::Fluid).count()
    );
    let mut fluid_sums = sums.iter();
    for k in 0..ch.pos.len() {
        let (x, v, t) = (&mut ch.pos[k], &mut ch.vel[k], &mut ch.temp[k]);
        if ch.phase[k] == Phase::Solid {
            cool_solid(s, ch.exposed[k] as u32, ch.contact[k], t);
        } else if let Some(g) = fluid_sums.next() {
            out.k_max = out.k_max.max(g.stiffness);
            out.tally.clamps += integrate(s, g, x, v, t) as u64;
            ch.exposed[k] = heat::exposed_octants(g.occupied) as u8;
            ch.contact[k] = g.contact;
            if g.solid_push > wake_force {
                out.pushed.push(g.solid_j);
            }
        }
    }
    for k in 0..ch.pos.len() {
        if ch.phase[k] == Phase::Solid {
            continue;
        }
        let (x, v, t) = (&mut ch.pos[k], &mut ch.vel[k], ch.temp[k]);
        ch.keep[k] = constrain(
            s,
            x,
            v,
            t,
            &mut ch.phase[k],
            &mut ch.slow[k],
            &mut out.tally,
        );
        if ch.keep[k] && ch.phase[k] == Phase::Fluid {
            out.v_max = out.v_max.max(norm(v));
        }
    }
    // What the next step needs, in loops of their own over the chunk (branch-light).
    if let Some(tv) = ch.tv {
        for (k, tv) in tv.iter_mut().enumerate() {
            *tv = f32_tv(ch.temp[k], &ch.vel[k], ch.phase[k]);
        }
    }
    out.escaped = built.and_then(|b| {
        let (at, wanted) = (
            &b.at[ch.base..][..ch.pos.len()],
            &b.wanted[ch.base..][..ch.pos.len()],
        );
        let half2 = b.escape2;
        let mut escaped = Vec::new();
        let mut holds = true;
        for k in 0..ch.pos.len() {
            if ch.keep[k] {
                holds &= wanted[k] || ch.phase[k] != Phase::Fluid;
                if dist2(&ch.pos[k], &at[k]) > half2 {
                    escaped.push((ch.base + k) as u32);
                }
            }
        }
        holds.then_some(escaped)
    });
    out
}

/// A frozen particle cools to air at its last exposure, and to the ground on contact
/// (eqs. 9, 10).
#[inline(always)]
fn cool_solid(s: &StepInputs, exposed: u32, contact: bool, t: &mut f64) {
    let p = s.params;
    let mut dtemp = heat::air_cooling(p.k_ha, exposed, *t);
    if contact {
        dtemp += heat::ground_cooling(p.ground.k_hg, *t);
    }
    *t = (*t + s.dt * dtemp).max(0.0);
}

/// Semi-implicit Euler for a fluid particle (eq. 1 with implicit viscosity; the stepper's
/// module docs), the speed cap, and the heat of eqs. 8-10. Returns whether it was capped.
#[inline(always)]
fn integrate(s: &StepInputs, g: &Gather, x: &mut [f64; 3], v: &mut [f64; 3], t: &mut f64) -> bool {
    let (p, dt) = (s.params, s.dt);
    let (m, gz) = (p.m, -p.g);
    let vcap = 0.5 * p.c / dt;
    let denom = 1.0 + dt * g.damping / m;
    let ext = [0.0, 0.0, m * gz];
    let mut nv = [0.0; 3];
    for k in 0..3 {
        nv[k] = (v[k] + dt / m * (g.force[k] + ext[k] + g.vsum[k])) / denom;
    }
    let speed = norm(&nv);
    let clamped = speed > vcap;
    if clamped {
        let f = vcap / speed;
        nv = nv.map(|c| c * f);
    }
    for k in 0..3 {
        x[k] += dt * nv[k];
    }
    *v = nv;
    *t = (*t + dt * g.dtemp).max(0.0);
    clamped
}

/// The ground constraint and solidification of a fluid particle; false when it is to be
/// removed (not finite, off the DEM, or flown off above it). No particle ends a step below
/// the terrain: it is put back on the surface and loses its velocity into the ground.
#[inline(always)]
pub(crate) fn constrain(
    s: &StepInputs,
    x: &mut [f64; 3],
    v: &mut [f64; 3],
    temp: f64,
    phase: &mut Phase,
    slow: &mut u32,
    tally: &mut Tally,
) -> bool {
    let ground = s.ground;
    if !(x.iter().chain(v.iter()).all(|c| c.is_finite()) && temp.is_finite()) {
        tally.nonfinite += 1;
        return false;
    }
    let Some(h) = ground.surface(x[0], x[1]) else {
        tally.lost += 1;
        return false;
    };
    if x[2] > ground.top() + 1000.0 * s.params.c {
        tally.lost += 1;
        return false;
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
        tally.below += 1;
    }
    let speed = norm(v);
    tally.max_speed = tally.max_speed.max(speed);
    if temp < s.solid.temperature && speed < s.solid.speed {
        *slow += 1;
        // Only cold, slow particles get here: the window's division (where `[solid] time`
        // is set) is not paid per particle.
        if *slow >= s.solid.window_steps(s.dt) {
            *phase = Phase::Solid;
            *v = [0.0; 3];
            tally.solidified += 1;
        }
    } else {
        *slow = 0;
    }
    true
}

/// The length of a vector (a speed).
#[inline(always)]
pub(crate) fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[inline(always)]
fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// The fast kernel's packed f32 temperature and velocity of one particle, the sign bit of
/// the temperature holding its phase (set for solid lava), so that the kernel reads a
/// neighbour's phase with its T and v instead of with a load of its own. Temperatures are
/// never negative (the integration clamps them at 0, a scene refuses a negative one), so
/// the magnitude is the temperature: `|T|` is what the kernel reads (-0.0 for a solid
/// particle at 0).
#[inline(always)]
pub(crate) fn f32_tv(t: f64, v: &[f64; 3], phase: Phase) -> [f32; 4] {
    let t = (t as f32).abs();
    let t = if phase == Phase::Solid { -t } else { t };
    [t, v[0] as f32, v[1] as f32, v[2] as f32]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::synthetic;

    #[test]
    fn the_f32_copy_carries_the_phase_in_the_sign_of_its_temperature() {
        let v = [0.25, -0.5, 1.0];
        for t in [0.0, 1e-30, 850.0, 1000.0] {
            let [fluid, ..] = f32_tv(t, &v, Phase::Fluid);
            let [solid, vx, vy, vz] = f32_tv(t, &v, Phase::Solid);
            assert!(
                !fluid.is_sign_negative() && solid.is_sign_negative(),
                "T = {t}"
            );
            assert_eq!(fluid.to_bits(), (t as f32).to_bits());
            assert_eq!(solid.abs().to_bits(), (t as f32).to_bits());
            assert_eq!([vx, vy, vz], [0.25, -0.5, 1.0]);
        }
    }

    /// Model time a cold particle resting on flat ground takes to become solid at step `dt`.
    fn time_to_solid(solid: &SolidParams, dt: f64) -> f64 {
        let params = ModelParams::paper();
        let ground = GroundModel::new(
            synthetic::plane(20, 1.0, 0.0).expect("dem"),
            1.0,
            params.ground.spacing,
        );
        let team = Team::new(1);
        let s = StepInputs {
            params: &params,
            solid,
            ground: &ground,
            dt,
            built: None,
            want_tv: false,
            team: &team,
        };
        let h = ground.surface(10.0, 10.0).expect("on the DEM");
        let (mut x, mut v) = ([10.0, 10.0, h], [0.0; 3]);
        let (mut phase, mut slow, mut tally) = (Phase::Fluid, 0, Tally::default());
        let mut steps = 0;
        while phase == Phase::Fluid {
            assert!(constrain(
                &s, &mut x, &mut v, 800.0, &mut phase, &mut slow, &mut tally
            ));
            steps += 1;
            assert!(steps < 100_000, "never solid");
        }
        steps as f64 * dt
    }

    /// `[solid] time` is a window of model time, the same at any dt; `steps` counts steps,
    /// so its window grows with dt.
    #[test]
    fn the_solidification_window_is_model_time_where_time_is_set() {
        let by_time = SolidParams {
            time: Some(50.0),
            ..SolidParams::default()
        };
        for dt in [0.25, 0.5, 0.6, 1.0] {
            let t = time_to_solid(&by_time, dt);
            assert!((50.0..50.0 + dt).contains(&t), "dt {dt}: solid after {t}");
        }
        let by_steps = SolidParams::default();
        assert_eq!(time_to_solid(&by_steps, 0.25), 50.0);
        assert_eq!(time_to_solid(&by_steps, 0.5), 100.0);
    }
}
