#![no_main]
//! Fuzz target: the GeoTiff reader on arbitrary bytes (no panic, no runaway allocation).

use libfuzzer_sys::fuzz_target;
use lavascape::dem::{DemFormat, ReadOptions, read_dem_bytes};

fuzz_target!(|data: &[u8]| {
    let opts = ReadOptions { max_cells: Some(4_000_000), ..Default::default() };
    let _ = read_dem_bytes(std::path::Path::new("fuzz.tif"), data, DemFormat::GeoTiff, &opts);
});
