//! GeoTIFF writer: Float32, DEFLATE with the floating-point predictor, with GeoKeys,
//! geotransform and GDAL_NODATA.

use std::path::Path;

use std::io::Write;

use flate2::Compression;
use flate2::write::ZlibEncoder;
use rayon::prelude::*;
use tiff::encoder::{DirectoryEncoder, TiffEncoder, TiffKind};
use tiff::tags::{
    CompressionMethod, PhotometricInterpretation, PlanarConfiguration, Predictor, SampleFormat, Tag,
};

use crate::dem::{WriteReport, atomic};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// Above this many bytes of pixel data, the file is written as BigTIFF.
const BIGTIFF_BYTES: u64 = 3_900_000_000;

/// Writes `dem` as a Float32 DEFLATE GeoTIFF with the floating-point predictor (GDAL's
/// `PREDICTOR=3`: each row's bytes split by significance and differenced, which takes a DEM's
/// files to about a third of plain DEFLATE's), its strips compressed in parallel. Nodata
/// cells get the DEM's nodata value (NaN when it has none; another where a valid cell holds
/// it, [`Heightfield::nodata_to_write`]), also written in the GDAL_NODATA tag.
pub fn write(dem: &Heightfield, path: &Path) -> Result<WriteReport> {
    let big = (dem.cols() * dem.rows()) as u64 * 4 > BIGTIFF_BYTES;
    write_strips(dem, path, STRIP_BYTES, big)
}

/// [`write()`] as a BigTIFF whatever the DEM's size: the layout [`write()`] picks for more than
/// 3.9 GB of heights (64-bit offsets), for a DEM of any size (tests read it with GDAL).
pub fn write_bigtiff(dem: &Heightfield, path: &Path) -> Result<WriteReport> {
    write_strips(dem, path, STRIP_BYTES, true)
}

/// [`write()`] with strips of about `strip_bytes` uncompressed bytes (at least a row), as a
/// BigTIFF where `big`.
fn write_strips(
    dem: &Heightfield,
    path: &Path,
    strip_bytes: usize,
    big: bool,
) -> Result<WriteReport> {
    let nodata = dem.nodata_to_write(true);
    let strips = Strips::of(dem, nodata.map(|v| v as f32), strip_bytes);
    atomic::write_atomic(path, |w| {
        let tiff_err =
            |e: tiff::TiffError| Error::format(path, format!("could not encode the GeoTIFF: {e}"));
        if big {
            let mut enc = TiffEncoder::new_big(w).map_err(tiff_err)?;
            let dir = enc.image_directory().map_err(tiff_err)?;
            encode(dir, dem, &strips, nodata, Ok).map_err(tiff_err)
        } else {
            let mut enc = TiffEncoder::new(w).map_err(tiff_err)?;
            let dir = enc.image_directory().map_err(tiff_err)?;
            encode(dir, dem, &strips, nodata, |o| {
                u32::try_from(o).map_err(|_| tiff::TiffError::IntSizeError)
            })
            .map_err(tiff_err)
        }
    })?;
    Ok(WriteReport {
        files: vec![path.to_path_buf()],
        ..Default::default()
    })
}

/// Uncompressed bytes per strip: about what the tiff crate and GDAL use (a megabyte), so
/// that a reader holds a strip at a time and a large DEM's strips compress on every core.
const STRIP_BYTES: usize = 1 << 20;

/// Strips compressed at a time (in parallel): at most this many megabytes are held
/// compressed before they are written.
const STRIPS_PER_BATCH: usize = 64;

/// A DEM's rows in strips, compressed batch by batch as the file is written.
struct Strips<'a> {
    dem: &'a Heightfield,
    nodata: Option<f32>,
    rows_per_strip: usize,
    level: Compression,
}

impl<'a> Strips<'a> {
    fn of(dem: &'a Heightfield, nodata: Option<f32>, strip_bytes: usize) -> Self {
        Strips {
            dem,
            nodata,
            rows_per_strip: (strip_bytes / (4 * dem.cols())).clamp(1, dem.rows()),
            level: deflate_level(dem.cols() * dem.rows()),
        }
    }

    fn count(&self) -> usize {
        self.dem.rows().div_ceil(self.rows_per_strip)
    }

    /// Strip `k`: its rows through the floating-point predictor, then zlib (TIFF's DEFLATE).
    fn compressed(&self, k: usize) -> std::io::Result<Vec<u8>> {
        let cols = self.dem.cols();
        let first = k * self.rows_per_strip;
        let last = (first + self.rows_per_strip).min(self.dem.rows());
        let mut raw = vec![0u8; (last - first) * cols * 4];
        for (row, out) in (first..last).zip(raw.chunks_exact_mut(cols * 4)) {
            let values = &self.dem.values()[row * cols..(row + 1) * cols];
            predict_row(values, self.nodata, out);
        }
        let mut z = ZlibEncoder::new(Vec::with_capacity(raw.len() / 3), self.level);
        z.write_all(&raw)?;
        z.finish()
    }
}

/// TIFF's floating-point predictor (Predictor = 3, TIFF Technical Note 3, as libtiff's
/// `fpDiff` does it) on one row of `values`, written to `out` (4 bytes a value): the values'
/// bytes regrouped most significant first (the row's top bytes, then the next ones...), then
/// each byte less the one before it. NaN becomes `nodata` where one is given.
fn predict_row(values: &[f32], nodata: Option<f32>, out: &mut [u8]) {
    let n = values.len();
    for (k, &v) in values.iter().enumerate() {
        let v = match nodata {
            Some(nd) if v.is_nan() => nd,
            _ => v,
        };
        let b = v.to_be_bytes();
        out[k] = b[0];
        out[n + k] = b[1];
        out[2 * n + k] = b[2];
        out[3 * n + k] = b[3];
    }
    for i in (1..out.len()).rev() {
        out[i] = out[i].wrapping_sub(out[i - 1]);
    }
}

/// Writes the strips and the image's tags into `d`; `offset` is a file offset as the
/// kind's StripOffsets and StripByteCounts hold it (u32 in a TIFF, u64 in a BigTIFF).
fn encode<W, K, O>(
    mut d: DirectoryEncoder<'_, W, K>,
    dem: &Heightfield,
    strips: &Strips,
    nodata: Option<f64>,
    offset: impl Fn(u64) -> tiff::TiffResult<O>,
) -> tiff::TiffResult<()>
where
    W: std::io::Write + std::io::Seek,
    K: TiffKind,
    [O]: tiff::encoder::TiffValue,
{
    let (mut offsets, mut counts) = (Vec::new(), Vec::new());
    let all: Vec<usize> = (0..strips.count()).collect();
    for batch in all.chunks(STRIPS_PER_BATCH) {
        let done = batch
            .par_iter()
            .map(|&k| strips.compressed(k))
            .collect::<std::io::Result<Vec<Vec<u8>>>>()?;
        for s in &done {
            offsets.push(offset(d.write_data(&s[..])?)?);
            counts.push(offset(s.len() as u64)?);
        }
    }
    let u32_of = |n: usize| u32::try_from(n).map_err(|_| tiff::TiffError::IntSizeError);
    d.write_tag(Tag::ImageWidth, u32_of(dem.cols())?)?;
    d.write_tag(Tag::ImageLength, u32_of(dem.rows())?)?;
    d.write_tag(Tag::BitsPerSample, 32u16)?;
    d.write_tag(Tag::Compression, CompressionMethod::Deflate.to_u16())?;
    d.write_tag(
        Tag::PhotometricInterpretation,
        PhotometricInterpretation::BlackIsZero.to_u16(),
    )?;
    d.write_tag(Tag::StripOffsets, &offsets[..])?;
    d.write_tag(Tag::SamplesPerPixel, 1u16)?;
    d.write_tag(Tag::RowsPerStrip, u32_of(strips.rows_per_strip)?)?;
    d.write_tag(Tag::StripByteCounts, &counts[..])?;
    d.write_tag(
        Tag::PlanarConfiguration,
        PlanarConfiguration::Chunky.to_u16(),
    )?;
    d.write_tag(Tag::Predictor, Predictor::FloatingPoint.to_u16())?;
    d.write_tag(Tag::SampleFormat, SampleFormat::IEEEFP.to_u16())?;
    let t = dem.transform;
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
    d.finish()
}

/// Nodes above which a GeoTIFF is DEFLATE-encoded at the fast level.
const FAST_DEFLATE_ABOVE: usize = 4096 * 4096;

/// DEFLATE's level for a raster of `nodes`: 6 (zlib's default, GDAL's too) up to
/// [`FAST_DEFLATE_ABOVE`], 1 above: the paper cone at 10,000 x 10,000 nodes in 73 MB
/// where level 3 gave 58 MB and level 6 57.9 MB, about 1 and 2 s longer on two threads
/// (`lavascape convert`, docs/performance.md, "A large DEM").
fn deflate_level(nodes: usize) -> Compression {
    if nodes > FAST_DEFLATE_ABOVE {
        Compression::new(1)
    } else {
        Compression::new(6)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::ReadOptions;
    use crate::terrain::{Crs, GeoTransform};

    /// libtiff's `fpDiff`, byte by byte as written there: the reference the row is checked
    /// against.
    fn fp_diff_reference(values: &[f32]) -> Vec<u8> {
        let n = values.len();
        let tmp: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
        let mut cp = vec![0u8; 4 * n];
        for count in 0..n {
            for byte in 0..4 {
                cp[(4 - byte - 1) * n + count] = tmp[4 * count + byte];
            }
        }
        for i in (1..4 * n).rev() {
            cp[i] = cp[i].wrapping_sub(cp[i - 1]);
        }
        cp
    }

    #[test]
    #[cfg(target_endian = "little")]
    fn a_row_is_predicted_as_libtiff_does_it() {
        let row = [1.5f32, -2.25, 1234.5678, 0.0, f32::MAX, 1e-30, 7.0];
        let mut out = vec![0u8; 4 * row.len()];
        predict_row(&row, None, &mut out);
        assert_eq!(out, fp_diff_reference(&row));
        // NaN becomes the nodata value before the prediction.
        let with_nan = [3.0f32, f32::NAN, 4.0];
        predict_row(&with_nan, Some(-9999.0), &mut out[..12]);
        assert_eq!(&out[..12], &fp_diff_reference(&[3.0, -9999.0, 4.0])[..]);
    }

    #[test]
    fn strips_of_any_height_read_back_bit_for_bit() {
        let (cols, rows) = (37usize, 23usize);
        let mut z: Vec<f32> = (0..cols * rows)
            .map(|k| ((k as f32) * 0.37).sin() * 100.0 + 1000.0)
            .collect();
        z[5] = f32::NAN;
        z[cols * rows - 1] = f32::NAN;
        let t = GeoTransform::new(500.0, 4000.0, 2.0, 2.0).expect("t");
        let dir = tempfile::tempdir().expect("tempdir");
        for nodata in [Some(-9999.0), None] {
            let dem = Heightfield::new(rows, cols, z.clone(), t, Crs::local_metres("t"), nodata)
                .expect("dem");
            // One row a strip, five (the last strip three), and the whole grid in one.
            for strip_bytes in [1, 5 * cols * 4, 1 << 20] {
                let path = dir.path().join("s.tif");
                write_strips(&dem, &path, strip_bytes, strip_bytes == 1).expect("write");
                let file = std::fs::File::open(&path).expect("open");
                let (back, _) = super::super::read::read_from(&path, file, &ReadOptions::default())
                    .expect("read");
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(back.values()), bits(dem.values()), "{strip_bytes}");
                assert_eq!(back.transform, dem.transform);
            }
        }
    }
}
