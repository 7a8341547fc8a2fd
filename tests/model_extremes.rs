//! The model at its extremes: each test runs the real stepper for thousands of steps and
//! asserts no NaN/inf, bounded kinetic energy and no particle below the terrain.

use lavascape::particles::ground::GroundModel;
use lavascape::particles::{
    Emitter, ModelParams, Phase, Schedule, Simulation, SolidParams, TimeStep, VentShape,
};
use lavascape::terrain::{Crs, GeoTransform, Heightfield, synthetic};

fn sim(dem: Heightfield, dt: TimeStep) -> Simulation {
    let p = ModelParams::paper();
    let g = GroundModel::new(dem, 1.0, p.ground.spacing);
    Simulation::new(p, SolidParams::default(), g, dt)
}

/// A block of nx x ny x nz particles at spacing c, its lowest layer 0.9 above the surface.
fn block(s: &mut Simulation, x0: f64, y0: f64, n: [usize; 3], temp: f64) {
    let mut id = s.particles().len() as u64;
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let (x, y) = (x0 + i as f64, y0 + j as f64);
                let h = s.ground.surface(x, y).expect("on the DEM");
                s.add_particle([x, y, h + 0.9 + k as f64], temp, id);
                id += 1;
            }
        }
    }
}

/// Steps `n` times, checking the invariants after every step; returns the largest kinetic
/// energy per particle seen.
fn run_checked(s: &mut Simulation, n: usize, mut emitter: Option<&mut Emitter>) -> f64 {
    let mut max_ke: f64 = 0.0;
    for _ in 0..n {
        let dt = s.next_dt();
        if let Some(e) = emitter.as_deref_mut() {
            e.emit(s, dt);
        }
        s.step();
        let p = &s.particles();
        for (i, x) in p.pos.iter().enumerate() {
            assert!(
                x.iter().all(|c| c.is_finite()) && p.temp[i].is_finite(),
                "non-finite particle"
            );
            let h = s
                .ground
                .surface(x[0], x[1])
                .expect("particles over data only");
            assert!(
                x[2] >= h - 1e-9,
                "particle {i} below ground: z {} < {h}",
                x[2]
            );
        }
        if !p.is_empty() {
            max_ke = max_ke.max(p.kinetic_energy(s.params.m) / p.len() as f64);
        }
    }
    assert_eq!(s.counters.nonfinite_events, 0);
    assert_eq!(s.counters.below_ground, 0);
    max_ke
}

/// Kinetic energy per particle a flow on flat ground should never exceed: a particle moving
/// at 0.3 spacings per unit time (far above any measured flow speed there, 0.01-0.1).
const KE_BOUND: f64 = 0.5 * 0.3 * 0.3;

/// On a slope, energy conservation bounds the kinetic energy per particle by the potential
/// energy of the relief it can fall (m g relief), plus the flat-ground allowance.
fn ke_bound_for_relief(relief: f64) -> f64 {
    ModelParams::paper().g * relief + KE_BOUND
}

#[test]
fn everything_cold_with_the_papers_dt_of_one() {
    let mut s = sim(
        synthetic::plane(40, 1.0, 0.0).expect("dem"),
        TimeStep::Fixed(1.0),
    );
    block(&mut s, 15.0, 15.0, [6, 6, 4], 0.0);
    let ke = run_checked(&mut s, 3000, None);
    assert!(ke < KE_BOUND, "KE per particle {ke}");
    assert_eq!(s.particles().len(), 144, "nothing flew off the DEM");
}

#[test]
fn everything_cold_with_auto_dt() {
    let mut s = sim(synthetic::plane(40, 1.0, 0.0).expect("dem"), TimeStep::Auto);
    block(&mut s, 15.0, 15.0, [6, 6, 4], 0.0);
    let ke = run_checked(&mut s, 3000, None);
    assert!(ke < KE_BOUND, "KE per particle {ke}");
    // Cold lava barely moves: the block stays a block.
    let zmax = s.particles().pos.iter().map(|x| x[2]).fold(0.0, f64::max);
    assert!(zmax > 3.0, "cold block kept its height: {zmax}");
}

#[test]
fn ten_times_t_max_stays_bounded() {
    let mut s = sim(synthetic::plane(60, 1.0, 0.0).expect("dem"), TimeStep::Auto);
    block(&mut s, 25.0, 25.0, [6, 6, 4], 10_000.0);
    let ke = run_checked(&mut s, 3000, None);
    assert!(ke < KE_BOUND, "KE per particle {ke}");
}

#[test]
fn hot_lava_at_dt_one_stays_bounded() {
    let mut s = sim(
        synthetic::plane(60, 1.0, 0.0).expect("dem"),
        TimeStep::Fixed(1.0),
    );
    block(&mut s, 25.0, 25.0, [6, 6, 4], 1000.0);
    let ke = run_checked(&mut s, 3000, None);
    // Clamped to half a spacing per step: KE <= 0.5 * 0.5^2.
    assert!(ke <= 0.125 + 1e-12, "KE per particle {ke}");
}

#[test]
fn sixty_degree_slope() {
    let mut s = sim(
        synthetic::incline(80, 1.0, 60.0).expect("dem"),
        TimeStep::Auto,
    );
    let mut e = Emitter::new(
        VentShape::Points(vec![[15.0, 40.0]]),
        Schedule::Bursts {
            per_burst: 10,
            interval: 100.0,
        },
        1000.0,
        2000.0,
        0,
    );
    let ke = run_checked(&mut s, 4000, Some(&mut e));
    assert!(e.emitted >= 100, "emitted {}", e.emitted);
    let relief = 79.0 * 60f64.to_radians().tan();
    assert!(ke < ke_bound_for_relief(relief), "KE per particle {ke}");
}

#[test]
fn vertical_cliff() {
    // A 30 m step between two adjacent columns of a 1 m grid.
    let n = 60;
    let z: Vec<f32> = (0..n * n)
        .map(|i| if i % n < 30 { 30.0 } else { 0.0 })
        .collect();
    let dem = Heightfield::new(
        n,
        n,
        z,
        GeoTransform::new(0.0, n as f64, 1.0, 1.0).expect("t"),
        Crs::default(),
        None,
    )
    .expect("dem");
    let mut s = sim(dem, TimeStep::Auto);
    let mut e = Emitter::new(
        VentShape::Points(vec![[26.0, 30.0]]),
        Schedule::Bursts {
            per_burst: 20,
            interval: 50.0,
        },
        1000.0,
        3000.0,
        0,
    );
    let ke = run_checked(&mut s, 8000, Some(&mut e));
    assert!(ke < ke_bound_for_relief(30.0), "KE per particle {ke}");
    let fell = s.particles().pos.iter().filter(|x| x[0] > 31.0).count();
    assert!(fell > 0, "some lava went over the cliff");
}

#[test]
fn two_thousand_particles_into_one_covered_vent() {
    let mut s = sim(
        synthetic::plane(120, 1.0, 0.0).expect("dem"),
        TimeStep::Auto,
    );
    let mut e = Emitter::new(
        VentShape::Points(vec![[60.0, 60.0]]),
        Schedule::Bursts {
            per_burst: 2000,
            interval: 1.0e9,
        },
        1000.0,
        10.0,
        0,
    );
    e.emit(&mut s, 0.1);
    // Placed without overlap: no two particles closer than 0.9 c.
    let p = &s.particles().pos;
    let mut min_d: f64 = f64::INFINITY;
    for i in 0..p.len() {
        for j in 0..i {
            let d = (0..3)
                .map(|k| (p[i][k] - p[j][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            min_d = min_d.min(d);
        }
    }
    assert!(min_d >= 0.9 - 1e-12, "closest pair {min_d}");
    assert_eq!(e.emitted + e.pending(), 2000);
    let ke = run_checked(&mut s, 3000, Some(&mut e));
    assert_eq!(e.emitted, 2000, "the pile made room for every particle");
    assert!(ke < KE_BOUND, "KE per particle {ke}");
}

#[test]
fn two_particles_at_the_same_point_separate() {
    let mut s = sim(synthetic::plane(20, 1.0, 0.0).expect("dem"), TimeStep::Auto);
    s.add_particle([10.0, 10.0, 0.9], 1000.0, 0);
    s.add_particle([10.0, 10.0, 0.9], 1000.0, 1);
    run_checked(&mut s, 2000, None);
    let (a, b) = (s.particles().pos[0], s.particles().pos[1]);
    let d = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    assert!(d > 0.8, "pushed apart to about the rest spacing: {d}");
}

#[test]
fn a_single_particle_settles_on_the_ground() {
    let mut s = sim(synthetic::plane(20, 1.0, 5.0).expect("dem"), TimeStep::Auto);
    s.add_particle([10.0, 10.0, 8.0], 1000.0, 0);
    run_checked(&mut s, 3000, None);
    let x = s.particles().pos[0];
    let v = s.particles().vel[0];
    assert!(
        x[2] > 5.0 && x[2] < 6.1,
        "rests just above the ground: {}",
        x[2]
    );
    assert!(v.iter().all(|c| c.abs() < 1e-3), "at rest: {v:?}");
}

#[test]
fn zero_particles() {
    let mut s = sim(synthetic::plane(10, 1.0, 0.0).expect("dem"), TimeStep::Auto);
    run_checked(&mut s, 1000, None);
    assert!(s.time > 0.0 && s.particles().is_empty());
    assert_eq!(s.counters.steps, 1000);
}

#[test]
fn lava_reaching_the_dem_edge_is_removed_and_counted() {
    let mut s = sim(
        synthetic::incline(40, 1.0, 30.0).expect("dem"),
        TimeStep::Auto,
    );
    let mut e = Emitter::new(
        VentShape::Points(vec![[30.0, 20.0]]),
        Schedule::Bursts {
            per_burst: 10,
            interval: 50.0,
        },
        1000.0,
        1500.0,
        0,
    );
    let ke = run_checked(&mut s, 5000, Some(&mut e));
    assert!(s.counters.lost > 0, "some lava ran off the east edge");
    assert_eq!(
        s.counters.lost + s.particles().len() as u64,
        e.emitted,
        "every particle accounted for"
    );
    assert!(
        ke < ke_bound_for_relief(39.0 * 30f64.to_radians().tan()),
        "KE per particle {ke}"
    );
}

#[test]
fn a_nodata_hole_swallows_lava_and_counts_it() {
    let n = 60;
    let t = GeoTransform::new(0.0, n as f64, 1.0, 1.0).expect("t");
    let mut z = synthetic::incline(n, 1.0, 25.0)
        .expect("dem")
        .values()
        .to_vec();
    for r in 20..40 {
        for c in 35..45 {
            z[r * n + c] = -9999.0;
        }
    }
    let dem = Heightfield::new(n, n, z, t, Crs::default(), Some(-9999.0)).expect("dem");
    let mut s = sim(dem, TimeStep::Auto);
    let mut e = Emitter::new(
        VentShape::Points(vec![[25.0, 30.0]]),
        Schedule::Bursts {
            per_burst: 10,
            interval: 50.0,
        },
        1000.0,
        2000.0,
        0,
    );
    run_checked(&mut s, 6000, Some(&mut e));
    assert!(s.counters.lost > 0, "lava flowing into the hole is removed");
    assert_eq!(s.counters.lost + s.particles().len() as u64, e.emitted);
    assert!(
        s.particles()
            .phase
            .iter()
            .all(|p| matches!(p, Phase::Fluid | Phase::Solid))
    );
}
