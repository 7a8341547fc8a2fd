use lavascape::particles::ground::GroundModel;
use lavascape::particles::*;
use lavascape::terrain::synthetic;
fn main() {
    let dem = synthetic::plane(120, 1.0, 0.0).unwrap();
    let p = ModelParams::paper();
    let g = GroundModel::new(dem, 1.0, p.ground.spacing);
    let mut sim = Simulation::new(p, SolidParams::default(), g, TimeStep::Auto);
    let mut em = Emitter::new(
        VentShape::Points(vec![[60.0, 60.0]]),
        Schedule::Bursts {
            per_burst: 100,
            interval: 100.0,
        },
        1000.0,
        2000.0,
        0,
    );
    while sim.time < 6000.0 {
        let dt = sim.next_dt();
        em.emit(&mut sim, dt);
        sim.step();
    }
    let pos = &sim.particles.pos;
    let n = pos.len();
    for rad in [2.0f64, 3.0] {
        let mut dens = vec![];
        for i in 0..n {
            // interior: at least rad from the top surface & ground... approximate: neighbours in all directions
            let c = pos[i];
            if c[2] < rad + 0.5 {
                continue;
            }
            let cnt = pos
                .iter()
                .filter(|q| (0..3).map(|k| (q[k] - c[k]).powi(2)).sum::<f64>() < rad * rad)
                .count();
            // require sphere fully inside: check a particle exists above at distance>rad
            let above = pos.iter().any(|q| {
                (q[0] - c[0]).abs() < 0.7 && (q[1] - c[1]).abs() < 0.7 && q[2] > c[2] + rad
            });
            if above {
                dens.push(cnt as f64 / (4.0 / 3.0 * std::f64::consts::PI * rad.powi(3)));
            }
        }
        let m = dens.iter().sum::<f64>() / dens.len() as f64;
        println!(
            "rad {rad}: interior samples {} density {:.4} -> volume per particle {:.4} c^3",
            dens.len(),
            m,
            1.0 / m
        );
    }
    // column method: per 1x1 cell, count and top z
    let mut cells = std::collections::HashMap::new();
    for q in pos {
        let k = (q[0].floor() as i64, q[1].floor() as i64);
        let e = cells.entry(k).or_insert((0usize, 0.0f64));
        e.0 += 1;
        e.1 = e.1.max(q[2]);
    }
    let mut ratio = vec![];
    for (_, (cnt, top)) in &cells {
        if *cnt >= 6 {
            ratio.push((top + 0.5) / *cnt as f64);
        }
    }
    println!(
        "column: {} cells, mean (top+0.5)/count = {:.4}",
        ratio.len(),
        ratio.iter().sum::<f64>() / ratio.len() as f64
    );
    let mut zs: Vec<f64> = pos
        .iter()
        .filter(|q| (q[0] - 60.0).abs() < 3.0 && (q[1] - 60.0).abs() < 3.0)
        .map(|q| q[2])
        .collect();
    zs.sort_by(f64::total_cmp);
    println!(
        "central 6x6: {} particles, z {:?}",
        zs.len(),
        zs.iter()
            .map(|z| (z * 10.0).round() / 10.0)
            .collect::<Vec<_>>()
    );
    let zmax = pos.iter().map(|q| q[2]).fold(0.0, f64::max);
    println!(
        "n {n} zmax {zmax:.2} ke {:.2e}",
        sim.particles.kinetic_energy(1.0) / n as f64
    );
}
