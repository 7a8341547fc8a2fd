//! The benchmark scene shared by `benches/step.rs` and `lavascape bench`: a block of hot lava
//! at spacing 0.95 c, 8 layers deep, on a flat plane, optionally beside a bed of solid
//! particles and on a DEM larger than the lava needs (to show what the step does not pay for).

use crate::particles::ground::GroundModel;
use crate::particles::{ModelParams, PairKernel, Phase, Simulation, SolidParams, TimeStep};
use crate::terrain::synthetic;
use crate::{Error, Result};

/// What the benchmark block is made of.
#[derive(Clone, Copy, Debug)]
pub struct BlockSpec {
    /// Fluid (hot) particles.
    pub fluid: usize,
    /// Solid particles in a separate bed one layer deep next to the block (they sit in the
    /// neighbour grid but touch no fluid particle).
    pub solid: usize,
    /// DEM side in cells (1 m cells); at least what the particles need.
    pub dem_size: Option<usize>,
    /// The lava pair kernel (also for the warm-up steps).
    pub kernel: PairKernel,
}

const LAYERS: usize = 8;
const SPACING: f64 = 0.95;
/// Elevation of the plane, metres (= model lengths: 1 m per length).
const BASE: f64 = 1.0;

/// Builds the block and takes three warm-up steps (grid order, ground tiles).
pub fn hot_block(spec: BlockSpec) -> Result<Simulation> {
    if spec.fluid == 0 {
        return Err(Error::invalid("the benchmark needs at least one particle"));
    }
    let side = ((spec.fluid / LAYERS) as f64).sqrt().ceil().max(1.0) as usize;
    let solid_side = (spec.solid as f64).sqrt().ceil() as usize;
    let needed = (side as f64 * SPACING) as usize + solid_side + 60;
    let size = spec.dem_size.unwrap_or(needed).max(needed);
    if size > synthetic::MAX_SIZE {
        return Err(Error::invalid(format!(
            "{} fluid and {} solid particles on a plane of {size} x {size} 1 m cells: more \
             than the {} a synthetic terrain may have; give fewer particles, or a --dem-size of at \
             most that",
            spec.fluid,
            spec.solid,
            synthetic::MAX_SIZE
        )));
    }
    let p = ModelParams::paper();
    // At 1 m (not 0) so that the heightfield's pages are really written: the benchmark's
    // peak memory then includes the whole DEM.
    let ground = GroundModel::new(synthetic::plane(size, 1.0, BASE)?, 1.0, p.ground.spacing);
    let mut s = Simulation::new(p, SolidParams::default(), ground, TimeStep::Auto);
    s.kernel = spec.kernel;
    let mut id = 0u64;
    'fill: for k in 0..LAYERS {
        for j in 0..side {
            for i in 0..side {
                if id as usize == spec.fluid {
                    break 'fill;
                }
                let (x, y) = (20.0 + i as f64 * SPACING, 20.0 + j as f64 * SPACING);
                s.add_particle([x, y, BASE + 0.9 + k as f64 * SPACING], 1000.0, id);
                id += 1;
            }
        }
    }
    // The solid bed starts 10 lengths east of the block: out of reach of the fluid.
    let x0 = 20.0 + side as f64 * SPACING + 10.0;
    for n in 0..spec.solid {
        let (i, j) = (n % solid_side.max(1), n / solid_side.max(1));
        s.add_particle(
            [
                x0 + i as f64 * SPACING,
                20.0 + j as f64 * SPACING,
                BASE + 0.9,
            ],
            100.0,
            id,
        );
        let last = s.particles().len() - 1;
        s.particles_mut().phase[last] = Phase::Solid;
        id += 1;
    }
    for _ in 0..3 {
        s.step();
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_has_the_requested_particles_and_dense_neighbours() {
        let s = hot_block(BlockSpec {
            fluid: 2000,
            solid: 500,
            dem_size: None,
            kernel: PairKernel::Exact,
        })
        .expect("block");
        assert_eq!(s.particles().len(), 2500);
        assert_eq!(s.particles().solid_count(), 500);
        let per = s.directed_pairs() as f64 / 2000.0;
        // Spacing 0.95 c with R = 1.5 c: about 14 neighbours inside, fewer at the faces.
        assert!((6.0..20.0).contains(&per), "{per} pairs per particle");
    }
}
