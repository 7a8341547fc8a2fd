//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `../shared/terrains` beside the project, or `None` with a clear message.
pub fn terrains() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/terrains");
    if p.is_dir() {
        Some(p)
    } else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have ../shared/terrains beside the project, but {} is missing",
            p.display()
        );
        eprintln!(
            "SKIPPED: {} not found; the real-terrain tests need it",
            p.display()
        );
        None
    }
}

/// True when GDAL's command-line tools are installed; under CI they must be.
pub fn have_gdal() -> bool {
    let ok = Command::new("gdalinfo")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install gdal-bin (.ci/run does)"
        );
        eprintln!("SKIPPED: gdalinfo not found; install gdal-bin");
    }
    ok
}

/// Runs the lavascape binary.
pub fn lavascape(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lavascape"))
        .args(args)
        .env_remove("LAVASCAPE_LOG")
        .output()
        .expect("the lavascape binary runs")
}

/// Runs a command and returns stdout, panicking with its stderr on failure.
pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("command starts");
    assert!(
        out.status.success(),
        "{:?} failed: {}",
        cmd,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `gdalinfo -json -stats` of a file, without writing .aux.xml files.
pub fn gdalinfo(path: &Path) -> serde_json::Value {
    let text = run_ok(
        Command::new("gdalinfo")
            .args(["-json", "-stats", "--config", "GDAL_PAM_ENABLED", "NO"])
            .arg(path),
    );
    serde_json::from_str(&text).expect("gdalinfo prints JSON")
}

/// `gdal_translate` with arguments.
pub fn gdal_translate(args: &[&str], src: &Path, dst: &Path) {
    run_ok(
        Command::new("gdal_translate")
            .arg("-q")
            .args(args)
            .arg(src)
            .arg(dst)
            .env("GDAL_PAM_ENABLED", "NO"),
    );
}

/// A run's `report.json` without what differs from run to run of the same bits: the wall
/// times of its eruptions, their fits and their timelines.
pub fn report_without_wall_times(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).expect("report.json written");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    for e in v["eruptions"].as_array_mut().expect("eruptions") {
        let e = e.as_object_mut().expect("object");
        e.remove("wall_s");
        e.remove("fit_s");
        for sample in e["timeline"].as_array_mut().expect("timeline") {
            sample.as_object_mut().expect("sample").remove("wall_s");
        }
    }
    v
}

/// Runs the command a message suggests: the text between the backquotes that open at
/// `opening` (which starts with the backquote or ends with it), with each (placeholder,
/// path) replaced and `extra` appended, through `sh`; panics with its stderr if it fails.
pub fn run_suggested(message: &str, opening: &str, replace: &[(&str, &Path)], extra: &str) {
    let at = message
        .find(opening)
        .unwrap_or_else(|| panic!("no {opening} in: {message}"));
    let start = at + opening.find('`').map_or(0, |k| k + 1);
    let mut command = message[start..]
        .split('`')
        .next()
        .expect("a closing backquote")
        .to_string();
    for (placeholder, path) in replace {
        command = command.replace(placeholder, path.to_str().expect("utf8"));
    }
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!("{command} {extra}"))
        .output()
        .expect("sh");
    assert!(
        o.status.success(),
        "{command}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Band 1's minimum, maximum and mean in `gdalinfo -json -stats` output.
pub fn stats(info: &serde_json::Value) -> (f64, f64, f64) {
    let b = &info["bands"][0];
    (
        b["minimum"].as_f64().expect("min"),
        b["maximum"].as_f64().expect("max"),
        b["mean"].as_f64().expect("mean"),
    )
}

/// Runs lavascape, failing the test with its stderr where it fails.
pub fn convert(args: &[&str]) {
    let out = lavascape(args);
    assert!(
        out.status.success(),
        "lavascape {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The project's own paper-cone GeoTIFF (the variants GDAL writes are made from it).
pub fn paper_cone() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif")
}

/// A path as the `&str` a command line takes.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The geotransform in `gdalinfo -json` output.
pub fn gt(info: &serde_json::Value) -> Vec<f64> {
    info["geoTransform"]
        .as_array()
        .expect("geoTransform")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect()
}

/// The paper cone and a folder to write in, where GDAL's tools are installed.
pub fn gdal_case() -> Option<(std::path::PathBuf, tempfile::TempDir)> {
    have_gdal().then(|| (paper_cone(), tempfile::tempdir().expect("tempdir")))
}

/// `src` as GDAL reads it, sidecars and all, in Float32 heights (`gdal_translate -unscale`),
/// written beside it as `unscaled_by_gdal.tif`.
pub fn unscaled_by_gdal(src: &Path) -> lavascape::terrain::Heightfield {
    let out = src.with_file_name("unscaled_by_gdal.tif");
    run_ok(
        std::process::Command::new("gdal_translate")
            .args(["-q", "-unscale", "-ot", "Float32"])
            .arg(src)
            .arg(&out),
    );
    lavascape::dem::read_dem(&out, &lavascape::dem::ReadOptions::default())
        .expect("GDAL's unscaled copy")
        .dem
}

/// Every cell the same height, or nodata in both.
pub fn assert_same_cells(
    ours: &lavascape::terrain::Heightfield,
    gdal: &lavascape::terrain::Heightfield,
) {
    assert_eq!(ours.nodata_count(), gdal.nodata_count());
    for (a, b) in ours.values().iter().zip(gdal.values()) {
        assert!(
            a == b || (a.is_nan() && b.is_nan()),
            "{a} against GDAL's {b}"
        );
    }
}
