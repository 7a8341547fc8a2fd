//! One step of the lava model on the benchmark block (`lavascape::particles::block`: hot lava
//! at spacing 0.95 c on a plane, paper preset, auto dt). Run: `cargo bench --bench step`.
//! ns per directed pair = time per step x threads / `Simulation::directed_pairs()` (printed
//! once); `lavascape bench` prints the same figures directly.
//!
//! - `step`: 10k / 100k / 1M fluid particles (cost grows with the active particles).
//! - `step_fast_kernel`: the same with the f32 pair kernel (`PairKernel::Fast`).
//! - `step_big_dem`: 10k particles on a 200 x 200 and a 10,000 x 10,000 DEM (same cost).
//! - `step_with_solid`: 10k fluid beside 0 / 100k solid particles.

use lavascape::particles::block::{BlockSpec, hot_block};
use lavascape::particles::{PairKernel, Simulation};

fn main() {
    divan::main();
}

fn block(fluid: usize, solid: usize, dem_size: Option<usize>) -> Simulation {
    block_with(fluid, solid, dem_size, PairKernel::Exact)
}

fn block_with(
    fluid: usize,
    solid: usize,
    dem_size: Option<usize>,
    kernel: PairKernel,
) -> Simulation {
    let s = hot_block(BlockSpec {
        fluid,
        solid,
        dem_size,
        kernel,
    })
    .expect("block");
    let pairs = s.directed_pairs();
    eprintln!(
        "{} particles ({solid} solid): {pairs} directed pairs per step ({:.1} per fluid particle), {} threads",
        s.particles().len(),
        pairs as f64 / fluid as f64,
        rayon::current_num_threads()
    );
    s
}

#[divan::bench(args = [10_000, 100_000, 1_000_000], sample_count = 5, sample_size = 1)]
fn step(bencher: divan::Bencher, n: usize) {
    let mut s = block(n, 0, None);
    bencher.bench_local(|| {
        s.step();
    });
}

#[divan::bench(args = [10_000, 100_000, 1_000_000], sample_count = 5, sample_size = 1)]
fn step_fast_kernel(bencher: divan::Bencher, n: usize) {
    let mut s = block_with(n, 0, None, PairKernel::Fast);
    bencher.bench_local(|| {
        s.step();
    });
}

#[divan::bench(args = [200, 10_000], sample_count = 10, sample_size = 1)]
fn step_big_dem(bencher: divan::Bencher, dem: usize) {
    let mut s = block(10_000, 0, Some(dem));
    bencher.bench_local(|| {
        s.step();
    });
}

#[divan::bench(args = [0, 100_000], sample_count = 10, sample_size = 1)]
fn step_with_solid(bencher: divan::Bencher, solid: usize) {
    let mut s = block(10_000, solid, None);
    bencher.bench_local(|| {
        s.step();
    });
}
