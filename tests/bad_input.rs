//! Bad input gets one clear line naming the file and the problem, exit code 1, no panic and
//! no output file.

mod common;

use std::path::Path;

use common::{gdal_translate, have_gdal, lavascape, terrains};

/// Runs `convert IN OUT`, asserts a clean failure whose message names `names` and contains
/// `what`, and that OUT was not created.
fn assert_refused(input: &Path, out: &Path, names: &Path, what: &str) {
    let o = lavascape(&[
        "convert",
        input.to_str().expect("utf8"),
        out.to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{}: {err}", input.display());
    assert!(!err.contains("panicked"), "panic: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(lines.len(), 1, "one error line: {err}");
    assert!(
        lines[0].contains(&names.display().to_string()),
        "names the file: {err}"
    );
    assert!(lines[0].contains(what), "says '{what}': {err}");
    assert!(!out.exists(), "no output written for {}", input.display());
    let Ok(listing) = std::fs::read_dir(out.parent().expect("dir")) else {
        return;
    };
    let leftovers: Vec<_> = listing
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn broken_files_are_refused_clearly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let out = d.join("out").join("x.tif");
    std::fs::create_dir(d.join("out")).expect("mkdir");

    let few = d.join("few.asc");
    std::fs::write(
        &few,
        "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4\n",
    )
    .expect("w");
    assert_refused(&few, &out, &few, "too few values");

    let neg = d.join("neg.asc");
    std::fs::write(
        &neg,
        "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize -10\n1\n",
    )
    .expect("w");
    assert_refused(&neg, &out, &neg, "must be positive");

    let missing = d.join("missing.tif");
    assert_refused(&missing, &out, &missing, "does not exist");

    // A folder (named like a DEM, too) is no DEM file.
    let folder = d.join("folder.tif");
    std::fs::create_dir(&folder).expect("mkdir");
    assert_refused(&folder, &out, &folder, "a folder, not a DEM file");

    let rgb = d.join("rgb.png");
    image::RgbImage::from_pixel(4, 4, image::Rgb([10, 20, 30]))
        .save(&rgb)
        .expect("png");
    assert_refused(&rgb, &out, &rgb, "not grayscale");
    assert_refused(&rgb, &out, &rgb, "Mapbox Terrain-RGB with `gdal_calc.py");
    // Grey stored as colour: one band of it.
    let grey = d.join("grey_rgb.png");
    image::RgbImage::from_pixel(4, 4, image::Rgb([40, 40, 40]))
        .save(&grey)
        .expect("png");
    assert_refused(&grey, &out, &grey, "`gdal_translate -b 1 IN.png OUT.png`");

    let fake = d.join("fake.tif");
    std::fs::write(&fake, b"ncols 1\n").expect("w");
    assert_refused(&fake, &out, &fake, "contents are");

    let empty = d.join("empty.asc");
    std::fs::write(&empty, b"").expect("w");
    assert_refused(&empty, &out, &empty, "empty");

    // An output whose folder does not exist.
    let good = d.join("good.asc");
    std::fs::write(
        &good,
        "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1\n",
    )
    .expect("w");
    let nowhere = d.join("no_such_folder").join("x.tif");
    assert_refused(&good, &nowhere, &nowhere, "does not exist");
    // An output that is the input.
    let o = lavascape(&[
        "convert",
        good.to_str().expect("u"),
        good.to_str().expect("u"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("overwrite the input"));
    assert_eq!(
        std::fs::read_to_string(&good).expect("r").lines().count(),
        6,
        "input untouched"
    );
}

#[test]
fn broken_tiffs_are_refused_clearly() {
    let Some(t) = terrains() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let out = d.join("x.asc");
    let src = t.join("st-helens-dome/msh_2.tif");
    let bytes = std::fs::read(&src).expect("read");
    let trunc = d.join("truncated.tif");
    std::fs::write(&trunc, &bytes[..bytes.len() / 2]).expect("w");
    assert_refused(&trunc, &out, &trunc, "truncated");
    let header_only = d.join("header.tif");
    std::fs::write(&header_only, &bytes[..16]).expect("w");
    assert_refused(&header_only, &out, &header_only, "truncated");

    if !have_gdal() {
        return;
    }
    let jpeg = d.join("jpeg.tif");
    gdal_translate(
        &["-ot", "Byte", "-scale", "-co", "COMPRESS=JPEG"],
        &src,
        &jpeg,
    );
    assert_refused(&jpeg, &out, &jpeg, "compression JPEG");
    let lerc = d.join("lerc.tif");
    gdal_translate(&["-co", "COMPRESS=LERC"], &src, &lerc);
    assert_refused(&lerc, &out, &lerc, "compression LERC");
    let rgb = d.join("rgb.tif");
    gdal_translate(
        &[
            "-ot",
            "Byte",
            "-scale",
            "-b",
            "1",
            "-b",
            "1",
            "-b",
            "1",
            "-co",
            "PHOTOMETRIC=RGB",
        ],
        &src,
        &rgb,
    );
    assert_refused(&rgb, &out, &rgb, "3 bands");
}
