//! The render stage: images of terrains, deposits and particles.
//!
//! Reads: a heightfield (metres) and particles in map coordinates (metres) with their
//! temperatures. Returns: images; callers write them atomically. Files: `colour` (eq. 12),
//! `camera` (the paper's views), `raster` (depth-buffered terrain and particle disks),
//! `maps` (2-D elevation, thickness, footprint, surface-temperature and deposit maps) and
//! `legend` (colour ramps, colour bars, the bitmap font), `plot` (a scatter plot for
//! `lavascape tradeoff`).

pub mod camera;
pub mod colour;
pub mod legend;
pub mod maps;
pub mod plot;
pub mod raster;

pub use camera::{BirdCamera, Camera, View};

use crate::terrain::Heightfield;

/// Particles to draw: map-coordinate positions (metres), temperatures, the disk radius in
/// metres (half the particle spacing) and the temperature scale of eq. 12.
pub struct ParticleLayer<'a> {
    pub pos: &'a [[f64; 3]],
    pub temp: &'a [f64],
    pub radius_m: f64,
    pub t_max: f64,
}

/// Background colour of 3-D views.
pub const SKY: [f32; 3] = [0.78, 0.82, 0.88];

/// Renders one view of the terrain and, when given, the particles.
pub fn render_view(
    dem: &Heightfield,
    particles: Option<&ParticleLayer<'_>>,
    view: View,
    width: u32,
    height: u32,
    bird: Option<&BirdCamera>,
) -> image::RgbImage {
    let (x0, y0, x1, y1) = dem.bounds();
    let (zlo, zhi) = dem.min_max().unwrap_or((0.0, 1.0));
    let mut zhi = zhi;
    if let Some(p) = particles {
        zhi = p.pos.iter().map(|q| q[2]).fold(zhi, f64::max);
    }
    let cam = Camera::for_view(view, [x0, y0, zlo], [x1, y1, zhi], width, height, bird);
    let mut frame = raster::Frame::new(width as usize, height as usize, SKY);
    raster::draw_terrain(&mut frame, &cam, dem);
    if let Some(p) = particles {
        raster::draw_particles(&mut frame, &cam, p.pos, p.temp, p.radius_m, p.t_max);
    }
    frame.to_image()
}
