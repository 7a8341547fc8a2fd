//! DEM input/output over the real files in ../shared/terrains, checked with GDAL itself.

mod common;

use std::path::Path;

use common::{convert, gdal_translate, gdalinfo, have_gdal, lavascape, s, stats, terrains};
use lavascape::dem::{ReadOptions, Remedy, read_dem};
use serde_json::Value;

fn epsg_of(info: &Value) -> Option<u64> {
    // The top-level ID of the WKT2 string is its last ID["EPSG",n].
    let wkt = info["coordinateSystem"]["wkt"].as_str()?;
    let at = wkt.rfind("ID[\"EPSG\",")? + 10;
    wkt[at..].split(']').next()?.parse().ok()
}

fn gt(info: &Value) -> Vec<f64> {
    info["geoTransform"]
        .as_array()
        .expect("geoTransform")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect()
}

#[test]
fn st_helens_round_trips_through_geotiff_and_ascii_as_gdal_sees_it() {
    let (Some(t), true) = (terrains(), have_gdal()) else {
        return;
    };
    let src = t.join("st-helens-dome/msh_2.tif");
    let dir = tempfile::tempdir().expect("tempdir");
    let tif = dir.path().join("a.tif");
    let asc = dir.path().join("a.asc");
    let back = dir.path().join("back.tif");
    convert(&["convert", s(&src), s(&tif)]);
    convert(&["convert", s(&src), s(&asc)]);
    convert(&["convert", s(&asc), s(&back)]);
    let want = gdalinfo(&src);
    assert_eq!(epsg_of(&want), Some(26910));
    for out in [&tif, &asc, &back] {
        let got = gdalinfo(out);
        assert_eq!(epsg_of(&got), Some(26910), "{}", out.display());
        assert_eq!(gt(&got), gt(&want), "{}", out.display());
        assert_eq!(
            got["bands"][0]["noDataValue"],
            want["bands"][0]["noDataValue"]
        );
        let (a, b) = (stats(&got), stats(&want));
        assert!(
            (a.0 - b.0).abs() < 1e-3 && (a.1 - b.1).abs() < 1e-3 && (a.2 - b.2).abs() < 1e-3,
            "{}: {a:?} vs {b:?}",
            out.display()
        );
    }
    // The GeoTIFF written by lavascape is DEFLATE Float32, as documented.
    let got = gdalinfo(&tif);
    assert_eq!(got["metadata"]["IMAGE_STRUCTURE"]["COMPRESSION"], "DEFLATE");
    assert_eq!(got["bands"][0]["type"], "Float32");
}

#[test]
fn piton_ascii_to_geotiff_lands_where_the_header_says() {
    let (Some(t), true) = (terrains(), have_gdal()) else {
        return;
    };
    let src = t.join("piton-de-la-fournaise/srtm_48_17_utm.asc");
    let dir = tempfile::tempdir().expect("tempdir");
    let tif = dir.path().join("piton.tif");
    convert(&["convert", s(&src), s(&tif), "--epsg", "32740"]);
    let got = gdalinfo(&tif);
    assert_eq!(epsg_of(&got), Some(32740));
    let cell = 89.043130141073;
    let want = [
        336_837.017_719_028_5,
        cell,
        0.0,
        7_633_807.851_194_767 + 456.0 * cell,
        0.0,
        -cell,
    ];
    for (g, w) in gt(&got).iter().zip(want) {
        assert!((g - w).abs() < 1e-6, "{g} vs {w}");
    }
    assert_eq!(got["bands"][0]["noDataValue"].as_f64(), Some(-32768.0));
    // Same values as GDAL reads from the ASCII grid itself.
    let (a, b) = (stats(&got), stats(&gdalinfo(&src)));
    assert!(
        (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9 && (a.2 - b.2).abs() < 1e-6,
        "{a:?} {b:?}"
    );
}

#[test]
fn marcath_without_geotags_loads_with_warnings_and_raw_heights() {
    let Some(t) = terrains() else { return };
    let p = t.join("marcath/topography.tif");
    let d = read_dem(&p, &ReadOptions::default()).expect("loads");
    let all: Vec<String> = d.warnings.iter().map(|w| w.with_flags()).collect();
    let all = all.join(" | ");
    assert!(all.contains("no georeferencing"), "{all}");
    assert!(all.contains("give --cell-size and --origin"), "{all}");
    assert!(all.contains("MINISWHITE"), "{all}");
    assert!(all.contains("no CRS"), "{all}");
    assert_eq!((d.dem.cols(), d.dem.rows()), (160, 91));
    // Heights are the stored values (GDAL: Computed Min/Max=1761.000,2050.000), not inverted.
    assert_eq!(d.dem.min_max(), Some((1761.0, 2050.0)));
    assert_eq!(d.dem.transform.cell_width, 1.0);
    // A user-given cell size is used, and the warning says it was not in the file.
    let o = ReadOptions {
        cell_size: Some(lavascape::dem::CellSize::square(30.0)),
        ..Default::default()
    };
    let d = read_dem(&p, &o).expect("loads");
    assert_eq!(d.dem.transform.cell_width, 30.0);
    assert_eq!(d.dem.transform.origin_y, 91.0 * 30.0);
}

#[test]
fn fuji_png_heights_follow_the_given_scale() {
    let Some(t) = terrains() else { return };
    let p = t.join("fuji/fuji_scoped.png");
    let d = read_dem(&p, &ReadOptions::default()).expect("loads");
    let vertical = d
        .warnings
        .iter()
        .find(|w| w.text.contains("no vertical scale"))
        .unwrap_or_else(|| panic!("{:?}", d.warnings));
    assert_eq!(vertical.remedy, Some(Remedy::VerticalScale));
    assert!(
        vertical
            .with_flags()
            .ends_with("give --z-scale and --z-offset to set it")
    );
    assert!(
        vertical
            .with_scene_keys()
            .ends_with("set z_scale and z_offset under [terrain] in the scene")
    );
    assert_eq!(
        d.dem.min_max(),
        Some((1025.0, 65535.0)),
        "raw 16-bit levels"
    );
    let scale = (3776.0 + 7.8) / 65535.0;
    let o = ReadOptions {
        z_scale: Some(scale),
        z_offset: Some(-7.8),
        cell_size: Some(lavascape::dem::CellSize::square(30.0)),
        ..Default::default()
    };
    let d = read_dem(&p, &o).expect("loads");
    let (lo, hi) = d.dem.min_max().expect("has data");
    assert!((hi - 3776.0).abs() < 1e-3, "summit {hi}");
    assert!((lo - (-7.8 + 1025.0 * scale)).abs() < 1e-3, "lowest {lo}");
    assert!(
        d.warnings
            .iter()
            .all(|w| w.remedy != Some(Remedy::VerticalScale)),
        "{:?}",
        d.warnings
    );
    // A scale is a PNG's: a GeoTIFF holds metres, and saying otherwise is an error.
    let e = read_dem(&t.join("st-helens-dome/msh_2.tif"), &o).expect_err("not a PNG");
    assert!(e.to_string().contains("PNG heightmaps only"), "{e}");
    // A scale of 0 (every height the offset) and one past f32's range (every height
    // infinite) are refused; a negative one (heights upside down) is the user's to give.
    for (z_scale, wanted) in [
        (0.0, "z scale 0 makes every height the offset (-7.8 m)"),
        (1e300, "give heights up to 6.554e304 m"),
    ] {
        let bad = ReadOptions {
            z_scale: Some(z_scale),
            ..o.clone()
        };
        let e = read_dem(&p, &bad).expect_err("refused").to_string();
        assert!(e.contains(wanted), "{e}");
    }
    let upside_down = ReadOptions {
        z_scale: Some(-scale),
        ..o.clone()
    };
    assert!(read_dem(&p, &upside_down).is_ok());
}

/// A scene's `[terrain]` keys tell the reader what the flags of `convert` do: the Fuji
/// heightmap read through a scene is the same grid, heights and corner as through the flags.
#[test]
fn a_scenes_terrain_keys_read_a_heightmap_as_the_flags_do() {
    let Some(t) = terrains() else { return };
    let p = t.join("fuji/fuji_scoped.png");
    let scale = (3776.0 + 7.8) / 65535.0;
    let by_flags = read_dem(
        &p,
        &ReadOptions {
            z_scale: Some(scale),
            z_offset: Some(-7.8),
            cell_size: Some(lavascape::dem::CellSize::square(120.0)),
            origin: Some((500_000.0, 3_900_000.0)),
            epsg: Some(32654),
            max_cells: None,
        },
    )
    .expect("loads")
    .dem;
    let text = format!(
        "[terrain]\ndem = {:?}\ncell_size = 120.0\norigin = [500000.0, 3900000.0]\nepsg = 32654\n\
         z_scale = {scale:?}\nz_offset = -7.8\n[[eruption]]\nvent = [524000.0, 3924000.0]\n\
         particles_per_burst = 5\nburst_interval_steps = 100\nsteps = 100\n",
        p.display().to_string()
    );
    let scene = lavascape::campaign::Scene::from_toml(&text, Path::new(".")).expect("scene");
    let by_scene = lavascape::campaign::run::load_terrain(&scene).expect("loads");
    assert_eq!(by_scene.values(), by_flags.values());
    assert_eq!(by_scene.transform, by_flags.transform);
    assert_eq!(by_scene.crs.epsg, Some(32654));
    assert_eq!(by_scene.transform.origin_y, 3_900_000.0 + 400.0 * 120.0);
    let (lo, hi) = by_scene.min_max().expect("has data");
    assert!((hi - 3776.0).abs() < 1e-3 && lo > 0.0, "{lo} .. {hi}");
}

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
    let mut files = Vec::new();
    for (name, written_right) in [
        ("le_p1", true),
        ("le_p3", true),
        ("be_p1", true),
        ("be_p3", true),
    ] {
        files.push((dir.path().join(format!("tf_{name}.tif")), written_right));
    }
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
    for (name, args) in variants {
        let p = dir.path().join(format!("{name}.tif"));
        gdal_translate(args, &src, &p);
        let d = read_dem(&p, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .dem;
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
        let p = dir.path().join(format!("{name}.tif"));
        gdal_translate(args, &src, &p);
        let d = read_dem(&p, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .dem;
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

#[test]
fn png_and_ascii_outputs_round_trip_through_lavascape() {
    let Some(t) = terrains() else { return };
    let src = t.join("kilauea/topo.asc");
    let orig = read_dem(
        &src,
        &ReadOptions {
            epsg: Some(32604),
            ..Default::default()
        },
    )
    .expect("loads")
    .dem;
    let dir = tempfile::tempdir().expect("tempdir");
    let png = dir.path().join("k.png");
    let asc = dir.path().join("k.asc");
    convert(&["convert", s(&src), s(&png), "--epsg", "32604"]);
    convert(&["convert", s(&src), s(&asc), "--epsg", "32604"]);
    let p = read_dem(&png, &ReadOptions::default()).expect("png loads");
    assert!(
        p.warnings.is_empty(),
        "sidecar and world file give everything: {:?}",
        p.warnings
    );
    assert_eq!(p.dem.transform, orig.transform);
    assert_eq!(p.dem.crs.epsg, Some(32604));
    let (lo, hi) = orig.min_max().expect("data");
    let step = (hi - lo) / 65535.0;
    for (a, b) in p.dem.values().iter().zip(orig.values()) {
        assert!(
            ((a - b) as f64).abs() <= step,
            "16-bit quantisation: {a} vs {b}"
        );
    }
    let a = read_dem(&asc, &ReadOptions::default())
        .expect("asc loads")
        .dem;
    assert_eq!(a.values(), orig.values(), "ASCII keeps every f32 exactly");
    assert_eq!(a.crs.epsg, Some(32604), "from the .prj lavascape wrote");
}

/// A CRS known only by GeoTIFF keys without an EPSG code (a user-defined transverse
/// Mercator, as GDAL writes it) cannot reach a PNG's sidecar or an ASCII grid's `.prj`:
/// both writers say so instead of dropping it silently (the ASCII one did).
#[test]
fn a_crs_the_writers_cannot_carry_is_reported() {
    if !have_gdal() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let tm = dir.path().join("tm.tif");
    let plane = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/plane.tif");
    gdal_translate(
        &[
            "-a_srs",
            "+proj=tmerc +lat_0=0 +lon_0=10 +k=1 +x_0=0 +y_0=0 +ellps=GRS80 +units=m",
        ],
        &plane,
        &tm,
    );
    let crs = read_dem(&tm, &ReadOptions::default())
        .expect("reads")
        .dem
        .crs;
    assert!(
        crs.epsg.is_none() && crs.geokeys.is_some() && crs.wkt.is_none(),
        "{crs:?}"
    );
    for (out, says) in [
        ("tm.png", "the PNG carries no CRS"),
        ("tm.asc", "no WKT lavascape can write"),
    ] {
        let o = lavascape(&["convert", s(&tm), s(&dir.path().join(out))]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success() && err.contains(says), "{out}: {err}");
    }
    assert!(!dir.path().join("tm.prj").exists());
}

/// A cell size or corner given for a file that carries its own georeferencing (GeoTIFF
/// tags, an ASCII header, a PNG's world file) is ignored, and the reader says so.
#[test]
fn a_files_own_georeferencing_wins_over_a_given_cell_size() {
    let Some(t) = terrains() else { return };
    let given = ReadOptions {
        cell_size: Some(lavascape::dem::CellSize::square(5.0)),
        origin: Some((0.0, 0.0)),
        ..Default::default()
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let tif = t.join("st-helens-dome/msh_2.tif");
    let png = dir.path().join("msh.png");
    lavascape::dem::write_dem(&read_dem(&tif, &Default::default()).expect("tif").dem, &png)
        .expect("png with a world file");
    for p in [tif, t.join("kilauea/topo.asc"), png] {
        let plain = read_dem(&p, &Default::default()).expect("loads");
        let d = read_dem(&p, &given).expect("loads");
        assert_eq!(d.dem.transform, plain.dem.transform, "{}", p.display());
        let ignored = d.warnings.iter().filter(|w| w.text.contains("ignored"));
        assert_eq!(ignored.count(), 1, "{}: {:?}", p.display(), d.warnings);
        assert!(plain.warnings.iter().all(|w| !w.text.contains("ignored")));
    }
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
