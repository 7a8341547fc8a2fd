//! Exports for other tools: particles and the terrain as binary little-endian PLY (ParaView,
//! Blender, Houdini, MeshLab open them).
//!
//! Coordinates (stated in every file's header comments): x and y in metres east and north of
//! the DEM's lower-left corner (`origin_x`, `origin_y` in the header, in the DEM's CRS), z in
//! metres of elevation. A local origin keeps float32 precise for UTM coordinates.

pub mod ply;

pub use ply::{ParticleCloud, read_particles, write_particles, write_terrain_mesh};
