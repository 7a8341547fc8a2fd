//! The particle stage: the paper's lava model (section 2) on a [`crate::terrain::Heightfield`].
//!
//! Reads: the terrain (metres) through [`ground::GroundModel`]. Writes: particles in model
//! units (length `c`, the paper's time step and temperature scale). Files: `params` (the
//! paper's symbols and presets), `forces` (eqs. 3-7, 11), `gather` (the per-step sums over
//! neighbours; the exact kernel), `fast_pairs` (the fast kernel), `heat` (eqs. 8-10 and the
//! octant rule), `state` (parallel arrays), `neighbours` (cell grid, Verlet lists),
//! `dormant` (solid lava out of the lava's reach), `ground` (virtual ground particles,
//! lazily), `stepper` (a step's stages), `advance` (the integration, the ground constraint
//! and solidification, one parallel pass), `team` (the threads of the step's parallel
//! loops), `simd` (CPU feature checks and what the SIMD paths share), `vents` (emission),
//! `block` (the benchmark scene).

// Three-component vector arithmetic reads best as index loops.
#![allow(clippy::needless_range_loop)]

pub(crate) mod advance;
pub mod block;
pub mod dormant;
pub(crate) mod fast_pairs;
pub mod forces;
pub mod gather;
pub mod ground;
pub mod ground_lists;
pub mod heat;
pub mod neighbours;
pub mod params;
pub(crate) mod simd;
pub mod state;
pub mod stepper;
pub mod team;
pub mod vents;

pub use gather::PairKernel;
pub use params::{GroundParams, ModelParams, SolidParams};
pub use simd::simd_paths;
pub use state::{Particles, Phase};
pub use stepper::{Counters, SimState, Simulation, TimeStep};
pub use vents::{Emitter, Schedule, VentShape};

/// A xorshift stream of pseudo-random numbers in [0, 1) from `seed` (non-zero), for tests.
#[cfg(test)]
pub(crate) fn unit_stream(seed: u64) -> impl FnMut() -> f64 {
    let mut z = seed;
    move || {
        z ^= z << 13;
        z ^= z >> 7;
        z ^= z << 17;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}
