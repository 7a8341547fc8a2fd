//! One 1920 x 1080 frame of 100,000 particles over the 200 x 200 paper cone, top and bird's-eye
//! views. `cargo bench --bench render`.

use lavascape::render::{ParticleLayer, View, render_view};
use lavascape::terrain::synthetic;

fn main() {
    divan::main();
}

fn scene() -> (lavascape::terrain::Heightfield, Vec<[f64; 3]>, Vec<f64>) {
    let dem = synthetic::PaperCone::default().build().expect("dem");
    // 100,000 particles in 10 layers over a 100 x 100 m patch around the crater.
    let mut pos = Vec::with_capacity(100_000);
    let mut temp = Vec::with_capacity(100_000);
    for k in 0..10 {
        for j in 0..100 {
            for i in 0..100 {
                let (x, y) = (50.0 + i as f64, 50.0 + j as f64);
                let z = dem.height_at(x, y).unwrap_or(0.0) + 0.9 + k as f64 * 0.8;
                pos.push([x, y, z]);
                temp.push(1000.0 - 80.0 * k as f64 - (i + j) as f64);
            }
        }
    }
    (dem, pos, temp)
}

#[divan::bench(args = [View::Top, View::Bird], sample_count = 10, sample_size = 1)]
fn frame_1920x1080_100k(bencher: divan::Bencher, view: View) {
    let (dem, pos, temp) = scene();
    let layer = ParticleLayer {
        pos: &pos,
        temp: &temp,
        radius_m: 0.5,
        t_max: 1000.0,
    };
    bencher.bench_local(|| render_view(&dem, Some(&layer), view, 1920, 1080, None));
}
