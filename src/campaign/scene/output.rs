//! `[output]`: where a run writes, and which of its outputs it writes (renders, frames, an
//! animation, particle snapshots, checkpoints, the terrain mesh).

use std::path::PathBuf;

use serde::Deserialize;

/// The scene's `[output]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    pub dir: Option<PathBuf>,
    /// Save a checkpoint every this many steps (0: only after each eruption).
    #[serde(default = "default_checkpoint_every")]
    pub checkpoint_every: u64,
    /// Render `views` every this many steps to `DIR/frames/VIEW_NNNNNN.png` (0: no frames).
    #[serde(default)]
    pub frames_every: u64,
    /// Views for frames and the final renders.
    #[serde(default = "default_views")]
    pub views: Vec<crate::render::View>,
    #[serde(default = "default_width")]
    pub width: u32,
    #[serde(default = "default_height")]
    pub height: u32,
    /// Also assemble the first view's frames into `DIR/animation_VIEW.gif`.
    #[serde(default)]
    pub animation: bool,
    /// Write particles to `DIR/particles/NNNNNN.ply` every this many steps (0: only the final ones).
    #[serde(default)]
    pub particles_every: u64,
    /// The bird's-eye camera (default: from the south-east, above).
    pub camera: Option<crate::render::BirdCamera>,
    /// Write the final DEM as a triangle mesh, `DIR/terrain_final.ply` (38 bytes a node).
    #[serde(default = "yes")]
    pub terrain_mesh: bool,
    /// The mesh's most nodes along either side: a DEM with more is meshed through its window
    /// means every k nodes, the fewest k that fit (`terrain::window_means::fitted`); as
    /// large as the DEM for its full resolution (3.8 GB for 10^8 nodes).
    #[serde(default = "default_mesh_max_side")]
    pub terrain_mesh_max_side: usize,
}

/// [`OutputSpec::terrain_mesh_max_side`]'s default: a 4,096 x 4,096 mesh is 640 MB.
pub const DEFAULT_MESH_MAX_SIDE: usize = 4096;

fn default_mesh_max_side() -> usize {
    DEFAULT_MESH_MAX_SIDE
}

fn yes() -> bool {
    true
}

fn default_views() -> Vec<crate::render::View> {
    vec![crate::render::View::Top, crate::render::View::Bird]
}

fn default_width() -> u32 {
    1280
}

fn default_height() -> u32 {
    720
}

fn default_checkpoint_every() -> u64 {
    20_000
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            dir: None,
            checkpoint_every: default_checkpoint_every(),
            frames_every: 0,
            views: default_views(),
            width: default_width(),
            height: default_height(),
            animation: false,
            particles_every: 0,
            camera: None,
            terrain_mesh: true,
            terrain_mesh_max_side: DEFAULT_MESH_MAX_SIDE,
        }
    }
}

impl OutputSpec {
    /// Keeps only the rasters and the report: no renders, frames, animation, particle
    /// snapshots or checkpoints during a run (the runs `tradeoff` and `calibrate` make).
    pub fn rasters_only(&mut self) {
        self.views.clear();
        self.frames_every = 0;
        self.animation = false;
        self.particles_every = 0;
        self.checkpoint_every = 0;
    }
}
