#![no_main]
//! Fuzz target: scene TOML parsing and validation.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(scene) = lavascape::campaign::Scene::from_toml(text, std::path::Path::new("."))
    {
        let _ = scene.model_params();
    }
});
