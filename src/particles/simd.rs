//! What the SIMD paths of the particle stage share: which instruction sets the CPU has
//! (checked at run time, so one build runs everywhere), and the offsets and r^2 of four
//! points at a time in f64 with the scalar code's operations in its order (no FMA), so that
//! a SIMD path keeps or drops exactly the pairs the scalar one does.

/// Whether the CPU has AVX2.
pub(crate) fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU has AVX-512 F and VL.
pub(crate) fn avx512_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The offsets d = p - q of four points q (x, y, z lanes) from p (broadcast), and
/// r^2 = (dx dx + dy dy) + dz dz: `[p[0] - q[0], ...]` and `d[0] * d[0] + d[1] * d[1] +
/// d[2] * d[2]` of the scalar code, lane by lane, with the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) fn offsets_and_r2(
    p: [std::arch::x86_64::__m256d; 3],
    q: [std::arch::x86_64::__m256d; 3],
) -> ([std::arch::x86_64::__m256d; 3], std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    let d = [
        _mm256_sub_pd(p[0], q[0]),
        _mm256_sub_pd(p[1], q[1]),
        _mm256_sub_pd(p[2], q[2]),
    ];
    let r2 = _mm256_add_pd(
        _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
        _mm256_mul_pd(d[2], d[2]),
    );
    (d, r2)
}

/// The AVX-512 and AVX2 variants of one function, those this CPU can run, named: what the
/// tests compare with the scalar code.
#[cfg(test)]
pub(crate) fn variants_on_this_cpu<F>(avx512: F, avx2: F) -> Vec<(&'static str, F)> {
    let mut variants = Vec::new();
    if avx512_available() {
        variants.push(("AVX-512", avx512));
    }
    if avx2_available() {
        variants.push(("AVX2", avx2));
    }
    variants
}

/// For each 4-bit mask, the lanes it selects in ascending order, then lane 0: the
/// `_mm_permutevar_ps` indices that move the selected lanes to the front ([`compress4`]).
#[cfg(target_arch = "x86_64")]
const COMPRESS4: [[i32; 4]; 16] = {
    let mut table = [[0i32; 4]; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut kept, mut lane) = (0usize, 0i32);
        while lane < 4 {
            if mask & (1 << lane) != 0 {
                table[mask][kept] = lane;
                kept += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    table
};

/// The lanes of `v` whose bits are set in `mask` (the low 4 bits), moved to the front in
/// ascending order; the lanes after them are filler. AVX's stand-in for AVX-512's
/// `_mm_maskz_compress_ps`: a permutation moves bits, so the values are those of `v`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) fn compress4(v: std::arch::x86_64::__m128, mask: i32) -> std::arch::x86_64::__m128 {
    use std::arch::x86_64::*;
    let [a, b, c, d] = COMPRESS4[(mask & 15) as usize];
    _mm_permutevar_ps(v, _mm_setr_epi32(a, b, c, d))
}

/// [`compress4`] for four 32-bit integers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) fn compress4_epi32(
    v: std::arch::x86_64::__m128i,
    mask: i32,
) -> std::arch::x86_64::__m128i {
    use std::arch::x86_64::*;
    _mm_castps_si128(compress4(_mm_castsi128_ps(v), mask))
}

/// Which instruction sets the step's SIMD paths use on this CPU, as `lavascape bench`
/// reports them: `"avx512"` (the fast kernel's packing and the lists' scan with AVX-512 VL,
/// its pair laws with AVX2), `"avx2"` (all three with AVX2) or `"baseline"`. Every path
/// gives the same bits.
pub fn simd_paths() -> &'static str {
    if avx512_available() && avx2_available() {
        "avx512"
    } else if avx2_available() {
        "avx2"
    } else {
        "baseline"
    }
}
