//! GeoTIFF: reading (strips and tiles, common compressions and predictors, integer and float
//! samples, BigTIFF, COG) and writing (Float32, DEFLATE, with the input's GeoKeys and nodata).

mod read;
mod write;

pub use read::{read, read_from};
pub use write::{format_nodata, write};
