//! GeoTIFF layouts other writers make (GDAL's striped, tiled, compressed, big-endian and
//! Float16 variants, tifffile's), read as GDAL reads them; and lavascape's own GeoTIFFs,
//! large ones included, read by GDAL value for value.

mod common;

use std::path::Path;

use common::{convert, gdal_translate, gdalinfo, gt, have_gdal, s, terrains};
use lavascape::dem::{ReadOptions, read_dem};

/// Float16 GeoTIFFs, little- and big-endian, with and without the floating-point
/// predictor, written by tifffile (an independent writer) and by GDAL (`-ot Float32 -co
/// NBITS=16`): lavascape reads every one as GDAL reads it. GDAL 3.6's own big-endian file with
/// the predictor holds each half with its bytes swapped (tifffile reads it as GDAL and
/// lavascape do: 43.16 m for a height of 1361.80), so only the others are checked against
/// the heights.
#[test]
fn float16_files_read_as_gdal_reads_them() {
    let (Some(t), true) = (terrains(), have_gdal()) else {
        return;
    };
    let has_tifffile = std::process::Command::new("python3")
        .args(["-c", "import tifffile, imagecodecs"])
        .status()
        .is_ok_and(|s| s.success());
    if !has_tifffile {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install tifffile and imagecodecs (.ci/run does)"
        );
        eprintln!("SKIPPED: python3 with tifffile and imagecodecs not found");
        return;
    }
    let src = t.join("st-helens-dome/msh_2.tif");
    let orig = read_dem(&src, &ReadOptions::default()).expect("loads").dem;
    let dir = tempfile::tempdir().expect("tempdir");
    // The heights as halves, from lavascape's own reading of the source.
    let raw = dir.path().join("heights.f32");
    let bytes: Vec<u8> = orig.values().iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&raw, bytes).expect("write");
    let script = format!(
        "import numpy as np, tifffile\n\
         z = np.fromfile({raw:?}, '<f4').reshape({rows}, {cols}).astype('f2')\n\
         for order, name in (('<', 'le'), ('>', 'be')):\n\
         \x20   for pred in (1, 3):\n\
         \x20       tifffile.imwrite({dir:?} + f'/tf_{{name}}_p{{pred}}.tif', z, byteorder=order,\n\
         \x20                        predictor=pred, compression='zlib', rowsperstrip=16)\n",
        raw = s(&raw),
        rows = orig.rows(),
        cols = orig.cols(),
        dir = s(dir.path()),
    );
    common::run_ok(std::process::Command::new("python3").args(["-c", &script]));
    // Each file, and whether its writer wrote the heights (every tifffile one does).
    let mut files: Vec<_> = ["le_p1", "le_p3", "be_p1", "be_p3"]
        .iter()
        .map(|name| (dir.path().join(format!("tf_{name}.tif")), true))
        .collect();
    for (endian, predictor) in [("LITTLE", "1"), ("LITTLE", "3"), ("BIG", "1"), ("BIG", "3")] {
        let p = dir.path().join(format!("gdal_{endian}_p{predictor}.tif"));
        let (e, pr) = (
            format!("ENDIANNESS={endian}"),
            format!("PREDICTOR={predictor}"),
        );
        let co = [
            "-ot",
            "Float32",
            "-co",
            "NBITS=16",
            "-co",
            &e,
            "-co",
            "COMPRESS=DEFLATE",
            "-co",
            &pr,
        ];
        gdal_translate(&co, &src, &p);
        files.push((p, !(endian == "BIG" && predictor == "3")));
    }
    for (p, written_right) in &files {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        // GDAL's reading, widened to plain Float32 (every half is a float).
        let widened = p.with_extension("f32.tif");
        gdal_translate(&["-ot", "Float32", "-co", "NBITS=32"], p, &widened);
        let by_gdal = read_dem(&widened, &ReadOptions::default())
            .expect("loads")
            .dem;
        let d = read_dem(p, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .dem;
        if name.starts_with("gdal") {
            assert_eq!(d.transform, orig.transform, "{name}: geotransform");
        }
        let differ = d
            .values()
            .iter()
            .zip(by_gdal.values())
            .filter(|(a, b)| a.to_bits() != b.to_bits() && !(a.is_nan() && b.is_nan()))
            .count();
        assert_eq!(differ, 0, "{name}: {differ} heights not GDAL's");
        if *written_right {
            // A half is within a unit of its 10-bit mantissa of the height (GDAL 3.6
            // truncates: 1361.796 to 1361; numpy rounds).
            for (a, b) in d.values().iter().zip(orig.values()) {
                assert!((a - b).abs() <= b.abs() / 1024.0, "{name}: {a} for {b}");
            }
        } else {
            let far = d
                .values()
                .iter()
                .zip(orig.values())
                .filter(|(a, b)| (*a - *b).abs() > 10.0)
                .count();
            eprintln!(
                "{name}: {far} of {} heights not the source's (GDAL's writer)",
                d.values().len()
            );
        }
    }
}

#[test]
fn gdal_written_variants_read_back_to_the_same_values() {
    let (Some(t), true) = (terrains(), have_gdal()) else {
        return;
    };
    let src = t.join("st-helens-dome/msh_2.tif");
    let orig = read_dem(&src, &ReadOptions::default()).expect("loads").dem;
    let dir = tempfile::tempdir().expect("tempdir");
    let variants: &[(&str, &[&str])] = &[
        (
            "tiled",
            &[
                "-co",
                "TILED=YES",
                "-co",
                "BLOCKXSIZE=64",
                "-co",
                "BLOCKYSIZE=32",
            ],
        ),
        (
            "deflate_p3",
            &["-co", "COMPRESS=DEFLATE", "-co", "PREDICTOR=3"],
        ),
        (
            "lzw_p2_float",
            &["-co", "COMPRESS=LZW", "-co", "PREDICTOR=2"],
        ),
        ("bigtiff", &["-co", "BIGTIFF=YES"]),
        ("cog", &["-of", "COG", "-co", "COMPRESS=DEFLATE"]),
        (
            "float64",
            &[
                "-ot",
                "Float64",
                "-co",
                "COMPRESS=DEFLATE",
                "-co",
                "PREDICTOR=3",
            ],
        ),
        ("point", &["-mo", "AREA_OR_POINT=Point"]),
        // Big-endian with the floating-point predictor: the tiff crate gives these samples'
        // bytes reversed; lavascape turns them back (until 2026-12-25 it read nonsense).
        (
            "big_endian_p3",
            &[
                "-co",
                "ENDIANNESS=BIG",
                "-co",
                "COMPRESS=DEFLATE",
                "-co",
                "PREDICTOR=3",
            ],
        ),
        (
            "big_endian_float64_p3_tiled",
            &[
                "-ot",
                "Float64",
                "-co",
                "ENDIANNESS=BIG",
                "-co",
                "PREDICTOR=3",
                "-co",
                "COMPRESS=ZSTD",
                "-co",
                "TILED=YES",
            ],
        ),
        (
            "zstd_p3_tiled",
            &[
                "-co",
                "COMPRESS=ZSTD",
                "-co",
                "PREDICTOR=3",
                "-co",
                "TILED=YES",
            ],
        ),
    ];
    // The source as GDAL writes it with `args`, read by lavascape.
    let translated = |name: &str, args: &[&str]| {
        let p = dir.path().join(format!("{name}.tif"));
        gdal_translate(args, &src, &p);
        read_dem(&p, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .dem
    };
    for (name, args) in variants {
        let d = translated(name, args);
        assert_eq!(d.values(), orig.values(), "{name}: values differ");
        assert_eq!(d.transform, orig.transform, "{name}: geotransform differs");
        assert_eq!(d.crs.epsg, Some(26910), "{name}");
    }
    // Integer types with predictor 2, PackBits and a nodata value: GDAL rounds, so compare
    // with the rounded original.
    let ints: &[(&str, &[&str])] = &[
        (
            "int16_lzw_p2",
            &["-ot", "Int16", "-co", "COMPRESS=LZW", "-co", "PREDICTOR=2"],
        ),
        (
            "uint16_packbits",
            &["-ot", "UInt16", "-co", "COMPRESS=PACKBITS"],
        ),
        (
            "int32_nodata",
            &[
                "-ot",
                "Int32",
                "-a_nodata",
                "-9999",
                "-co",
                "COMPRESS=DEFLATE",
                "-co",
                "PREDICTOR=2",
            ],
        ),
        ("uint32", &["-ot", "UInt32"]),
        (
            "int16_zstd_p2",
            &["-ot", "Int16", "-co", "COMPRESS=ZSTD", "-co", "PREDICTOR=2"],
        ),
    ];
    for (name, args) in ints {
        let d = translated(name, args);
        for (a, b) in d.values().iter().zip(orig.values()) {
            assert_eq!(*a, b.round(), "{name}");
        }
    }
    // A PixelIsPoint file keeps its raster type when lavascape writes it back.
    let point = dir.path().join("point.tif");
    let out = dir.path().join("point_out.tif");
    convert(&["convert", s(&point), s(&out)]);
    let info = gdalinfo(&out);
    assert_eq!(info["metadata"][""]["AREA_OR_POINT"], "Point");
    assert_eq!(gt(&info), gt(&gdalinfo(&src)));
}

/// A GeoTIFF of more than 4096 x 4096 nodes is DEFLATE-encoded at the fast level: larger,
/// and the same heights (read back here; GDAL, where installed, sees DEFLATE).
#[test]
fn a_large_geotiff_is_written_fast_and_reads_back_the_same() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (small, large) = (
        lavascape::terrain::synthetic::PaperCone::over(4096, 0.05)
            .build()
            .expect("dem"),
        lavascape::terrain::synthetic::PaperCone::over(4097, 0.05)
            .build()
            .expect("dem"),
    );
    let mut sizes = Vec::new();
    for (name, dem) in [("small.tif", &small), ("large.tif", &large)] {
        let path = dir.path().join(name);
        lavascape::dem::write_dem(dem, &path).expect("write");
        sizes.push(
            std::fs::metadata(&path).expect("size").len() as f64 / (dem.cols() * dem.rows()) as f64,
        );
        let back = read_dem(&path, &ReadOptions::default()).expect("read").dem;
        assert_eq!(back.values(), dem.values(), "{name}");
        assert_eq!(back.transform, dem.transform);
        if common::have_gdal() {
            let info = common::gdalinfo(&path);
            assert!(info.to_string().contains("DEFLATE"), "{name}: {info}");
        }
    }
    // Bytes per node: the fast level's file is the larger.
    assert!(sizes[1] > 1.02 * sizes[0], "bytes per node {sizes:?}");
}

/// GDAL reads every value of a GeoTIFF lavascape writes exactly (DEFLATE with the
/// floating-point predictor, in strips compressed in parallel), nodata included, and of the
/// BigTIFF it writes past 3.9 GB of heights; and
/// lavascape reads GeoTIFFs GDAL writes, striped or tiled, with and without the predictor,
/// the same whether their chunks are decoded on every core (from a file) or one after
/// another (from memory).
#[test]
fn gdal_reads_every_value_lavascape_writes_and_the_reverse() {
    if !have_gdal() {
        return;
    }
    let (cols, rows) = (1_100usize, 1_000usize);
    let mut z: Vec<f32> = (0..cols * rows)
        .map(|k| {
            let (c, r) = ((k % cols) as f32, (k / cols) as f32);
            1500.0 + 30.0 * (c * 0.013).sin() * (r * 0.021).cos() + 1e-3 * ((k * 7919) % 13) as f32
        })
        .collect();
    for k in [0, 17, 5_000, cols * rows / 2, cols * rows - 1] {
        z[k] = f32::NAN;
    }
    let t = lavascape::terrain::GeoTransform::new(400_000.0, 5_000_000.0, 0.5, 0.5).expect("t");
    let dem = lavascape::terrain::Heightfield::new(
        rows,
        cols,
        z,
        t,
        lavascape::terrain::Crs::local_metres("t"),
        Some(-9999.0),
    )
    .expect("dem");
    let dir = tempfile::tempdir().expect("tempdir");
    let ours = dir.path().join("ours.tif");
    lavascape::dem::write_dem(&dem, &ours).expect("write");
    let info = gdalinfo(&ours);
    assert_eq!(
        info["metadata"]["IMAGE_STRUCTURE"]["PREDICTOR"], "3",
        "{info}"
    );
    assert_eq!(info["bands"][0]["noDataValue"], -9999.0);
    // The BigTIFF layout a DEM of more than 3.9 GB gets, written for this one.
    let big = dir.path().join("big.tif");
    lavascape::dem::geotiff::write_bigtiff(&dem, &big).expect("write");
    assert_eq!(
        &std::fs::read(&big).expect("bytes")[..4],
        b"II+\0",
        "BigTIFF"
    );
    // GDAL's raw Float32 of the file against the DEM's values, nodata as -9999.
    let raw_of = |p: &Path| {
        let raw = dir.path().join("raw.bin");
        gdal_translate(&["-of", "ENVI"], p, &raw);
        let bytes = std::fs::read(&raw).expect("raw");
        bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect::<Vec<f32>>()
    };
    let want: Vec<u32> = dem
        .values()
        .iter()
        .map(|v| if v.is_nan() { -9999.0f32 } else { *v }.to_bits())
        .collect();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    assert_eq!(
        bits(&raw_of(&ours)),
        want,
        "GDAL's reading of lavascape's file"
    );
    assert_eq!(
        bits(&raw_of(&big)),
        want,
        "GDAL's reading of lavascape's BigTIFF"
    );
    let back = read_dem(&big, &ReadOptions::default()).expect("read").dem;
    assert_eq!(bits(back.values()), bits(dem.values()));
    assert_eq!(gt(&gdalinfo(&big)), gt(&info));
    for (name, args) in [
        (
            "tiled_p3.tif",
            vec![
                "-co",
                "TILED=YES",
                "-co",
                "COMPRESS=DEFLATE",
                "-co",
                "PREDICTOR=3",
            ],
        ),
        (
            "striped_p3.tif",
            vec!["-co", "COMPRESS=DEFLATE", "-co", "PREDICTOR=3"],
        ),
        (
            "tiled_lzw.tif",
            vec![
                "-co",
                "TILED=YES",
                "-co",
                "COMPRESS=LZW",
                "-co",
                "BLOCKXSIZE=128",
                "-co",
                "BLOCKYSIZE=64",
            ],
        ),
        ("plain.tif", vec![]),
        ("big_endian.tif", vec!["-co", "ENDIANNESS=BIG"]),
        (
            "big_endian_tiled_p3.tif",
            vec![
                "-co",
                "ENDIANNESS=BIG",
                "-co",
                "TILED=YES",
                "-co",
                "COMPRESS=DEFLATE",
                "-co",
                "PREDICTOR=3",
            ],
        ),
    ] {
        let p = dir.path().join(name);
        gdal_translate(&args, &ours, &p);
        let from_file = read_dem(&p, &ReadOptions::default()).expect("read").dem;
        let from_memory = lavascape::dem::geotiff::read_from(
            &p,
            std::io::Cursor::new(std::fs::read(&p).expect("bytes")),
            &ReadOptions::default(),
        )
        .expect("read")
        .0;
        assert_eq!(bits(from_file.values()), bits(dem.values()), "{name}");
        assert_eq!(bits(from_memory.values()), bits(dem.values()), "{name}");
        assert_eq!(from_file.transform, dem.transform, "{name}");
    }
}
