//! Which DEM format a path holds: chosen by extension, confirmed by the file's magic bytes.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// The DEM formats lavascape reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemFormat {
    /// GeoTIFF (classic or BigTIFF, including Cloud-Optimized GeoTIFF).
    GeoTiff,
    /// ESRI ASCII grid (`.asc`).
    AsciiGrid,
    /// Grayscale PNG heightmap (8 or 16 bit).
    Png,
}

impl std::fmt::Display for DemFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DemFormat::GeoTiff => "a GeoTIFF",
            DemFormat::AsciiGrid => "an ESRI ASCII grid",
            DemFormat::Png => "a PNG",
        })
    }
}

/// The kind of vector file an extension names (outlines as GIS tools keep them), if any.
///
/// ```
/// use lavascape::dem::format::vector_kind;
/// assert_eq!(vector_kind(std::path::Path::new("flow.SHP")), Some("an ESRI shapefile"));
/// assert_eq!(vector_kind(std::path::Path::new("dem.tif")), None);
/// ```
pub fn vector_kind(path: &Path) -> Option<&'static str> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "shp" | "shx" | "dbf" => "an ESRI shapefile",
        "geojson" | "json" => "GeoJSON",
        "gpkg" => "a GeoPackage",
        "kml" | "kmz" => "KML",
        "gml" => "GML",
        "fgb" => "a FlatGeobuf",
        "gpx" => "GPX",
        _ => return None,
    })
}

/// The refusal of a vector file (`kind`, [`vector_kind`]) where a raster is read, with the
/// `gdal_rasterize` command that burns it onto a grid: `grid`'s cell size and corners filled
/// in where the caller knows the grid it goes with (placeholders else), and what to do with
/// the raster it writes.
pub fn vector_refusal(
    path: &Path,
    kind: &str,
    grid: Option<&crate::terrain::Heightfield>,
    then: &str,
) -> String {
    let (tr, te) = match grid {
        Some(g) => {
            let (x0, y0, x1, y1) = g.bounds();
            let t = g.transform;
            (
                format!("{} {}", t.cell_width, t.cell_height),
                format!("{x0} {y0} {x1} {y1}"),
            )
        }
        None => ("CELL CELL".to_string(), "XMIN YMIN XMAX YMAX".to_string()),
    };
    format!(
        "this is a vector file ({kind}), not a raster: lavascape reads grids; burn it onto the grid of the raster it goes with first, `gdal_rasterize -burn 1 -init 0 -ot Byte -tr {tr} -te {te} {} OUT.tif`, {then}",
        path.display()
    )
}

impl DemFormat {
    /// The format an extension names, for reading or writing.
    pub fn from_extension(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("tif" | "tiff" | "gtiff") => Ok(DemFormat::GeoTiff),
            Some("asc" | "grd" | "txt") => Ok(DemFormat::AsciiGrid),
            Some("png") => Ok(DemFormat::Png),
            _ => Err(Error::format(
                path,
                "unknown DEM extension; use .tif (GeoTIFF), .asc (ESRI ASCII grid) or .png (16-bit heightmap)",
            )),
        }
    }

    /// The format of an existing file: by extension, checked against its first bytes. A
    /// vector file (an outline) is refused with the command that burns it onto a grid.
    pub fn detect(path: &Path) -> Result<Self> {
        if let Some(kind) = vector_kind(path) {
            return Err(Error::format(
                path,
                vector_refusal(
                    path,
                    kind,
                    None,
                    "with that grid's cell size and corners (`lavascape info` gives them), and give OUT.tif",
                ),
            ));
        }
        let by_ext = Self::from_extension(path)?;
        let mut head = [0u8; 8];
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let n = f.read(&mut head).map_err(|e| Error::io(path, e))?;
        let head = &head[..n];
        let by_magic = if head.starts_with(b"II*\0")
            || head.starts_with(b"MM\0*")
            || head.starts_with(b"II+\0")
            || head.starts_with(b"MM\0+")
        {
            Some(DemFormat::GeoTiff)
        } else if head.starts_with(b"\x89PNG") {
            Some(DemFormat::Png)
        } else if !head.is_empty()
            && head
                .iter()
                .all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace())
        {
            Some(DemFormat::AsciiGrid)
        } else {
            None
        };
        match by_magic {
            Some(m) if m == by_ext => Ok(m),
            Some(m) => Err(Error::format(
                path,
                format!(
                    "the extension says {by_ext:?} but the contents are {m:?}; rename the file"
                ),
            )),
            None if n == 0 => Err(Error::format(path, "the file is empty")),
            None => Err(Error::format(
                path,
                format!("the contents are not {by_ext} (unrecognised first bytes)"),
            )),
        }
    }
}
