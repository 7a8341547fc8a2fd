//! Tests of a step's stages against fresh passes over the state.

use super::*;
use crate::particles::vents::{Emitter, Schedule, VentShape};
use crate::terrain::synthetic;

/// What the last step carried over equals what a fresh pass finds now; returns whether
/// the lists hold.
fn check_carry(s: &Simulation) -> bool {
    let c = s.carry.as_ref().expect("a step leaves what it found");
    let p = &s.particles;
    let fresh: Vec<[f32; 4]> = (0..p.len())
        .map(|i| advance::f32_tv(p.temp[i], &p.vel[i], p.phase[i]))
        .collect();
    assert!(c.tv == fresh, "f32 copy of T and v");
    let fresh = s
        .lists
        .escaped_for(&p.pos, |i| p.phase[i] == Phase::Fluid, &s.team);
    assert_eq!(
        c.escaped, fresh,
        "escaped particles at step {}",
        s.counters.steps
    );
    s.lists.valid_given(p.len(), c.escaped.as_deref())
}

/// A solid crust that hot lava breaks (wakes), on a DEM it flows off (losses), and a block
/// of lava falling onto it (more particles past half the skin than the lists can patch),
/// with the fast kernel: after every step, the f32 copy and the particles past half the skin that
/// the step's pass carried over are those a separate pass over the new state finds.
#[test]
fn what_a_step_carries_over_matches_a_fresh_pass() {
    let p = ModelParams::paper();
    let dem = synthetic::incline(40, 1.0, 25.0).expect("dem");
    let g = GroundModel::new(dem, 1.0, p.ground.spacing);
    let mut s = Simulation::new(p, SolidParams::default(), g, TimeStep::Fixed(0.5));
    s.kernel = PairKernel::Fast;
    let mut id = 1_000_000;
    for layer in 0..2 {
        for j in 12..28 {
            let (x, y) = (14.0 + layer as f64, j as f64);
            let h = s.ground.surface(x, y).expect("on the DEM");
            s.add_particle([x, y, h + 0.9], 0.0, id);
            id += 1;
        }
    }
    for ph in s.particles_mut().phase.iter_mut() {
        *ph = Phase::Solid;
    }
    let mut e = Emitter::new(
        VentShape::Points(vec![[8.0, 20.0], [32.0, 20.0]]),
        Schedule::Bursts {
            per_burst: 16,
            interval: 50.0,
        },
        1000.0,
        1000.0,
        0,
    );
    let (mut held, mut patched, mut broke) = (0, 0, 0);
    let mut dropped = false;
    while s.time < 1500.0 {
        let dt = s.next_dt();
        e.emit(&mut s, dt);
        if !dropped && s.time >= 700.0 {
            // A block of 75 hot particles dropped from 4 above the slope: more than
            // MAX_ESCAPED of them move half the skin between two rebuilds as they fall.
            for k in 0..75u64 {
                let (x, y) = (20.0 + (k % 5) as f64, 10.0 + ((k / 5) % 5) as f64);
                let h = s.ground.surface(x, y).expect("on the DEM");
                s.add_particle([x, y, h + 4.0 + (k / 25) as f64], 1000.0, 2_000_000 + k);
            }
            dropped = true;
        }
        let dirty = s.lists_dirty;
        s.step();
        if check_carry(&s) {
            held += 1;
            let escaped = s.carry.as_ref().and_then(|c| c.escaped.as_ref());
            patched += escaped.is_some_and(|e| !e.is_empty()) as usize;
        } else if !dirty {
            broke += 1;
        }
    }
    eprintln!(
        "{held} steps kept the lists ({patched} with escaped particles), {broke} did not; \
         {} woken, {} lost",
        s.counters.woken, s.counters.lost
    );
    assert!(
        held > 100 && patched > 100 && broke > 0,
        "every outcome compared"
    );
    assert!(s.counters.woken > 0, "a crust particle was woken");
    assert!(s.counters.lost > 0, "lava left the DEM");
}

/// dt = "auto" on a compressed cluster of hot lava (27 particles 0.7 apart, far above the
/// ground): the step it picks satisfies symplectic Euler's limit `dt^2 lambda_max / m <= 4`,
/// lambda_max the largest eigenvalue of the cluster's full stiffness matrix (eq. 3's pair
/// Jacobians, `forces::pressure_jacobian`), and the stiffness bound is what sets it.
#[test]
fn auto_dt_is_within_the_stiffness_matrix_limit() {
    use crate::particles::forces;
    let p = ModelParams::paper();
    let dem = synthetic::plane(30, 1.0, 0.0).expect("dem");
    let g = GroundModel::new(dem, 1.0, p.ground.spacing);
    let mut s = Simulation::new(p.clone(), SolidParams::default(), g, TimeStep::Auto);
    let mut pos = Vec::new();
    for (k, (a, b, c)) in (0..27).map(|k| (k % 3, (k / 3) % 3, k / 9)).enumerate() {
        let x = [
            15.0 + 0.7 * a as f64,
            15.0 + 0.7 * b as f64,
            10.0 + 0.7 * c as f64,
        ];
        s.add_particle(x, 1000.0, k as u64);
        pos.push(x);
    }
    s.step();
    let dt = s.next_dt();

    let n = pos.len();
    let mut h = nalgebra::DMatrix::<f64>::zeros(3 * n, 3 * n);
    let k2 = forces::cohesion_k2(&p, 1000.0);
    for i in 0..n {
        for j in (0..n).filter(|&j| j != i) {
            let d = [0, 1, 2].map(|q| pos[i][q] - pos[j][q]);
            let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            if r >= p.r_cut {
                continue;
            }
            let block = forces::pressure_jacobian(&p, d, r, k2);
            for a in 0..3 {
                for b in 0..3 {
                    h[(3 * i + a, 3 * i + b)] += block[a][b];
                    h[(3 * i + a, 3 * j + b)] -= block[a][b];
                }
            }
        }
    }
    let lambda = h
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .fold(f64::NEG_INFINITY, |m, &v| m.max(v));
    let limit = 2.0 / (lambda / p.m).sqrt();
    eprintln!("auto dt {dt}, the stiffness matrix's limit {limit}, lambda_max {lambda}");
    assert!(
        dt < 0.45,
        "the stiffness bound sets dt, not the 0.5 cap: {dt}"
    );
    assert!(
        dt <= limit,
        "auto dt {dt} above symplectic Euler's limit {limit}"
    );
}
