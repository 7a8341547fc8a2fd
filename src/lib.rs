//! # lavascape
//!
//! Terrain evolution with the particle lava model of Oda, Fujimoto, Muraoka and Chiba
//! ("Particle-based Visual Simulation of Lava Flows"). The data's way:
//!
//! DEM file -> [`dem`] -> [`terrain::Heightfield`] -> particles -> deposit -> updated
//! heightfield -> [`dem`] -> GIS.
//!
//! See `docs/ARCHITECTURE.md` for where each stage lives.

pub mod campaign;
pub mod dem;
pub mod deposit;
pub mod error;
pub mod export;
pub mod particles;
pub mod render;
pub mod terrain;
pub mod validation;

pub use error::{Error, Result};
