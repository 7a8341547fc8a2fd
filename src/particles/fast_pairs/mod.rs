//! The `fast` lava pair kernel ([`crate::particles::PairKernel::Fast`]): the same pair laws
//! as [`crate::particles::forces`] and [`crate::particles::heat`] (eqs. 3, 4, 6, 7, 8 and the
//! octants of eq. 9), evaluated in f32 over batches of neighbours so that the compiler turns
//! them into SIMD lanes, with a polynomial `exp`.
//!
//! Per fluid particle, in three passes over chunks of its Verlet list:
//! 1. four candidates at a time with AVX-512 VL or AVX2, else scalar: offsets d = x_i - x_j
//!    and r^2 in f64; the pairs within R are packed to the front, their offsets,
//!    temperatures and velocities as f32;
//! 2. lanes, f32: the pair laws (r, the pair temperature, k2, k_v, w, f_d, |f_d'|) and each
//!    pair's terms of the sums, added into eight partial sums per quantity;
//! 3. the partial sums, in a fixed order, into the particle's f64 sums.
//!
//! The partial sums have a fixed number of lanes and a fixed order, so the result is the
//! same for any thread count and any vector width: each particle's passes are compiled for
//! the baseline x86-64 (SSE2) and for AVX2, passes 1 and 2 for AVX-512 VL too, picked at run
//! time, and none uses FMA (tested bit for bit). What f32 costs in accuracy is measured in docs/tradeoff.md.

use crate::particles::gather::Gather;
use crate::particles::params::ModelParams;
use crate::particles::simd::{avx2_available, avx512_available};
use crate::particles::state::Particles;
use crate::particles::team::Team;

mod lanes;
mod pack;
#[cfg(test)]
mod tests;

use lanes::{Occupied, Sums, pair_laws_avx2, pair_laws_avx512, pair_laws_lanes};
use pack::pack_scalar;
#[cfg(target_arch = "x86_64")]
use pack::{pack_avx2, pack_avx512};

/// Neighbour candidates per batch.
const CHUNK: usize = 64;
/// Lanes of the partial sums (the AVX2 width in f32); a fixed number, so that the sums come
/// out the same whatever vector width the compiler picks.
const LANES: usize = 8;
/// Quantities summed per pair: force (3), viscous velocity sum (3), damping, conduction,
/// stiffness.
const SUMS: usize = 9;

/// The pair-law constants in f32.
#[derive(Clone, Copy, Debug)]
struct Consts {
    c: f32,
    c2: f32,
    r_cut: f32,
    inv_rc: f32,
    inv_rc4: f32,
    k1: f32,
    b_d: f32,
    a_d: f32,
    b_v: f32,
    a_v: f32,
    b_w: f32,
    a_w: f32,
    k_h: f32,
}

/// Every particle's T and v as f32 (`advance::f32_tv`) for the fast kernel: one buffer,
/// written by a step's pass and read by the next step's gather, for the whole run (a fresh
/// zeroed one per step cost a `memset` of 16 bytes per particle on one thread).
#[derive(Debug, Default)]
pub(crate) struct TvCopy {
    pub values: Vec<[f32; 4]>,
    /// Whether `values` are those of the particles as they are now; else the buffer is
    /// refilled before use (after a rebuild reordered the particles, or once they changed).
    pub current: bool,
}

/// The fast kernel for one step: the constants and each particle's temperature and velocity
/// in f32, packed (one 16-byte load per neighbour).
pub(crate) struct FastPairs {
    k: Consts,
    /// a_d = a_v: one exp gives k2 and k_v (the paper's values).
    same_exp: bool,
    r2max: f64,
    tv: Vec<[f32; 4]>,
    /// Pass 2 ([`pair_laws_avx2`]) and pass 1 ([`pack_avx2`]) with AVX2 where AVX-512 is
    /// missing.
    avx2: bool,
    /// Passes 1 and 2 with AVX-512 VL ([`pack_avx512`], [`pair_laws_avx512`]).
    avx512: bool,
}

/// One thread's batch: the packed pairs of pass 1 (offsets in f32, relative to particle i,
/// so no precision is lost to large coordinates) and the laws of pass 2.
pub(crate) struct Scratch {
    r2: [f32; CHUNK],
    d: [[f32; CHUNK]; 3],
    tj: [f32; CHUNK],
    v: [[f32; CHUNK]; 3],
    j: [u32; CHUNK],
    /// 1 for a packed pair, 0 for the padding up to a whole group of LANES.
    live: [f32; CHUNK],
    fd: [f32; CHUNK],
    /// 1 where the packed neighbour is solid.
    solid: [u32; CHUNK],
    /// Pass 2's ordering key of a solid neighbour's push ([`strongest_solid_push`]).
    push_key: [u32; CHUNK],
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            r2: [0.0; CHUNK],
            d: [[0.0; CHUNK]; 3],
            tj: [0.0; CHUNK],
            v: [[0.0; CHUNK]; 3],
            j: [0; CHUNK],
            live: [0.0; CHUNK],
            fd: [0.0; CHUNK],
            solid: [0; CHUNK],
            push_key: [0; CHUNK],
        }
    }
}

impl FastPairs {
    /// The kernel for `parts`, with their T and v as f32 from `tv` (refilled here unless
    /// current; [`FastPairs::into_tv`] hands the buffer back).
    pub fn new(p: &ModelParams, parts: &Particles, tv: TvCopy, team: &Team) -> Self {
        let rc = p.r_cut - p.c;
        let TvCopy {
            values: mut tv,
            current,
        } = tv;
        if !(current && tv.len() == parts.len()) {
            // Every entry is written below; the resize zeroes only what the buffer gains.
            // In parallel, although it is light: a serial pass here would let the other
            // workers fall asleep just before the gather needs them (waking one takes 50-140
            // us on the 2-core build machine, against 18 us with no pause before a parallel
            // loop).
            tv.resize(parts.len(), [0.0f32; 4]);
            let c = crate::particles::stepper::LIGHT_CHUNK;
            let tasks: Vec<&mut [[f32; 4]]> = tv.chunks_mut(c).collect();
            team.map_items(tasks, |k, task| {
                for (o, i) in task.iter_mut().zip(k * c..) {
                    *o = crate::particles::advance::f32_tv(
                        parts.temp[i],
                        &parts.vel[i],
                        parts.phase[i],
                    );
                }
            });
        }
        FastPairs {
            k: Consts {
                c: p.c as f32,
                c2: (p.c * p.c) as f32,
                r_cut: p.r_cut as f32,
                inv_rc: (1.0 / rc) as f32,
                inv_rc4: (1.0 / rc.powi(4)) as f32,
                k1: p.k1 as f32,
                b_d: p.b_d as f32,
                a_d: p.a_d as f32,
                b_v: p.b_v as f32,
                a_v: p.a_v as f32,
                b_w: p.b_w as f32,
                a_w: p.a_w as f32,
                k_h: p.k_h as f32,
            },
            same_exp: p.a_d == p.a_v,
            r2max: p.r_cut * p.r_cut,
            tv,
            avx2: avx2_available(),
            avx512: avx512_available(),
        }
    }

    /// The buffer of the particles' f32 T and v, for the step's pass to write the next
    /// step's into.
    pub fn into_tv(self) -> Vec<[f32; 4]> {
        self.tv
    }

    /// The lava pairs of fluid particle i (what `gather::exact_lava_pairs` computes).
    pub fn lava_pairs(
        &self,
        parts: &Particles,
        list: &[u32],
        i: usize,
        s: &mut Scratch,
        g: &mut Gather,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2.
            unsafe { self.lava_pairs_avx2(parts, list, i, s, g) };
            return;
        }
        self.lava_pairs_body(parts, list, i, s, g)
    }

    /// [`FastPairs::lava_pairs`] compiled for AVX2 as a whole (no FMA: the same bits):
    /// the zeroing of the partial sums becomes a few vector stores instead of a `memset`
    /// call per particle, and the per-pair loads and pass 3 get AVX2 too; 2-4 % of a step
    /// on the paper run's states (docs/performance_history.md, "Another host").
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn lava_pairs_avx2(
        &self,
        parts: &Particles,
        list: &[u32],
        i: usize,
        s: &mut Scratch,
        g: &mut Gather,
    ) {
        self.lava_pairs_body(parts, list, i, s, g)
    }

    #[inline(always)]
    fn lava_pairs_body(
        &self,
        parts: &Particles,
        list: &[u32],
        i: usize,
        s: &mut Scratch,
        g: &mut Gather,
    ) {
        let [ti, ..] = self.tv[i];
        let mut sums = [[0.0f32; LANES]; SUMS];
        let mut occupied = [0u32; LANES];
        for chunk in list.chunks(CHUNK) {
            // Pass 1: pack the pairs within R.
            let n = self.pack(parts, i, chunk, s);
            if n == 0 {
                continue;
            }
            self.partner_tv(n, s);
            // Padding: a harmless pair (r = 1, no offset, no velocity, weight 0): finite laws
            // that add nothing.
            for l in n..n.next_multiple_of(LANES) {
                s.r2[l] = 1.0;
                s.tj[l] = 0.0;
                for k in 0..3 {
                    s.d[k][l] = 0.0;
                    s.v[k][l] = 0.0;
                }
                s.live[l] = 0.0;
            }
            // Pass 2: the pair laws and their partial sums, in lanes.
            self.pair_laws(ti, n, s, &mut sums, &mut occupied);
            // Crust breaking needs the strongest push from a solid neighbour, the first in
            // list order where several push as hard.
            strongest_solid_push(s, n, g);
        }
        g.occupied |= occupied.iter().fold(0, |a, &b| a | b) as u8;
        // Pass 3: the lanes' partial sums into the f64 sums, per quantity as a fixed tree
        // (lanes l and l + 4 first, then (0 + 2) + (1 + 3)), which vectorises: the same for
        // any thread count, with half the dependent adds of lane-by-lane sums.
        let total = lane_totals(&sums);
        for k in 0..3 {
            g.force[k] += total[k];
            g.vsum[k] += total[3 + k];
        }
        g.damping += total[6];
        g.dtemp += total[7];
        g.stiffness += total[8];
    }

    /// The packed pairs' partners (`0..n`): T and v from the f32 copy, the phase from T's
    /// sign bit ([`crate::particles::advance::f32_tv`]), and the live flag. Four pairs at a
    /// time with one 4 x 4 transpose on x86-64 (instead of four scalar stores per pair), the
    /// rest one by one.
    #[inline(always)]
    fn partner_tv(&self, n: usize, s: &mut Scratch) {
        let n = n.min(CHUNK);
        let mut l = 0;
        #[cfg(target_arch = "x86_64")]
        while l + 4 <= n {
            use std::arch::x86_64::*;
            let q: [&[f32; 4]; 4] = std::array::from_fn(|k| &self.tv[s.j[l + k] as usize]);
            // SAFETY: SSE is part of x86-64; each load reads one [f32; 4] and each store
            // writes 4 floats at l..l + 4 <= CHUNK of a CHUNK-long buffer.
            unsafe {
                let (a, b) = (_mm_loadu_ps(q[0].as_ptr()), _mm_loadu_ps(q[1].as_ptr()));
                let (c, d) = (_mm_loadu_ps(q[2].as_ptr()), _mm_loadu_ps(q[3].as_ptr()));
                let (ab_lo, cd_lo) = (_mm_unpacklo_ps(a, b), _mm_unpacklo_ps(c, d));
                let (ab_hi, cd_hi) = (_mm_unpackhi_ps(a, b), _mm_unpackhi_ps(c, d));
                let t = _mm_movelh_ps(ab_lo, cd_lo);
                let sign = _mm_set1_ps(-0.0);
                _mm_storeu_ps(s.tj.as_mut_ptr().add(l), _mm_andnot_ps(sign, t));
                _mm_storeu_si128(
                    s.solid.as_mut_ptr().add(l).cast(),
                    _mm_srli_epi32::<31>(_mm_castps_si128(t)),
                );
                _mm_storeu_ps(s.v[0].as_mut_ptr().add(l), _mm_movehl_ps(cd_lo, ab_lo));
                _mm_storeu_ps(s.v[1].as_mut_ptr().add(l), _mm_movelh_ps(ab_hi, cd_hi));
                _mm_storeu_ps(s.v[2].as_mut_ptr().add(l), _mm_movehl_ps(cd_hi, ab_hi));
            }
            l += 4;
        }
        for l in l..n {
            let [t, vx, vy, vz] = self.tv[s.j[l] as usize];
            s.tj[l] = t.abs();
            s.solid[l] = t.is_sign_negative() as u32;
            s.v[0][l] = vx;
            s.v[1][l] = vy;
            s.v[2][l] = vz;
        }
        for l in 0..n {
            s.live[l] = 1.0;
        }
    }

    /// Pass 1 for one chunk: the candidates within R packed to the front of `s` (offsets,
    /// r^2 and index); returns how many. With AVX-512 or AVX2 four candidates at a time (the
    /// same values: the same f64 operations in the same order, no FMA), else [`pack_scalar`].
    #[inline(always)]
    fn pack(&self, parts: &Particles, i: usize, chunk: &[u32], s: &mut Scratch) -> usize {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU reports AVX-512 F and VL, and every
            // index of the lists is below `parts.len()` (`pack_avx512`'s contract).
            if let Some(n) = unsafe { pack_avx512(&parts.pos, parts.pos[i], self.r2max, chunk, s) }
            {
                return n;
            }
        } else if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2; the indices as above.
            if let Some(n) = unsafe { pack_avx2(&parts.pos, parts.pos[i], self.r2max, chunk, s) } {
                return n;
            }
        }
        pack_scalar(parts, i, self.r2max, chunk, s)
    }

    fn pair_laws(&self, ti: f32, n: usize, s: &mut Scratch, sums: &mut Sums, occ: &mut Occupied) {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU reports AVX-512 F and VL (and so
            // AVX2: `avx512_available`).
            unsafe { pair_laws_avx512(&self.k, self.same_exp, ti, n, s, sums, occ) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2 (`avx2_available`).
            unsafe { pair_laws_avx2(&self.k, self.same_exp, ti, n, s, sums, occ) };
            return;
        }
        pair_laws_lanes(&self.k, self.same_exp, ti, n, s, sums, occ);
    }
}

/// Pass 3's totals: per quantity, (a0 + a2) + (a1 + a3) in f64 with a_l = lane l + lane
/// l + 4. With SSE2 two lanes at a time (the same operations in the same order: the same
/// bits; the compiler left the scalar form unvectorised, 115 instructions per particle).
#[inline(always)]
fn lane_totals(sums: &Sums) -> [f64; SUMS] {
    let mut total = [0.0f64; SUMS];
    for (t, lane) in total.iter_mut().zip(sums) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            // SAFETY: SSE2 is part of x86-64; the loads read lanes 0..4 and 4..8 of 8.
            unsafe {
                let (x, y) = (
                    _mm_loadu_ps(lane.as_ptr()),
                    _mm_loadu_ps(lane.as_ptr().add(4)),
                );
                // (a0, a1) and (a2, a3).
                let a01 = _mm_add_pd(_mm_cvtps_pd(x), _mm_cvtps_pd(y));
                let a23 = _mm_add_pd(
                    _mm_cvtps_pd(_mm_movehl_ps(x, x)),
                    _mm_cvtps_pd(_mm_movehl_ps(y, y)),
                );
                let s = _mm_add_pd(a01, a23);
                *t = _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let a: [f64; 4] = std::array::from_fn(|l| lane[l] as f64 + lane[l + 4] as f64);
            *t = (a[0] + a[2]) + (a[1] + a[3]);
        }
    }
    total
}

/// The strongest repulsive push (f_d > 0, eq. 3) of a solid neighbour among the packed
/// pairs `0..n`, into `g` where it beats the chunks before: what a loop over the pairs in
/// list order with `if solid && fd > g.solid_push` gives, without its branches. Positive
/// f32 values order as their bits do, so pass 2 writes each pair's key (f_d's bits, or 0)
/// and the maximum is an integer one that vectorises; the pair that attains it is looked up
/// only when it beats the chunks before.
#[inline(always)]
fn strongest_solid_push(s: &Scratch, n: usize, g: &mut Gather) {
    let keys = &s.push_key[..n.min(CHUNK)];
    let best = keys.iter().fold(0, |a, &b| a.max(b));
    let push = f32::from_bits(best) as f64;
    if best > 0
        && push > g.solid_push
        && let Some(l) = keys.iter().position(|&k| k == best)
    {
        g.solid_push = push;
        g.solid_j = s.j[l];
    }
}
