//! The packing lava particles settle at, which sets the volume of one particle
//! (`campaign::units::PACKING`, in units of c^3).

use lavascape::campaign::units::PACKING;
use lavascape::particles::ground::GroundModel;
use lavascape::particles::{
    Emitter, ModelParams, Schedule, Simulation, SolidParams, TimeStep, VentShape,
};
use lavascape::terrain::synthetic;

#[test]
fn settled_lava_packs_at_the_documented_volume_per_particle() {
    let p = ModelParams::paper();
    let g = GroundModel::new(
        synthetic::plane(120, 1.0, 0.0).expect("dem"),
        1.0,
        p.ground.spacing,
    );
    let mut s = Simulation::new(p, SolidParams::default(), g, TimeStep::Auto);
    let mut e = Emitter::new(
        VentShape::Points(vec![[60.0, 60.0]]),
        Schedule::Bursts {
            per_burst: 100,
            interval: 100.0,
        },
        1000.0,
        2000.0,
        0,
    );
    while s.time < 6000.0 {
        let dt = s.next_dt();
        e.emit(&mut s, dt);
        s.step();
    }
    // The thick centre of the pile: a 6 x 6 column. Bulk volume per particle between the
    // centres of the bottom and top layers: area x height / (particles between them, the two
    // boundary layers counted half). The top layer is found at the 95th percentile of height,
    // so that a particle or two perched on the pile does not move it; particles above the top
    // layer are outside the slab.
    let mut zs: Vec<f64> = s
        .all_particles()
        .pos
        .iter()
        .filter(|q| (q[0] - 60.0).abs() < 3.0 && (q[1] - 60.0).abs() < 3.0)
        .map(|q| q[2])
        .collect();
    zs.sort_by(f64::total_cmp);
    let zlo = zs[0];
    let zhi = zs[(zs.len() * 95) / 100];
    let bottom = zs.iter().filter(|&&z| z < zlo + 0.3).count() as f64;
    let top = zs.iter().filter(|&&z| (z - zhi).abs() < 0.3).count() as f64;
    let above = zs.iter().filter(|&&z| z >= zhi + 0.3).count() as f64;
    let between = zs.len() as f64 - above - 0.5 * (bottom + top);
    let top_mean = zs.iter().filter(|&&z| (z - zhi).abs() < 0.3).sum::<f64>() / top;
    let bottom_mean = zs.iter().filter(|&&z| z < zlo + 0.3).sum::<f64>() / bottom;
    let volume = 36.0 * (top_mean - bottom_mean) / between;
    eprintln!(
        "{} particles in the column ({above} perched above the top layer), layers {bottom_mean:.2}..{top_mean:.2}: {volume:.3} c^3 per particle",
        zs.len()
    );
    assert!(zs.len() > 100, "a thick pile");
    assert!(
        (volume - PACKING).abs() / PACKING < 0.1,
        "measured {volume:.3}, documented {PACKING}"
    );
}
