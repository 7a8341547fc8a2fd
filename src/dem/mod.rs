//! DEM input and output: GeoTIFF, ESRI ASCII grid and 16-bit PNG heightmaps.
//!
//! Reads: a DEM file (and its `.prj`, world file or lavascape sidecar when present).
//! Writes: DEM files, atomically (see [`atomic`]). Heights are metres; the georeferencing is
//! kept as read, so that a round trip writes back the CRS and geotransform that came in.

pub mod ascii_grid;
pub mod atomic;
pub mod format;
pub mod geotiff;
pub mod pam;
pub mod png;
pub mod world_file;

use std::path::Path;

pub use format::DemFormat;

use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// The most cells a DEM may have before lavascape refuses to allocate it (2^31, 8 GiB as f32).
pub const MAX_CELLS: u64 = 1 << 31;

/// What the user can tell a reader that the file may not say.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Cell size in map units for a file with no georeferencing (default 1 x 1).
    pub cell_size: Option<CellSize>,
    /// Map coordinates of the lower-left corner for a file with no georeferencing (default 0, 0).
    pub origin: Option<(f64, f64)>,
    /// EPSG code to assign (overrides what the file says).
    pub epsg: Option<u32>,
    /// PNG: metres per grey level (default 1, or the lavascape sidecar's value).
    pub z_scale: Option<f64>,
    /// PNG: metres added after scaling (default 0, or the lavascape sidecar's value).
    pub z_offset: Option<f64>,
    /// Refuse grids with more cells than this (default [`MAX_CELLS`]).
    pub max_cells: Option<u64>,
}

/// The size of a cell in map units: `width` east-west, `height` north-south. Grids in
/// geographic steps (1 arc-second DEMs) have cells that are not square in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellSize {
    pub width: f64,
    pub height: f64,
}

impl CellSize {
    pub fn square(size: f64) -> Self {
        CellSize {
            width: size,
            height: size,
        }
    }
}

impl std::fmt::Display for CellSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.width == self.height {
            write!(f, "{}", self.width)
        } else {
            write!(f, "{} x {}", self.width, self.height)
        }
    }
}

/// A DEM as read, with what the reader had to assume.
#[derive(Clone, Debug)]
pub struct LoadedDem {
    pub dem: Heightfield,
    /// Things the file lacked or lavascape ignored, one sentence each.
    pub warnings: Vec<ReadWarning>,
    pub format: DemFormat,
}

/// One thing a reader had to assume or ignore, and which [`ReadOptions`] field would
/// settle it: the caller names that option its own way (a command-line flag, a scene key).
#[derive(Clone, Debug, PartialEq)]
pub struct ReadWarning {
    /// What was assumed or ignored, one sentence without the remedy.
    pub text: String,
    pub remedy: Option<Remedy>,
}

/// The [`ReadOptions`] that settle a [`ReadWarning`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Remedy {
    /// `epsg`.
    Crs,
    /// `cell_size` and `origin`.
    Georeferencing,
    /// `cell_size` (the origin was given).
    CellSize,
    /// `origin` (the cell size was given).
    Origin,
    /// `z_scale` and `z_offset`.
    VerticalScale,
}

impl Remedy {
    /// The command-line flags of [`ReadOptions`] (`info`, `convert`, `remove-flow`).
    pub fn flags(self) -> &'static str {
        match self {
            Remedy::Crs => "--epsg",
            Remedy::Georeferencing => "--cell-size and --origin",
            Remedy::CellSize => "--cell-size",
            Remedy::Origin => "--origin",
            Remedy::VerticalScale => "--z-scale and --z-offset",
        }
    }

    /// The scene keys of [`ReadOptions`] (a scene's `[terrain]` table).
    pub fn scene_keys(self) -> &'static str {
        match self {
            Remedy::Crs => "epsg",
            Remedy::Georeferencing => "cell_size and origin",
            Remedy::CellSize => "cell_size",
            Remedy::Origin => "origin",
            Remedy::VerticalScale => "z_scale and z_offset",
        }
    }

    /// True for the options that place a raster on the map (cell size, origin).
    pub fn places(self) -> bool {
        matches!(
            self,
            Remedy::Georeferencing | Remedy::CellSize | Remedy::Origin
        )
    }
}

/// The geotransform of a raster of `rows` that has none, from the options (cell size 1,
/// lower-left corner (0, 0) where they give none), and the warning that says what was
/// assumed, naming only the options not given; `missing` says what the file lacks
/// ("no georeferencing tags").
pub(crate) fn assumed_placement(
    missing: &str,
    rows: usize,
    opts: &ReadOptions,
) -> Result<(crate::terrain::GeoTransform, Option<ReadWarning>)> {
    let cell = opts.cell_size.unwrap_or(CellSize::square(1.0));
    let (x0, y0) = opts.origin.unwrap_or((0.0, 0.0));
    let warning = match (opts.cell_size.is_some(), opts.origin.is_some()) {
        (true, true) => None,
        (true, false) => Some(ReadWarning::settled_by(
            format!("{missing}: lower-left corner (0, 0) assumed (cell size {cell} as given)"),
            Remedy::Origin,
        )),
        (false, true) => Some(ReadWarning::settled_by(
            format!("{missing}: cell size 1 assumed (lower-left corner ({x0}, {y0}) as given)"),
            Remedy::CellSize,
        )),
        (false, false) => Some(ReadWarning::settled_by(
            format!("{missing}: using cell size 1 and lower-left corner (0, 0)"),
            Remedy::Georeferencing,
        )),
    };
    let t = crate::terrain::GeoTransform::new(
        x0,
        y0 + rows as f64 * cell.height,
        cell.width,
        cell.height,
    )?;
    Ok((t, warning))
}

impl ReadWarning {
    /// A warning with nothing to settle it.
    pub fn note(text: impl Into<String>) -> Self {
        ReadWarning {
            text: text.into(),
            remedy: None,
        }
    }

    /// A warning the options named by `remedy` settle.
    pub fn settled_by(text: impl Into<String>, remedy: Remedy) -> Self {
        ReadWarning {
            text: text.into(),
            remedy: Some(remedy),
        }
    }

    /// The warning with the command-line flags that settle it.
    pub fn with_flags(&self) -> String {
        match self.remedy {
            Some(r) => format!("{}; give {} to set it", self.text, r.flags()),
            None => self.text.clone(),
        }
    }

    /// The warning with the scene's `[terrain]` keys that settle it.
    pub fn with_scene_keys(&self) -> String {
        match self.remedy {
            Some(r) => format!(
                "{}; set {} under [terrain] in the scene",
                self.text,
                r.scene_keys()
            ),
            None => self.text.clone(),
        }
    }
}

impl std::fmt::Display for ReadWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// How a written file can be read back (for PNG, the vertical scale used).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WriteReport {
    /// Files written, the DEM first.
    pub files: Vec<std::path::PathBuf>,
    /// PNG only: height = grey level x z_scale + z_offset.
    pub z_scale: Option<f64>,
    pub z_offset: Option<f64>,
    /// What the written files could not carry, one sentence each (e.g. a CRS without a
    /// WKT form for an ASCII grid's `.prj`).
    pub warnings: Vec<String>,
}

/// Reads a DEM of any supported format.
pub fn read_dem(path: &Path, opts: &ReadOptions) -> Result<LoadedDem> {
    if !path.exists() {
        return Err(Error::format(path, "the file does not exist"));
    }
    if path.is_dir() {
        // An ArcInfo binary grid is a folder of .adf files, which GDAL reads by the folder.
        let what = if path.join("hdr.adf").is_file() {
            gdal_conversion(path, "an ArcInfo binary grid (a folder with hdr.adf)", "")
        } else {
            "a folder, not a DEM file (.tif, .asc or .png)".to_string()
        };
        return Err(Error::format(path, what));
    }
    let format = DemFormat::detect(path)?;
    check_options_fit(path, format, opts)?;
    let (mut dem, warnings) = match format {
        DemFormat::GeoTiff => geotiff::read(path, opts)?,
        DemFormat::AsciiGrid => ascii_grid::read(path, opts)?,
        DemFormat::Png => png::read(path, opts)?,
    };
    if let Some(epsg) = opts.epsg {
        dem.crs = crate::terrain::Crs::from_epsg(epsg);
    }
    Ok(LoadedDem {
        dem,
        warnings,
        format,
    })
}

/// Why `epsg` cannot be a CRS's EPSG code, if it cannot: a GeoTIFF stores the code in a
/// 16-bit GeoKey, and EPSG's codes lie in 1024..=32766 (32767 is GeoTIFF's "user-defined").
pub fn epsg_problem(epsg: u32) -> Option<String> {
    (!(1024..=32766).contains(&epsg)).then(|| {
        format!(
            "EPSG:{epsg} is not an EPSG code (they run from 1024 to 32766; e.g. 32610 for UTM zone 10N, 4326 for WGS 84)"
        )
    })
}

/// A vertical scale is a PNG heightmap's: every other format stores metres.
fn check_options_fit(path: &Path, format: DemFormat, opts: &ReadOptions) -> Result<()> {
    if let Some(e) = opts.epsg.and_then(epsg_problem) {
        return Err(Error::format(path, e));
    }
    if format != DemFormat::Png && (opts.z_scale.is_some() || opts.z_offset.is_some()) {
        return Err(Error::format(
            path,
            format!(
                "a vertical scale (z scale, z offset) applies to PNG heightmaps only; {format} holds heights in metres: drop the scale and offset"
            ),
        ));
    }
    Ok(())
}

/// Reads a DEM from bytes already in memory, without sidecar files (`.prj`, world file,
/// `.png.json`); `label` names it in messages. The fuzz targets use this.
pub fn read_dem_bytes(
    label: &Path,
    bytes: &[u8],
    format: DemFormat,
    opts: &ReadOptions,
) -> Result<LoadedDem> {
    let (dem, warnings) = match format {
        DemFormat::GeoTiff => geotiff::read_from(label, std::io::Cursor::new(bytes), opts)?,
        DemFormat::AsciiGrid => ascii_grid::parse(label, bytes, opts, false)?,
        DemFormat::Png => png::decode(label, bytes, opts, false)?,
    };
    check_options_fit(label, format, opts)?;
    Ok(LoadedDem {
        dem,
        warnings,
        format,
    })
}

/// Writes a DEM in the format its extension names, atomically.
pub fn write_dem(dem: &Heightfield, path: &Path) -> Result<WriteReport> {
    atomic::check_output_path(path, &[])?;
    let report = match DemFormat::from_extension(path)? {
        DemFormat::GeoTiff => geotiff::write(dem, path),
        DemFormat::AsciiGrid => ascii_grid::write(dem, path),
        DemFormat::Png => png::write(dem, path),
    }?;
    remove_stale_sidecars(path)?;
    Ok(report)
}

/// Copies a GeoTIFF that [`write_dem`] wrote to `to`, as `write_dem` would write the same
/// raster there (atomically, stale GDAL sidecars of `to` removed): the same bytes without
/// encoding them again (DEFLATE of a 10,000 x 10,000 DEM takes about 10 s).
pub fn copy_written_geotiff(from: &Path, to: &Path) -> Result<WriteReport> {
    atomic::check_output_path(to, &[from])?;
    let mut src = std::fs::File::open(from).map_err(|e| Error::io(from, e))?;
    atomic::write_atomic(to, |w| {
        std::io::copy(&mut src, w).map_err(|e| Error::io(from, e))?;
        Ok(())
    })?;
    remove_stale_sidecars(to)?;
    Ok(WriteReport {
        files: vec![to.to_path_buf()],
        ..Default::default()
    })
}

/// GDAL's files beside a raster of this name written before, of another image: its PAM
/// sidecar (whose geotransform, CRS and statistics GDAL and QGIS would take over the new
/// file's own), its external mask and its external overviews (which QGIS shows when zoomed
/// out). GDAL removes them when it writes a raster of that name; so does lavascape.
fn remove_stale_sidecars(path: &Path) -> Result<()> {
    for suffix in [".aux.xml", ".msk", ".ovr"] {
        let stale = beside(path, suffix);
        if stale.is_file() {
            std::fs::remove_file(&stale).map_err(|e| Error::io(&stale, e))?;
        }
    }
    Ok(())
}

/// Memory the machine has available now, bytes (Linux `MemAvailable`), if known.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Where `need` bytes are more than the machine has available: (need, available) in GiB,
/// for the messages that refuse such work; None where they fit or the memory is not known.
pub fn memory_short(need: f64) -> Option<(f64, f64)> {
    let avail = available_memory()? as f64;
    let gib = |b: f64| b / (1u64 << 30) as f64;
    (need > avail).then(|| (gib(need), gib(avail)))
}

/// Bytes a DEM of `cells` cells needs while being read and used (decoded samples up to 8
/// bytes each, the f32 heightfield, a working copy).
pub fn dem_bytes(cells: u64) -> u64 {
    cells.saturating_mul(16)
}

/// Checks a header's claimed size before anything is allocated: against `opts.max_cells`
/// (default [`MAX_CELLS`]) and against the memory the machine has.
pub(crate) fn check_size(path: &Path, cols: u64, rows: u64, opts: &ReadOptions) -> Result<()> {
    if cols == 0 || rows == 0 {
        return Err(Error::format(
            path,
            format!("the grid is empty ({cols} x {rows} cells)"),
        ));
    }
    let cells = cols.saturating_mul(rows);
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    let limit = opts.max_cells.unwrap_or(MAX_CELLS);
    if cells > limit {
        return Err(Error::format(
            path,
            format!(
                "the header claims {cols} x {rows} cells ({:.1} GiB to read), more than the limit of {limit} cells; crop it first (gdal_translate -srcwin) or resample it (gdalwarp -tr)",
                gib(dem_bytes(cells))
            ),
        ));
    }
    if let Some((need, avail)) = memory_short(dem_bytes(cells) as f64) {
        return Err(Error::format(
            path,
            format!(
                "the header claims {cols} x {rows} cells: reading it needs {need:.1} GiB, the machine has {avail:.1} GiB available; crop it (gdal_translate -srcwin) or resample it (gdalwarp -tr)"
            ),
        ));
    }
    Ok(())
}

/// The file named `path` with `suffix` added (`dem.tif` + `.aux.xml`): where GDAL and
/// lavascape keep what belongs to a raster beside it.
pub fn beside(path: &Path, suffix: &str) -> std::path::PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(suffix);
    std::path::PathBuf::from(name)
}

/// The message for a raster lavascape does not read that GDAL does: what it is (`kind`),
/// the `gdal_translate` command that makes a GeoTIFF of it, and `then`, what else to know.
pub fn gdal_conversion(path: &Path, kind: &str, then: &str) -> String {
    format!(
        "this is {kind}, which lavascape does not read; convert it with `gdal_translate -of GTiff {} {out}` and give {out}{then}",
        path.display(),
        out = suggested_output(path),
    )
}

/// The output name a suggested command writes to: `OUT.tif`, or `OUT_2.tif` where the input
/// itself is named `OUT.tif` (as one an earlier suggestion wrote), so that no command a
/// message gives reads and writes the same file.
///
/// ```
/// use lavascape::dem::suggested_output;
/// use std::path::Path;
/// assert_eq!(suggested_output(Path::new("dem.hgt")), "OUT.tif");
/// assert_eq!(suggested_output(Path::new("work/OUT.tif")), "OUT_2.tif");
/// ```
pub fn suggested_output(input: &Path) -> &'static str {
    let named_out = input
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.eq_ignore_ascii_case("OUT.tif"));
    if named_out { "OUT_2.tif" } else { "OUT.tif" }
}
