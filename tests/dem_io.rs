//! DEM input/output over the real files in ../shared/terrains, checked with GDAL itself.

mod common;

use std::path::Path;

use common::{convert, gdal_translate, gdalinfo, gt, have_gdal, lavascape, s, stats, terrains};
use lavascape::dem::{ReadOptions, Remedy, read_dem};
use serde_json::Value;

fn epsg_of(info: &Value) -> Option<u64> {
    // The top-level ID of the WKT2 string is its last ID["EPSG",n].
    let wkt = info["coordinateSystem"]["wkt"].as_str()?;
    let at = wkt.rfind("ID[\"EPSG\",")? + 10;
    wkt[at..].split(']').next()?.parse().ok()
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
