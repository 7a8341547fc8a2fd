//! What GDAL keeps of a DEM beside or around its heights, read as GDAL reads it: a band's
//! scale, offset and unit type, south-up grids, nodata masks (internal and external) and
//! alpha bands, and rasters it reads that lavascape does not. A GeoTIFF's or PNG's `.aux.xml`
//! and world file: tests/gdal_sidecars.rs.

mod common;

use common::{
    assert_same_cells, convert, gdal_case, gdal_translate, gdalinfo, have_gdal, lavascape,
    paper_cone, s, stats, unscaled_by_gdal,
};
use std::path::Path;

use lavascape::dem::{ReadOptions, read_dem};
use serde_json::Value;

/// An integer DEM with GDAL's band scale and offset (heights in decimetres above 100 m, say)
/// reads as the heights they give, as `gdal_translate -unscale` (and QGIS) gives them: the
/// nodata cells found among the stored values, every other cell stored x scale + offset; the
/// warning says so. lavascape's own GeoTIFFs of it are in metres, without a scale.
#[test]
fn a_band_scale_and_offset_give_the_heights() {
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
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
    let ours = read_dem(&scaled, &ReadOptions::default()).expect("scaled");
    let nodata = ours.dem.nodata_count();
    // The cone's flat base (0 m, stored 0) is nodata: thousands of cells, not scaled to 100.
    assert!(nodata > 10_000, "{nodata}");
    assert_same_cells(&ours.dem, &unscaled_by_gdal(&scaled));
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
    assert_same_cells(&back, &ours.dem);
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
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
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
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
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
fn an_internal_or_external_nodata_mask_is_refused_with_a_remedy_that_works() {
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
    let with_nodata = dir.path().join("nodata0.tif");
    gdal_translate(&["-a_nodata", "0"], &cone, &with_nodata);
    // GDAL_TIFF_INTERNAL_MASK=NO writes the mask beside the file, as NAME.tif.msk.
    for (kind, internal) in [("internal", "YES"), ("external", "NO")] {
        let masked = dir.path().join(format!("masked_{kind}.tif"));
        common::run_ok(
            std::process::Command::new("gdal_translate")
                .args(["-q", "-b", "1", "-mask", "1", "-a_nodata", "none"])
                .args(["--config", "GDAL_TIFF_INTERNAL_MASK", internal])
                .arg(&with_nodata)
                .arg(&masked)
                .env("GDAL_PAM_ENABLED", "NO"),
        );
        let msk = dir.path().join(format!("masked_{kind}.tif.msk"));
        assert_eq!(msk.is_file(), kind == "external");
        // The cells GDAL's mask band keeps (255; 0 where masked).
        let mask = dir.path().join(format!("mask_{kind}.asc"));
        gdal_translate(&["-of", "AAIGrid", "-b", "mask"], &masked, &mask);
        let kept = read_dem(&mask, &ReadOptions::default())
            .expect("mask")
            .dem
            .values()
            .iter()
            .filter(|&&v| v != 0.0)
            .count();
        assert!(kept > 20_000 && kept < 30_000, "{kind}: {kept}");
        let err = read_dem(&masked, &ReadOptions::default()).expect_err("masked");
        let text = err.to_string();
        assert!(text.contains(&format!("{kind} nodata mask")), "{text}");
        let out = dir.path().join(format!("unmasked_{kind}.tif"));
        common::run_suggested(&text, "`gdalwarp", &[("OUT.tif", &out)], "-q");
        let dem = read_dem(&out, &ReadOptions::default())
            .expect("unmasked")
            .dem;
        let valid = dem.values().iter().filter(|v| !v.is_nan()).count();
        assert_eq!(valid, kept, "{kind}");
    }
    // A file without a mask, overviews and all (a COG), reads.
    let cog = dir.path().join("cog.tif");
    gdal_translate(&["-of", "COG"], &with_nodata, &cog);
    assert!(read_dem(&cog, &ReadOptions::default()).is_ok());
}

/// A GeoTIFF of a band of heights and an alpha band (`-co ALPHA=YES`), pixel by pixel or
/// band by band, reads with its transparent cells (alpha 0, as GDAL reads the alpha band) as
/// nodata, and every other cell the heights' own value.
#[test]
fn an_alpha_band_makes_its_transparent_cells_nodata() {
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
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

/// Rasters GDAL reads and lavascape does not (a VRT mosaic, Surfer grids named .grd, an SRTM
/// tile) are refused with the `gdal_translate` command that converts them; the SRTM tile's
/// conversion, in degrees, then gets the `gdalwarp` command to metres, writing to a name of
/// its own though the tile was converted to `OUT.tif` as told: the commands, run, give a
/// terrain a scene takes.
#[test]
fn rasters_lavascape_does_not_read_are_refused_with_conversions_that_work() {
    if !have_gdal() {
        return;
    }
    let cone = paper_cone();
    let orig = read_dem(&cone, &ReadOptions::default()).expect("cone").dem;
    let dir = tempfile::tempdir().expect("tempdir");
    let vrt = dir.path().join("mosaic.vrt");
    common::run_ok(
        std::process::Command::new("gdalbuildvrt")
            .arg("-q")
            .arg(&vrt)
            .arg(&cone),
    );
    let text = read_dem(&vrt, &ReadOptions::default())
        .expect_err("a VRT")
        .to_string();
    assert!(text.contains("GDAL virtual raster"), "{text}");
    let mosaic = dir.path().join("mosaic.tif");
    common::run_suggested(&text, "`gdal_translate", &[("OUT.tif", &mosaic)], "-q");
    let back = read_dem(&mosaic, &ReadOptions::default())
        .expect("converted")
        .dem;
    assert_eq!(back.values(), orig.values());
    assert_eq!(back.transform, orig.transform);
    // A .grd that is no ESRI grid (Surfer's, ASCII or binary), known by its first bytes.
    for (driver, says) in [
        ("GSAG", "Surfer ASCII grid"),
        ("GS7BG", "Surfer 7 binary grid"),
    ] {
        let grd = dir.path().join(format!("{driver}.grd"));
        gdal_translate(&["-of", driver], &cone, &grd);
        let text = read_dem(&grd, &ReadOptions::default())
            .expect_err(driver)
            .to_string();
        assert!(text.contains(says), "{text}");
        let tif = dir.path().join(format!("{driver}.tif"));
        common::run_suggested(&text, "`gdal_translate", &[("OUT.tif", &tif)], "-q");
        let back = read_dem(&tif, &ReadOptions::default())
            .expect("converted")
            .dem;
        for (a, b) in back.values().iter().zip(orig.values()) {
            assert!((a - b).abs() < 1e-3, "{driver}: {a} against {b}");
        }
    }
    // An SRTM tile of Hawaii's Big Island's longitudes (UTM zone 5N).
    let hgt = dir.path().join("N19W156.hgt");
    let half = 0.5 / 1200.0;
    let (w, n, e, s) = (-156.0 - half, 20.0 + half, -155.0 + half, 19.0 - half);
    gdal_translate(
        &[
            "-of",
            "SRTMHGT",
            "-ot",
            "Int16",
            "-outsize",
            "1201",
            "1201",
            "-a_srs",
            "EPSG:4326",
            "-a_ullr",
            &w.to_string(),
            &n.to_string(),
            &e.to_string(),
            &s.to_string(),
        ],
        &cone,
        &hgt,
    );
    let text = read_dem(&hgt, &ReadOptions::default())
        .expect_err("an HGT")
        .to_string();
    assert!(
        text.contains("SRTM height tile") && text.contains("degrees"),
        "{text}"
    );
    let tile = dir.path().join("OUT.tif");
    common::run_suggested(&text, "`gdal_translate", &[("OUT.tif", &tile)], "-q");
    let degrees = read_dem(&tile, &ReadOptions::default()).expect("tile").dem;
    let refusal = lavascape::campaign::scene::check_metres(&tile, &degrees)
        .expect_err("degrees")
        .to_string();
    assert!(
        refusal.contains("EPSG:32605") && refusal.contains("OUT_2.tif"),
        "{refusal}"
    );
    let metres = dir.path().join("OUT_2.tif");
    common::run_suggested(&refusal, "`gdalwarp", &[("OUT_2.tif", &metres)], "-q");
    let utm = read_dem(&metres, &ReadOptions::default())
        .expect("warped")
        .dem;
    assert_eq!(utm.crs.epsg, Some(32605));
    lavascape::campaign::scene::check_metres(&metres, &utm).expect("in metres");
    assert!(utm.transform.cell_width > 80.0 && utm.transform.cell_width < 100.0);
}
