//! DEM input/output over the real files in ../shared/terrains, checked with GDAL itself.

mod common;

use std::path::Path;

use common::{gdal_translate, gdalinfo, have_gdal, lavascape, terrains};
use lavascape::dem::{ReadOptions, Remedy, read_dem};
use serde_json::Value;

fn epsg_of(info: &Value) -> Option<u64> {
    // The top-level ID of the WKT2 string is its last ID["EPSG",n].
    let wkt = info["coordinateSystem"]["wkt"].as_str()?;
    let at = wkt.rfind("ID[\"EPSG\",")? + 10;
    wkt[at..].split(']').next()?.parse().ok()
}

fn stats(info: &Value) -> (f64, f64, f64) {
    let b = &info["bands"][0];
    (
        b["minimum"].as_f64().expect("min"),
        b["maximum"].as_f64().expect("max"),
        b["mean"].as_f64().expect("mean"),
    )
}

fn gt(info: &Value) -> Vec<f64> {
    info["geoTransform"]
        .as_array()
        .expect("geoTransform")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect()
}

fn convert(args: &[&str]) {
    let out = lavascape(args);
    assert!(
        out.status.success(),
        "lavascape {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The project's own paper-cone GeoTIFF (the variants GDAL writes are made from it).
fn paper_cone() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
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

/// An integer DEM with GDAL's band scale and offset (heights in decimetres above 100 m, say)
/// reads as the heights they give, as `gdal_translate -unscale` (and QGIS) gives them: the
/// nodata cells found among the stored values, every other cell stored x scale + offset; the
/// warning says so. lavascape's own GeoTIFFs of it are in metres, without a scale.
#[test]
fn a_band_scale_and_offset_give_the_heights() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let scaled = dir.path().join("dm.tif");
    let args = [
        "-ot",
        "Int16",
        "-a_scale",
        "0.1",
        "-a_offset",
        "100",
        "-a_nodata",
        "0",
    ];
    gdal_translate(&args, &cone, &scaled);
    let unscaled = dir.path().join("m.tif");
    gdal_translate(&["-unscale", "-ot", "Float32"], &scaled, &unscaled);
    let ours = read_dem(&scaled, &ReadOptions::default()).expect("scaled");
    let gdal = read_dem(&unscaled, &ReadOptions::default())
        .expect("unscaled")
        .dem;
    let (a, b) = (ours.dem.values(), gdal.values());
    let nodata = a.iter().filter(|v| v.is_nan()).count();
    // The cone's flat base (0 m, stored 0) is nodata: thousands of cells, not scaled to 100.
    assert!(nodata > 10_000, "{nodata}");
    for (x, y) in a.iter().zip(b) {
        assert!(
            x == y || (x.is_nan() && y.is_nan()),
            "{x} against GDAL's {y}"
        );
    }
    let (lo, hi) = ours.dem.min_max().expect("heights");
    assert!(lo > 100.0 && hi <= 103.6 + 1e-4, "{lo}..{hi}");
    assert!(
        ours.warnings
            .iter()
            .any(|w| w.text.contains("stored values x 0.1 + 100")),
        "{:?}",
        ours.warnings
    );
    // Written back: metres, no scale or offset for another reader to apply twice.
    let out = dir.path().join("out.tif");
    convert(&["convert", s(&scaled), s(&out)]);
    let info = gdalinfo(&out);
    let band = &info["bands"][0];
    assert!(band.get("scale").is_none_or(|v| v == 1.0), "{band}");
    assert!(band.get("offset").is_none_or(|v| v == 0.0), "{band}");
    let back = read_dem(&out, &ReadOptions::default()).expect("back").dem;
    for (x, y) in back.values().iter().zip(a) {
        assert!(x == y || (x.is_nan() && y.is_nan()));
    }
    // A scale of 0 (every height the offset) and one that takes heights past f32 are refused.
    for (scale, says) in [
        ("0", "a finite, non-zero scale"),
        ("1e38", "past f32's range"),
    ] {
        let bad = dir.path().join(format!("scale_{scale}.tif"));
        gdal_translate(&["-a_scale", scale], &cone, &bad);
        let err = read_dem(&bad, &ReadOptions::default()).expect_err(scale);
        assert!(err.to_string().contains(says), "{err}");
    }
}

/// A south-up GeoTIFF (GDAL's pixel size (1, 1)) is refused in GDAL's terms, and the command
/// the message gives makes one that reads, with the same heights.
#[test]
fn a_south_up_geotiff_is_refused_with_a_remedy_that_works() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let south_up = dir.path().join("south_up.tif");
    gdal_translate(&["-a_ullr", "0", "0", "200", "200"], &cone, &south_up);
    let err = read_dem(&south_up, &ReadOptions::default()).expect_err("south-up");
    let text = err.to_string();
    assert!(
        text.contains("GDAL's pixel size (1, 1)") && text.contains("south-up"),
        "{text}"
    );
    assert!(text.contains("`gdalwarp in.tif out.tif`"), "{text}");
    let warped = dir.path().join("north_up.tif");
    common::run_ok(
        std::process::Command::new("gdalwarp")
            .arg("-q")
            .arg(&south_up)
            .arg(&warped)
            .env("GDAL_PAM_ENABLED", "NO"),
    );
    let d = read_dem(&warped, &ReadOptions::default())
        .expect("warped")
        .dem;
    let orig = read_dem(&cone, &ReadOptions::default()).expect("cone").dem;
    assert_eq!(d.min_max(), orig.min_max());
    assert_eq!((d.rows(), d.cols()), (orig.rows(), orig.cols()));
}

/// A GeoTIFF whose band says its heights are feet (`gdal_edit.py -units ft`) is refused as
/// a scene's terrain, in `info` too, with a command that converts it; the converted file
/// runs. A unit type lavascape does not know is read as metres with a warning.
#[test]
fn a_band_unit_in_feet_is_refused_with_a_conversion_that_works() {
    // Installed (gdal_edit.py --help exits with 2).
    let have = |tool: &str| {
        std::process::Command::new(tool)
            .arg("--help")
            .output()
            .is_ok()
    };
    if !(have_gdal() && have("gdal_edit.py") && have("gdal_calc.py")) {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let feet = dir.path().join("feet.tif");
    std::fs::copy(&cone, &feet).expect("copy");
    common::run_ok(
        std::process::Command::new("gdal_edit.py")
            .args(["-units", "ft"])
            .arg(&feet),
    );
    let scene = |dem: &Path| {
        let p = dem.with_extension("toml");
        std::fs::write(
            &p,
            format!(
                "[terrain]\ndem = {:?}\n[[eruption]]\nvent = [100.0, 100.0]\nparticles_per_burst = 5\nburst_interval_steps = 100\nsteps = 200\n",
                dem.to_str().expect("utf8")
            ),
        )
        .expect("scene");
        p
    };
    let o = lavascape(&[
        "run",
        s(&scene(&feet)),
        "--out",
        s(&dir.path().join("o1")),
        "-q",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the DEM's height unit is the foot (0.3048 m; its band's unit type is 'ft')"),
        "{err}"
    );
    let info = lavascape(&["info", s(&feet)]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        text.contains("refuses it") && text.contains("foot"),
        "{text}"
    );
    // The command the message gives.
    let metres = dir.path().join("metres.tif");
    common::run_suggested(&err, "`gdal_calc.py", &[("OUT.tif", &metres)], "--quiet");
    let o = lavascape(&[
        "run",
        s(&scene(&metres)),
        "--out",
        s(&dir.path().join("o2")),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = read_dem(&metres, &ReadOptions::default())
        .expect("metres")
        .dem;
    let (_, hi) = m.min_max().expect("heights");
    assert!((hi - 36.374 * 0.3048).abs() < 1e-3, "{hi}");
    // An unknown unit: read as metres, said.
    let odd = dir.path().join("odd.tif");
    std::fs::copy(&cone, &odd).expect("copy");
    common::run_ok(
        std::process::Command::new("gdal_edit.py")
            .args(["-units", "furlong"])
            .arg(&odd),
    );
    let r = read_dem(&odd, &ReadOptions::default()).expect("odd");
    assert!(
        r.warnings.iter().any(|w| w.text.contains("'furlong'")),
        "{:?}",
        r.warnings
    );
    assert!(r.dem.crs.vertical_unit().is_none());
}

/// A Mapbox Terrain-RGB tile (heights encoded in its colours) is refused as a PNG heightmap
/// with the `gdal_calc.py` command that decodes it, and that command gives the heights.
#[test]
fn a_terrain_rgb_tile_is_refused_with_a_decoding_that_works() {
    if std::process::Command::new("gdal_calc.py")
        .arg("--help")
        .output()
        .is_err()
    {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let tile = dir.path().join("tile.png");
    // Heights 1000 + (col + row) / 2 m, encoded as -10000 + (R 65536 + G 256 + B) / 10.
    let img = image::RgbImage::from_fn(32, 32, |c, r| {
        let v = ((1000.0 + 0.5 * f64::from(c + r) + 10000.0) / 0.1).round() as u32;
        image::Rgb([(v >> 16) as u8, (v >> 8) as u8, v as u8])
    });
    img.save(&tile).expect("png");
    let err = read_dem(&tile, &ReadOptions::default()).expect_err("colour");
    let text = err.to_string();
    let out = dir.path().join("decoded.tif");
    common::run_suggested(
        &text,
        "Mapbox Terrain-RGB with `",
        &[("IN.png", &tile), ("OUT.tif", &out)],
        "--quiet",
    );
    let dem = read_dem(&out, &ReadOptions::default())
        .expect("decoded")
        .dem;
    for r in 0..32 {
        for c in 0..32 {
            let want = 1000.0 + 0.5 * (c + r) as f64;
            let got = dem.get(c, r).expect("height");
            assert!((got - want).abs() < 1e-3, "({c}, {r}): {got} for {want}");
        }
    }
}

/// On a DEM whose nodata value is 0 (the cone's flat base, 0 m, made nodata), the thickness
/// and footprint rasters, where 0 means no lava, are written with another nodata value: GDAL
/// reads as many valid cells in them as in the DEM, 0 where no lava lies.
#[test]
fn rasters_that_hold_the_dems_nodata_value_as_data_get_another() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let dem = dir.path().join("nodata0.tif");
    gdal_translate(&["-a_nodata", "0"], &cone, &dem);
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[terrain]\ndem = \"nodata0.tif\"\n[[eruption]]\nvent = [100.0, 100.0]\n\
         particles_per_burst = 5\nburst_interval_steps = 100\nsteps = 300\n",
    )
    .expect("scene");
    let out = dir.path().join("out");
    let o = lavascape(&["run", s(&scene), "--out", s(&out), "-q"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let valid = |info: &Value| -> f64 {
        info["bands"][0]["metadata"][""]["STATISTICS_VALID_PERCENT"]
            .as_str()
            .and_then(|v| v.parse().ok())
            .expect("valid percent")
    };
    let dem_info = gdalinfo(&out.join("dem_final.tif"));
    assert_eq!(dem_info["bands"][0]["noDataValue"], 0.0);
    let want = valid(&dem_info);
    assert!(want > 50.0 && want < 70.0, "{want}");
    for raster in [
        "thickness.tif",
        "eruption_1/thickness.tif",
        "eruption_1/footprint.tif",
    ] {
        let info = gdalinfo(&out.join(raster));
        assert_eq!(valid(&info), want, "{raster}");
        assert_eq!(info["bands"][0]["noDataValue"], -9999.0, "{raster}");
        let (lo, hi, _) = stats(&info);
        assert_eq!(lo, 0.0, "{raster}: no lava is 0");
        assert!(hi > 0.0, "{raster}");
    }
}

/// A GeoTIFF with an internal nodata mask (GDAL's mask band, not a nodata value) is refused:
/// lavascape does not read the mask and would take its masked cells for heights. The
/// `gdalwarp` command the message gives writes those cells as nodata: as many valid cells
/// as GDAL counts in the masked file.
#[test]
fn an_internal_nodata_mask_is_refused_with_a_remedy_that_works() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let with_nodata = dir.path().join("nodata0.tif");
    gdal_translate(&["-a_nodata", "0"], &cone, &with_nodata);
    let masked = dir.path().join("masked.tif");
    common::run_ok(
        std::process::Command::new("gdal_translate")
            .args(["-q", "-b", "1", "-mask", "1", "-a_nodata", "none"])
            .args(["--config", "GDAL_TIFF_INTERNAL_MASK", "YES"])
            .arg(&with_nodata)
            .arg(&masked)
            .env("GDAL_PAM_ENABLED", "NO"),
    );
    // The cells GDAL's mask band keeps (255; 0 where masked).
    let mask = dir.path().join("mask.asc");
    gdal_translate(&["-of", "AAIGrid", "-b", "mask"], &masked, &mask);
    let kept = read_dem(&mask, &ReadOptions::default())
        .expect("mask")
        .dem
        .values()
        .iter()
        .filter(|&&v| v != 0.0)
        .count();
    assert!(kept > 20_000 && kept < 30_000, "{kept}");
    let err = read_dem(&masked, &ReadOptions::default()).expect_err("masked");
    let text = err.to_string();
    assert!(text.contains("internal nodata mask"), "{text}");
    let out = dir.path().join("unmasked.tif");
    common::run_suggested(&text, "`gdalwarp", &[("OUT.tif", &out)], "-q");
    let dem = read_dem(&out, &ReadOptions::default())
        .expect("unmasked")
        .dem;
    let valid = dem.values().iter().filter(|v| !v.is_nan()).count();
    assert_eq!(valid, kept);
    // A file without a mask, overviews and all (a COG), reads.
    let cog = dir.path().join("cog.tif");
    gdal_translate(&["-of", "COG"], &with_nodata, &cog);
    assert!(read_dem(&cog, &ReadOptions::default()).is_ok());
}

/// A PNG written by GDAL (`gdal_translate -of PNG`) keeps its geotransform and CRS in
/// `NAME.png.aux.xml`, its nodata value as PNG transparency and its scale and offset there
/// too: lavascape reads them as GDAL does, the same heights and nodata cells as GDAL's own
/// `-unscale` to GeoTIFF, and the placement and CRS of the DEM it came from.
#[test]
fn a_png_written_by_gdal_reads_with_its_aux_xml() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let png = dir.path().join("cone.png");
    let args = [
        "-of",
        "PNG",
        "-ot",
        "UInt16",
        "-scale",
        "0",
        "40",
        "0",
        "4000",
        "-a_scale",
        "0.01",
        "-a_nodata",
        "0",
    ];
    // GDAL_PAM_ENABLED must stay on here: the sidecar is the point.
    common::run_ok(
        std::process::Command::new("gdal_translate")
            .arg("-q")
            .args(args)
            .arg(&cone)
            .arg(&png),
    );
    assert!(dir.path().join("cone.png.aux.xml").is_file());
    let r = read_dem(&png, &ReadOptions::default()).expect("png");
    let orig = read_dem(&cone, &ReadOptions::default()).expect("cone").dem;
    assert_eq!(r.dem.transform, orig.transform);
    assert_eq!(r.dem.crs.local_name(), orig.crs.local_name());
    assert!(r.warnings.is_empty(), "nothing assumed: {:?}", r.warnings);
    let tif = dir.path().join("unscaled.tif");
    common::run_ok(
        std::process::Command::new("gdal_translate")
            .args(["-q", "-unscale", "-ot", "Float32"])
            .arg(&png)
            .arg(&tif),
    );
    let gdal = read_dem(&tif, &ReadOptions::default())
        .expect("unscaled")
        .dem;
    let nodata = gdal.nodata_count();
    assert!(nodata > 10_000, "{nodata}");
    assert_eq!(r.dem.nodata_count(), nodata);
    for (a, b) in r.dem.values().iter().zip(gdal.values()) {
        assert!(
            a == b || (a.is_nan() && b.is_nan()),
            "{a} against GDAL's {b}"
        );
    }
    // lavascape writing over that PNG (another DEM, elsewhere) drops GDAL's sidecar of the
    // old image, whose geotransform would place the new one.
    let moved = dir.path().join("moved.asc");
    std::fs::write(
        &moved,
        "ncols 2\nnrows 2\nxllcorner 1000\nyllcorner 2000\ncellsize 5\n1 2\n3 4\n",
    )
    .expect("asc");
    convert(&["convert", s(&moved), s(&png)]);
    assert!(!dir.path().join("cone.png.aux.xml").exists());
    let back = read_dem(&png, &ReadOptions::default())
        .expect("rewritten")
        .dem;
    assert_eq!(back.bounds(), (1000.0, 2000.0, 1010.0, 2010.0));
}

/// A GeoTIFF of a band of heights and an alpha band (`-co ALPHA=YES`), pixel by pixel or
/// band by band, reads with its transparent cells (alpha 0, as GDAL reads the alpha band) as
/// nodata, and every other cell the heights' own value.
#[test]
fn an_alpha_band_makes_its_transparent_cells_nodata() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let dir = tempfile::tempdir().expect("tempdir");
    let with_nodata = dir.path().join("nodata0.tif");
    gdal_translate(&["-a_nodata", "0"], &cone, &with_nodata);
    let orig = read_dem(&cone, &ReadOptions::default()).expect("cone").dem;
    for interleave in ["PIXEL", "BAND"] {
        let alpha = dir.path().join(format!("alpha_{interleave}.tif"));
        let args = [
            "-b",
            "1",
            "-b",
            "mask",
            "-co",
            "ALPHA=YES",
            "-co",
            &format!("INTERLEAVE={interleave}"),
            "-a_nodata",
            "none",
        ];
        gdal_translate(&args, &with_nodata, &alpha);
        let info = gdalinfo(&alpha);
        assert_eq!(
            info["bands"][1]["colorInterpretation"], "Alpha",
            "{interleave}"
        );
        assert!(
            info["bands"][0].get("noDataValue").is_none(),
            "{interleave}"
        );
        // Its alpha band, as GDAL reads it: 0 where transparent.
        let mask = dir.path().join(format!("alpha_{interleave}.asc"));
        gdal_translate(&["-of", "AAIGrid", "-b", "2"], &alpha, &mask);
        let mask = read_dem(&mask, &ReadOptions::default()).expect("mask").dem;
        let dem = read_dem(&alpha, &ReadOptions::default())
            .unwrap_or_else(|e| panic!("{interleave}: {e}"))
            .dem;
        let hidden = mask.values().iter().filter(|&&m| m == 0.0).count();
        assert!(hidden > 10_000, "{hidden}");
        for ((z, m), o) in dem.values().iter().zip(mask.values()).zip(orig.values()) {
            if *m == 0.0 {
                assert!(z.is_nan(), "{interleave}: a transparent cell read as {z}");
            } else {
                assert_eq!(z, o, "{interleave}");
            }
        }
    }
}
