//! Pass 1 of the fast kernel: the candidates within R packed to the front of a
//! [`Scratch`], scalar, with AVX2 and with AVX-512 VL (the same values).

use super::{CHUNK, Scratch};
use crate::particles::gather::coincident_direction;
use crate::particles::state::Particles;

/// Pass 1, scalar: offsets and r^2 in f64 of every candidate, packed to the front where
/// r < R (branch-free: write, then advance or not). A candidate at the particle's own
/// position gets a direction from the ids at r = 1e-12, so f_d / r * d is f_d along it (as
/// the exact kernel).
#[inline(always)]
pub(super) fn pack_scalar(
    parts: &Particles,
    i: usize,
    r2max: f64,
    chunk: &[u32],
    s: &mut Scratch,
) -> usize {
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
/// C probe against 1.8-2.1 ns with plain loads (docs/performance_history.md, "Another host").
///
/// # Safety
/// The CPU must have AVX2 and AVX-512 F and VL, and every index in `chunk` must be below
/// `pos.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
pub(super) unsafe fn pack_avx512(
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

/// Pass 1 with AVX2, four candidates at a time: [`pack_avx512`]'s loads and f64 operations,
/// the compare masks moved to integers and those within R moved to the front with a
/// permutation from a table ([`compress4`]) instead of AVX-512's compress. The same values
/// as [`pack_scalar`]; None where a candidate sits at the particle's position.
///
/// # Safety
/// The CPU must have AVX2, and every index in `chunk` must be below `pos.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn pack_avx2(
    pos: &[[f64; 3]],
    xi: [f64; 3],
    r2max: f64,
    chunk: &[u32],
    s: &mut Scratch,
) -> Option<usize> {
    use crate::particles::simd::{compress4, compress4_epi32, offsets_and_r2};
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
        let valid = (1i32 << len) - 1;
        // SAFETY (all below): `start + l.min(len - 1) < chunk.len()`, lanes past the list
        // repeat its last candidate (no mask lets them through), every index is below
        // `pos.len()`, and the stores write 4 values from `n <= start`, with `start + 4 <=
        // CHUNK`.
        let j: [u32; 4] =
            std::array::from_fn(|l| unsafe { *chunk.get_unchecked(start + l.min(len - 1)) });
        let q: [&[f64; 3]; 4] = j.map(|j| unsafe { pos.get_unchecked(j as usize) });
        let (px, py, pz) = (
            _mm256_set_pd(q[3][0], q[2][0], q[1][0], q[0][0]),
            _mm256_set_pd(q[3][1], q[2][1], q[1][1], q[0][1]),
            _mm256_set_pd(q[3][2], q[2][2], q[1][2], q[0][2]),
        );
        let ([dx, dy, dz], r2) = offsets_and_r2([x, y, z], [px, py, pz]);
        if _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(r2, tiny)) & valid != 0 {
            return None;
        }
        let inside = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, limit)) & valid;
        unsafe {
            let put = |dst: *mut f32, v: __m256d| {
                _mm_storeu_ps(dst, compress4(_mm256_cvtpd_ps(v), inside))
            };
            put(s.d[0].as_mut_ptr().add(n), dx);
            put(s.d[1].as_mut_ptr().add(n), dy);
            put(s.d[2].as_mut_ptr().add(n), dz);
            put(s.r2.as_mut_ptr().add(n), r2);
            let j = _mm_setr_epi32(j[0] as i32, j[1] as i32, j[2] as i32, j[3] as i32);
            _mm_storeu_si128(
                s.j.as_mut_ptr().add(n) as *mut __m128i,
                compress4_epi32(j, inside),
            );
        }
        n += inside.count_ones() as usize;
    }
    Some(n)
}
