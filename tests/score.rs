//! `lavascape score` through the CLI: hand-made ASCII grids on different grids with known
//! answers, the JSON fields, and the real Piton mask against itself.

mod common;

use std::path::Path;

use common::lavascape;

/// An ESRI ASCII grid from rows of 0/1 (first row north).
fn asc(xll: f64, yll: f64, cell: f64, rows: &[&str]) -> String {
    let mut s = format!(
        "ncols {}\nnrows {}\nxllcorner {xll}\nyllcorner {yll}\ncellsize {cell}\nNODATA_value -9999\n",
        rows[0].len(),
        rows.len()
    );
    for r in rows {
        let line: Vec<String> = r.chars().map(|c| c.to_string()).collect();
        s.push_str(&line.join(" "));
        s.push('\n');
    }
    s
}

#[test]
fn score_resamples_a_finer_simulation_and_reports_json() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Mapped: 3 x 3 cells of 10 m from (0, 0); lava in an L shape (5 cells).
    let real = asc(0.0, 0.0, 10.0, &["100", "100", "111"]);
    // Simulated: 6 x 6 cells of 5 m over the same area; lava covering the west column and
    // the centre cell of the real grid (each real cell centre falls in a sim cell).
    let sim = asc(
        0.0,
        0.0,
        5.0,
        &["110000", "110000", "111100", "111100", "110000", "110000"],
    );
    let (rp, sp) = (dir.path().join("real.asc"), dir.path().join("sim.asc"));
    std::fs::write(&rp, real).expect("write");
    std::fs::write(&sp, sim).expect("write");
    let v = score_json(&sp, &rp, "0", &[]);
    // Real lava: (0,0), (0,1), (0,2), (1,2), (2,2). Sim at real centres: west column and
    // the centre (1,1). TP 3, FP 1 (centre), FN 2 ((1,2), (2,2)), TN 3.
    assert_eq!(v["true_positive"], 3);
    assert_eq!(v["false_positive"], 1);
    assert_eq!(v["false_negative"], 2);
    assert_eq!(v["true_negative"], 3);
    assert_eq!(v["resampled"], true);
    assert_eq!(v["jaccard"].as_f64(), Some(0.5));
    assert_eq!(v["real_area_m2"].as_f64(), Some(500.0));
}

/// Mapped lava off the simulated raster counts as missed, and the score says how much of it
/// there is: a run on that terrain could not have reached it.
#[test]
fn score_counts_and_warns_of_mapped_lava_off_the_simulated_raster() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Mapped: 4 x 2 cells of 10 m from (0, 0), lava in the whole south row (4 cells).
    let real = asc(0.0, 0.0, 10.0, &["0000", "1111"]);
    // Simulated: 5 m cells over the west half only (x 0..20), lava everywhere on it.
    let sim = asc(0.0, 0.0, 5.0, &["1111", "1111", "1111", "1111"]);
    let (rp, sp) = (dir.path().join("real.asc"), dir.path().join("sim.asc"));
    std::fs::write(&rp, real).expect("write");
    std::fs::write(&sp, sim).expect("write");
    let (s, r) = (sp.to_str().expect("u"), rp.to_str().expect("u"));
    let v = score_json(&sp, &rp, "0", &[]);
    // West half: both rows lava in the simulation; the mapped south row's two west cells
    // hit, its two east cells (off the simulated raster) missed, the north row's two west
    // cells simulated only.
    assert_eq!(v["true_positive"], 2);
    assert_eq!(v["false_negative"], 2);
    assert_eq!(v["false_positive"], 2);
    assert_eq!(v["real_lava_outside_sim"], 2);
    let o = lavascape(&["score", s, r]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("2 of the 4 mapped lava cells (200 m^2) lie off the simulated raster"),
        "{err}"
    );
    // A simulation that covers the mapped grid: nothing off it, no warning.
    let whole = asc(0.0, 0.0, 5.0, &["00000000"; 4]);
    std::fs::write(&sp, whole).expect("write");
    assert_eq!(score_json(&sp, &rp, "0", &[])["real_lava_outside_sim"], 0);
    assert!(!String::from_utf8_lossy(&lavascape(&["score", s, r]).stderr).contains("warning"));
}

/// `--vent`: how far each flow reaches from the vent, over the lava connected to it (a lone
/// mapped cell beyond a gap does not count), each on its own grid.
#[test]
fn score_compares_flow_lengths_from_the_vent() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Mapped: 8 x 3 cells of 10 m; lava from the vent's cell (0, 1) east to (4, 1), and a
    // lone cell at (7, 1).
    let real = asc(0.0, 0.0, 10.0, &["00000000", "11111001", "00000000"]);
    // Simulated: 5 m cells, lava on rows 2-3 from column 0 to 11 (cell centres up to
    // x = 57.5 m, y = 17.5 and 12.5 m).
    let mut rows = vec!["0000000000000000"; 6];
    rows[2] = "1111111111110000";
    rows[3] = "1111111111110000";
    let sim = asc(0.0, 0.0, 5.0, &rows);
    let (rp, sp) = (dir.path().join("real.asc"), dir.path().join("sim.asc"));
    std::fs::write(&rp, real).expect("write");
    std::fs::write(&sp, sim).expect("write");
    let args = |extra: &[&'static str]| {
        let mut a = vec![
            "score".to_string(),
            sp.to_str().expect("u").to_string(),
            rp.to_str().expect("u").to_string(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |a: Vec<String>| {
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = lavascape(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o.stdout
    };
    // The vent at the centre of mapped cell (0, 1): (5, 15).
    let v: serde_json::Value =
        serde_json::from_slice(&run(args(&["--vent", "5,15", "--json"]))).expect("json");
    let real_m = v["real_flow_length_m"].as_f64().expect("real length");
    let sim_m = v["sim_flow_length_m"].as_f64().expect("sim length");
    assert!((real_m - 40.0).abs() < 1e-9, "mapped {real_m}");
    let want = (52.5f64.powi(2) + 2.5f64.powi(2)).sqrt();
    assert!((sim_m - want).abs() < 1e-9, "simulated {sim_m} vs {want}");
    let text = String::from_utf8(run(args(&["--vent", "5,15"]))).expect("utf8");
    assert!(
        text.contains(
            "flow length from the vent: simulated 53 m, mapped 40 m (simulated / mapped 1.314)"
        ),
        "{text}"
    );
    // Without a vent, no lengths.
    let v: serde_json::Value = serde_json::from_slice(&run(args(&["--json"]))).expect("json");
    assert!(v.get("real_flow_length_m").is_none());
    // A vent that is not X,Y is refused by the parser.
    let o = lavascape(&["score", "a.asc", "b.asc", "--vent", "5"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected X,Y"));
    // Nor one that is not a number.
    let o = lavascape(&["score", "a.asc", "b.asc", "--vent", "nan,5"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("'nan' is not a finite number"));
    // A vent off the rasters (both are 80 x 30 m) was measured from the lava nearest to it,
    // however far: refused, naming the first raster it is off.
    let map = dir.path().join("agreement.png");
    let mut a = args(&["--vent", "5,45", "--map"]);
    a.push(map.to_str().expect("u").to_string());
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = lavascape(&refs);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--vent 5,45 is outside")
            && err.contains("sim.asc (x 0.0..80.0, y 0.0..30.0)"),
        "{err}"
    );
    assert!(!map.exists(), "a refused score writes no map");
}

#[test]
fn the_mapped_piton_flow_scores_one_against_itself() {
    let Some(t) = common::terrains() else {
        return;
    };
    let mask = t.join("piton-de-la-fournaise/lavaflow_mask.asc");
    let m = mask.to_str().expect("u");
    let o = lavascape(&["score", m, m, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["jaccard"].as_f64(), Some(1.0));
    assert!(v["real_area_m2"].as_f64().expect("area") > 1e5, "{v}");
    assert_eq!(v["false_positive"], 0);
}

/// A mapped outline as a shapefile (Piton's) is refused as a raster with the gdal_rasterize
/// command onto the simulated raster's grid, filled in; that command's raster scores 1
/// against the mapped mask rasterized for the shared data.
#[test]
fn a_vector_outline_gets_the_command_that_rasterizes_it() {
    let (Some(t), true) = (common::terrains(), common::have_gdal()) else {
        return;
    };
    let mask = t.join("piton-de-la-fournaise/lavaflow_mask.asc");
    let outline = t.join("piton-de-la-fournaise/lavaflow_outline.shp");
    let (m, shp) = (mask.to_str().expect("u"), outline.to_str().expect("u"));
    let o = lavascape(&["score", m, shp]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("a vector file (an ESRI shapefile)"), "{err}");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("outline.tif");
    common::run_suggested(&err, "`gdal_rasterize", &[("OUT.tif", &out)], "-q");
    let o = lavascape(&["score", m, out.to_str().expect("u"), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["jaccard"].as_f64(), Some(1.0), "{v}");
    // Any command reading a DEM says what to do with one too.
    let o = lavascape(&["info", shp]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("vector file") && err.contains("gdal_rasterize"),
        "{err}"
    );
}

/// Runs a scene's first 5,000 model units into `out` and returns its first eruption's report.
fn run_quick(scene: &Path, out: &Path) -> serde_json::Value {
    let o = lavascape(&[
        "run",
        scene.to_str().expect("utf8"),
        "--quick",
        "--out",
        out.to_str().expect("utf8"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).expect("report"))
            .expect("json");
    report["eruptions"][0].clone()
}

/// `lavascape score SIM REAL --sim-threshold T --json [extra]`, parsed.
fn score_json(sim: &Path, real: &Path, threshold: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "score",
        sim.to_str().expect("utf8"),
        real.to_str().expect("utf8"),
        "--sim-threshold",
        threshold,
        "--json",
    ];
    args.extend(extra);
    let o = lavascape(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("json")
}

/// The real Piton scene (`examples/piton_eruption.toml`, its first 5,000 model units with
/// `--quick`) runs and its footprint is scored against the mapped flow: it starts where the
/// mapped flow starts (most simulated lava cells are in it).
#[test]
fn the_piton_scene_runs_and_scores_against_the_mapped_flow() {
    let Some(t) = common::terrains() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = dir.path().join("piton");
    let e = run_quick(&root.join("examples/piton_eruption.toml"), &out);
    assert!(e["volume_error"].as_f64().expect("ve") < 1e-3);
    assert_eq!(e["particles_lost"], 0);
    let map = dir.path().join("agreement.png");
    let s = score_json(
        &out.join("thickness.tif"),
        &t.join("piton-de-la-fournaise/lavaflow_mask.asc"),
        "0.15",
        &["--map", map.to_str().expect("utf8")],
    );
    let precision = s["precision"].as_f64().expect("precision");
    let jaccard = s["jaccard"].as_f64().expect("jaccard");
    assert!(precision > 0.3, "precision {precision}");
    assert!(jaccard > 0.03 && jaccard < 1.0, "jaccard {jaccard}");
    assert!(image::open(&map).is_ok(), "agreement map written");
}

/// The Marcath scene (`examples/marcath_eruption.toml`, first 5,000 model units) with the
/// paper preset and with `preset = "basalt"`: both start inside the mapped field (most of
/// their lava cells are in it), conserve volume, and the basalt preset's lava runs farther.
#[test]
fn the_marcath_scene_runs_and_the_basalt_preset_runs_farther() {
    if common::terrains().is_none() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let paper =
        std::fs::read_to_string(root.join("examples/marcath_eruption.toml")).expect("scene");
    let basalt = paper.replace("preset = \"paper\"", "preset = \"basalt\"");
    assert_ne!(paper, basalt);
    let mut runouts = vec![];
    for (name, text) in [("paper", paper), ("basalt", basalt)] {
        // The scene's DEM path is relative to examples/; the copy names it absolutely.
        let scene = dir.path().join(format!("{name}.toml"));
        let dem = root.join("terrains/marcath/pre_eruption.tif");
        let text = text.replace(
            "../terrains/marcath/pre_eruption.tif",
            dem.to_str().expect("utf8"),
        );
        std::fs::write(&scene, text).expect("write scene");
        let out = dir.path().join(name);
        let e = run_quick(&scene, &out);
        assert!(e["volume_error"].as_f64().expect("ve") < 1e-3, "{name}");
        runouts.push(e["runout_m"].as_f64().expect("runout"));
        let s = score_json(
            &out.join("thickness.tif"),
            &root.join("terrains/marcath/lavafield.tif"),
            "0.2",
            &[],
        );
        let precision = s["precision"].as_f64().expect("precision");
        assert!(precision > 0.4, "{name}: precision {precision}");
    }
    assert!(
        runouts[1] > 1.5 * runouts[0],
        "basalt runout {} m vs paper {} m",
        runouts[1],
        runouts[0]
    );
}

/// A mapped flow without georeferencing (the shared Marcath outline, a MATLAB TIFF) is
/// placed by the reader's flags: against the project's georeferenced copy of the same
/// outline it scores 1 once placed, and unplaced it is refused with the flags to use.
#[test]
fn an_unplaced_mask_is_placed_by_the_readers_flags() {
    let Some(t) = common::terrains() else { return };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let placed = root.join("terrains/marcath/lavafield.tif");
    let raw = t.join("marcath/lavafield.tif");
    let (p, r) = (placed.to_str().expect("u"), raw.to_str().expect("u"));
    let o = lavascape(&["score", p, r]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("do not overlap") && err.contains("--cell-size and --origin"),
        "{err}"
    );
    let info = lavascape::dem::read_dem(&placed, &Default::default()).expect("placed mask");
    let (x0, y0, _, _) = info.dem.bounds();
    let tr = info.dem.transform;
    let o = lavascape(&[
        "score",
        p,
        r,
        "--cell-size",
        &format!("{},{}", tr.cell_width, tr.cell_height),
        "--origin",
        &format!("{x0},{y0}"),
        "--epsg",
        "32611",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["jaccard"].as_f64(), Some(1.0), "{v}");
    let lava = info.dem.values().iter().filter(|&&z| z > 0.0).count();
    assert!(lava > 1000, "{lava} lava cells");
    assert_eq!(v["true_positive"].as_u64(), Some(lava as u64));
}

/// A threshold that is not a number is refused before any file is read; a negative one
/// under every value makes the whole grid lava, and the score says so.
#[test]
fn score_refuses_a_threshold_that_is_not_a_number_and_warns_of_one_below_every_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    let real = asc(0.0, 0.0, 10.0, &["100", "110"]);
    let sim = asc(0.0, 0.0, 10.0, &["100", "000"]);
    let (rp, sp) = (dir.path().join("real.asc"), dir.path().join("sim.asc"));
    std::fs::write(&rp, real).expect("write");
    std::fs::write(&sp, sim).expect("write");
    let (s, r) = (sp.to_str().expect("u"), rp.to_str().expect("u"));
    for (flag, value) in [("--sim-threshold", "NaN"), ("--real-threshold", "inf")] {
        let o = lavascape(&["score", s, r, flag, value]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&format!("{flag} {value}")), "{err}");
        assert!(err.contains("must be a number"), "{err}");
    }
    // -1 on the simulated 0/1 grid: all 6 cells simulated lava, 3 of them mapped.
    let v = score_json(&sp, &rp, "-1", &[]);
    assert_eq!(v["true_positive"], 3);
    assert_eq!(v["false_positive"], 3);
    assert_eq!(v["jaccard"].as_f64(), Some(0.5));
    let o = lavascape(&["score", s, r, "--sim-threshold", "-1"]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(
            "every one of the 6 cells compared counts as simulated lava: --sim-threshold -1"
        ),
        "{err}"
    );
    assert!(!err.contains("mapped lava:"), "{err}");
    // The default threshold: no warning.
    let o = lavascape(&["score", s, r]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"));
}
