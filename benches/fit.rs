//! The deposit fit on a 200 x 200 window (40,000 unknowns): a Gaussian mound of particles
//! on a plane. `cargo bench --bench fit`. "first" builds the symbolic factorisation; "reuse"
//! runs the same pattern again with the cached one.

use lavascape::deposit::{FitOptions, FitSolver, splat};
use lavascape::terrain::synthetic;

fn main() {
    divan::main();
}

fn problem() -> (
    lavascape::terrain::Heightfield,
    lavascape::terrain::Window,
    Vec<f64>,
    f64,
) {
    let dem = synthetic::plane(220, 1.0, 0.0).expect("dem");
    let mut xy = Vec::new();
    for j in 0..400 {
        for i in 0..400 {
            let (x, y) = (10.25 + i as f64 * 0.5, 10.25 + j as f64 * 0.5);
            let h = 2.0
                * (-((x - 110.0).powi(2) + (y - 110.0).powi(2)) / (2.0 * 40.0f64.powi(2))).exp();
            let k = (h * 0.25 / 0.05).round() as usize;
            xy.extend(std::iter::repeat_n([x, y], k));
        }
    }
    let (w, target, vol) = splat(&dem, &xy, 0.05, 0.5, 0).expect("splat");
    eprintln!(
        "window {} x {} nodes, {} particles",
        w.cols,
        w.rows,
        xy.len()
    );
    (dem, w, target, vol)
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn first(bencher: divan::Bencher) {
    let (dem, w, target, vol) = problem();
    bencher.bench_local(|| {
        FitSolver::new(FitOptions::default())
            .fit(&dem, w, &target, vol)
            .expect("fit")
    });
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn reuse(bencher: divan::Bencher) {
    let (dem, w, target, vol) = problem();
    let mut solver = FitSolver::new(FitOptions::default());
    solver.fit(&dem, w, &target, vol).expect("warm");
    bencher.bench_local(|| solver.fit(&dem, w, &target, vol).expect("fit"));
}
