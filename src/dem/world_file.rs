//! ESRI world files (`.tfw`, `.pgw`, `.wld`, ...): the placement of a raster that has none of
//! its own, six numbers `A D B E C F` = x size, two rotations, -y size, and the x and y of
//! the top-left pixel's centre.
//!
//! Reads: the world file beside a raster, found as GDAL finds it. Writes nothing (the PNG
//! writer writes its `.pgw` itself).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::terrain::georef::GeoTransform;

/// The world file beside `raster`, looked for as GDAL does: the extension's first and last
/// letters and a `w` (`.tfw` for `.tif`, `.pgw` for `.png`), the extension and a `w`
/// (`.tifw`, `.pngw`), then `.wld`; each as written, in lower and in upper case.
///
/// ```
/// use lavascape::dem::world_file::candidates;
/// use std::path::Path;
/// let names: Vec<String> = candidates(Path::new("d/dem.tif"))
///     .iter()
///     .map(|p| p.display().to_string())
///     .collect();
/// assert_eq!(&names[..3], ["d/dem.tfw", "d/dem.TFW", "d/dem.tifw"]);
/// assert_eq!(names.last().map(String::as_str), Some("d/dem.WLD"));
/// ```
pub fn find(raster: &Path) -> Option<PathBuf> {
    candidates(raster).into_iter().find(|p| p.is_file())
}

/// Every name [`find`] tries, in its order.
pub fn candidates(raster: &Path) -> Vec<PathBuf> {
    let ext = raster
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or_default();
    let mut exts = Vec::new();
    let chars: Vec<char> = ext.chars().collect();
    if chars.len() >= 2 {
        exts.push(format!("{}{}w", chars[0], chars[chars.len() - 1]));
        exts.push(format!("{ext}w"));
    }
    exts.push("wld".to_string());
    let mut names = Vec::new();
    for e in exts {
        for variant in [e.to_lowercase(), e.to_uppercase()] {
            let p = raster.with_extension(&variant);
            if !names.contains(&p) {
                names.push(p);
            }
        }
    }
    names
}

/// Reads a world file: north-up only (a rotated one is refused).
pub fn read(path: &Path) -> Result<GeoTransform> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| Error::format(path, "a world file holds six numbers"))?;
    if v.len() != 6 {
        return Err(Error::format(
            path,
            format!("a world file holds six numbers, this one {}", v.len()),
        ));
    }
    if v[1] != 0.0 || v[2] != 0.0 {
        return Err(Error::format(
            path,
            "the world file is rotated; lavascape needs a north-up grid (warp the raster with `gdalwarp`)",
        ));
    }
    let (dx, dy) = (v[0], -v[3]);
    GeoTransform::new(v[4] - dx / 2.0, v[5] + dy / 2.0, dx, dy)
        .map_err(|e| Error::format(path, e.to_string()))
}
