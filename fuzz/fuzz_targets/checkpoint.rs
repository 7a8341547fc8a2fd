#![no_main]
//! Fuzz target: checkpoint decoding.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = lavascape::campaign::checkpoint::Checkpoint::from_bytes(std::path::Path::new("fuzz.bin"), data);
});
