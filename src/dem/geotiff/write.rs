//! GeoTIFF writer: Float32, DEFLATE, with GeoKeys, geotransform and GDAL_NODATA.

use std::path::Path;

use tiff::encoder::{Compression, DeflateLevel, TiffEncoder, TiffKind, colortype};
use tiff::tags::Tag;

use crate::dem::{WriteReport, atomic};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// Above this many bytes of pixel data, the file is written as BigTIFF.
const BIGTIFF_BYTES: u64 = 3_900_000_000;

/// Writes `dem` as a Float32 DEFLATE GeoTIFF. Nodata cells get the DEM's nodata value
/// (NaN when it has none; another where a valid cell holds it,
/// [`Heightfield::nodata_to_write`]), also written in the GDAL_NODATA tag.
pub fn write(dem: &Heightfield, path: &Path) -> Result<WriteReport> {
    let nodata = dem.nodata_to_write(true);
    let data: Vec<f32> = match nodata {
        Some(nd) => dem
            .values()
            .iter()
            .map(|&v| if v.is_nan() { nd as f32 } else { v })
            .collect(),
        None => dem.values().to_vec(),
    };
    let big = data.len() as u64 * 4 > BIGTIFF_BYTES;
    atomic::write_atomic(path, |w| {
        let tiff_err =
            |e: tiff::TiffError| Error::format(path, format!("could not encode the GeoTIFF: {e}"));
        if big {
            let enc = TiffEncoder::new_big(w).map_err(tiff_err)?;
            encode(enc, dem, &data, nodata).map_err(tiff_err)
        } else {
            let enc = TiffEncoder::new(w).map_err(tiff_err)?;
            encode(enc, dem, &data, nodata).map_err(tiff_err)
        }
    })?;
    Ok(WriteReport {
        files: vec![path.to_path_buf()],
        ..Default::default()
    })
}

fn encode<W: std::io::Write + std::io::Seek, K: TiffKind>(
    enc: TiffEncoder<W, K>,
    dem: &Heightfield,
    data: &[f32],
    nodata: Option<f64>,
) -> tiff::TiffResult<()> {
    let level = deflate_level(dem.cols() * dem.rows());
    let mut enc = enc.with_compression(Compression::Deflate(level));
    let mut img = enc.new_image::<colortype::Gray32Float>(dem.cols() as u32, dem.rows() as u32)?;
    let t = dem.transform;
    let d = img.encoder();
    d.write_tag(
        Tag::ModelPixelScaleTag,
        &[t.cell_width, t.cell_height, 0.0][..],
    )?;
    let point = dem
        .crs
        .geokeys
        .as_ref()
        .is_some_and(|k| k.is_pixel_is_point());
    let (tx, ty) = if point {
        (
            t.origin_x + t.cell_width / 2.0,
            t.origin_y - t.cell_height / 2.0,
        )
    } else {
        (t.origin_x, t.origin_y)
    };
    d.write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, tx, ty, 0.0][..])?;
    if let Some(keys) = &dem.crs.geokeys {
        d.write_tag(Tag::GeoKeyDirectoryTag, &keys.directory[..])?;
        if !keys.doubles.is_empty() {
            d.write_tag(Tag::GeoDoubleParamsTag, &keys.doubles[..])?;
        }
        if !keys.ascii.is_empty() {
            d.write_tag(Tag::GeoAsciiParamsTag, keys.ascii.as_str())?;
        }
    }
    if let Some(nd) = nodata {
        d.write_tag(Tag::GdalNodata, format_nodata(nd).as_str())?;
    }
    img.write_data(data)
}

/// Nodes above which a GeoTIFF is DEFLATE-encoded at the fast level: the tiff crate encodes
/// on one thread, and at the balanced level a 10,000 x 10,000 DEM took 10 s.
const FAST_DEFLATE_ABOVE: usize = 4096 * 4096;

/// DEFLATE's level for a raster of `nodes`: balanced (the smaller file) up to
/// [`FAST_DEFLATE_ABOVE`], fast above (a 10,000 x 10,000 DEM in 3-4 s instead of 11-13 s,
/// the file 10 % larger).
fn deflate_level(nodes: usize) -> DeflateLevel {
    if nodes > FAST_DEFLATE_ABOVE {
        DeflateLevel::Fast
    } else {
        DeflateLevel::Balanced
    }
}

/// The GDAL_NODATA text for a value: integers without a decimal point, NaN as `nan`.
pub fn format_nodata(v: f64) -> String {
    if v.is_nan() {
        "nan".to_string()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}
