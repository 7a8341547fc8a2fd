//! The per-step gather: for every fluid particle, the sums over its lava neighbours (eqs.
//! 3-8) and its ground particles (eqs. 10, 11) and its air exposure (eq. 9), which the
//! integrator in [`crate::particles::stepper`] turns into a step.
//!
//! Reads: positions, velocities, temperatures, phases (model units) and the Verlet lists.
//! Writes: one `Gather` per particle; nothing is shared between particles, so the result
//! is the same for any thread count.
//!
//! Two kernels compute the lava pairs ([`PairKernel`]): `Exact` in f64 with libm's `exp`
//! (the default; every figure in docs/validation.md was made with it), and `Fast`
//! (`particles::fast_pairs`), single precision in SIMD lanes with f32 partial sums;
//! each particle's totals are f64 in both.

use crate::particles::fast_pairs::{FastPairs, Scratch, TvCopy};
use crate::particles::forces;
use crate::particles::ground_lists::GroundQuery;
use crate::particles::heat;
use crate::particles::neighbours::VerletLists;
use crate::particles::params::ModelParams;
use crate::particles::state::{Particles, Phase};
use crate::particles::stepper::TASK;
use crate::particles::team::Team;

/// How the lava pair laws (eqs. 3, 4, 6, 7, 8) are evaluated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PairKernel {
    /// f64 throughout, libm `exp`: the reference.
    #[default]
    Exact,
    /// f32 pair laws in SIMD lanes with a polynomial `exp` (within 2e-6 of each law's
    /// scale), f32 partial sums with f64 totals: 1.5x faster per step on the 10k-1M blocks
    /// (docs/performance.md); its effect on footprints is measured by `lavascape tradeoff
    /// --kernels exact,fast` (docs/tradeoff.md).
    Fast,
}

impl std::str::FromStr for PairKernel {
    type Err = String;

    /// `"exact"` or `"fast"`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "exact" => Ok(PairKernel::Exact),
            "fast" => Ok(PairKernel::Fast),
            _ => Err(format!("unknown kernel {s:?}: use exact or fast")),
        }
    }
}

impl PairKernel {
    pub fn name(self) -> &'static str {
        match self {
            PairKernel::Exact => "exact",
            PairKernel::Fast => "fast",
        }
    }
}

/// Per-particle results of the gather.
#[derive(Clone, Copy, Default)]
pub(crate) struct Gather {
    pub force: [f64; 3],
    pub vsum: [f64; 3],
    pub damping: f64,
    pub dtemp: f64,
    pub stiffness: f64,
    pub occupied: u8,
    pub contact: bool,
    /// Largest repulsive pair force from a solid neighbour, and that neighbour.
    pub solid_push: f64,
    pub solid_j: u32,
}

/// A unit vector for two particles at the same point, from their ids: deterministic, and
/// opposite for the two members of the pair.
pub(crate) fn coincident_direction(id_i: u64, id_j: u64) -> [f64; 3] {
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

/// The gather of every fluid particle, in tasks of [`TASK`] particles: element k holds the
/// fluid particles among `k * TASK..`, in order (solid ones gather nothing). `tv`: every
/// particle's T and v as f32 for the fast kernel (the last step's pass's, or a buffer to
/// refill); its buffer is returned with the sums, for the step's pass to write the next
/// step's copy into.
pub(crate) fn gather(
    p: &ModelParams,
    parts: &Particles,
    lists: &VerletLists,
    ground: GroundQuery,
    kernel: PairKernel,
    tv: TvCopy,
    team: &Team,
) -> (Vec<Vec<Gather>>, Vec<[f32; 4]>) {
    let (fast, unused) = match kernel {
        PairKernel::Fast => (Some(FastPairs::new(p, parts, tv, team)), Vec::new()),
        PairKernel::Exact => (None, tv.values),
    };
    let n = parts.len();
    // Each task allocates its own results: a serial allocation of all of them before the
    // loop cost 10-20 % of the gather at two threads.
    let sums = team.map(n.div_ceil(TASK), |k| {
        let range = k * TASK..((k + 1) * TASK).min(n);
        let mut out = Vec::with_capacity(range.len());
        SCRATCH.with_borrow_mut(|s| {
            for i in range {
                if parts.phase[i] == Phase::Fluid {
                    let mut g = Gather::default();
                    match &fast {
                        Some(f) => f.lava_pairs(parts, lists.of(i), i, s, &mut g),
                        None => exact_lava_pairs(p, parts, lists.of(i), i, &mut g),
                    }
                    ground_pairs(p, ground, i, parts.pos[i], parts.temp[i], &mut g);
                    out.push(g);
                }
            }
        });
        out
    });
    (sums, fast.map_or(unused, FastPairs::into_tv))
}

thread_local! {
    /// The fast kernel's batch buffer, one per thread and reused by every task it runs: no
    /// content carries over from one particle to the next (pass 1 writes every lane that
    /// pass 2 reads, the padding included), and a zeroed 3 KB buffer per task of 128
    /// particles cost 1-2 % of a step in `memset`.
    static SCRATCH: std::cell::RefCell<Box<Scratch>> = std::cell::RefCell::new(Box::default());
}

/// The lava pairs of fluid particle i, in f64 with libm `exp`.
fn exact_lava_pairs(p: &ModelParams, parts: &Particles, list: &[u32], i: usize, g: &mut Gather) {
    let r2max = p.r_cut * p.r_cut;
    let xi = parts.pos[i];
    let ti = parts.temp[i];
    for &j in list {
        let j = j as usize;
        let xj = parts.pos[j];
        let d = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if r2 >= r2max {
            continue;
        }
        let r = r2.sqrt();
        let e = if r > 1e-12 {
            let inv = 1.0 / r;
            [d[0] * inv, d[1] * inv, d[2] * inv]
        } else {
            coincident_direction(parts.id[i], parts.id[j])
        };
        let tj = parts.temp[j];
        let t_ij = forces::pair_temperature(ti, tj);
        let (k2, kv) = forces::cohesion_and_viscosity(p, t_ij);
        let fd = forces::pressure(p, r, k2);
        let w = forces::weight(p, r);
        let kw = kv * w;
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
    }
}

/// The ground particles near a fluid particle at `xi` with temperature `ti` (eq. 11), its
/// ground contact (eq. 10 and the ground viscosity) and its air cooling (eq. 9), which needs
/// every neighbour's octant and so comes last.
fn ground_pairs(
    p: &ModelParams,
    ground: GroundQuery,
    i: usize,
    xi: [f64; 3],
    ti: f64,
    g: &mut Gather,
) {
    let gp = &p.ground;
    // One exp per lava particle, and only for those with ground within R0.
    let mut k20 = None;
    // Beyond both R_g and R0 a point only marks its octant: no square root there (the bound
    // is widened far above rounding, so the tests on r below decide as before).
    let reach = gp.r_g.max(gp.r0) * (1.0 + 1e-9);
    let reach2 = reach * reach;
    let near = |d: [f64; 3], r2: f64| {
        let r = r2.sqrt();
        if r < gp.r_g {
            g.contact = true;
        }
        if r < gp.r0 {
            let e = if r > 1e-12 {
                [d[0] / r, d[1] / r, d[2] / r]
            } else {
                [0.0, 0.0, 1.0]
            };
            let k20 = *k20.get_or_insert_with(|| forces::ground_k20(gp, ti));
            let f = forces::ground_pressure(p.c, gp, r, k20);
            for k in 0..3 {
                g.force[k] += f * e[k];
            }
            g.stiffness += forces::ground_stiffness(p.c, gp, r, k20);
        }
    };
    g.occupied |= ground.octants_and_near(i, &xi, p.r_cut, reach2, near);
    if g.contact {
        g.damping += forces::ground_viscosity_kv(gp, ti);
        g.dtemp += heat::ground_cooling(gp.k_hg, ti);
    }
    g.dtemp += heat::air_cooling(p.k_ha, heat::exposed_octants(g.occupied), ti);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::block::{BlockSpec, hot_block};

    /// The fast kernel follows the exact one on the collapsing benchmark block: the same
    /// particles, centre of mass within 1e-3 spacings (measured: 2e-7), mean temperature
    /// within 1e-6 relative (measured: 2e-7), after 150 steps (the flow is chaotic at the
    /// particle scale, so single particles are not compared).
    #[test]
    fn fast_kernel_follows_the_exact_one() {
        let run = |kernel| {
            let mut s = hot_block(BlockSpec {
                fluid: 2000,
                solid: 0,
                dem_size: None,
                kernel,
            })
            .expect("block");
            for _ in 0..150 {
                s.step();
            }
            s
        };
        let (a, b) = (run(PairKernel::Exact), run(PairKernel::Fast));
        assert_eq!(a.particles().len(), b.particles().len());
        assert_eq!(b.counters.lost + b.counters.nonfinite_events, 0);
        let mean = |s: &crate::particles::Simulation, f: &dyn Fn(usize) -> f64| {
            (0..s.particles().len()).map(f).sum::<f64>() / s.particles().len() as f64
        };
        for k in 0..3 {
            let (ca, cb) = (
                mean(&a, &|i| a.particles().pos[i][k]),
                mean(&b, &|i| b.particles().pos[i][k]),
            );
            assert!((ca - cb).abs() < 1e-3, "centre of mass {k}: {ca} vs {cb}");
        }
        // The block spread: the comparison is not between two resting blocks.
        let z0 = 1.0 + 0.9 + 3.5 * 0.95;
        assert!(mean(&a, &|i| a.particles().pos[i][2]) < z0 - 0.05);
        let (ta, tb) = (
            mean(&a, &|i| a.particles().temp[i]),
            mean(&b, &|i| b.particles().temp[i]),
        );
        assert!((ta - tb).abs() / ta < 1e-6, "mean temperature {ta} vs {tb}");
    }
}
