//! The paper's phenomena (section 1), measured on the real stepper with the paper preset.

use lavascape::particles::ground::GroundModel;
use lavascape::particles::{
    Emitter, ModelParams, Phase, Schedule, Simulation, SolidParams, TimeStep, VentShape,
};
use lavascape::terrain::{Heightfield, synthetic};

fn erupt(dem: Heightfield, vent: [f64; 2], time: f64) -> (Simulation, Emitter) {
    let p = ModelParams::paper();
    let g = GroundModel::new(dem, 1.0, p.ground.spacing);
    let mut s = Simulation::new(p, SolidParams::default(), g, TimeStep::Auto);
    let mut e = Emitter::new(
        VentShape::Points(vec![vent]),
        Schedule::Bursts {
            per_burst: 25,
            interval: 250.0,
        },
        1000.0,
        time,
        0,
    );
    while s.time < time {
        let dt = s.next_dt();
        e.emit(&mut s, dt);
        s.step();
    }
    (s, e)
}

fn extents(s: &Simulation) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let p = &s.particles().pos;
    let (mut lo, mut hi, mut mean) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], [0.0; 2]);
    for x in p {
        for k in 0..2 {
            lo[k] = lo[k].min(x[k]);
            hi[k] = hi[k].max(x[k]);
            mean[k] += x[k] / p.len() as f64;
        }
    }
    (lo, hi, mean)
}

#[test]
fn flat_ground_spreads_like_a_fan_in_all_directions() {
    let (s, e) = erupt(
        synthetic::plane(120, 1.0, 0.0).expect("dem"),
        [60.0, 60.0],
        5000.0,
    );
    assert_eq!(e.emitted, 500);
    let (lo, hi, mean) = extents(&s);
    let (wx, wy) = (hi[0] - lo[0], hi[1] - lo[1]);
    let aspect = wx / wy;
    eprintln!("flat: {wx:.1} x {wy:.1}, aspect {aspect:.3}, centroid {mean:?}");
    assert!(
        (0.85..=1.18).contains(&aspect),
        "footprint aspect {aspect} ({wx} x {wy})"
    );
    assert!(
        (mean[0] - 60.0).abs() < 1.0 && (mean[1] - 60.0).abs() < 1.0,
        "centred: {mean:?}"
    );
    assert!(wx > 10.0, "it spread: {wx}");
}

#[test]
fn an_incline_sends_it_downhill() {
    let (s, _) = erupt(
        synthetic::incline(120, 1.0, 25.0).expect("dem"),
        [30.0, 60.0],
        5000.0,
    );
    let (lo, hi, mean) = extents(&s);
    let down = mean[0] - 30.0;
    eprintln!(
        "incline: centroid {mean:?}, x {:.1}..{:.1}, y {:.1}..{:.1}",
        lo[0], hi[0], lo[1], hi[1]
    );
    assert!(down > 3.0, "centroid moved downhill (+x) by {down}");
    assert!(
        down > 3.0 * (mean[1] - 60.0).abs(),
        "and not sideways: {mean:?}"
    );
    assert!(
        hi[0] - 30.0 > 2.0 * (30.0 - lo[0]),
        "runs further down than up: {lo:?} {hi:?}"
    );
}

#[test]
fn hot_lava_moves_faster_and_the_surface_holds_hot_and_cold() {
    let (s, e) = erupt(
        synthetic::incline(120, 1.0, 25.0).expect("dem"),
        [30.0, 60.0],
        6000.0,
    );
    let p = &s.particles();
    // Leave out the last burst, still falling from the vent.
    let settled: Vec<usize> = (0..p.len())
        .filter(|&i| p.id[i] + 25 < e.emitted && p.phase[i] == Phase::Fluid)
        .collect();
    let mut temps: Vec<f64> = settled.iter().map(|&i| p.temp[i]).collect();
    temps.sort_by(f64::total_cmp);
    let median = temps[temps.len() / 2];
    let speed = |i: usize| p.vel[i].iter().map(|c| c * c).sum::<f64>().sqrt();
    let mean = |f: &dyn Fn(f64) -> bool| {
        let v: Vec<f64> = settled
            .iter()
            .filter(|&&i| f(p.temp[i]))
            .map(|&i| speed(i))
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (hot, cold) = (mean(&|t| t > median), mean(&|t| t <= median));
    eprintln!("speeds: hot half {hot:.4}, cold half {cold:.4}, median T {median:.1}");
    assert!(hot > 1.5 * cold, "hot half {hot} vs cold half {cold}");
    // (4)/(5): exposed (surface) particles span bright and dark.
    let surface: Vec<f64> = (0..p.len())
        .filter(|&i| p.exposed[i] > 0)
        .map(|i| p.temp[i])
        .collect();
    let (tmin, tmax) = surface
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    eprintln!(
        "surface T {tmin:.1}..{tmax:.1} over {} exposed particles",
        surface.len()
    );
    assert!(
        tmax > 990.0 && tmin < 900.0,
        "surface temperatures {tmin}..{tmax}"
    );
}

#[test]
fn hot_lava_breaks_a_solid_crust() {
    let p = ModelParams::paper();
    let g = GroundModel::new(
        synthetic::incline(100, 1.0, 25.0).expect("dem"),
        1.0,
        p.ground.spacing,
    );
    let mut s = Simulation::new(p, SolidParams::default(), g, TimeStep::Auto);
    // A cold solid crust, two particles thick, across the slope below the vent.
    let mut id = 1_000_000;
    for layer in 0..2 {
        for j in 35..66 {
            let (x, y) = (42.0 + layer as f64, j as f64);
            let h = s.ground.surface(x, y).expect("on DEM");
            s.add_particle([x, y, h + 0.9], 0.0, id);
            id += 1;
        }
    }
    for ph in s.particles_mut().phase.iter_mut() {
        *ph = Phase::Solid;
    }
    let mut e = Emitter::new(
        VentShape::Points(vec![[30.0, 50.0]]),
        Schedule::Bursts {
            per_burst: 25,
            interval: 100.0,
        },
        1000.0,
        5000.0,
        0,
    );
    while s.time < 5000.0 {
        let dt = s.next_dt();
        e.emit(&mut s, dt);
        s.step();
    }
    eprintln!(
        "crust: {} woken, {} solid of {}",
        s.counters.woken,
        s.particles().solid_count(),
        s.particles().len()
    );
    assert!(s.counters.woken > 0, "no crust particle was woken");
}
