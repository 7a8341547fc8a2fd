//! Verlet lists of ground particles: for every fluid particle, the lattice points of the
//! ground within `R + skin` of where it was when the neighbour lists were built, so that a
//! step's ground pairs (eqs. 10, 11) read a short list instead of setting up a lattice box
//! per particle (the box set-up, not the points, was most of the ground's cost:
//! docs/performance_history.md, "Ground lists").
//!
//! Reads: the [`GroundModel`]'s tiles (model units) and the particles' positions. The
//! ground does not move during an eruption, so a list holds every ground particle within
//! R of its particle for as long as the particle is within [`MAX_MOVE`] of the skin of
//! where the list was built (unlike a pair of lava particles, of which both move and so
//! each only half the skin; the rest of the skin is a margin far above rounding); a
//! particle past it, or without a list (woken since the build), is served by
//! [`GroundModel::for_each_within`]. Both give the same points in the same order with the
//! same offsets ([`GroundModel::offset`]), so the choice changes no bit.

use crate::particles::ground::{GroundModel, GroundPoint};
use crate::particles::heat;
use crate::particles::simd::avx2_available;
use crate::particles::team::Team;

/// The move since the build, as a fraction of the skin, up to which a list serves.
pub const MAX_MOVE: f64 = 0.9;

/// The move since an earlier list's build, as a fraction of the skin, up to which a new
/// build copies that list instead of querying the lattice again: it then still serves for
/// half a skin more, about what a particle moves between two builds of the neighbour lists
/// (they are rebuilt when particles have moved half the skin).
pub const REUSE_MOVE: f64 = 0.4;

/// The slot of a particle without a list.
const NONE: u32 = u32::MAX;

/// One particle's list: where the particle was at the build, and its span of points.
#[derive(Clone, Copy, Debug)]
struct Entry {
    at: [f64; 3],
    start: u32,
    end: u32,
}

impl Entry {
    /// The squared move from where the list was built to `p` (NaN for a NaN position).
    #[inline]
    fn moved2(&self, p: &[f64; 3]) -> f64 {
        let w = self.at;
        let m = [p[0] - w[0], p[1] - w[1], p[2] - w[2]];
        m[0] * m[0] + m[1] * m[1] + m[2] * m[2]
    }
}

/// Per-particle ground particles within `R + skin`: spans of one point array, held only
/// for the particles that got a list (4 bytes for each of the others: solid lava).
#[derive(Clone, Debug, Default)]
pub struct GroundLists {
    /// Each particle's index into `entries`, or [`NONE`].
    slot: Vec<u32>,
    entries: Vec<Entry>,
    points: Vec<GroundPoint>,
    /// Squared displacement from an entry's `at` up to which its list serves queries.
    max_move2: f64,
    /// The largest radius a list serves.
    radius: f64,
}

/// The lists of an earlier build that a new one may copy from, and where each particle
/// was then: new index k held index `old_of[k]` in them (the particle arrays' `permute`).
#[derive(Clone, Copy)]
pub struct Earlier<'a> {
    pub lists: &'a GroundLists,
    pub old_of: &'a [u32],
}

impl<'a> Earlier<'a> {
    /// Particle k's earlier list, where it was built with the same radius and skin and the
    /// particle, now at `p`, is within [`REUSE_MOVE`] x skin of where it was built: its
    /// build position and points (every ground particle within `radius + skin` of that
    /// position, in the lattice query's order, as a new build there would give them).
    fn reusable(
        &self,
        k: usize,
        p: &[f64; 3],
        radius: f64,
        max_move2: f64,
        reuse2: f64,
    ) -> Option<([f64; 3], &'a [GroundPoint])> {
        let l: &'a GroundLists = self.lists;
        if l.radius != radius || l.max_move2 != max_move2 {
            return None;
        }
        let e = l.entry(*self.old_of.get(k)? as usize)?;
        // NaN fails the test.
        (e.moved2(p) <= reuse2).then(|| (e.at, l.points_of(e)))
    }
}

impl GroundLists {
    /// The lists for particles at `pos` with `wants[i]`, holding the ground particles
    /// within `radius + skin`; they serve queries within `radius` for moves up to
    /// [`MAX_MOVE`] x skin. A particle within [`REUSE_MOVE`] x skin of where its list in
    /// `earlier` was built keeps that list (the ground does not move: the same points in the
    /// same order, so no bit changes); the others query the lattice.
    /// The tiles within `radius + skin` of those particles must have been ensured.
    pub fn build(
        ground: &GroundModel,
        pos: &[[f64; 3]],
        wants: &[bool],
        radius: f64,
        skin: f64,
        earlier: Option<Earlier>,
        team: &Team,
    ) -> Self {
        const BLOCK: usize = 1024;
        let reach = radius + skin;
        let max_move2 = (MAX_MOVE * skin).powi(2);
        let reuse2 = (REUSE_MOVE * skin).powi(2);
        // Fixed blocks joined in order: the same lists at any thread count.
        // Per block: (particle, entry relative to the block's points), the points.
        type Block = (Vec<(usize, Entry)>, Vec<GroundPoint>);
        let blocks: Vec<Block> = team.map(pos.len().div_ceil(BLOCK), |b| {
            let mut entries = Vec::new();
            let mut points = Vec::new();
            for i in b * BLOCK..((b + 1) * BLOCK).min(pos.len()) {
                if !wants[i] {
                    continue;
                }
                let start = points.len() as u32;
                let kept = earlier.and_then(|e| e.reusable(i, &pos[i], radius, max_move2, reuse2));
                let at = match kept {
                    Some((at, old)) => {
                        points.extend_from_slice(old);
                        at
                    }
                    None if ground.points_within(&pos[i], reach, &mut points) => pos[i],
                    None => continue,
                };
                let end = points.len() as u32;
                entries.push((i, Entry { at, start, end }));
            }
            (entries, points)
        });
        let total: usize = blocks.iter().map(|(_, p)| p.len()).sum();
        if total >= u32::MAX as usize || pos.len() >= u32::MAX as usize {
            // Too many to index: every query takes the lattice.
            return GroundLists::default();
        }
        let mut slot = vec![NONE; pos.len()];
        let mut entries = Vec::with_capacity(blocks.iter().map(|(e, _)| e.len()).sum());
        let mut points = Vec::with_capacity(total);
        for (block_entries, pts) in blocks {
            let base = points.len() as u32;
            for (i, e) in block_entries {
                slot[i] = entries.len() as u32;
                entries.push(Entry {
                    start: base + e.start,
                    end: base + e.end,
                    ..e
                });
            }
            points.extend_from_slice(&pts);
        }
        GroundLists {
            slot,
            entries,
            points,
            max_move2,
            radius,
        }
    }

    /// Drops the particles with `keep[i] == false` (the particle arrays' `retain`).
    pub fn retain(&mut self, keep: &[bool]) {
        if keep.len() != self.slot.len() {
            *self = GroundLists::default();
            return;
        }
        let mut slot = Vec::with_capacity(self.slot.len());
        let mut entries = Vec::with_capacity(self.entries.len());
        let mut points = Vec::with_capacity(self.points.len());
        for (&s, _) in self.slot.iter().zip(keep).filter(|(_, k)| **k) {
            if s == NONE {
                slot.push(NONE);
                continue;
            }
            let e = self.entries[s as usize];
            let start = points.len() as u32;
            points.extend_from_slice(self.points_of(&e));
            slot.push(entries.len() as u32);
            entries.push(Entry {
                start,
                end: points.len() as u32,
                ..e
            });
        }
        self.slot = slot;
        self.entries = entries;
        self.points = points;
    }

    /// Particle i's ground particles within `radius + skin` of where it was at the build,
    /// which hold every one within `radius` of `p`, its position now; None where its list
    /// does not serve (none, moved past [`MAX_MOVE`] x skin, or a larger radius).
    #[inline]
    pub fn serving(&self, i: usize, p: &[f64; 3], radius: f64) -> Option<&[GroundPoint]> {
        let e = self.entry(i)?;
        if radius > self.radius {
            return None;
        }
        let moved2 = e.moved2(p);
        if moved2.is_nan() || moved2 > self.max_move2 {
            return None;
        }
        Some(self.points_of(e))
    }

    /// Particle i's entry, if it has a list.
    #[inline]
    fn entry(&self, i: usize) -> Option<&Entry> {
        self.slot.get(i).and_then(|&s| self.entries.get(s as usize))
    }

    #[inline]
    fn points_of(&self, e: &Entry) -> &[GroundPoint] {
        &self.points[e.start as usize..e.end as usize]
    }

    /// Calls `f(d, r2)` for every ground particle q within `radius` of `p`, particle i's
    /// position, as [`GroundModel::for_each_within`] would (the same points, order and
    /// bits), and returns true; returns false without calling `f` where particle i's list
    /// does not serve ([`GroundLists::serving`]). What the tests compare with the lattice;
    /// a step reads the lists through [`GroundQuery::octants_and_near`].
    #[cfg(test)]
    pub fn for_each_within(
        &self,
        ground: &GroundModel,
        i: usize,
        p: &[f64; 3],
        radius: f64,
        mut f: impl FnMut([f64; 3], f64),
    ) -> bool {
        let Some(points) = self.serving(i, p, radius) else {
            return false;
        };
        let r2max = radius * radius;
        for q in points {
            let (d, r2) = ground.offset(p, q);
            if r2 < r2max {
                f(d, r2);
            }
        }
        true
    }

    /// Number of stored ground points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The ground as a step's gather queries it: particle i's list where it serves, else the
/// lattice.
#[derive(Clone, Copy)]
pub struct GroundQuery<'a> {
    pub model: &'a GroundModel,
    pub lists: &'a GroundLists,
    /// The lists' points four at a time ([`octants_and_near_avx2`]): the CPU has AVX2 and
    /// the lattice's indices fit an i32.
    avx2: bool,
}

impl<'a> GroundQuery<'a> {
    pub fn new(model: &'a GroundModel, lists: &'a GroundLists) -> Self {
        GroundQuery {
            model,
            lists,
            avx2: avx2_available() && model.indices_fit_i32(),
        }
    }

    /// What a step needs of the ground particles within `radius` of particle i at `p`:
    /// returns the octants that hold one (bit [`heat::octant`] of -d, eq. 9) and calls
    /// `near(d, r2)`, in [`GroundModel::for_each_within`]'s order and with its bits, for
    /// those also within r2 < `near2` (the few that push or touch: eqs. 10, 11). From a
    /// list that serves, four points at a time with AVX2.
    #[inline]
    pub fn octants_and_near(
        &self,
        i: usize,
        p: &[f64; 3],
        radius: f64,
        near2: f64,
        mut near: impl FnMut([f64; 3], f64),
    ) -> u8 {
        let r2max = radius * radius;
        let Some(points) = self.lists.serving(i, p, radius) else {
            let mut occupied = 0;
            self.model.for_each_within(p, radius, |d, r2| {
                octant_and_near(d, r2, near2, &mut occupied, &mut near)
            });
            return occupied;
        };
        #[cfg(target_arch = "x86_64")]
        if self.avx2 && points.len() >= 4 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2 and every lattice index
            // fits an i32.
            return unsafe {
                octants_and_near_avx2(self.model, points, p, r2max, near2, &mut near)
            };
        }
        octants_and_near_scalar(self.model, points, p, r2max, near2, &mut near)
    }
}

/// [`GroundQuery::octants_and_near`] over `points`, one at a time.
#[inline(always)]
fn octants_and_near_scalar(
    ground: &GroundModel,
    points: &[GroundPoint],
    p: &[f64; 3],
    r2max: f64,
    near2: f64,
    near: &mut impl FnMut([f64; 3], f64),
) -> u8 {
    let mut occupied = 0;
    for q in points {
        let (d, r2) = ground.offset(p, q);
        if r2 < r2max {
            octant_and_near(d, r2, near2, &mut occupied, near);
        }
    }
    occupied
}

/// One ground particle within R at offset d: its octant (eq. 9) into `occupied`, and
/// `near(d, r2)` where it is also within `near2`.
#[inline(always)]
fn octant_and_near(
    d: [f64; 3],
    r2: f64,
    near2: f64,
    occupied: &mut u8,
    near: &mut impl FnMut([f64; 3], f64),
) {
    *occupied |= 1 << heat::octant(-d[0], -d[1], -d[2]);
    if r2 < near2 {
        near(d, r2);
    }
}

/// [`octants_and_near_scalar`] four points at a time: [`GroundModel::offset`]'s f64
/// operations in its order (the lattice indices through i32, exact), the octants from the
/// signs in lanes (octant(-d) sets bit k where d_k <= 0) OR-ed together, and `near` for
/// the lanes within `near2`, in order.
///
/// # Safety
/// The CPU must have AVX2, and every lattice index of `ground` must fit an i32
/// ([`GroundModel::indices_fit_i32`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn octants_and_near_avx2(
    ground: &GroundModel,
    points: &[GroundPoint],
    p: &[f64; 3],
    r2max: f64,
    near2: f64,
    near: &mut impl FnMut([f64; 3], f64),
) -> u8 {
    use crate::particles::simd::offsets_and_r2;
    use std::arch::x86_64::*;
    let at = [
        _mm256_set1_pd(p[0]),
        _mm256_set1_pd(p[1]),
        _mm256_set1_pd(p[2]),
    ];
    let spacing = _mm256_set1_pd(ground.spacing());
    let (limit, close, zero) = (
        _mm256_set1_pd(r2max),
        _mm256_set1_pd(near2),
        _mm256_setzero_pd(),
    );
    let (one, two, four) = (
        _mm256_set1_epi64x(1),
        _mm256_set1_epi64x(2),
        _mm256_set1_epi64x(4),
    );
    let mut octants = _mm256_setzero_si256();
    let groups = points.chunks_exact(4);
    let rest = groups.remainder();
    for q in groups {
        let ii = _mm_setr_epi32(q[0].i as i32, q[1].i as i32, q[2].i as i32, q[3].i as i32);
        let jj = _mm_setr_epi32(q[0].j as i32, q[1].j as i32, q[2].j as i32, q[3].j as i32);
        let at_q = [
            _mm256_mul_pd(_mm256_cvtepi32_pd(ii), spacing),
            _mm256_mul_pd(_mm256_cvtepi32_pd(jj), spacing),
            _mm256_cvtps_pd(_mm_setr_ps(q[0].z, q[1].z, q[2].z, q[3].z)),
        ];
        let (d, r2) = offsets_and_r2(at, at_q);
        // Per lane within R: bit (dx <= 0) | (dy <= 0) << 1 | (dz <= 0) << 2 of a byte,
        // OR-ed into `octants` (lanes outside R add nothing).
        let [bx, by, bz] = d.map(|v| _mm256_castpd_si256(_mm256_cmp_pd::<_CMP_LE_OQ>(v, zero)));
        let code = _mm256_or_si256(
            _mm256_and_si256(bx, one),
            _mm256_or_si256(_mm256_and_si256(by, two), _mm256_and_si256(bz, four)),
        );
        let within = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, limit);
        octants = _mm256_or_si256(
            octants,
            _mm256_and_si256(_mm256_castpd_si256(within), _mm256_sllv_epi64(one, code)),
        );
        let mut lanes = _mm256_movemask_pd(_mm256_and_pd(
            within,
            _mm256_cmp_pd::<_CMP_LT_OQ>(r2, close),
        ));
        if lanes != 0 {
            let mut v = [[0.0f64; 4]; 4];
            // SAFETY: each store writes 4 f64 into a [f64; 4].
            unsafe {
                for (out, x) in v.iter_mut().zip([d[0], d[1], d[2], r2]) {
                    _mm256_storeu_pd(out.as_mut_ptr(), x);
                }
            }
            while lanes != 0 {
                let l = lanes.trailing_zeros() as usize;
                near([v[0][l], v[1][l], v[2][l]], v[3][l]);
                lanes &= lanes - 1;
            }
        }
    }
    let mut lanes = [0u64; 4];
    // SAFETY: the store writes 4 u64 into a [u64; 4].
    unsafe { _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, octants) };
    let octants = lanes.iter().fold(0, |a, &b| a | b) as u8;
    octants | octants_and_near_scalar(ground, rest, p, r2max, near2, near)
}

#[cfg(test)]
mod tests;
