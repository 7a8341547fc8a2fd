//! GeoTIFF: reading (strips and tiles, common compressions and predictors, integer and float
//! samples, BigTIFF, COG; GDAL's band scale and offset applied; GDAL's `.aux.xml` and a world file beside it read) and writing (Float32, DEFLATE with the floating-point predictor, strips compressed in parallel, with the input's GeoKeys and nodata); a large single band of Float32 is decoded chunk by chunk on every core (`chunks`).

mod chunks;
mod gdal_metadata;
mod read;
mod write;

pub use gdal_metadata::{scale_and_offset, unit_type};
pub use read::{read, read_from};
pub use write::{format_nodata, write, write_bigtiff};
