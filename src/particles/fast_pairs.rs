//! The `fast` lava pair kernel ([`crate::particles::PairKernel::Fast`]): the same pair laws
//! as [`crate::particles::forces`] and [`crate::particles::heat`] (eqs. 3, 4, 6, 7, 8 and the
//! octants of eq. 9), evaluated in f32 over batches of neighbours so that the compiler turns
//! them into SIMD lanes, with a polynomial `exp`.
//!
//! Per fluid particle, in three passes over chunks of its Verlet list:
//! 1. scalar: offsets d = x_i - x_j and r^2 in f64; the pairs within R are packed to the
//!    front, their offsets, temperatures and velocities as f32;
//! 2. lanes, f32: the pair laws (r, the pair temperature, k2, k_v, w, f_d, |f_d'|) and each
//!    pair's terms of the sums, added into eight partial sums per quantity;
//! 3. the partial sums, in a fixed order, into the particle's f64 sums.
//!
//! The partial sums have a fixed number of lanes and a fixed order, so the result is the
//! same for any thread count and any vector width: each particle's passes are compiled for
//! the baseline x86-64 (SSE2) and for AVX2, picked at run time, and neither uses FMA (tested
//! bit for bit). What f32 costs in accuracy is measured in docs/tradeoff.md.

use crate::particles::gather::{Gather, coincident_direction};
use crate::particles::params::ModelParams;
use crate::particles::simd::{avx2_available, avx512_available};
use crate::particles::state::{Particles, Phase};
use crate::particles::team::Team;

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

/// The fast kernel for one step: the constants and each particle's temperature and velocity
/// in f32, packed (one 16-byte load per neighbour).
pub(crate) struct FastPairs {
    k: Consts,
    /// a_d = a_v: one exp gives k2 and k_v (the paper's values).
    same_exp: bool,
    r2max: f64,
    tv: Vec<[f32; 4]>,
    avx2: bool,
    /// Pass 1 with AVX-512 ([`pack_avx512`]).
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
    /// The kernel for `parts`; `tv`: their T and v as f32 (`advance::f32_tv`) where the
    /// last step's pass made them, else empty.
    pub fn new(p: &ModelParams, parts: &Particles, tv: Vec<[f32; 4]>, team: &Team) -> Self {
        let rc = p.r_cut - p.c;
        let tv = if tv.len() == parts.len() {
            tv
        } else {
            // In parallel, although it is light: a serial pass here would let the other
            // workers fall asleep just before the gather needs them (waking one takes 50-140
            // us on the 2-core build machine, against 18 us with no pause before a parallel
            // loop).
            let mut tv = vec![[0.0f32; 4]; parts.len()];
            let c = crate::particles::stepper::LIGHT_CHUNK;
            let tasks: Vec<&mut [[f32; 4]]> = tv.chunks_mut(c).collect();
            team.map_items(tasks, |k, task| {
                for (o, i) in task.iter_mut().zip(k * c..) {
                    *o = crate::particles::advance::f32_tv(parts.temp[i], &parts.vel[i]);
                }
            });
            tv
        };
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
    /// on the paper run's states (docs/performance.md).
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
            self.partner_tv(parts, n, s);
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
        let mut total = [0.0f64; SUMS];
        for (t, lane) in total.iter_mut().zip(&sums) {
            let a: [f64; 4] = std::array::from_fn(|l| lane[l] as f64 + lane[l + 4] as f64);
            *t = (a[0] + a[2]) + (a[1] + a[3]);
        }
        for k in 0..3 {
            g.force[k] += total[k];
            g.vsum[k] += total[3 + k];
        }
        g.damping += total[6];
        g.dtemp += total[7];
        g.stiffness += total[8];
    }

    /// The packed pairs' partners (`0..n`): T and v from the f32 copy, the phase, and the
    /// live flag. Four pairs at a time with one 4 x 4 transpose on x86-64 (instead of four
    /// scalar stores per pair), the rest one by one.
    #[inline(always)]
    fn partner_tv(&self, parts: &Particles, n: usize, s: &mut Scratch) {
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
                _mm_storeu_ps(s.tj.as_mut_ptr().add(l), _mm_movelh_ps(ab_lo, cd_lo));
                _mm_storeu_ps(s.v[0].as_mut_ptr().add(l), _mm_movehl_ps(cd_lo, ab_lo));
                _mm_storeu_ps(s.v[1].as_mut_ptr().add(l), _mm_movelh_ps(ab_hi, cd_hi));
                _mm_storeu_ps(s.v[2].as_mut_ptr().add(l), _mm_movehl_ps(cd_hi, ab_hi));
            }
            l += 4;
        }
        for l in l..n {
            let [t, vx, vy, vz] = self.tv[s.j[l] as usize];
            s.tj[l] = t;
            s.v[0][l] = vx;
            s.v[1][l] = vy;
            s.v[2][l] = vz;
        }
        for l in 0..n {
            s.solid[l] = (parts.phase[s.j[l] as usize] == Phase::Solid) as u32;
            s.live[l] = 1.0;
        }
    }

    /// Pass 1 for one chunk: the candidates within R packed to the front of `s` (offsets,
    /// r^2 and index); returns how many. With AVX-512 four candidates at a time (the same
    /// values: the same f64 operations in the same order, no FMA), else [`pack_scalar`].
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
        }
        pack_scalar(parts, i, self.r2max, chunk, s)
    }

    fn pair_laws(&self, ti: f32, n: usize, s: &mut Scratch, sums: &mut Sums, occ: &mut Occupied) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2 (`avx2_available`).
            unsafe { pair_laws_avx2(&self.k, self.same_exp, ti, n, s, sums, occ) };
            return;
        }
        pair_laws_lanes(&self.k, self.same_exp, ti, n, s, sums, occ);
    }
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

/// Pass 1, scalar: offsets and r^2 in f64 of every candidate, packed to the front where
/// r < R (branch-free: write, then advance or not). A candidate at the particle's own
/// position gets a direction from the ids at r = 1e-12, so f_d / r * d is f_d along it (as
/// the exact kernel).
#[inline(always)]
fn pack_scalar(parts: &Particles, i: usize, r2max: f64, chunk: &[u32], s: &mut Scratch) -> usize {
    let xi = parts.pos[i];
    let mut n = 0;
    for &j in chunk {
        let xj = parts.pos[j as usize];
        let mut d = [xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]];
        let mut r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let inside = r2 < r2max;
        if r2 <= 1e-24 {
            let e = coincident_direction(parts.id[i], parts.id[j as usize]);
            d = e.map(|c| c * 1e-12);
            r2 = 1e-24;
        }
        for k in 0..3 {
            s.d[k][n] = d[k] as f32;
        }
        s.r2[n] = r2 as f32;
        s.j[n] = j;
        n += inside as usize;
    }
    n
}

/// Pass 1 with AVX-512 VL, four candidates at a time in 256-bit registers: the positions
/// loaded one candidate at a time (not gathered: below), the offsets and r^2 in f64 (the
/// operations of [`pack_scalar`] in its order), those within R compressed to the front. 512-bit registers are left alone on purpose: on
/// the build machine, switching between them and pass 2's AVX2 for every particle made
/// pass 2 six times slower. None where a candidate sits at the particle's position (the
/// scalar pass gives it its direction). The build machine's CPU ("Intel Xeon Processor @
/// 2.60GHz", 2026-12-17) takes about 30 cycles per 4-lane gather, 8 ns per candidate in a
/// C probe against 1.8-2.1 ns with plain loads (docs/performance.md).
///
/// # Safety
/// The CPU must have AVX2 and AVX-512 F and VL, and every index in `chunk` must be below
/// `pos.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
unsafe fn pack_avx512(
    pos: &[[f64; 3]],
    xi: [f64; 3],
    r2max: f64,
    chunk: &[u32],
    s: &mut Scratch,
) -> Option<usize> {
    use crate::particles::simd::offsets_and_r2;
    use std::arch::x86_64::*;
    debug_assert!(chunk.len() <= CHUNK);
    debug_assert!(chunk.iter().all(|&j| (j as usize) < pos.len()));
    let (x, y, z) = (
        _mm256_set1_pd(xi[0]),
        _mm256_set1_pd(xi[1]),
        _mm256_set1_pd(xi[2]),
    );
    let (limit, tiny) = (_mm256_set1_pd(r2max), _mm256_set1_pd(1e-24));
    let mut n = 0usize;
    for start in (0..chunk.len()).step_by(4) {
        let len = (chunk.len() - start).min(4);
        let valid: __mmask8 = (1u8 << len) - 1;
        // SAFETY (all below): `start + len <= chunk.len()`, masked lanes are not loaded
        // from the list (and repeat its last candidate's position, which no mask lets
        // through), every index is below `pos.len()`, and the stores write 4 values from
        // `n <= start`, with `start + 4 <= CHUNK`.
        let j = unsafe { _mm_maskz_loadu_epi32(valid, chunk.as_ptr().add(start) as *const i32) };
        // Each candidate's x, y, z with plain loads: the same values as AVX-512 gathers,
        // which cost 4x as much per candidate on the build machine's CPU.
        let q: [&[f64; 3]; 4] = std::array::from_fn(|l| unsafe {
            pos.get_unchecked(*chunk.get_unchecked(start + l.min(len - 1)) as usize)
        });
        let (px, py, pz) = (
            _mm256_set_pd(q[3][0], q[2][0], q[1][0], q[0][0]),
            _mm256_set_pd(q[3][1], q[2][1], q[1][1], q[0][1]),
            _mm256_set_pd(q[3][2], q[2][2], q[1][2], q[0][2]),
        );
        let ([dx, dy, dz], r2) = offsets_and_r2([x, y, z], [px, py, pz]);
        if _mm256_mask_cmp_pd_mask::<_CMP_LE_OQ>(valid, r2, tiny) != 0 {
            return None;
        }
        let inside = _mm256_mask_cmp_pd_mask::<_CMP_LT_OQ>(valid, r2, limit);
        unsafe {
            let put = |dst: *mut f32, v: __m256d| {
                _mm_storeu_ps(dst, _mm_maskz_compress_ps(inside, _mm256_cvtpd_ps(v)))
            };
            put(s.d[0].as_mut_ptr().add(n), dx);
            put(s.d[1].as_mut_ptr().add(n), dy);
            put(s.d[2].as_mut_ptr().add(n), dz);
            put(s.r2.as_mut_ptr().add(n), r2);
            _mm_storeu_si128(
                s.j.as_mut_ptr().add(n) as *mut __m128i,
                _mm_maskz_compress_epi32(inside, j),
            );
        }
        n += inside.count_ones() as usize;
    }
    Some(n)
}

type Sums = [[f32; LANES]; SUMS];
/// Per lane, the octants (eq. 9) that hold a neighbour, as bits.
type Occupied = [u32; LANES];

/// Pass 2 compiled for AVX2 (no FMA: the same bits as the baseline build). The buffers are
/// separate `&mut` parameters on purpose: bundled into a struct they lose their no-alias
/// guarantee and the loop no longer vectorises (measured: 29 -> 49 ns per pair).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pair_laws_avx2(
    k: &Consts,
    same_exp: bool,
    ti: f32,
    n: usize,
    s: &mut Scratch,
    sums: &mut Sums,
    occ: &mut Occupied,
) {
    pair_laws_lanes(k, same_exp, ti, n, s, sums, occ)
}

/// Pass 2: the packed pairs `0..n`, padded to whole groups of LANES (the padding adds
/// zeros).
#[inline(always)]
fn pair_laws_lanes(
    k: &Consts,
    same_exp: bool,
    ti: f32,
    n: usize,
    s: &mut Scratch,
    sums: &mut Sums,
    occ: &mut Occupied,
) {
    if same_exp {
        lanes::<true>(k, ti, n, s, sums, occ)
    } else {
        lanes::<false>(k, ti, n, s, sums, occ)
    }
}

#[inline(always)]
fn lanes<const SAME_EXP: bool>(
    k: &Consts,
    ti: f32,
    n: usize,
    s: &mut Scratch,
    sums: &mut Sums,
    occ: &mut Occupied,
) {
    let ti2 = ti * ti;
    // Stated, so that the compiler sees every group inside the buffers and vectorises the
    // lanes without a bounds check per lane (it did not always find it by itself).
    let n = n.min(CHUNK);
    for group in 0..n.div_ceil(LANES) {
        let base = group * LANES;
        for l in 0..LANES {
            let idx = base + l;
            let r2 = s.r2[idx];
            let tj = s.tj[idx];
            let r = r2.sqrt();
            // Pair temperature (RMS, as forces::pair_temperature), eqs. 4 and 6.
            let t = ((ti2 + tj * tj) * 0.5).sqrt();
            let e_d = exp_f32(-k.a_d * t);
            let e_v = if SAME_EXP { e_d } else { exp_f32(-k.a_v * t) };
            let k2 = k.b_d * e_d;
            // Eq. 7.
            let w = k.b_w * exp_f32(-k.a_w * r);
            // Eq. 3 and its slope (as forces::pressure, forces::pressure_stiffness); r < R.
            let a = r - k.c;
            let bb = k.r_cut - r;
            let q = bb * k.inv_rc;
            let q2 = q * q;
            let cohesion = -k2 * a * bb * (q2 * q2);
            let b2 = bb * bb;
            let cohesion_slope = (k2 * (b2 * b2) * (bb - 5.0 * a)).abs() * k.inv_rc4;
            let inside = r < k.c;
            let live = s.live[idx];
            let fd = if inside { k.k1 * (k.c2 - r2) } else { cohesion };
            let fdr = fd / r;
            let kw = live * (k.b_v * e_v * w);
            s.fd[idx] = fd;
            // The push's key for strongest_solid_push: positive f32 values order as their
            // bits do; 0 for fluid neighbours, pulls and the padding.
            let pushes = s.solid[idx] != 0 && fd > 0.0 && live > 0.0;
            s.push_key[idx] = if pushes { fd.to_bits() } else { 0 };
            for c in 0..3 {
                sums[c][l] += fdr * s.d[c][idx];
                sums[3 + c][l] += kw * s.v[c][idx];
            }
            sums[6][l] += kw;
            // Eq. 8.
            sums[7][l] += live * (k.k_h * (tj - ti) * w);
            let st = if inside {
                2.0 * k.k1 * r
            } else {
                cohesion_slope
            };
            sums[8][l] += live * st;
            // The octant of j seen from i (heat::octant of -d), for live pairs only.
            let (dx, dy, dz) = (s.d[0][idx], s.d[1][idx], s.d[2][idx]);
            let octant = (dx <= 0.0) as u32 | ((dy <= 0.0) as u32) << 1 | ((dz <= 0.0) as u32) << 2;
            occ[l] |= if live > 0.0 { 1 << octant } else { 0 };
        }
    }
}

/// e^x in f32 for x <= 88 (clamped below at -87, where it is 1.6e-38): Cody-Waite reduction
/// to |r| <= ln 2 / 2 and a degree-7 Taylor polynomial; relative error below 3e-7 (tested).
/// Only adds, multiplies and bit shifts, so it vectorises and gives the same bits in every
/// lane width.
#[inline(always)]
fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 * 2^23: adding and subtracting it rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    let x = if x < -87.0 { -87.0 } else { x };
    let x = if x > 88.0 { 88.0 } else { x };
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // The low mantissa bits of `shifted` hold n (offset by those of ROUND): 2^n from them
    // with integer adds and a shift (a float-to-int cast would not vectorise).
    let n_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::{forces, heat};

    #[test]
    fn exp_is_accurate_over_the_range_the_laws_use() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x <= 10.0 {
            let rel = (exp_f32(x) as f64 / (x as f64).exp() - 1.0).abs();
            worst = worst.max(rel);
            x += 0.001_3;
        }
        assert!(worst < 3e-7, "worst relative error {worst:e}");
        assert_eq!(exp_f32(0.0), 1.0);
        assert!(exp_f32(-1000.0) > 0.0 && exp_f32(-1000.0) < 2e-38);
    }

    fn scratch_of(pairs: &[(f64, f64)]) -> Box<Scratch> {
        let mut s = Box::<Scratch>::default();
        for (l, &(r, tj)) in pairs.iter().enumerate() {
            // Along a direction that is not an axis, so every component is exercised.
            let e = [0.48, -0.6, 0.64];
            for k in 0..3 {
                s.d[k][l] = (r * e[k]) as f32;
                s.v[k][l] = (0.1 * (k as f64 + 1.0)) as f32;
            }
            s.r2[l] = (r * r) as f32;
            s.tj[l] = tj as f32;
            s.live[l] = 1.0;
        }
        // The padding as pass 1 leaves it.
        for l in pairs.len()..pairs.len().next_multiple_of(LANES) {
            s.r2[l] = 1.0;
        }
        s
    }

    /// Each pair alone (n = 1) against the f64 laws of `forces`, over r in (0, R) and T in
    /// [0, 1260], for the paper's a_d = a_v and for a_d != a_v.
    #[test]
    fn lanes_match_the_exact_pair_laws() {
        for same in [true, false] {
            let mut p = ModelParams::paper();
            if !same {
                p.a_v = 0.004;
            }
            let fast = FastPairs::new(&p, &Particles::default(), Vec::new(), &Team::new(1));
            let ti = 950.0;
            for l in 0..CHUNK {
                let (r, tj) = (0.05 + 1.44 * l as f64 / CHUNK as f64, 20.0 * l as f64);
                let mut s = scratch_of(&[(r, tj)]);
                let mut sums = [[0.0f32; LANES]; SUMS];
                let mut occ = [0u32; LANES];
                fast.pair_laws(ti as f32, 1, &mut s, &mut sums, &mut occ);
                // d = r (0.48, -0.6, 0.64): j is at -d, the octant x < 0, y >= 0, z < 0.
                let want = heat::octant(-0.48, 0.6, -0.64);
                assert_eq!(occ, [1 << want, 0, 0, 0, 0, 0, 0, 0]);
                // Only lane 0 holds a pair; the padding adds nothing.
                for q in &sums {
                    assert!(q[1..].iter().all(|&x| x == 0.0));
                }
                let r = (s.r2[0] as f64).sqrt();
                let tj = s.tj[0] as f64;
                let t = forces::pair_temperature(ti, tj);
                let (k2, kv) = forces::cohesion_and_viscosity(&p, t);
                let w = forces::weight(&p, r);
                let fd = forces::pressure(&p, r, k2);
                let st = forces::pressure_stiffness(&p, r, k2);
                let close = |got: f32, want: f64, scale: f64| {
                    (got as f64 - want).abs() <= 2e-6 * scale.max(want.abs()) + 1e-30
                };
                // The force term is f_d / r * d = f_d e, relative to the law's scale.
                let fd_scale = p.k1 * p.c * p.c + k2;
                assert!(
                    close(s.fd[0], fd, fd_scale),
                    "fd at r = {r}: {} vs {fd}",
                    s.fd[0]
                );
                assert!(close(sums[0][0], fd * 0.48, fd_scale), "force x at r = {r}");
                assert!(close(sums[2][0], fd * 0.64, fd_scale), "force z at r = {r}");
                assert!(close(sums[6][0], kv * w, kv * w), "k_v w at r = {r}");
                assert!(
                    close(sums[3][0], kv * w * 0.1, kv * w * 0.1),
                    "v sum at r = {r}"
                );
                let heat = p.k_h * (tj - ti) * w;
                assert!(
                    close(sums[7][0], heat, p.k_h * 1000.0 * w),
                    "conduction at r = {r}"
                );
                assert!(
                    close(sums[8][0], st, 2.0 * p.k1 + k2),
                    "stiffness at r = {r}"
                );
            }
        }
    }

    /// The strongest push of a solid neighbour: the first of the largest f_d > 0 among the
    /// solid pairs, not a fluid one's nor a pull, nor a padding lane's; one that does not
    /// beat the chunks before leaves the gather as it was.
    #[test]
    fn the_strongest_solid_push_is_the_first_largest_of_the_solid_pushes() {
        let p = ModelParams::paper();
        let fast = FastPairs::new(&p, &Particles::default(), Vec::new(), &Team::new(1));
        // r < c pushes (the closer, the harder); r in (c, R) pulls.
        let pairs = [
            (0.6, 900.0),
            (0.2, 900.0),
            (0.3, 900.0),
            (0.5, 900.0),
            (0.3, 900.0),
            (1.2, 900.0),
        ];
        let mut s = scratch_of(&pairs);
        for (l, j) in [7u32, 8, 9, 10, 11, 12].into_iter().enumerate() {
            s.j[l] = j;
        }
        // Lane 1, the hardest push, is fluid; lanes 2 and 4 push as hard; lane 5 pulls.
        s.solid[..6].copy_from_slice(&[1, 0, 1, 1, 1, 1]);
        // A stale solid flag in the padding must not count.
        s.solid[6] = 1;
        let mut sums = [[0.0f32; LANES]; SUMS];
        let mut occ = [0u32; LANES];
        fast.pair_laws(950.0, pairs.len(), &mut s, &mut sums, &mut occ);
        assert!(s.fd[1] > s.fd[2] && s.fd[2] > s.fd[3] && s.fd[3] > s.fd[0] && s.fd[5] < 0.0);
        assert_eq!(s.fd[2].to_bits(), s.fd[4].to_bits());
        let mut g = Gather::default();
        strongest_solid_push(&s, pairs.len(), &mut g);
        assert_eq!((g.solid_j, g.solid_push), (9, s.fd[2] as f64));
        let mut stronger = Gather {
            solid_push: 1e9,
            solid_j: 42,
            ..Gather::default()
        };
        strongest_solid_push(&s, pairs.len(), &mut stronger);
        assert_eq!((stronger.solid_j, stronger.solid_push), (42, 1e9));
    }

    /// The AVX2 build and the baseline build of pass 2 give the same bits.
    #[test]
    fn lane_widths_agree_bit_for_bit() {
        let p = ModelParams::paper();
        let fast = FastPairs::new(&p, &Particles::default(), Vec::new(), &Team::new(1));
        let pairs: Vec<(f64, f64)> = (0..CHUNK - 3)
            .map(|l| {
                (
                    0.01 + 1.48 * ((l * 37) % CHUNK) as f64 / CHUNK as f64,
                    17.3 * l as f64,
                )
            })
            .collect();
        let mut base_s = scratch_of(&pairs);
        let mut wide_s = scratch_of(&pairs);
        let (mut base, mut wide) = ([[0.0f32; LANES]; SUMS], [[0.0f32; LANES]; SUMS]);
        let (mut base_occ, mut wide_occ) = ([0u32; LANES], [0u32; LANES]);
        pair_laws_lanes(
            &fast.k,
            true,
            812.5,
            pairs.len(),
            &mut base_s,
            &mut base,
            &mut base_occ,
        );
        fast.pair_laws(812.5, pairs.len(), &mut wide_s, &mut wide, &mut wide_occ);
        assert_eq!(base_occ, wide_occ);
        assert_eq!(
            base.map(|q| q.map(f32::to_bits)),
            wide.map(|q| q.map(f32::to_bits))
        );
        assert_eq!(base_s.fd.map(f32::to_bits), wide_s.fd.map(f32::to_bits));
        assert!(base.iter().flatten().any(|&x| x != 0.0));
    }

    /// A whole particle's lava pairs give the same bits with every build the CPU allows
    /// (baseline; AVX2; AVX2 with the AVX-512 packing): 299 candidates, some
    /// solid, over more than one chunk.
    #[test]
    fn every_build_gives_a_particle_the_same_sums() {
        let p = ModelParams::paper();
        let mut parts = Particles::default();
        let mut unit = crate::particles::unit_stream(0x9e37_79b9_7f4a_7c15u64);
        parts.push([50.25, 40.5, 12.125], 990.0, 0);
        for id in 1..300u64 {
            let q = [0, 1, 2].map(|k| parts.pos[0][k] + (unit() - 0.5) * 3.6);
            parts.push(q, 600.0 + 400.0 * unit(), id);
            parts.vel[id as usize] = [unit() - 0.5, unit() - 0.5, -unit()];
            if id % 7 == 0 {
                parts.phase[id as usize] = Phase::Solid;
            }
        }
        let list: Vec<u32> = (1..parts.len() as u32).collect();
        let sums = |avx2: bool, avx512: bool| {
            let mut fast = FastPairs::new(&p, &parts, Vec::new(), &Team::new(1));
            (fast.avx2, fast.avx512) = (avx2 && fast.avx2, avx512 && fast.avx512);
            let mut g = Gather::default();
            let mut s = Box::<Scratch>::default();
            fast.lava_pairs(&parts, &list, 0, &mut s, &mut g);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            (
                bits(&[g.force, g.vsum].concat()),
                bits(&[g.damping, g.dtemp, g.stiffness, g.solid_push]),
                (g.occupied, g.solid_j),
            )
        };
        let base = sums(false, false);
        assert!(base.0.iter().any(|&b| b != 0), "the particle has pairs");
        assert!(base.1[3] != 0, "a solid neighbour pushes");
        assert!(sums(true, false) == base, "AVX2 against the baseline build");
        assert!(
            sums(true, true) == base,
            "AVX2 and AVX-512 against the baseline build"
        );
    }

    /// Pass 1 with AVX-512 packs what the scalar pass packs, bit for bit: chunks of 1 to 64
    /// candidates in shuffled order around a particle far from the origin, about half within
    /// R, some at r^2 within a few ulps of R^2; and it hands a chunk with a coincident
    /// candidate to the scalar pass.
    #[test]
    fn simd_packing_matches_the_scalar_one() {
        if !avx512_available() {
            eprintln!("no AVX-512 on this CPU: only the scalar pass runs");
            return;
        }
        let r2max = 1.5f64 * 1.5;
        let mut parts = Particles::default();
        let xi = [1234.5, -987.25, 321.125];
        parts.push(xi, 1000.0, 0);
        let mut unit = crate::particles::unit_stream(0x2545_f491_4f6c_dd1du64);
        for id in 1..400u64 {
            let q = if id % 37 == 0 {
                // On the sphere of radius R, to the rounding of the coordinates.
                let (a, b) = (unit() * 6.3, unit() * 3.1);
                let r = 1.5;
                [
                    xi[0] + r * b.sin() * a.cos(),
                    xi[1] + r * b.sin() * a.sin(),
                    xi[2] + r * b.cos(),
                ]
            } else {
                [0, 1, 2].map(|k| xi[k] + (unit() - 0.5) * 4.0)
            };
            parts.push(q, 900.0, id);
        }
        let n_all = parts.len() as u32;
        let mut order: Vec<u32> = (1..n_all).collect();
        for k in (1..order.len()).rev() {
            let m = (unit() * (k + 1) as f64) as usize;
            order.swap(k, m.min(k));
        }
        let mut packed_any = 0;
        for len in 1..=CHUNK {
            let start = (len * 5) % (order.len() - CHUNK);
            let chunk = &order[start..start + len];
            let (mut a, mut b) = (Box::<Scratch>::default(), Box::<Scratch>::default());
            let n = pack_scalar(&parts, 0, r2max, chunk, &mut a);
            // SAFETY: AVX-512 F and VL are present (checked above), every index < len.
            let m = unsafe { pack_avx512(&parts.pos, xi, r2max, chunk, &mut b) };
            assert_eq!(m, Some(n), "chunk of {len}");
            for l in 0..n {
                assert_eq!(a.j[l], b.j[l]);
                assert_eq!(a.r2[l].to_bits(), b.r2[l].to_bits());
                for k in 0..3 {
                    assert_eq!(a.d[k][l].to_bits(), b.d[k][l].to_bits());
                }
            }
            packed_any += n;
        }
        assert!(packed_any > 300, "pairs within R packed: {packed_any}");
        // A candidate at the particle's own position: the scalar pass's direction.
        parts.push(xi, 900.0, 999);
        let chunk = [1, 2, n_all, 3];
        let mut b = Box::<Scratch>::default();
        // SAFETY: as above.
        assert_eq!(
            unsafe { pack_avx512(&parts.pos, xi, r2max, &chunk, &mut b) },
            None
        );
    }
}
