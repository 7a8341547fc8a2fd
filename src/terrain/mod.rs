//! The terrain stage: the [`Heightfield`] with its georeferencing, synthetic terrains, and
//! the removal of a mapped flow from a post-eruption DEM.

pub mod epsg;
pub mod fill;
pub mod flow_removal;
pub mod georef;
pub mod heightfield;
pub mod summits;
pub mod synthetic;
pub mod window_means;
pub mod wkt;

pub use georef::{Crs, GeoKeys, GeoTransform};
pub use heightfield::{Heightfield, Window};
