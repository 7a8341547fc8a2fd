//! `info`, `convert` and `terrain`.

use std::path::Path;

use anyhow::Result;
use clap::{Args, ValueEnum};
use lavascape::dem::{self, CellSize, LoadedDem, ReadOptions};
use lavascape::terrain::synthetic;

/// Options that tell a reader what the file may not say.
#[derive(Args, Debug, Clone, Default)]
pub struct ReadArgs {
    /// Assign this EPSG code as the CRS.
    #[arg(long)]
    epsg: Option<u32>,
    /// Cell size in map units, for a file without georeferencing: "C" or "WIDTH,HEIGHT".
    #[arg(long, value_parser = parse_cell_size)]
    cell_size: Option<CellSize>,
    /// Lower-left corner "X,Y" for a file without georeferencing.
    #[arg(long, value_parser = parse_xy)]
    origin: Option<(f64, f64)>,
    /// PNG input: metres per grey level.
    #[arg(long)]
    z_scale: Option<f64>,
    /// PNG input: metres added after scaling.
    #[arg(long, allow_hyphen_values = true)]
    z_offset: Option<f64>,
}

/// One coordinate of a flag's "X,Y" or "X,Y,Z": a finite number.
pub(crate) fn parse_finite(t: &str) -> std::result::Result<f64, String> {
    match t.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("'{t}' is not a finite number")),
    }
}

pub(crate) fn parse_xy(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or("expected X,Y")?;
    Ok((parse_finite(a)?, parse_finite(b)?))
}

fn parse_cell_size(s: &str) -> std::result::Result<CellSize, String> {
    let size = if s.contains(',') {
        let (w, h) = parse_xy(s)?;
        CellSize {
            width: w,
            height: h,
        }
    } else {
        CellSize::square(
            s.trim()
                .parse()
                .map_err(|_| format!("'{s}' is not a number"))?,
        )
    };
    if !(size.width.is_finite() && size.width > 0.0 && size.height.is_finite() && size.height > 0.0)
    {
        return Err(format!("cell sizes must be positive numbers, got '{s}'"));
    }
    Ok(size)
}

impl ReadArgs {
    pub fn options(&self) -> ReadOptions {
        ReadOptions {
            cell_size: self.cell_size,
            origin: self.origin,
            epsg: self.epsg,
            z_scale: self.z_scale,
            z_offset: self.z_offset,
            max_cells: None,
        }
    }
}

/// Reads a DEM and logs its warnings.
pub fn load(path: &Path, read: &ReadArgs) -> Result<LoadedDem> {
    let loaded = dem::read_dem(path, &read.options())?;
    for w in &loaded.warnings {
        tracing::warn!("{}: {}", path.display(), w.with_flags());
    }
    Ok(loaded)
}

/// Reads a DEM lavascape wrote (a run's raster) and logs its warnings without a remedy:
/// no flag of the command applies to it.
pub fn load_as_written(path: &Path) -> Result<LoadedDem> {
    let loaded = dem::read_dem(path, &ReadOptions::default())?;
    for w in &loaded.warnings {
        tracing::warn!("{}: {w}", path.display());
    }
    Ok(loaded)
}

#[derive(serde::Serialize)]
struct InfoJson {
    cols: usize,
    rows: usize,
    cell_size: [f64; 2],
    origin: [f64; 2],
    epsg: Option<u32>,
    /// What the CRS is, as the text output says it ("EPSG:32610", "local, metres (...)",
    /// "unknown").
    crs: String,
    nodata: Option<f64>,
    nodata_cells: usize,
    min: Option<f64>,
    max: Option<f64>,
    mean: Option<f64>,
    format: String,
    /// The unit of the cell size and origin: "metre", "degree", a CRS's own unit ("US survey
    /// foot"), or "unknown, taken as metres" without a CRS.
    horizontal_unit: String,
    /// Why `run` refuses this DEM as a scene's terrain (not in metres), with what to do;
    /// None where it takes it.
    run_refuses: Option<String>,
    /// The DEM's main summits, the most prominent first ([`INFO_SUMMITS`] at most).
    summits: Vec<SummitJson>,
    warnings: Vec<String>,
}

/// A summit in `info`: map x, y, its height and its prominence (m, or the DEM's unit).
#[derive(serde::Serialize)]
struct SummitJson {
    x: f64,
    y: f64,
    height: f64,
    prominence: f64,
}

/// The most summits `info` lists.
const INFO_SUMMITS: usize = 5;

/// The main summits of `d` for `info` ([`lavascape::terrain::summits::Summits::main`]).
fn main_summits(d: &lavascape::terrain::Heightfield) -> Vec<SummitJson> {
    let Some((lo, hi)) = d.min_max() else {
        return Vec::new();
    };
    let summits = lavascape::terrain::summits::Summits::of(d);
    summits
        .main(hi - lo)
        .take(INFO_SUMMITS)
        .map(|k| {
            let s = summits.list[k];
            let (x, y) = d.node_xy(s.col, s.row);
            SummitJson {
                x,
                y,
                height: s.height,
                prominence: s.prominence,
            }
        })
        .collect()
}

/// The unit of a DEM's map coordinates, for `info`.
fn horizontal_unit(crs: &lavascape::terrain::Crs) -> String {
    if crs.is_geographic() {
        return "degree".to_string();
    }
    match crs.linear_unit() {
        Some((_, m)) if lavascape::terrain::georef::is_metre(m) => "metre".to_string(),
        Some((name, _)) => name,
        None if crs.is_unknown() => "unknown, taken as metres".to_string(),
        None => "metre".to_string(),
    }
}

/// A CRS in a few words, for `info`.
fn describe_crs(crs: &lavascape::terrain::Crs) -> String {
    match (crs.epsg, crs.local_name(), &crs.wkt, &crs.geokeys) {
        (Some(e), ..) => format!("EPSG:{e}"),
        (None, Some(name), ..) => format!("local, metres (\"{name}\")"),
        (None, None, Some(_), _) => "WKT without EPSG code".to_string(),
        (None, None, None, Some(_)) => "GeoKeys without EPSG code".to_string(),
        _ => "unknown".to_string(),
    }
}

pub fn info(path: &Path, json: bool, read: &ReadArgs) -> Result<()> {
    let loaded = if json {
        dem::read_dem(path, &read.options())?
    } else {
        load(path, read)?
    };
    let d = &loaded.dem;
    let t = d.transform;
    let mm = d.min_max();
    let info = InfoJson {
        cols: d.cols(),
        rows: d.rows(),
        cell_size: [t.cell_width, t.cell_height],
        origin: [t.origin_x, t.origin_y],
        epsg: d.crs.epsg,
        crs: describe_crs(&d.crs),
        nodata: d.nodata_value.filter(|v| !v.is_nan()),
        nodata_cells: d.nodata_count(),
        min: mm.map(|m| m.0),
        max: mm.map(|m| m.1),
        mean: d.mean(),
        format: format!("{:?}", loaded.format),
        horizontal_unit: horizontal_unit(&d.crs),
        run_refuses: lavascape::campaign::scene::check_metres(path, d)
            .err()
            .map(|e| e.to_string()),
        summits: main_summits(d),
        warnings: loaded.warnings.iter().map(|w| w.with_flags()).collect(),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(());
    }
    println!("{}", path.display());
    println!("  format     {}", info.format);
    println!("  size       {} cols x {} rows", info.cols, info.rows);
    println!(
        "  cell size  {} x {} ({})",
        t.cell_width, t.cell_height, info.horizontal_unit
    );
    println!(
        "  origin     ({}, {}) (top-left corner)",
        t.origin_x, t.origin_y
    );
    println!("  crs        {}", info.crs);
    match d.nodata_value {
        // GDAL's f32 maximum (gdal_calc.py's default) as 3.402823466e38, not 39 digits.
        Some(v) if v.abs() >= 1e15 => println!("  nodata     {v:e} ({} cells)", info.nodata_cells),
        Some(v) => println!("  nodata     {v} ({} cells)", info.nodata_cells),
        None => println!("  nodata     none ({} cells)", info.nodata_cells),
    }
    let z_unit = d
        .crs
        .vertical_unit()
        .filter(|(_, m)| !lavascape::terrain::georef::is_metre(*m))
        .map_or("m".to_string(), |(name, _)| name);
    match mm {
        Some((lo, hi)) => println!(
            "  elevation  min {lo:.3}  max {hi:.3}  mean {:.3} {z_unit}",
            info.mean.unwrap_or(f64::NAN)
        ),
        None => println!("  elevation  every cell is nodata"),
    }
    // Map coordinates to the centimetre, or to about 10 cm in degrees.
    let digits = if d.crs.is_geographic() { 6 } else { 2 };
    for (k, s) in info.summits.iter().enumerate() {
        println!(
            "  {}  {:.1} {z_unit} at ({:.digits$}, {:.digits$}), {:.1} {z_unit} prominent",
            if k == 0 { "summits  " } else { "         " },
            s.height,
            s.x,
            s.y,
            s.prominence
        );
    }
    if let Some(why) = &info.run_refuses {
        println!("  run        refuses it as a scene's terrain: {why}");
    }
    Ok(())
}

pub fn convert(input: &Path, output: &Path, read: &ReadArgs, quiet: bool) -> Result<()> {
    dem::atomic::check_output_path(output, &[input])?;
    dem::DemFormat::from_extension(output)?;
    let loaded = load(input, read)?;
    let report = dem::write_dem(&loaded.dem, output)?;
    for w in &report.warnings {
        tracing::warn!("{w}");
    }
    if !quiet {
        let files: Vec<String> = report
            .files
            .iter()
            .map(|f| f.display().to_string())
            .collect();
        println!("wrote {}", files.join(", "));
        if let (Some(s), Some(o)) = (report.z_scale, report.z_offset) {
            println!("height = grey level x {s} + {o} m (also in the .png.json sidecar)");
        }
    }
    Ok(())
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum TerrainKind {
    /// The paper's figure-3 cone with a crater and a valley, scaled to the grid (its shape at any --size and --cell: 200 x 200 nodes of 1 m by default, 40 m tall)
    PaperCone,
    /// A flat plane.
    Plane,
    /// A plane inclined by --slope degrees, falling east.
    Incline,
}

#[derive(Args, Debug, Clone)]
pub struct TerrainArgs {
    /// Nodes per side.
    #[arg(long, default_value_t = 200)]
    size: usize,
    /// Cell size in metres.
    #[arg(long, default_value_t = 1.0)]
    cell: f64,
    /// Incline slope in degrees.
    #[arg(long, default_value_t = 15.0)]
    slope: f64,
    /// Plane elevation in metres.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    elevation: f64,
}

pub fn terrain(kind: TerrainKind, output: &Path, a: &TerrainArgs, quiet: bool) -> Result<()> {
    dem::atomic::check_output_path(output, &[])?;
    let h = match kind {
        TerrainKind::PaperCone => synthetic::PaperCone::over(a.size, a.cell).build()?,
        TerrainKind::Plane => synthetic::plane(a.size, a.cell, a.elevation)?,
        TerrainKind::Incline => synthetic::incline(a.size, a.cell, a.slope)?,
    };
    let report = dem::write_dem(&h, output)?;
    if !quiet {
        println!("wrote {}", report.files[0].display());
    }
    Ok(())
}

/// `remove-flow`: the pre-eruption surface under a mapped flow.
pub fn remove_flow(
    post: &Path,
    mask: &Path,
    output: &Path,
    thickness: Option<&Path>,
    read: &ReadArgs,
    quiet: bool,
) -> Result<()> {
    dem::atomic::check_output_path(output, &[post, mask])?;
    dem::DemFormat::from_extension(output)?;
    if let Some(t) = thickness {
        if dem::atomic::same_file_name(t, output) {
            anyhow::bail!(
                "{}: --thickness and --out name the same file; give the thickness another name",
                t.display()
            );
        }
        dem::atomic::check_output_path(t, &[post, mask, output])?;
        dem::DemFormat::from_extension(t)?;
    }
    let post_dem = load(post, read)?.dem;
    let mask_dem = load(mask, read)?.dem;
    let removed = lavascape::terrain::flow_removal::remove_flow(&post_dem, &mask_dem)
        .map_err(|e| anyhow::anyhow!("{} and {}: {e}", post.display(), mask.display()))?;
    dem::write_dem(&removed.pre, output)?;
    if let Some(t) = thickness {
        dem::write_dem(&removed.thickness, t)?;
    }
    if !quiet {
        println!(
            "flow: {} cells, {:.3} km^2, volume {:.4e} m^3, thickness mean {:.2} m, max {:.2} m ({} sweeps)",
            removed.cells,
            removed.area_m2 / 1e6,
            removed.volume_m3,
            removed.mean_thickness_m,
            removed.max_thickness_m,
            removed.sweeps
        );
        println!("wrote {}", output.display());
    }
    Ok(())
}
