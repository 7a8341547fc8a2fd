//! The lists' scan: the candidates within reach of a particle among the rows of cells
//! around it, kept in ascending order, four at a time with AVX-512 VL or AVX2 where the CPU
//! has it (the same lists: the same f64 test).

use std::mem::MaybeUninit;

use super::CellGrid;
use crate::particles::simd::{avx2_available, avx512_available};

/// Appends to `idx` the particles within `reach` of particle i at `pos` (ascending, i
/// excluded), scanning `grid`. Inlined into the build's loop (called through a reference,
/// the scan ran 1.3x slower).
#[inline(always)]
pub(super) fn scan_candidates(
    grid: &CellGrid,
    pos: &[[f64; 3]],
    i: usize,
    reach: f64,
    idx: &mut Vec<u32>,
) {
    let p = pos[i];
    grid.for_each_row_within(&p, reach, |row| keep_within(pos, p, i, row, reach, idx));
}

/// Appends to `idx` the particles of `js` (an index range, ascending) within `reach` of
/// `p`, particle `skip` excluded. Branch-free: every candidate is written, and the end advances
/// only past those within reach (about 1 in 6 is: a branch per candidate mispredicts often).
/// The candidates go into the list's spare capacity, not into entries zeroed first (a
/// `memset` call per row of cells: 0.7 % of a step on the paper run's 200,000-unit state).
#[inline(always)]
pub(super) fn keep_within(
    pos: &[[f64; 3]],
    p: [f64; 3],
    skip: usize,
    js: std::ops::Range<usize>,
    reach: f64,
    idx: &mut Vec<u32>,
) {
    let reach2 = reach * reach;
    let at = idx.len();
    idx.reserve(js.len());
    let out = &mut idx.spare_capacity_mut()[..js.len()];
    let mut kept = 0;
    let mut rest = js.clone();
    #[cfg(target_arch = "x86_64")]
    if js.len() >= 4 && avx512_available() {
        // SAFETY: AVX-512 F and VL are present, and `js` indexes `pos` (the slice below
        // panics otherwise).
        let (k, done) =
            unsafe { keep_within_avx512(&pos[js.clone()], js.start, p, skip, reach2, out) };
        kept = k;
        rest = js.start + done..js.end;
    } else if js.len() >= 4 && avx2_available() {
        // SAFETY: AVX2 is present, and `js` indexes `pos` (the slice below panics otherwise).
        let (k, done) =
            unsafe { keep_within_avx2(&pos[js.clone()], js.start, p, skip, reach2, out) };
        kept = k;
        rest = js.start + done..js.end;
    }
    for (j, q) in rest.clone().zip(&pos[rest]) {
        let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        let near = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach2;
        out[kept].write(j as u32);
        kept += (near && j != skip) as usize;
    }
    // SAFETY: the entries up to `kept` of `out` are written: each kept candidate is written
    // at the end before the end moves past it, in the loop above and in the SIMD paths
    // (which store four entries at the end and move it past those kept), and `kept <=
    // js.len()`, the capacity reserved after `at`.
    unsafe { idx.set_len(at + kept) };
}

/// [`keep_within`] for whole groups of four candidates of `row` (the positions of particles
/// `first..`) with AVX-512 VL in 256-bit registers: the same r^2 (the same f64 operations in
/// the same order) and test, those kept compressed to the front of `out` in ascending order.
/// Returns how many were kept and how many candidates were done (a multiple of four).
///
/// # Safety
/// The CPU must have AVX-512 F and VL; `out` must hold `row.len()` entries.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
unsafe fn keep_within_avx512(
    row: &[[f64; 3]],
    first: usize,
    p: [f64; 3],
    skip: usize,
    reach2: f64,
    out: &mut [MaybeUninit<u32>],
) -> (usize, usize) {
    use crate::particles::simd::offsets_and_r2;
    use std::arch::x86_64::*;
    debug_assert!(out.len() >= row.len());
    let (px, py, pz) = (
        _mm256_set1_pd(p[0]),
        _mm256_set1_pd(p[1]),
        _mm256_set1_pd(p[2]),
    );
    let limit = _mm256_set1_pd(reach2);
    // Four particles are 12 f64 (x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3): each coordinate's
    // four values are picked from the first two loads, then the third (indices 4-7 select
    // from the second operand).
    let (xa, xb) = (
        _mm256_setr_epi64x(0, 3, 6, 0),
        _mm256_setr_epi64x(0, 1, 2, 5),
    );
    let (ya, yb) = (
        _mm256_setr_epi64x(1, 4, 7, 0),
        _mm256_setr_epi64x(0, 1, 2, 6),
    );
    let (za, zb) = (
        _mm256_setr_epi64x(2, 5, 0, 0),
        _mm256_setr_epi64x(0, 1, 4, 7),
    );
    let groups = row.len() / 4;
    let base = row.as_ptr() as *const f64;
    let mut kept = 0usize;
    for g in 0..groups {
        // SAFETY: group g's 12 values lie inside `row`; the store writes 4 entries at `kept`,
        // and `kept <= 4 g`, so it ends within `out` (4 g + 4 <= row.len() <= out.len()).
        let (a, b, c) = unsafe {
            let q = base.add(12 * g);
            (
                _mm256_loadu_pd(q),
                _mm256_loadu_pd(q.add(4)),
                _mm256_loadu_pd(q.add(8)),
            )
        };
        let x = _mm256_permutex2var_pd(_mm256_permutex2var_pd(a, xa, b), xb, c);
        let y = _mm256_permutex2var_pd(_mm256_permutex2var_pd(a, ya, b), yb, c);
        let z = _mm256_permutex2var_pd(_mm256_permutex2var_pd(a, za, b), zb, c);
        let (_, r2) = offsets_and_r2([px, py, pz], [x, y, z]);
        let j0 = first + 4 * g;
        let mut near = _mm256_cmp_pd_mask::<_CMP_LT_OQ>(r2, limit);
        if (j0..j0 + 4).contains(&skip) {
            near &= !(1u8 << (skip - j0));
        }
        let j = _mm_add_epi32(_mm_set1_epi32(j0 as i32), _mm_setr_epi32(0, 1, 2, 3));
        unsafe {
            _mm_storeu_si128(
                out.as_mut_ptr().add(kept) as *mut __m128i,
                _mm_maskz_compress_epi32(near, j),
            )
        };
        kept += near.count_ones() as usize;
    }
    (kept, 4 * groups)
}

/// [`keep_within_avx512`] with AVX2: each coordinate's four values taken from the three
/// loads with lane swaps and shuffles, the kept indices moved to the front with a
/// permutation from a table ([`compress4_epi32`]). The same r^2, test and order.
///
/// # Safety
/// The CPU must have AVX2; `out` must hold `row.len()` entries.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn keep_within_avx2(
    row: &[[f64; 3]],
    first: usize,
    p: [f64; 3],
    skip: usize,
    reach2: f64,
    out: &mut [MaybeUninit<u32>],
) -> (usize, usize) {
    use crate::particles::simd::{compress4_epi32, offsets_and_r2};
    use std::arch::x86_64::*;
    debug_assert!(out.len() >= row.len());
    let (px, py, pz) = (
        _mm256_set1_pd(p[0]),
        _mm256_set1_pd(p[1]),
        _mm256_set1_pd(p[2]),
    );
    let limit = _mm256_set1_pd(reach2);
    let groups = row.len() / 4;
    let base = row.as_ptr() as *const f64;
    let mut kept = 0usize;
    for g in 0..groups {
        // SAFETY: group g's 12 values lie inside `row`; the store writes 4 entries at `kept`,
        // and `kept <= 4 g`, so it ends within `out` (4 g + 4 <= row.len() <= out.len()).
        let (a, b, c) = unsafe {
            let q = base.add(12 * g);
            (
                _mm256_loadu_pd(q),
                _mm256_loadu_pd(q.add(4)),
                _mm256_loadu_pd(q.add(8)),
            )
        };
        // a = x0 y0 | z0 x1, b = y1 z1 | x2 y2, c = z2 x3 | y3 z3: particles 0 and 1 in the
        // low halves, 2 and 3 in the high ones (e: the even particle, o: the odd one).
        let xy_e = _mm256_permute2f128_pd::<0x30>(a, b); // x0 y0 | x2 y2
        let zx = _mm256_permute2f128_pd::<0x21>(a, c); // z0 x1 | z2 x3
        let yz_o = _mm256_permute2f128_pd::<0x30>(b, c); // y1 z1 | y3 z3
        let x = _mm256_shuffle_pd::<0b1010>(xy_e, zx);
        let y = _mm256_shuffle_pd::<0b0101>(xy_e, yz_o);
        let z = _mm256_shuffle_pd::<0b1010>(zx, yz_o);
        let (_, r2) = offsets_and_r2([px, py, pz], [x, y, z]);
        let j0 = first + 4 * g;
        let mut near = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, limit));
        if (j0..j0 + 4).contains(&skip) {
            near &= !(1 << (skip - j0));
        }
        let j = _mm_add_epi32(_mm_set1_epi32(j0 as i32), _mm_setr_epi32(0, 1, 2, 3));
        unsafe {
            _mm_storeu_si128(
                out.as_mut_ptr().add(kept) as *mut __m128i,
                compress4_epi32(j, near),
            )
        };
        kept += near.count_ones() as usize;
    }
    (kept, 4 * groups)
}

#[cfg(test)]
mod tests {
    use super::super::tests::scatter;
    use super::*;
    use crate::particles::simd::variants_on_this_cpu;

    /// The AVX-512 and AVX2 scans (those the CPU has) keep what the scalar test keeps, in the
    /// same order: rows of 0 to 40 particles, the particle itself inside the row or not, and
    /// points within a few ulps of the reach.
    #[test]
    fn simd_scans_keep_what_the_scalar_one_keeps() {
        type Scan = unsafe fn(
            &[[f64; 3]],
            usize,
            [f64; 3],
            usize,
            f64,
            &mut [MaybeUninit<u32>],
        ) -> (usize, usize);
        let scans = variants_on_this_cpu::<Scan>(keep_within_avx512, keep_within_avx2);
        if scans.is_empty() {
            eprintln!("no AVX2 on this CPU: only the scalar scan runs");
        }
        let (mut pos, mut unit) = scatter(7, 600, [6.0, 6.0, 6.0]);
        let reach = 1.8;
        // Points at the reach from particle 0, to the rounding of the coordinates.
        for k in 0..40 {
            let a = k as f64 * 0.37;
            pos[100 + 7 * k] = [
                pos[0][0] + reach * a.cos() * 0.6,
                pos[0][1] + reach * a.sin() * 0.6,
                pos[0][2] + reach * 0.8,
            ];
        }
        let mut kept_any = 0;
        for trial in 0..400 {
            let len = trial % 41;
            let start = (unit() * (pos.len() - len) as f64) as usize;
            let i = if trial % 3 == 0 { start + len / 2 } else { 0 };
            let p = pos[i];
            let want: Vec<u32> = (start..start + len)
                .filter(|&j| {
                    let q = pos[j];
                    let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach * reach && j != i
                })
                .map(|j| j as u32)
                .collect();
            for &(name, scan) in &scans {
                let mut out = vec![MaybeUninit::<u32>::uninit(); len];
                // SAFETY: the CPU has the scan's instruction sets (checked above); `out` holds
                // `len`.
                let (kept, done) = unsafe {
                    scan(
                        &pos[start..start + len],
                        start,
                        p,
                        i,
                        reach * reach,
                        &mut out,
                    )
                };
                assert_eq!(done, len / 4 * 4);
                let simd_part: Vec<u32> = want
                    .iter()
                    .copied()
                    .filter(|&j| (j as usize) < start + done)
                    .collect();
                // SAFETY: the scan wrote the entries it kept.
                let out: Vec<u32> = out[..kept]
                    .iter()
                    .map(|o| unsafe { o.assume_init() })
                    .collect();
                assert_eq!(
                    &out[..],
                    &simd_part[..],
                    "{name}: row {start}..+{len}, particle {i}"
                );
                kept_any += kept;
            }
            let mut idx = vec![99];
            keep_within(&pos, p, i, start..start + len, reach, &mut idx);
            assert_eq!(idx[0], 99);
            assert_eq!(&idx[1..], &want[..]);
        }
        assert!(
            scans.is_empty() || kept_any > 100 * scans.len(),
            "candidates kept: {kept_any}"
        );
    }
}
