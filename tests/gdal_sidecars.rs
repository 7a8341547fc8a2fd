//! The files GDAL keeps beside a raster, read as GDAL reads them: a GeoTIFF's `.aux.xml` and
//! world file (geotransform, CRS, nodata, scale and offset), and a PNG's `.aux.xml`.

mod common;

use common::{assert_same_cells, convert, gdal_case, gdal_translate, s, unscaled_by_gdal};
use std::path::Path;

use lavascape::dem::{ReadOptions, read_dem};
use serde_json::Value;

/// `gdalinfo -json` with GDAL's sidecars read (and none written: no statistics asked for).
fn gdal_reads(path: &Path) -> Value {
    let text = common::run_ok(
        std::process::Command::new("gdalinfo")
            .arg("-json")
            .arg(path),
    );
    serde_json::from_str(&text).expect("gdalinfo prints JSON")
}

/// A GeoTIFF written with GDAL's baseline profile (`-co PROFILE=BASELINE`: no GeoTIFF or
/// GDAL tags) keeps its geotransform, CRS, nodata value, scale and offset in NAME.tif.aux.xml,
/// and with `-co TFW=YES` its placement in a world file too: lavascape reads them as GDAL
/// does, the same placement, CRS, heights and nodata cells as GDAL's own `-unscale` to a
/// GeoTIFF with tags. A sidecar's placement wins over the file's own tags, as in GDAL; a
/// lavascape raster written over such a file removes the sidecar, mask and overviews of
/// the old one.
#[test]
fn a_geotiffs_aux_xml_and_world_file_place_it_as_gdal_does() {
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
    let baseline = dir.path().join("baseline.tif");
    // GDAL_PAM_ENABLED must stay on here: the sidecar is the point.
    common::run_ok(
        std::process::Command::new("gdal_translate")
            .args(["-q", "-co", "PROFILE=BASELINE", "-co", "TFW=YES"])
            .args(["-a_ullr", "1000", "5200", "1200", "5000"])
            .args(["-a_srs", "EPSG:32610", "-a_nodata", "0", "-ot", "Int16"])
            .args(["-a_scale", "0.5", "-a_offset", "100"])
            .arg(&cone)
            .arg(&baseline),
    );
    let aux = dir.path().join("baseline.tif.aux.xml");
    assert!(aux.is_file() && dir.path().join("baseline.tfw").is_file());
    let info = gdal_reads(&baseline);
    let r = read_dem(&baseline, &ReadOptions::default()).expect("baseline");
    let t = r.dem.transform;
    assert_eq!(
        [t.origin_x, t.cell_width, t.origin_y, -t.cell_height],
        [1000.0, 1.0, 5200.0, -1.0]
    );
    let g = &info["geoTransform"];
    assert_eq!((g[0].as_f64(), g[3].as_f64()), (Some(1000.0), Some(5200.0)));
    assert_eq!(r.dem.crs.epsg, Some(32610));
    let gdal = unscaled_by_gdal(&baseline);
    assert_eq!(gdal.transform, r.dem.transform);
    assert!(gdal.nodata_count() > 1_000, "{}", gdal.nodata_count());
    assert_same_cells(&r.dem, &gdal);
    // lavascape's GeoTIFF of it carries that placement and CRS in its own tags.
    let tagged_copy = dir.path().join("tagged_copy.tif");
    convert(&["convert", s(&baseline), s(&tagged_copy)]);
    let copy = gdal_reads(&tagged_copy);
    assert_eq!(copy["geoTransform"], gdal_reads(&baseline)["geoTransform"]);
    let wkt = copy["coordinateSystem"]["wkt"].as_str().expect("a CRS");
    assert!(
        wkt.contains("UTM zone 10N") && wkt.contains("32610"),
        "{wkt}"
    );
    // Without the sidecar, the world file places it (GDAL has no CRS for it then either).
    std::fs::remove_file(&aux).expect("rm aux");
    let info = gdal_reads(&baseline);
    assert!(info.get("coordinateSystem").is_none(), "{info}");
    let unscaled = dir.path().join("unscaled_by_gdal.tif");
    assert_eq!(info["geoTransform"], gdal_reads(&unscaled)["geoTransform"]);
    let w = read_dem(&baseline, &ReadOptions::default()).expect("tfw");
    assert_eq!(w.dem.transform, r.dem.transform);
    assert!(w.dem.crs.is_unknown());
    assert!(
        w.warnings
            .iter()
            .all(|w| !w.text.contains("georeferencing"))
    );
    // A .prj beside it, as ArcGIS writes one, is read by neither; the warning gives the
    // command that writes it into a copy, which then has both.
    let prj = dir.path().join("baseline.prj");
    let wkt1 = common::run_ok(std::process::Command::new("gdalsrsinfo").args([
        "-o",
        "wkt1",
        "EPSG:32610",
    ]));
    std::fs::write(&prj, wkt1).expect("prj");
    let w = read_dem(&baseline, &ReadOptions::default()).expect("tfw and prj");
    let hint = w
        .warnings
        .iter()
        .find(|w| w.text.contains("baseline.prj beside it is not read"))
        .unwrap_or_else(|| panic!("{:?}", w.warnings));
    let with_crs = dir.path().join("with_crs.tif");
    common::run_suggested(
        &hint.text,
        "`gdal_translate",
        &[("OUT.tif", &with_crs)],
        "-q",
    );
    let c = read_dem(&with_crs, &ReadOptions::default()).expect("with its CRS");
    assert_eq!(
        (c.dem.crs.epsg, c.dem.transform),
        (Some(32610), r.dem.transform)
    );
    // A sidecar's placement wins over the file's own tags, in GDAL and here.
    let tagged = dir.path().join("tagged.tif");
    gdal_translate(&["-a_ullr", "0", "200", "200", "0"], &cone, &tagged);
    let moved = "<PAMDataset><GeoTransform>5.0e+02, 2.0, 0.0, 9.0e+02, 0.0, -2.0</GeoTransform></PAMDataset>";
    std::fs::write(dir.path().join("tagged.tif.aux.xml"), moved).expect("aux");
    let info = gdal_reads(&tagged);
    let m = read_dem(&tagged, &ReadOptions::default()).expect("tagged");
    let t = m.dem.transform;
    let gdal_gt: Vec<f64> = info["geoTransform"]
        .as_array()
        .expect("gt")
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    assert_eq!(gdal_gt, [500.0, 2.0, 0.0, 900.0, 0.0, -2.0]);
    assert_eq!(
        [t.origin_x, t.cell_width, t.origin_y, t.cell_height],
        [500.0, 2.0, 900.0, 2.0]
    );
    assert!(m.warnings.iter().any(|w| w.text.contains("elsewhere")));
    // lavascape writing over it removes the old file's sidecar, mask and overviews: GDAL then
    // places the new file by its own tags.
    for old in ["tagged.tif.msk", "tagged.tif.ovr"] {
        std::fs::write(dir.path().join(old), b"stale").expect("stale");
    }
    convert(&["convert", s(&cone), s(&tagged)]);
    for old in ["tagged.tif.aux.xml", "tagged.tif.msk", "tagged.tif.ovr"] {
        assert!(!dir.path().join(old).exists(), "{old}");
    }
    let g = &gdal_reads(&tagged)["geoTransform"];
    assert_eq!((g[0].as_f64(), g[3].as_f64()), (Some(0.0), Some(200.0)));
    // A sidecar lavascape cannot make sense of is named, with what to do (GDAL ignores
    // such a geotransform with a warning and reads the file unplaced).
    std::fs::write(
        dir.path().join("tagged.tif.aux.xml"),
        "<PAMDataset><GeoTransform>1, 2</GeoTransform></PAMDataset>",
    )
    .expect("aux");
    let text = read_dem(&tagged, &ReadOptions::default())
        .expect_err("a broken sidecar")
        .to_string();
    assert!(
        text.contains("tagged.tif.aux.xml: its GeoTransform has 2 numbers")
            && text.contains("correct it, or remove it"),
        "{text}"
    );
}

/// A PNG written by GDAL (`gdal_translate -of PNG`) keeps its geotransform and CRS in
/// `NAME.png.aux.xml`, its nodata value as PNG transparency and its scale and offset there
/// too: lavascape reads them as GDAL does, the same heights and nodata cells as GDAL's own
/// `-unscale` to GeoTIFF, and the placement and CRS of the DEM it came from.
#[test]
fn a_png_written_by_gdal_reads_with_its_aux_xml() {
    let Some((cone, dir)) = gdal_case() else {
        return;
    };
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
    let gdal = unscaled_by_gdal(&png);
    assert!(gdal.nodata_count() > 10_000, "{}", gdal.nodata_count());
    assert_same_cells(&r.dem, &gdal);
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
