//! Grayscale PNG heightmaps (8 or 16 bit).
//!
//! Height in metres = grey level x `z_scale` + `z_offset`. Defaults: `z_scale` = 1,
//! `z_offset` = 0, cell size 1, lower-left corner (0, 0), unless a sidecar says otherwise:
//! - a world file (`.pgw`, `.pngw` or `.wld`) beside the PNG gives the geotransform;
//! - lavascape's own sidecar `NAME.png.json` (written with every PNG lavascape writes) gives
//!   `z_scale`, `z_offset`, the grey level used for nodata, and the EPSG code;
//! - GDAL's sidecar `NAME.png.aux.xml` (what `gdal_translate -of PNG` writes, [`crate::dem::pam`])
//!   gives the geotransform (before a world file, as GDAL reads them), the CRS, and band 1's
//!   scale, offset, nodata value and unit type, where lavascape's sidecar does not.
//!
//! Command-line options override them all.

use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageBuffer, Luma};

use crate::dem::{ReadOptions, ReadWarning, Remedy, WriteReport, atomic, check_size};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;
use crate::terrain::georef::Crs;

/// The vertical mapping of a PNG, as stored in lavascape's sidecar.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PngSidecar {
    pub z_scale: f64,
    pub z_offset: f64,
    /// The grey level that stands for nodata, if any.
    pub nodata_level: Option<u16>,
    pub epsg: Option<u32>,
    /// The CRS as WKT where it has no EPSG code (a `.prj`'s, or a synthetic terrain's local
    /// CRS); none in sidecars written before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wkt: Option<String>,
}

/// `NAME.png.json` beside `NAME.png`.
pub fn sidecar_path(path: &Path) -> PathBuf {
    crate::dem::beside(path, ".json")
}

/// Reads a grayscale PNG heightmap and its sidecars.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<(Heightfield, Vec<ReadWarning>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode(path, &bytes, opts, true)
}

/// Decodes a PNG heightmap from bytes; `path` names it in messages and, when `sidecars`,
/// locates the world file and the `.png.json`.
pub fn decode(
    path: &Path,
    bytes: &[u8],
    opts: &ReadOptions,
    sidecars: bool,
) -> Result<(Heightfield, Vec<ReadWarning>)> {
    let reader =
        || image::ImageReader::with_format(std::io::Cursor::new(bytes), image::ImageFormat::Png);
    let (w, h) = reader()
        .into_dimensions()
        .map_err(|e| Error::format(path, format!("not a readable PNG: {e}")))?;
    check_size(path, w as u64, h as u64, opts)?;
    let mut reader = reader();
    let mut limits = image::Limits::default();
    limits.max_alloc = Some((w as u64 * h as u64 * 8).max(1 << 20));
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| Error::format(path, format!("could not decode the PNG: {e}")))?;
    // A grey PNG with transparency (a tRNS chunk, which is how GDAL writes a nodata value to
    // PNG, or an alpha channel) decodes as grey + alpha: its transparent cells are nodata.
    let mut transparent: Option<Vec<bool>> = None;
    let levels: Vec<u16> = match img {
        DynamicImage::ImageLuma16(b) => b.into_raw(),
        DynamicImage::ImageLuma8(b) => b.into_raw().into_iter().map(u16::from).collect(),
        DynamicImage::ImageLumaA16(b) => {
            let (l, a): (Vec<u16>, Vec<bool>) = b.pixels().map(|p| (p[0], p[1] == 0)).unzip();
            transparent = Some(a);
            l
        }
        DynamicImage::ImageLumaA8(b) => {
            let (l, a): (Vec<u16>, Vec<bool>) =
                b.pixels().map(|p| (u16::from(p[0]), p[1] == 0)).unzip();
            transparent = Some(a);
            l
        }
        other => {
            // Grey stored as colour takes one band; colours that differ are no heightmap,
            // or a web map's terrain tile that encodes heights in them.
            let grey = other
                .to_rgb16()
                .pixels()
                .all(|p| p[0] == p[1] && p[1] == p[2]);
            let what_to_do = if grey {
                "its colour channels are equal: take one as the heights with `gdal_translate -b 1 IN.png OUT.png`".to_string()
            } else {
                let decode = |calc: &str| {
                    format!(
                        "`gdal_calc.py -A IN.png --A_band=1 -B IN.png --B_band=2 -C IN.png --C_band=3 --calc=\"{calc}\" --type=Float32 --outfile OUT.tif`"
                    )
                };
                format!(
                    "its colour channels differ, so it is not a grey heightmap; a terrain tile that encodes heights in them is decoded to metres first: Mapbox Terrain-RGB with {}, Terrarium with {}",
                    decode("-10000+(A*65536.0+B*256+C)*0.1"),
                    decode("A*256.0+B+C/256.0-32768")
                )
            };
            return Err(Error::format(
                path,
                format!(
                    "the PNG is {:?}, not grayscale; a heightmap PNG must be 8- or 16-bit gray: {what_to_do}",
                    other.color()
                ),
            ));
        }
    };
    let mut warnings = Vec::new();
    let side_path = sidecar_path(path);
    let sidecar: Option<PngSidecar> = if sidecars && side_path.is_file() {
        let text = std::fs::read_to_string(&side_path).map_err(|e| Error::io(&side_path, e))?;
        Some(
            serde_json::from_str(&text)
                .map_err(|e| Error::format(&side_path, format!("bad sidecar: {e}")))?,
        )
    } else {
        None
    };
    // GDAL's sidecar (what `gdal_translate -of PNG` writes), after lavascape's own.
    let pam = if sidecars {
        crate::dem::pam::read_beside(path)?
    } else {
        None
    };
    let pam = pam.unwrap_or_default();
    let z_scale = opts
        .z_scale
        .or(sidecar.as_ref().map(|s| s.z_scale))
        .or(pam.scale)
        .unwrap_or(1.0);
    let z_offset = opts
        .z_offset
        .or(sidecar.as_ref().map(|s| s.z_offset))
        .or(pam.offset)
        .unwrap_or(0.0);
    if !(z_scale.is_finite() && z_offset.is_finite()) {
        return Err(Error::invalid(format!(
            "z scale {z_scale} and offset {z_offset} must be finite"
        )));
    }
    if z_scale == 0.0 {
        return Err(Error::invalid(format!(
            "z scale 0 makes every height the offset ({z_offset} m): give the metres per grey level"
        )));
    }
    // The heights are kept as f32: the scale and offset must keep every grey level in range.
    let top = 65535.0 * z_scale + z_offset;
    if !((top as f32).is_finite() && (z_offset as f32).is_finite()) {
        return Err(Error::invalid(format!(
            "z scale {z_scale:e} and offset {z_offset:e} give heights up to {top:.3e} m, beyond the \
             {:.1e} m a DEM height can hold",
            f32::MAX
        )));
    }
    if opts.z_scale.is_none() && sidecar.is_none() && pam.scale.is_none() && pam.offset.is_none() {
        warnings.push(ReadWarning::settled_by(
            format!(
                "PNG heights have no vertical scale: using grey level x {z_scale} + {z_offset} m"
            ),
            Remedy::VerticalScale,
        ));
    }
    let pam_level = pam
        .nodata
        .filter(|v| v.fract() == 0.0 && (0.0..=65535.0).contains(v))
        .map(|v| v as u16);
    let nodata_level = sidecar.as_ref().and_then(|s| s.nodata_level).or(pam_level);
    let clear = |k: usize| transparent.as_ref().is_none_or(|t| !t[k]);
    let z: Vec<f32> = levels
        .iter()
        .enumerate()
        .map(|(k, &l)| {
            if Some(l) == nodata_level || !clear(k) {
                f32::NAN
            } else {
                (l as f64 * z_scale + z_offset) as f32
            }
        })
        .collect();
    // GDAL's order: its sidecar's geotransform, then a world file.
    let pam_path = crate::dem::pam::pam_path(path);
    let placed_by = pam
        .geotransform
        .map(|gt| (pam_path.clone(), Some(gt)))
        .or_else(|| {
            crate::dem::world_file::find(path)
                .filter(|_| sidecars)
                .map(|wf| (wf, None))
        });
    let transform = match placed_by {
        Some((file, gt)) => {
            if opts.cell_size.is_some() || opts.origin.is_some() {
                warnings.push(ReadWarning::note(format!(
                    "{} georeferences the image: the cell size and origin given are ignored",
                    file.display()
                )));
            }
            match gt {
                Some(gt) => crate::dem::pam::north_up(&file, path, gt)?,
                None => crate::dem::world_file::read(&file)?,
            }
        }
        None => {
            let (t, warning) = super::assumed_placement("no world file (.pgw)", h as usize, opts)?;
            warnings.extend(warning);
            t
        }
    };
    let mut crs = match sidecar.as_ref().map(|s| (s.epsg, s.wkt.as_deref())) {
        Some((Some(e), _)) => Crs::from_epsg(e),
        Some((None, Some(wkt))) => Crs::from_wkt(wkt),
        _ if pam.srs_wkt.is_some() => Crs::from_wkt(pam.srs_wkt.as_deref().unwrap_or_default()),
        _ => {
            if opts.epsg.is_none() {
                warnings.push(ReadWarning::settled_by("no CRS", Remedy::Crs));
            }
            Crs::default()
        }
    };
    crs.band_unit = pam.unit_type.clone();
    let transparent_cells = transparent.as_ref().is_some_and(|t| t.iter().any(|&t| t));
    let nodata_value = (nodata_level.is_some() || transparent_cells).then_some(-9999.0);
    let mut dem = Heightfield::new(h as usize, w as usize, z, transform, crs, None)
        .map_err(|e| Error::format(path, e.to_string()))?;
    dem.nodata_value = nodata_value;
    Ok((dem, warnings))
}

/// Writes a 16-bit PNG spanning the DEM's range (grey 1..65535; 0 is nodata when the DEM has
/// any), a world file `.pgw`, and the sidecar with the scale and offset used.
pub fn write(dem: &Heightfield, path: &Path) -> Result<WriteReport> {
    let (lo, hi) = dem
        .min_max()
        .ok_or_else(|| Error::format(path, "every cell is nodata; nothing to write"))?;
    let has_nodata = dem.nodata_count() > 0;
    let (first, levels) = if has_nodata {
        (1u16, 65534.0)
    } else {
        (0u16, 65535.0)
    };
    let z_scale = if hi > lo { (hi - lo) / levels } else { 1.0 };
    let z_offset = lo - first as f64 * z_scale;
    let data: Vec<u16> = dem
        .values()
        .iter()
        .map(|&v| {
            if v.is_nan() {
                0
            } else {
                ((v as f64 - z_offset) / z_scale)
                    .round()
                    .clamp(first as f64, 65535.0) as u16
            }
        })
        .collect();
    let buf: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(dem.cols() as u32, dem.rows() as u32, data)
            .ok_or_else(|| Error::format(path, "internal: image buffer size mismatch"))?;
    atomic::write_atomic(path, |w| {
        let mut cursor = std::io::Cursor::new(Vec::new());
        buf.write_to(&mut cursor, image::ImageFormat::Png)
            .map_err(|e| Error::format(path, format!("could not encode PNG: {e}")))?;
        std::io::Write::write_all(w, cursor.get_ref()).map_err(|e| Error::io(path, e))
    })?;
    let t = dem.transform;
    let pgw = path.with_extension("pgw");
    let world = format!(
        "{}\n0\n0\n{}\n{}\n{}\n",
        t.cell_width,
        -t.cell_height,
        t.origin_x + t.cell_width / 2.0,
        t.origin_y - t.cell_height / 2.0
    );
    atomic::write_bytes_atomic(&pgw, world.as_bytes())?;
    let side = PngSidecar {
        z_scale,
        z_offset,
        nodata_level: has_nodata.then_some(0),
        epsg: dem.crs.epsg,
        wkt: dem
            .crs
            .epsg
            .is_none()
            .then(|| dem.crs.wkt.clone())
            .flatten(),
    };
    let side_path = sidecar_path(path);
    let json = serde_json::to_string_pretty(&side)
        .map_err(|e| Error::format(&side_path, e.to_string()))?;
    atomic::write_bytes_atomic(&side_path, json.as_bytes())?;
    let lost_crs = side.epsg.is_none() && side.wkt.is_none() && !dem.crs.is_unknown();
    Ok(WriteReport {
        warnings: lost_crs
            .then(|| {
                format!(
                    "{}: the CRS has neither an EPSG code nor a WKT, which is all the sidecar keeps: the PNG carries no CRS (write a GeoTIFF to keep it)",
                    side_path.display()
                )
            })
            .into_iter()
            .collect(),
        files: vec![path.to_path_buf(), pgw, side_path],
        z_scale: Some(z_scale),
        z_offset: Some(z_offset),
    })
}
