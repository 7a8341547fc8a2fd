//! The terrain stage: the [`Heightfield`] with its georeferencing, and synthetic terrains.

pub mod georef;
pub mod heightfield;
pub mod synthetic;
pub mod wkt;

pub use georef::{Crs, GeoKeys, GeoTransform};
pub use heightfield::{Heightfield, Window};
