//! The scene's `[terrain]` table: a DEM file and what its reader needs to know that the
//! file may not say, or a synthetic terrain.

use std::path::PathBuf;

use serde::Deserialize;

use crate::dem::ReadOptions;
use crate::error::{Error, Result};

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainSpec {
    pub dem: Option<PathBuf>,
    pub synthetic: Option<String>,
    pub size: Option<usize>,
    pub cell: Option<f64>,
    pub slope: Option<f64>,
    pub elevation: Option<f64>,
    /// For a DEM without georeferencing: metres per cell, or `[width, height]`.
    pub cell_size: Option<CellSizeSpec>,
    /// For a DEM without georeferencing: map coordinates of the lower-left corner.
    pub origin: Option<[f64; 2]>,
    /// The CRS to assign (overrides what the file says).
    pub epsg: Option<u32>,
    /// PNG heightmaps: metres per grey level (default 1, or the lavascape sidecar's).
    pub z_scale: Option<f64>,
    /// PNG heightmaps: metres added after scaling (default 0, or the sidecar's).
    pub z_offset: Option<f64>,
}

/// `cell_size = 30.0` or `cell_size = [24.2, 30.9]` (east-west, north-south).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(
    untagged,
    expecting = "[terrain] cell_size: a cell size in metres (30.0) or [width, height] ([24.2, 30.8])"
)]
pub enum CellSizeSpec {
    Square(f64),
    Rect([f64; 2]),
}

impl CellSizeSpec {
    pub fn cell_size(self) -> crate::dem::CellSize {
        match self {
            CellSizeSpec::Square(c) => crate::dem::CellSize::square(c),
            CellSizeSpec::Rect([w, h]) => crate::dem::CellSize {
                width: w,
                height: h,
            },
        }
    }
}

impl TerrainSpec {
    /// What the DEM reader is told (`cell_size`, `origin`, `epsg`, `z_scale`, `z_offset`).
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            cell_size: self.cell_size.map(CellSizeSpec::cell_size),
            origin: self.origin.map(|[x, y]| (x, y)),
            epsg: self.epsg,
            z_scale: self.z_scale,
            z_offset: self.z_offset,
            max_cells: None,
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if self.dem.is_some() == self.synthetic.is_some() {
            return Err(Error::invalid(
                "[terrain] needs exactly one of dem = \"path\" or synthetic = \"kind\"",
            ));
        }
        let file_keys = [
            ("cell_size", self.cell_size.is_some()),
            ("origin", self.origin.is_some()),
            ("epsg", self.epsg.is_some()),
            ("z_scale", self.z_scale.is_some()),
            ("z_offset", self.z_offset.is_some()),
        ];
        if self.synthetic.is_some()
            && let Some((key, _)) = file_keys.iter().find(|(_, set)| *set)
        {
            return Err(Error::invalid(format!(
                "[terrain] {key} describes a DEM file; a synthetic terrain takes size, cell, slope and elevation"
            )));
        }
        if let Some(e) = self.epsg.and_then(crate::dem::epsg_problem) {
            return Err(Error::invalid(format!("[terrain] epsg: {e}")));
        }
        if let Some(c) = self.cell_size {
            let s = c.cell_size();
            if !(s.width.is_finite() && s.width > 0.0 && s.height.is_finite() && s.height > 0.0) {
                return Err(Error::invalid(format!(
                    "[terrain] cell_size must be positive metres, got {s}"
                )));
            }
        }
        if let Some(o) = self.origin
            && !o.iter().all(|v| v.is_finite())
        {
            return Err(Error::invalid(format!(
                "[terrain] origin must be finite map coordinates, got {o:?}"
            )));
        }
        if let Some(z) = self.z_scale
            && !(z.is_finite() && z > 0.0)
        {
            return Err(Error::invalid(format!(
                "[terrain] z_scale must be positive metres per grey level, got {z}"
            )));
        }
        if let Some(z) = self.z_offset
            && !z.is_finite()
        {
            return Err(Error::invalid(format!(
                "[terrain] z_offset must be finite metres, got {z}"
            )));
        }
        Ok(())
    }
}
