//! Tests of the fast kernel: its exp, its lanes against the exact pair laws, its builds and
//! packings against each other bit for bit.

use super::lanes::exp_f32;
use super::*;
use crate::particles::simd::variants_on_this_cpu;
use crate::particles::state::Phase;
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
        let fast = FastPairs::new(&p, &Particles::default(), TvCopy::default(), &Team::new(1));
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
    let fast = FastPairs::new(&p, &Particles::default(), TvCopy::default(), &Team::new(1));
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

/// The AVX-512 and AVX2 builds (those the CPU has) and the baseline build of pass 2 give
/// the same bits.
#[test]
fn lane_widths_agree_bit_for_bit() {
    let p = ModelParams::paper();
    let fast = FastPairs::new(&p, &Particles::default(), TvCopy::default(), &Team::new(1));
    let pairs: Vec<(f64, f64)> = (0..CHUNK - 3)
        .map(|l| {
            (
                0.01 + 1.48 * ((l * 37) % CHUNK) as f64 / CHUNK as f64,
                17.3 * l as f64,
            )
        })
        .collect();
    let mut base_s = scratch_of(&pairs);
    let mut base = [[0.0f32; LANES]; SUMS];
    let mut base_occ = [0u32; LANES];
    pair_laws_lanes(
        &fast.k,
        true,
        812.5,
        pairs.len(),
        &mut base_s,
        &mut base,
        &mut base_occ,
    );
    assert!(base.iter().flatten().any(|&x| x != 0.0));
    let builds = [(true, true), (true, false)]
        .into_iter()
        .filter(|&(avx2, avx512)| avx2 && fast.avx2 && (!avx512 || fast.avx512));
    for (avx2, avx512) in builds {
        let mut wide_s = scratch_of(&pairs);
        let mut wide = [[0.0f32; LANES]; SUMS];
        let mut wide_occ = [0u32; LANES];
        let mut f = FastPairs::new(&p, &Particles::default(), TvCopy::default(), &Team::new(1));
        (f.avx2, f.avx512) = (avx2, avx512);
        f.pair_laws(812.5, pairs.len(), &mut wide_s, &mut wide, &mut wide_occ);
        let build = if avx512 { "AVX-512" } else { "AVX2" };
        assert_eq!(base_occ, wide_occ, "{build}");
        assert_eq!(
            base.map(|q| q.map(f32::to_bits)),
            wide.map(|q| q.map(f32::to_bits)),
            "{build}"
        );
        assert_eq!(
            base_s.fd.map(f32::to_bits),
            wide_s.fd.map(f32::to_bits),
            "{build}"
        );
    }
}

/// A whole particle's lava pairs give the same bits with every build the CPU allows
/// (baseline; AVX2; AVX-512 in passes 1 and 2): 299 candidates, some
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
        let mut fast = FastPairs::new(&p, &parts, TvCopy::default(), &Team::new(1));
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
    // The phase comes with T and v (its sign bit): the push found is a solid particle's,
    // the strongest of them, read from the f64 state.
    let j = base.2.1 as usize;
    assert_eq!(parts.phase[j], Phase::Solid);
    assert!(parts.temp[j] > 0.0);
    assert!(sums(true, false) == base, "AVX2 against the baseline build");
    assert!(
        sums(true, true) == base,
        "AVX-512 against the baseline build"
    );
}

/// Pass 1 with AVX-512 and with AVX2 (those the CPU has) packs what the scalar pass packs,
/// bit for bit: chunks of 1 to 64 candidates in shuffled order around a particle far from
/// the origin, about half within R, some at r^2 within a few ulps of R^2; and each hands a
/// chunk with a coincident candidate to the scalar pass.
#[test]
fn simd_packing_matches_the_scalar_one() {
    type Pack = unsafe fn(&[[f64; 3]], [f64; 3], f64, &[u32], &mut Scratch) -> Option<usize>;
    let packs = variants_on_this_cpu::<Pack>(pack_avx512, pack_avx2);
    if packs.is_empty() {
        eprintln!("no AVX2 on this CPU: only the scalar pass runs");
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
    for &(name, pack) in &packs {
        let mut packed_any = 0;
        for len in 1..=CHUNK {
            let start = (len * 5) % (order.len() - CHUNK);
            let chunk = &order[start..start + len];
            let (mut a, mut b) = (Box::<Scratch>::default(), Box::<Scratch>::default());
            let n = pack_scalar(&parts, 0, r2max, chunk, &mut a);
            // SAFETY: the CPU has the pass's instruction sets (checked above), every index
            // < len.
            let m = unsafe { pack(&parts.pos, xi, r2max, chunk, &mut b) };
            assert_eq!(m, Some(n), "{name}: chunk of {len}");
            for l in 0..n {
                assert_eq!(a.j[l], b.j[l], "{name}");
                assert_eq!(a.r2[l].to_bits(), b.r2[l].to_bits(), "{name}");
                for k in 0..3 {
                    assert_eq!(a.d[k][l].to_bits(), b.d[k][l].to_bits(), "{name}");
                }
            }
            packed_any += n;
        }
        assert!(
            packed_any > 300,
            "{name}: pairs within R packed: {packed_any}"
        );
    }
    // A candidate at the particle's own position: the scalar pass's direction.
    parts.push(xi, 900.0, 999);
    let chunk = [1, 2, n_all, 3];
    for &(name, pack) in &packs {
        let mut b = Box::<Scratch>::default();
        // SAFETY: as above.
        let m = unsafe { pack(&parts.pos, xi, r2max, &chunk, &mut b) };
        assert_eq!(m, None, "{name}");
    }
}
