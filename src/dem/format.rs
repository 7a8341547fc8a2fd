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
        "this is a vector file ({kind}), not a raster: lavascape reads grids; burn it onto the grid of the raster it goes with first, `gdal_rasterize -burn 1 -init 0 -ot Byte -tr {tr} -te {te} {} {out}`, {then}",
        path.display(),
        out = crate::dem::suggested_output(path),
    )
}

/// What a raster file lavascape does not read is, and how to make one it reads: the
/// `gdal_translate` command for a format GDAL reads, a way out of the tool that wrote it
/// for a headerless heightmap. None for the formats lavascape reads and unknown ones.
///
/// ```
/// use lavascape::dem::format::unread_raster;
/// use std::path::Path;
/// let why = unread_raster(Path::new("tiles/mosaic.vrt")).unwrap();
/// assert!(why.contains("GDAL virtual raster"));
/// assert!(why.contains("`gdal_translate -of GTiff tiles/mosaic.vrt OUT.tif`"));
/// assert!(unread_raster(Path::new("island.r16")).unwrap().contains("16-bit PNG"));
/// assert_eq!(unread_raster(Path::new("dem.tif")), None);
/// ```
pub fn unread_raster(path: &Path) -> Option<String> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    let gdal_then = |kind: &str, then: &str| crate::dem::gdal_conversion(path, kind, then);
    let gdal = |kind: &str| gdal_then(kind, "");
    let degrees = format!(
        " (its cells are in degrees: `lavascape info {}` then gives the `gdalwarp` command that puts it in metres)",
        crate::dem::suggested_output(path)
    );
    Some(match ext.as_str() {
        "vrt" => gdal("a GDAL virtual raster (VRT)"),
        "hgt" => gdal_then("an SRTM height tile (HGT)", &degrees),
        "dt0" | "dt1" | "dt2" => gdal_then("a DTED tile", &degrees),
        "img" => gdal("an ERDAS Imagine image"),
        "dem" => gdal("a .dem file (USGS DEM, or another format GDAL reads)"),
        "bil" | "bip" | "bsq" => gdal("an ESRI band-interleaved raster (BIL, BIP or BSQ)"),
        "flt" => gdal("an ESRI float grid"),
        "adf" => gdal("a file of an ArcInfo binary grid (give the grid's folder)"),
        "nc" | "nc4" => gdal("a netCDF file"),
        "grb" | "grb2" | "grib" | "grib2" => gdal("a GRIB file"),
        "hdf" | "h5" | "hdf5" | "he5" => gdal("an HDF file"),
        "jp2" | "j2k" => gdal("a JPEG 2000 image"),
        "ecw" => gdal("an ECW image"),
        "sid" => gdal("a MrSID image"),
        "kea" => gdal("a KEA image"),
        "rst" => gdal("an Idrisi raster"),
        "sdat" | "sgrd" => gdal("a SAGA grid"),
        "xyz" => gdal("an XYZ grid"),
        "ter" => gdal("a Terragen terrain"),
        "bt" => gdal("a VTP binary terrain"),
        "mbtiles" => gdal("an MBTiles tile set"),
        "jpg" | "jpeg" => gdal("a JPEG image (lossy: its heights come back approximate)"),
        "bmp" | "gif" | "webp" => gdal("an image format without 16-bit grey (8-bit heights at most)"),
        "exr" => "this is an OpenEXR image, which lavascape does not read; export the heightmap as a 16-bit PNG or a Float32 GeoTIFF (or convert it with `gdal_translate -of GTiff`, where GDAL has its EXR driver)".to_string(),
        "r16" | "r32" | "raw" => "this is a headerless raw heightmap (as World Machine, Gaea or Unity write them), which says neither its size nor its byte order; export it as a 16-bit PNG instead".to_string(),
        _ => return None,
    })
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
        if let Some(why) = unread_raster(path) {
            return Err(Error::format(path, why));
        }
        let by_ext = Self::from_extension(path)?;
        let mut head = [0u8; 8];
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let n = f.read(&mut head).map_err(|e| Error::io(path, e))?;
        let head = &head[..n];
        // A .grd is often no ESRI grid: Surfer's (ASCII or binary) and GMT's (netCDF) are
        // known by their first bytes.
        let other_grid = [
            (&b"DSAA"[..], "a Surfer ASCII grid"),
            (b"DSBB", "a Surfer 6 binary grid"),
            (b"DSRB", "a Surfer 7 binary grid"),
            (b"CDF\x01", "a netCDF grid (GMT's)"),
            (b"CDF\x02", "a netCDF grid (GMT's)"),
            (b"\x89HDF", "a netCDF-4 grid (GMT's)"),
        ]
        .into_iter()
        .find(|(magic, _)| head.starts_with(magic));
        if let Some((_, kind)) = other_grid {
            return Err(Error::format(
                path,
                crate::dem::gdal_conversion(path, kind, ""),
            ));
        }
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
