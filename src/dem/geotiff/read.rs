//! GeoTIFF reader.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;
use tiff::{ColorType, TiffError};

use super::chunks::{PARALLEL_READ_NODES, Reopen, read_f32_chunks};
use crate::dem::pam::Pam;
use crate::dem::{ReadOptions, ReadWarning, Remedy, check_size};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;
use crate::terrain::georef::{Crs, GeoKeys, GeoTransform};

fn tiff_err(path: &Path, e: TiffError) -> Error {
    let msg = match &e {
        TiffError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            "the file is truncated (it ends before its image data does)".to_string()
        }
        TiffError::IoError(io) => format!("could not read the TIFF: {io}"),
        TiffError::FormatError(f) => format!("the TIFF is corrupt: {f}"),
        TiffError::UnsupportedError(u) => format!("unsupported TIFF feature: {u}"),
        TiffError::LimitsExceeded => "the TIFF is larger than lavascape's limits".to_string(),
        other => format!("could not decode the TIFF: {other}"),
    };
    Error::format(path, msg)
}

fn compression_name(code: u16) -> &'static str {
    match code {
        2 => "CCITT RLE",
        3 | 4 => "CCITT fax",
        6 | 7 => "JPEG",
        34887 => "LERC",
        34925 => "LZMA",
        50001 => "WebP",
        _ => "an unknown method",
    }
}

/// Reads a single-band GeoTIFF DEM with the files GDAL reads beside it: its PAM sidecar
/// `NAME.tif.aux.xml` (the geotransform and CRS before the file's own, the nodata value,
/// scale, offset and unit type where the file has none: what `gdal_translate -co
/// PROFILE=BASELINE` writes there) and a world file (`.tfw`) where neither places it.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<(Heightfield, Vec<ReadWarning>)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let reopen = || File::open(path).map(BufReader::new);
    decode(path, BufReader::new(file), opts, true, Some(&reopen))
}

/// Reads a single-band GeoTIFF DEM from any seekable reader, without the files beside it;
/// `path` names it in messages.
pub fn read_from<R: std::io::Read + std::io::Seek>(
    path: &Path,
    reader: R,
    opts: &ReadOptions,
) -> Result<(Heightfield, Vec<ReadWarning>)> {
    decode(path, reader, opts, false, None)
}

fn decode<R: std::io::Read + std::io::Seek>(
    path: &Path,
    reader: R,
    opts: &ReadOptions,
    sidecars: bool,
    reopen: Option<Reopen>,
) -> Result<(Heightfield, Vec<ReadWarning>)> {
    let mut dec = Decoder::new(reader).map_err(|e| tiff_err(path, e))?;
    let mut warnings = Vec::new();

    let compression: u16 = dec
        .find_tag_unsigned(Tag::Compression)
        .map_err(|e| tiff_err(path, e))?
        .unwrap_or(1);
    if !matches!(compression, 1 | 5 | 8 | 32946 | 32773 | 50000) {
        return Err(Error::format(
            path,
            format!(
                "compression {} ({compression}) is not supported for DEMs; re-encode it with `gdal_translate -co COMPRESS=DEFLATE in.tif out.tif`",
                compression_name(compression)
            ),
        ));
    }
    let samples: u16 = dec
        .find_tag_unsigned(Tag::SamplesPerPixel)
        .map_err(|e| tiff_err(path, e))?
        .unwrap_or(1);
    // A band of heights and an alpha band (GDAL's `-co ALPHA=YES`, or a warp's -dstalpha):
    // its transparent cells are nodata, as GDAL reads them.
    let extra: Option<u16> = dec.find_tag_unsigned(Tag::ExtraSamples).ok().flatten();
    let planar: u16 = dec
        .find_tag_unsigned(Tag::PlanarConfiguration)
        .ok()
        .flatten()
        .unwrap_or(1);
    let with_alpha = samples == 2 && matches!(extra, Some(1 | 2));
    if samples != 1 && !with_alpha {
        return Err(Error::format(
            path,
            format!(
                "the image has {samples} bands; a DEM has one (pick a band with `gdal_translate -b 1`)"
            ),
        ));
    }
    let colortype = dec.colortype().map_err(|e| tiff_err(path, e))?;
    let heights_and_alpha = matches!(colortype, ColorType::Multiband { num_samples: 2, .. });
    if !(matches!(colortype, ColorType::Gray(_)) || (with_alpha && heights_and_alpha)) {
        return Err(Error::format(
            path,
            format!("the image is {colortype:?}, not a single band of heights"),
        ));
    }
    let photometric: Option<u16> = dec
        .find_tag_unsigned(Tag::PhotometricInterpretation)
        .map_err(|e| tiff_err(path, e))?;
    if photometric == Some(0) {
        warnings.push(ReadWarning::note(
            "photometric interpretation is MINISWHITE; the stored values are used as heights unchanged (as GDAL does)",
        ));
    }
    let (cols, rows) = dec.dimensions().map_err(|e| tiff_err(path, e))?;
    check_size(path, cols as u64, rows as u64, opts)?;
    // Nothing the file says may make the decoder allocate more than the grid itself needs.
    let grid_bytes = (cols as usize)
        .saturating_mul(rows as usize)
        .saturating_mul(8 * usize::from(samples));
    let mut limits = Limits::default();
    limits.decoding_buffer_size = grid_bytes.max(1 << 20);
    limits.intermediate_buffer_size = grid_bytes.max(1 << 20);
    dec = dec.with_limits(limits.clone());

    // The tiff crate inverts MINISWHITE samples (v -> MAX - v, or 1 - v for floats); a DEM's
    // stored values are heights, so undo it exactly, in the sample type, as GDAL reads them.
    let white = photometric == Some(0);
    // Every plane (read_image reads a band-by-band file's first only), in the sample type.
    // The tiff crate undoes the floating-point predictor as if every file were little-endian:
    // a big-endian file's Float32 and Float64 samples come out with their bytes reversed
    // (GDAL reads them right); they are turned back below. Float16 ones come out right (as
    // GDAL and tifffile read them: tests/geotiff_variants.rs).
    let swapped = matches!(dec.byte_order(), tiff::tags::ByteOrder::BigEndian)
        && dec.find_tag_unsigned::<u16>(Tag::Predictor).ok().flatten() == Some(3);
    let parallel = reopen.filter(|_| {
        !white
            && samples == 1
            && colortype == ColorType::Gray(32)
            && dec
                .find_tag_unsigned::<u16>(Tag::SampleFormat)
                .ok()
                .flatten()
                == Some(3)
            && cols as usize * rows as usize >= PARALLEL_READ_NODES
    });
    let decoded = match parallel {
        Some(reopen) => DecodingResult::F32(
            read_f32_chunks(&mut dec, reopen, &limits, cols as usize, rows as usize)
                .map_err(|e| tiff_err(path, e))?,
        ),
        None => {
            let mut decoded = DecodingResult::U8(Vec::new());
            dec.read_image_to_buffer(&mut decoded)
                .map_err(|e| tiff_err(path, e))?;
            decoded
        }
    };
    let z: Vec<f32> = match decoded {
        DecodingResult::U8(v) => v
            .into_iter()
            .map(|x| f32::from(if white { !x } else { x }))
            .collect(),
        DecodingResult::U16(v) => v
            .into_iter()
            .map(|x| f32::from(if white { u16::MAX - x } else { x }))
            .collect(),
        DecodingResult::U32(v) => v
            .into_iter()
            .map(|x| (if white { u32::MAX - x } else { x }) as f32)
            .collect(),
        DecodingResult::U64(v) => v
            .into_iter()
            .map(|x| (if white { u64::MAX - x } else { x }) as f32)
            .collect(),
        DecodingResult::I8(v) => v.into_iter().map(f32::from).collect(),
        DecodingResult::I16(v) => v.into_iter().map(f32::from).collect(),
        DecodingResult::I32(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::F16(v) => v.into_iter().map(f32::from).collect(),
        DecodingResult::F32(v) => v
            .into_iter()
            .map(|x| {
                if swapped {
                    f32::from_bits(x.to_bits().swap_bytes())
                } else {
                    x
                }
            })
            .map(|x| if white { 1.0 - x } else { x })
            .collect(),
        DecodingResult::F64(v) => v
            .into_iter()
            .map(|x| {
                if swapped {
                    f64::from_bits(x.to_bits().swap_bytes())
                } else {
                    x
                }
            })
            .map(|x| (if white { 1.0 - x } else { x }) as f32)
            .collect(),
    };
    let expected = cols as usize * rows as usize;
    if z.len() != expected * usize::from(samples) {
        return Err(Error::format(
            path,
            format!("decoded {} values for a {cols} x {rows} image", z.len()),
        ));
    }
    // Heights and alpha, pixel by pixel or band by band: a transparent cell is nodata.
    let opaque = |(h, a): (f32, f32)| if a == 0.0 { f32::NAN } else { h };
    let z: Vec<f32> = match (samples, planar) {
        (2, 1) => z.chunks_exact(2).map(|p| opaque((p[0], p[1]))).collect(),
        (2, _) => {
            let (heights, alpha) = z.split_at(expected);
            heights
                .iter()
                .copied()
                .zip(alpha.iter().copied())
                .map(opaque)
                .collect()
        }
        _ => z,
    };

    let pam_path = crate::dem::pam::pam_path(path);
    let pam = if sidecars {
        crate::dem::pam::read_beside(path)?.unwrap_or_default()
    } else {
        Pam::default()
    };
    let geokeys = read_geokeys(&mut dec, path)?;
    let pixel_is_point = geokeys.as_ref().is_some_and(GeoKeys::is_pixel_is_point);
    let internal = read_transform(&mut dec, path, pixel_is_point)?;
    // GDAL's order: the PAM sidecar, the file's own tags, a world file.
    let world = (sidecars && pam.geotransform.is_none() && internal.is_none())
        .then(|| crate::dem::world_file::find(path))
        .flatten();
    let placed = if let Some(gt) = pam.geotransform {
        let t = crate::dem::pam::north_up(&pam_path, path, gt)?;
        if internal.is_some_and(|i| i != t) {
            warnings.push(ReadWarning::note(format!(
                "{} places the grid elsewhere than the file's own tags do; its placement is used, as GDAL and QGIS use it",
                pam_path.display()
            )));
        }
        Some(t)
    } else if let Some(wf) = world {
        Some(crate::dem::world_file::read(&wf)?)
    } else {
        internal
    };
    let transform = match placed {
        Some(t) => {
            if opts.cell_size.is_some() || opts.origin.is_some() {
                warnings.push(ReadWarning::note(
                    "the file is georeferenced: the cell size and origin given are ignored",
                ));
            }
            t
        }
        None => {
            let (t, warning) =
                crate::dem::assumed_placement("no georeferencing tags", rows as usize, opts)
                    .map_err(|e| Error::format(path, e.to_string()))?;
            warnings.extend(warning);
            t
        }
    };
    let crs = match (pam.srs_wkt.as_deref(), geokeys) {
        (Some(wkt), _) => Crs::from_wkt(wkt),
        (None, Some(k)) => Crs::from_geokeys(k),
        (None, None) => {
            if opts.epsg.is_none() {
                // ArcGIS writes a world file and a .prj beside a plain TIFF; GDAL reads the
                // first and not the second, and so does lavascape.
                let prj = path.with_extension("prj");
                let text = if sidecars && prj.is_file() {
                    format!(
                        "no CRS (no GeoKeys; the {} beside it is not read, as GDAL reads none beside a TIFF: `gdal_translate -a_srs {} {} {}` writes it into a copy)",
                        prj.display(),
                        prj.display(),
                        path.display(),
                        crate::dem::suggested_output(path)
                    )
                } else {
                    "no CRS (no GeoKeys)".to_string()
                };
                warnings.push(ReadWarning::settled_by(text, Remedy::Crs));
            }
            Crs::default()
        }
    };
    // The file's own nodata, scale, offset and unit type before its sidecar's (GDAL's order).
    let nodata = read_nodata(&mut dec, path)?.or(pam.nodata);
    let metadata = read_gdal_metadata(&mut dec, path)?;
    let mut crs = crs;
    crs.band_unit = metadata
        .as_deref()
        .and_then(super::unit_type)
        .or(pam.unit_type.clone());
    if let Some(unit) = &crs.band_unit
        && crate::terrain::georef::height_unit_of_name(unit).is_none()
    {
        warnings.push(ReadWarning::note(format!(
            "the band's unit type is '{unit}' (GDAL_METADATA), not a unit lavascape knows; its heights are taken as metres"
        )));
    }
    let mask_file = crate::dem::beside(path, ".msk");
    if sidecars && mask_file.is_file() {
        return Err(Error::format(
            path,
            format!(
                "the file has an external nodata mask ({}, GDAL's mask band), which lavascape does not read: its masked cells would be taken for heights; write them as nodata first with `gdalwarp -dstnodata -9999 {} {out}` and give {out}",
                mask_file.display(),
                path.display(),
                out = crate::dem::suggested_output(path),
            ),
        ));
    }
    if has_mask(&mut dec, (cols, rows)) {
        return Err(Error::format(
            path,
            format!(
                "the file has an internal nodata mask (GDAL's mask band), which lavascape does not read: its masked cells would be taken for heights; write them as nodata first with `gdalwarp -dstnodata -9999 {} {out}` and give {out}",
                path.display(),
                out = crate::dem::suggested_output(path),
            ),
        ));
    }
    let mut dem = Heightfield::new(rows as usize, cols as usize, z, transform, crs, nodata)
        .map_err(|e| Error::format(path, e.to_string()))?;
    let from_pam = (pam.scale.is_some() || pam.offset.is_some())
        .then(|| (pam.scale.unwrap_or(1.0), pam.offset.unwrap_or(0.0)));
    let (scaling, source) = match scale_offset(metadata.as_deref(), path)? {
        Some(so) => (Some(so), "GDAL_METADATA".to_string()),
        None => (
            from_pam
                .map(|(s, o)| checked_scale(s, o, &pam_path.display().to_string(), path))
                .transpose()?,
            pam_path.display().to_string(),
        ),
    };
    if let Some((scale, offset)) = scaling
        && (scale, offset) != (1.0, 0.0)
    {
        // The nodata cells were found among the stored values, as GDAL finds them; the rest
        // become heights. The nodata value stays the stored one (no height is -32768 m).
        let stored = dem;
        dem = stored
            .raster_like(|c, r| {
                stored
                    .get(c, r)
                    .map_or(f32::NAN, |v| (v * scale + offset) as f32)
            })
            .map_err(|e| Error::format(path, e.to_string()))?;
        // A height past f32's range would have become nodata.
        if dem.nodata_count() != stored.nodata_count() {
            return Err(Error::format(
                path,
                format!(
                    "its scale {scale:e} and offset {offset:e} ({source}) take heights past f32's range; store them as Float32 metres (`gdal_translate -unscale -ot Float32 {} {out}`)",
                    path.display(),
                    out = crate::dem::suggested_output(path),
                ),
            ));
        }
        warnings.push(ReadWarning::note(format!(
            "heights are the stored values x {scale} + {offset} (the band's scale and offset in {source}, as QGIS shows them)"
        )));
    }
    Ok((dem, warnings))
}

/// Whether a later image of the file is a transparency mask of the full grid
/// (NewSubfileType with bit 4 set, GDAL's internal mask: `GDAL_TIFF_INTERNAL_MASK`); the
/// overviews and their masks are smaller. Leaves the decoder on another image: call it last.
/// A later image that cannot be read is no mask (the grid read is whole without it).
fn has_mask<R: std::io::Read + std::io::Seek>(dec: &mut Decoder<R>, size: (u32, u32)) -> bool {
    // A file of many pages is no DEM's; a bound on the scan all the same.
    for _ in 0..64 {
        if !dec.more_images() || dec.next_image().is_err() {
            return false;
        }
        let kind = dec
            .find_tag_unsigned::<u32>(Tag::NewSubfileType)
            .ok()
            .flatten()
            .unwrap_or(0);
        if kind & 4 != 0 && dec.dimensions().ok() == Some(size) {
            return true;
        }
    }
    false
}

/// The text of GDAL's metadata tag (42112), where the file has one as text.
fn read_gdal_metadata<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<String>> {
    let Some(v) = dec
        .find_tag(Tag::Unknown(42112))
        .map_err(|e| tiff_err(path, e))?
    else {
        return Ok(None);
    };
    // Not text: not GDAL's, nothing a DEM's heights depend on.
    Ok(v.into_string().ok())
}

/// The band's scale and offset from GDAL's metadata, where it has them; a scale of 0 or
/// one that is not finite is refused.
fn scale_offset(metadata: Option<&str>, path: &Path) -> Result<Option<(f64, f64)>> {
    let Some(text) = metadata else {
        return Ok(None);
    };
    let Some((scale, offset)) =
        super::scale_and_offset(text).map_err(|m| Error::format(path, m))?
    else {
        return Ok(None);
    };
    checked_scale(scale, offset, "GDAL_METADATA", path).map(Some)
}

/// A band's scale and offset, refused where the scale is 0 or either is not finite.
fn checked_scale(scale: f64, offset: f64, source: &str, path: &Path) -> Result<(f64, f64)> {
    if !(scale.is_finite() && scale != 0.0 && offset.is_finite()) {
        return Err(Error::format(
            path,
            format!(
                "{source} gives the band a scale of {scale} and an offset of {offset}: heights need a finite, non-zero scale and a finite offset (set them with `gdal_edit.py -scale S -offset O`)"
            ),
        ));
    }
    Ok((scale, offset))
}

fn read_geokeys<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<GeoKeys>> {
    let Some(dir) = dec
        .find_tag(Tag::GeoKeyDirectoryTag)
        .map_err(|e| tiff_err(path, e))?
    else {
        return Ok(None);
    };
    let directory: Vec<u16> = dir.into_u16_vec().map_err(|e| tiff_err(path, e))?;
    let doubles = match dec
        .find_tag(Tag::GeoDoubleParamsTag)
        .map_err(|e| tiff_err(path, e))?
    {
        Some(v) => v.into_f64_vec().map_err(|e| tiff_err(path, e))?,
        None => Vec::new(),
    };
    let ascii = match dec
        .find_tag(Tag::GeoAsciiParamsTag)
        .map_err(|e| tiff_err(path, e))?
    {
        Some(v) => v.into_string().map_err(|e| tiff_err(path, e))?,
        None => String::new(),
    };
    Ok(Some(GeoKeys {
        directory,
        doubles,
        ascii,
    }))
}

fn read_transform<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
    pixel_is_point: bool,
) -> Result<Option<GeoTransform>> {
    let f64s = |dec: &mut Decoder<R>, tag: Tag| -> Result<Option<Vec<f64>>> {
        match dec.find_tag(tag).map_err(|e| tiff_err(path, e))? {
            Some(v) => Ok(Some(v.into_f64_vec().map_err(|e| tiff_err(path, e))?)),
            None => Ok(None),
        }
    };
    let (mut x0, mut y0, dx, dy) = if let Some(m) = f64s(dec, Tag::ModelTransformationTag)? {
        if m.len() < 8 {
            return Err(Error::format(
                path,
                "ModelTransformationTag has fewer than 8 values",
            ));
        }
        if m[1] != 0.0 || m[4] != 0.0 {
            return Err(Error::format(
                path,
                "the geotransform is rotated or sheared; lavascape needs a north-up grid (warp it with `gdalwarp`)",
            ));
        }
        (m[3], m[7], m[0], -m[5])
    } else {
        let (Some(scale), Some(tie)) = (
            f64s(dec, Tag::ModelPixelScaleTag)?,
            f64s(dec, Tag::ModelTiepointTag)?,
        ) else {
            return Ok(None);
        };
        if scale.len() < 2 || tie.len() < 6 {
            return Err(Error::format(
                path,
                "ModelPixelScale or ModelTiepoint has too few values",
            ));
        }
        if tie.len() > 6 {
            return Err(Error::format(
                path,
                "the file has several tie points (a warped grid); lavascape needs a north-up grid (warp it with `gdalwarp`)",
            ));
        }
        let (dx, dy) = (scale[0], scale[1]);
        (tie[3] - tie[0] * dx, tie[4] + tie[1] * dy, dx, dy)
    };
    if !(dx > 0.0 && dy > 0.0) {
        // In GDAL's terms (gdalinfo's "Pixel Size"), a north-up grid's is (+w, -h).
        let how = if !(dx.is_finite() && dy.is_finite()) || dx == 0.0 || dy == 0.0 {
            "is zero or not a number"
        } else if dy < 0.0 && dx < 0.0 {
            "has its rows running south to north and its columns west from east"
        } else if dy < 0.0 {
            "has its rows running south to north (south-up)"
        } else {
            "has its columns running from east to west"
        };
        return Err(Error::format(
            path,
            format!(
                "the grid (GDAL's pixel size ({dx}, {})) {how}; lavascape needs a north-up grid: `gdalwarp in.tif out.tif` writes one",
                -dy
            ),
        ));
    }
    if pixel_is_point {
        // The tie point names a pixel centre: move it to the outer corner.
        x0 -= dx / 2.0;
        y0 += dy / 2.0;
    }
    GeoTransform::new(x0, y0, dx, dy)
        .map(Some)
        .map_err(|e| Error::format(path, e.to_string()))
}

fn read_nodata<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<f64>> {
    let Some(v) = dec
        .find_tag(Tag::GdalNodata)
        .map_err(|e| tiff_err(path, e))?
    else {
        return Ok(None);
    };
    let text = v.into_string().map_err(|e| tiff_err(path, e))?;
    let t = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
    if t.eq_ignore_ascii_case("nan") {
        return Ok(Some(f64::NAN));
    }
    t.parse::<f64>()
        .map(Some)
        .map_err(|_| Error::format(path, format!("GDAL_NODATA tag '{t}' is not a number")))
}
