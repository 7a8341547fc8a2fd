//! One step of the lava model at 10k and 100k particles on a flat plane (paper preset,
//! auto dt), hot lava in a settled-looking block at spacing c. Run: `cargo bench --bench step`.
//! ns per directed pair = time per step / `Simulation::directed_pairs()` (printed once).

use lavascape::particles::ground::GroundModel;
use lavascape::particles::{ModelParams, Simulation, SolidParams, TimeStep};
use lavascape::terrain::synthetic;

fn main() {
    divan::main();
}

/// A block of about `n` particles, 8 layers deep, at spacing 0.95 c on a plane.
fn block(n: usize) -> Simulation {
    let layers = 8;
    let side = ((n / layers) as f64).sqrt().ceil() as usize;
    let size = side + 40;
    let p = ModelParams::paper();
    let ground = GroundModel::new(
        synthetic::plane(size, 1.0, 0.0).expect("dem"),
        1.0,
        p.ground.spacing,
    );
    let mut s = Simulation::new(p, SolidParams::default(), ground, TimeStep::Auto);
    let mut id = 0;
    'fill: for k in 0..layers {
        for j in 0..side {
            for i in 0..side {
                if id as usize == n {
                    break 'fill;
                }
                let (x, y) = (20.0 + i as f64 * 0.95, 20.0 + j as f64 * 0.95);
                s.add_particle([x, y, 0.9 + k as f64 * 0.95], 1000.0, id);
                id += 1;
            }
        }
    }
    // A few steps so the grid order and ground tiles are warm.
    for _ in 0..3 {
        s.step();
    }
    let pairs = s.directed_pairs();
    eprintln!(
        "{} particles: {pairs} directed pairs per step ({:.1} per particle), {} threads",
        s.particles.len(),
        pairs as f64 / s.particles.len() as f64,
        rayon::current_num_threads()
    );
    s
}

#[divan::bench(args = [10_000, 100_000], sample_count = 10, sample_size = 1)]
fn step(bencher: divan::Bencher, n: usize) {
    let mut s = block(n);
    bencher.bench_local(|| {
        s.step();
    });
}
