//! The committed synthetic terrains are exactly what `lavascape terrain` makes.

mod common;

use lavascape::dem::{ReadOptions, read_dem};
use lavascape::terrain::synthetic::LOCAL_CRS_NAME;

#[test]
fn committed_terrains_regenerate_exactly() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    for (kind, file, extra) in [
        ("paper-cone", "paper_cone.tif", vec![]),
        ("plane", "plane.tif", vec![]),
        ("incline", "incline.tif", vec!["--slope", "15"]),
    ] {
        let out = dir.path().join(file);
        let mut args = vec!["terrain", kind, out.to_str().expect("utf8")];
        args.extend(extra);
        let o = common::lavascape(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let fresh = read_dem(&out, &ReadOptions::default()).expect("reads").dem;
        let committed = read_dem(&root.join("terrains").join(file), &ReadOptions::default())
            .expect("committed terrain reads")
            .dem;
        assert_eq!(fresh.values(), committed.values(), "{file}");
        assert_eq!(fresh.transform, committed.transform, "{file}");
        assert_eq!(fresh.crs, committed.crs, "{file}");
        assert_eq!(
            committed.crs.local_name().as_deref(),
            Some(LOCAL_CRS_NAME),
            "{file}"
        );
        assert_eq!((fresh.rows(), fresh.cols()), (200, 200));
    }
}

/// A synthetic terrain's local CRS (metres from its own corner, on no map) reaches GDAL as
/// an engineering CRS of its name, from the GeoTIFF and from an ASCII grid's `.prj`, and a
/// GeoTIFF written from that grid has the committed file's keys again: the outputs of a run
/// on the bundled cone say what their coordinates are, and reading the cone warns of
/// nothing.
#[test]
fn the_synthetic_terrains_local_crs_reaches_gdal_through_every_writer() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cone = root.join("terrains/paper_cone.tif");
    let loaded = read_dem(&cone, &ReadOptions::default()).expect("reads");
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let dir = tempfile::tempdir().expect("tempdir");
    let (asc, tif) = (dir.path().join("cone.asc"), dir.path().join("back.tif"));
    let png = dir.path().join("cone.png");
    for (from, to) in [(&cone, &asc), (&asc, &tif), (&cone, &png)] {
        let o = common::lavascape(&[
            "convert",
            from.to_str().expect("utf8"),
            to.to_str().expect("utf8"),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success() && !err.contains("WARN"), "{err}");
    }
    let prj = std::fs::read_to_string(dir.path().join("cone.prj")).expect(".prj written");
    assert!(
        prj.starts_with(&format!("LOCAL_CS[\"{LOCAL_CRS_NAME}\",UNIT[\"metre\",1]")),
        "{prj}"
    );
    let o = common::lavascape(&["info", "--json", tif.to_str().expect("utf8")]);
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).expect("info --json");
    assert_eq!(info["crs"], format!("local, metres (\"{LOCAL_CRS_NAME}\")"));
    assert_eq!(info["epsg"], serde_json::Value::Null);
    let back = read_dem(&tif, &ReadOptions::default()).expect("reads").dem;
    assert_eq!(back.crs.geokeys, loaded.dem.crs.geokeys);
    // A PNG keeps it in its sidecar.
    let png = read_dem(&png, &ReadOptions::default()).expect("reads");
    assert!(png.warnings.is_empty(), "{:?}", png.warnings);
    assert_eq!(png.dem.crs.local_name().as_deref(), Some(LOCAL_CRS_NAME));
    assert_eq!(back.values(), loaded.dem.values());
    if !common::have_gdal() {
        return;
    }
    for f in [&cone, &asc, &tif] {
        let wkt = common::gdalinfo(f)["coordinateSystem"]["wkt"]
            .as_str()
            .expect("a CRS")
            .to_string();
        assert!(
            wkt.starts_with(&format!("ENGCRS[\"{LOCAL_CRS_NAME}\""))
                && wkt.contains("LENGTHUNIT[\"metre\",1"),
            "{}: {wkt}",
            f.display()
        );
    }
}

/// terrains/marcath/ is made from ../shared/terrains/marcath by the commands in its README:
/// the georeferenced outline and the pre-eruption surface with the flow removed.
#[test]
fn marcath_pre_eruption_surface_regenerates_exactly() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let Some(terrains) = common::terrains() else {
        return;
    };
    let src = terrains.join("marcath");
    let dir = tempfile::tempdir().expect("tempdir");
    let georef = [
        "--cell-size",
        "24.2355,30.8349",
        "--origin",
        "586001.62,4258985.03",
        "--epsg",
        "32611",
    ];
    let s = |p: &std::path::Path| p.to_str().expect("utf8").to_string();
    let (mask, pre) = (dir.path().join("lavafield.tif"), dir.path().join("pre.tif"));
    let mut convert = vec![
        "-q".to_string(),
        "convert".into(),
        s(&src.join("lavafield.tif")),
        s(&mask),
    ];
    convert.extend(georef.iter().map(|a| a.to_string()));
    let mut remove = vec![
        "-q".to_string(),
        "remove-flow".into(),
        s(&src.join("topography.tif")),
        "--mask".into(),
        s(&src.join("lavafield.tif")),
        "--out".into(),
        s(&pre),
    ];
    remove.extend(georef.iter().map(|a| a.to_string()));
    for args in [convert, remove] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = common::lavascape(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let read = |p: &std::path::Path| read_dem(p, &ReadOptions::default()).expect("reads").dem;
    for (fresh, committed) in [(&mask, "lavafield.tif"), (&pre, "pre_eruption.tif")] {
        let (a, b) = (
            read(fresh),
            read(&root.join("terrains/marcath").join(committed)),
        );
        assert_eq!(a.values(), b.values(), "{committed}");
        assert_eq!(a.transform, b.transform, "{committed}");
        assert_eq!(a.crs.epsg, Some(32611));
    }
    // The flow came out: lower or equal inside the outline on average, unchanged outside.
    let (post, m, p) = (
        read_dem(
            &src.join("topography.tif"),
            &ReadOptions {
                cell_size: Some(lavascape::dem::CellSize {
                    width: 24.2355,
                    height: 30.8349,
                }),
                ..Default::default()
            },
        )
        .expect("reads")
        .dem,
        read(&mask),
        read(&pre),
    );
    let (mut removed, mut cells) = (0.0, 0);
    for i in 0..post.values().len() {
        let d = post.values()[i] as f64 - p.values()[i] as f64;
        if m.values()[i] > 0.5 {
            removed += d;
            cells += 1;
        } else {
            assert_eq!(d, 0.0, "cell {i} outside the flow changed");
        }
    }
    let mean = removed / cells as f64;
    assert!(
        (4.0..6.0).contains(&mean),
        "mean thickness removed {mean} m"
    );
}

/// remove-flow refuses a mask on another grid, a mask with no lava, an output over its
/// input and a thickness over its output, with a message naming the files, and writes
/// nothing.
#[test]
fn remove_flow_refuses_bad_masks_and_writes_nothing() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("pre.tif");
    let plane = root.join("terrains/plane.tif");
    let other = root.join("terrains/marcath/lavafield.tif");
    let s = |p: &std::path::Path| p.to_str().expect("utf8").to_string();
    for (mask, output, expected) in [
        (s(&other), s(&out), "must be on the same grid"),
        (s(&plane), s(&out), "marks no cell of the DEM as lava"),
        (s(&plane), s(&plane), "would overwrite the input"),
    ] {
        let o = common::lavascape(&["remove-flow", &s(&plane), "--mask", &mask, "--out", &output]);
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(expected), "{err}");
        assert!(!out.exists(), "nothing written");
    }
    // --thickness and --out the same new file, by two spellings of its folder: one would
    // have replaced the other.
    let other_name = dir.path().join(".").join("pre.tif");
    let o = common::lavascape(&[
        "remove-flow",
        &s(&plane),
        "--mask",
        &s(&plane),
        "--out",
        &s(&out),
        "--thickness",
        &s(&other_name),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--thickness and --out name the same file"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
}

/// lavascape's EPSG lists (`terrain::epsg`, from PROJ 9.5's database) against GDAL's own
/// database (GDAL 3.6 on CI, an older EPSG release): for every fifth range of each list, the
/// codes at its ends and just outside them, GDAL's WKT2 says geographic exactly where the
/// list does, and a projected CRS's axes are in the list's unit (by its length in metres) or
/// in metres where the list has none. Codes this GDAL does not know are skipped (most of
/// those just outside a range are no code at all); it knows nine in ten of the listed ones.
#[test]
fn the_epsg_lists_agree_with_gdal() {
    use lavascape::terrain::epsg::{GEOGRAPHIC, NOT_METRES, is_geographic, unit_not_metre};
    if !common::have_gdal() {
        return;
    }
    let ends = |a: u16, b: u16| [a - 1, a, b, b + 1];
    let mut codes: Vec<u16> = GEOGRAPHIC
        .iter()
        .step_by(5)
        .flat_map(|&(a, b)| ends(a, b))
        .collect();
    codes.extend(
        NOT_METRES
            .iter()
            .step_by(5)
            .flat_map(|&(a, b, _)| ends(a, b)),
    );
    codes.sort_unstable();
    codes.dedup();
    let wkt_of = |c: u16| {
        let o = std::process::Command::new("gdalsrsinfo")
            .args(["-o", "wkt2_2019", &format!("EPSG:{c}")])
            // A deprecated code as itself, not its replacement.
            .env("OSR_USE_NON_DEPRECATED", "NO")
            .output()
            .expect("gdalsrsinfo runs");
        let wkt = String::from_utf8_lossy(&o.stdout).trim().to_string();
        (c, (o.status.success() && !wkt.is_empty()).then_some(wkt))
    };
    let wkts: Vec<(u16, Option<String>)> = std::thread::scope(|s| {
        let threads: Vec<_> = codes
            .chunks(codes.len().div_ceil(4))
            .map(|chunk| s.spawn(move || chunk.iter().map(|&c| wkt_of(c)).collect::<Vec<_>>()))
            .collect();
        threads
            .into_iter()
            .flat_map(|h| h.join().expect("thread"))
            .collect()
    });
    // The metres per unit of a WKT2 CRS's axes: the first LENGTHUNIT of its top-level CS.
    let axis_metres = |wkt: &str| -> Option<f64> {
        let cs = &wkt[wkt.find("\n    CS[")?..];
        let unit = &cs[cs.find("LENGTHUNIT[\"")? + 12..];
        let value = &unit[unit.find("\",")? + 2..];
        value[..value.find([',', ']'])?].trim().parse().ok()
    };
    let listed = |c: u32| is_geographic(c) || unit_not_metre(c).is_some();
    let in_lists = wkts.iter().filter(|(c, _)| listed(u32::from(*c))).count();
    let (mut known, mut geographic, mut feet) = (0, 0, 0);
    for (code, wkt) in &wkts {
        let code = u32::from(*code);
        let Some(wkt) = wkt else { continue };
        known += usize::from(listed(code));
        let gdal_geographic = wkt.starts_with("GEOGCRS[");
        assert_eq!(is_geographic(code), gdal_geographic, "EPSG:{code}: {wkt}");
        geographic += usize::from(gdal_geographic);
        if !wkt.starts_with("PROJCRS[") {
            assert_eq!(unit_not_metre(code), None, "EPSG:{code}: {wkt}");
            continue;
        }
        let metres = axis_metres(wkt).unwrap_or_else(|| panic!("EPSG:{code}: no unit in {wkt}"));
        match unit_not_metre(code) {
            Some((_, ours)) => {
                // GDAL writes 15 significant digits.
                assert!(
                    (ours / metres - 1.0).abs() < 1e-12,
                    "EPSG:{code}: {ours} m against {wkt}"
                );
                feet += usize::from((metres - 0.3048).abs() < 1e-5);
            }
            None => assert_eq!(metres, 1.0, "EPSG:{code}: {wkt}"),
        }
    }
    assert!(
        known * 10 >= in_lists * 9,
        "GDAL knows {known} of the {in_lists} listed codes"
    );
    assert!(
        geographic > 50 && feet > 50,
        "{geographic} geographic, {feet} in feet"
    );
}

/// `info` says the unit of a DEM's cells and, where `run` refuses the DEM as not in metres,
/// why and what to do: here the bundled plane told it is in a State Plane CRS in US survey
/// feet, and in GDA2020 (degrees), by their EPSG codes alone.
#[test]
fn info_says_the_units_and_whether_run_takes_the_dem() {
    let plane = concat!(env!("CARGO_MANIFEST_DIR"), "/terrains/plane.tif");
    let info = |extra: &[&str]| {
        let mut args = vec!["info", "--json", plane];
        args.extend_from_slice(extra);
        let o = common::lavascape(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).expect("info --json")
    };
    let own = info(&[]);
    assert_eq!(own["horizontal_unit"], "metre");
    assert_eq!(own["run_refuses"], serde_json::Value::Null);
    let feet = info(&["--epsg", "2227"]);
    assert_eq!(feet["horizontal_unit"], "US survey foot");
    let why = feet["run_refuses"].as_str().expect("refused");
    assert!(
        why.contains("horizontal unit is the US survey foot") && why.contains("gdalwarp"),
        "{why}"
    );
    let degrees = info(&["--epsg", "7844"]);
    assert_eq!(degrees["horizontal_unit"], "degree");
    let why = degrees["run_refuses"].as_str().expect("refused");
    assert!(why.contains("the DEM is in degrees (EPSG:7844"), "{why}");
    // The text output says it too.
    let o = common::lavascape(&["info", plane, "--epsg", "2227"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("cell size  1 x 1 (US survey foot)"), "{text}");
    assert!(
        text.contains("run        refuses it as a scene's terrain"),
        "{text}"
    );
}

/// `info` lists a DEM's main summits, the most prominent first, as `terrain::summits` finds
/// them: two cones, 100 m and 60 m, both listed with their heights and prominences at their
/// nodes' map coordinates; a higher hill cut by the DEM's edge is not a summit.
#[test]
fn info_lists_the_main_summits() {
    let (cols, rows) = (80usize, 45usize);
    let cone = |c: usize, r: usize, cx: f64, cy: f64, h: f64, s: f64| {
        (h - s * ((c as f64 - cx).powi(2) + (r as f64 - cy).powi(2)).sqrt()).max(0.0)
    };
    let z: Vec<f32> = (0..cols * rows)
        .map(|k| {
            let (c, r) = (k % cols, k / cols);
            cone(c, r, 20.0, 20.0, 100.0, 4.0)
                .max(cone(c, r, 60.0, 25.0, 60.0, 2.5))
                .max(cone(c, r, 79.0, 44.0, 120.0, 20.0)) as f32
        })
        .collect();
    let t = lavascape::terrain::GeoTransform::new(5000.0, 9000.0, 10.0, 10.0).expect("transform");
    let dem = lavascape::terrain::Heightfield::new(rows, cols, z, t, Default::default(), None)
        .expect("dem");
    let dir = tempfile::tempdir().expect("tempdir");
    let tif = dir.path().join("cones.tif");
    lavascape::dem::write_dem(&dem, &tif).expect("write");
    let o = common::lavascape(&["info", "--json", common::s(&tif)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).expect("info --json");
    let listed = info["summits"].as_array().expect("summits");
    let found = lavascape::terrain::summits::Summits::of(&dem);
    assert_eq!(listed.len(), 2, "{listed:?}");
    for (json, (c, r, height)) in listed.iter().zip([(20, 20, 100.0), (60, 25, 60.0)]) {
        let (x, y) = dem.node_xy(c, r);
        assert_eq!((json["x"].as_f64(), json["y"].as_f64()), (Some(x), Some(y)));
        assert_eq!(json["height"].as_f64(), Some(height));
        let s = found
            .list
            .iter()
            .find(|s| (s.col, s.row) == (c, r))
            .expect("a summit there");
        assert_eq!(json["prominence"].as_f64(), Some(s.prominence));
    }
    // The edge hill's top is higher than both, and a summit of the sweep, but not listed.
    assert!(found.list.iter().any(|s| s.height == 120.0));
    let o = common::lavascape(&["info", common::s(&tif)]);
    let text = String::from_utf8_lossy(&o.stdout);
    // The higher cone stands above its saddle with the edge hill, not above the plain.
    let prominence = listed[0]["prominence"].as_f64().expect("prominence");
    assert!(prominence < 100.0 && prominence > 80.0, "{prominence}");
    assert!(
        text.contains(&format!(
            "  summits    100.0 m at (5205.00, 8795.00), {prominence:.1} m prominent\n             60.0 m at"
        )),
        "{text}"
    );
}
