//! Pass 2 of the fast kernel: the pair laws in f32 lanes and their partial sums, with a
//! polynomial `exp`.

use super::{CHUNK, Consts, LANES, SUMS, Scratch};

pub(super) type Sums = [[f32; LANES]; SUMS];
/// Per lane, the octants (eq. 9) that hold a neighbour, as bits.
pub(super) type Occupied = [u32; LANES];

/// Pass 2 compiled for AVX2 (no FMA: the same bits as the baseline build). The buffers are
/// separate `&mut` parameters on purpose: bundled into a struct they lose their no-alias
/// guarantee and the loop no longer vectorises (measured: 29 -> 49 ns per pair).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn pair_laws_avx2(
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

/// [`pair_laws_avx2`] compiled for AVX-512 VL: the same 256-bit lanes with 32 registers,
/// so that the constants stay in them (193 -> 147 instructions per group of 8; 6 % less
/// time per pair alone, docs/performance_history.md, "A shorter chain in pass 2, tried").
/// No FMA: the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
pub(super) fn pair_laws_avx512(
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
pub(super) fn pair_laws_lanes(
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
pub(super) fn exp_f32(x: f32) -> f32 {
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
