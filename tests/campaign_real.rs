//! Campaigns end to end: five eruptions on a real DEM read by GDAL, and kill/resume.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{gdalinfo, have_gdal, terrains};
use lavascape::campaign::checkpoint::Checkpoint;
use lavascape::dem::{ReadOptions, read_dem};

fn values(p: &Path) -> Vec<f32> {
    read_dem(p, &ReadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"))
        .dem
        .values()
        .to_vec()
}

#[test]
fn five_eruptions_on_st_helens_export_a_dem_gdal_reads_and_that_adds_up() {
    let Some(t) = terrains() else { return };
    let input = t.join("st-helens-dome/msh_2.tif");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut scene = format!("[terrain]\ndem = \"{}\"\n", input.display());
    // Vents on the crater floor and the dome's flanks (map coordinates, EPSG:26910).
    for (k, (x, y)) in [
        (562400.0, 5117400.0),
        (562500.0, 5117300.0),
        (562700.0, 5117500.0),
        (562300.0, 5117200.0),
        (562600.0, 5117200.0),
    ]
    .iter()
    .enumerate()
    {
        scene.push_str(&format!(
            "[[eruption]]\nvent = [{x}, {y}]\nparticles_per_burst = 25\nburst_interval_steps = 200\nsteps = {}\n",
            1500 + 200 * k
        ));
    }
    let scene_path = dir.path().join("msh.toml");
    std::fs::write(&scene_path, scene).expect("write scene");
    let out = dir.path().join("out");
    let o = common::lavascape(&[
        "run",
        scene_path.to_str().expect("u"),
        "--out",
        out.to_str().expect("u"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = values(&input);
    let after = values(&out.join("dem_final.tif"));
    let total = values(&out.join("thickness.tif"));
    let mut summed = vec![0.0f64; before.len()];
    for k in 1..=5 {
        for (s, v) in summed
            .iter_mut()
            .zip(values(&out.join(format!("eruption_{k}/thickness.tif"))))
        {
            *s += v as f64;
        }
    }
    let mut max_dev: f64 = 0.0;
    for i in 0..before.len() {
        max_dev = max_dev.max(((after[i] - before[i]) as f64 - total[i] as f64).abs());
        assert!(
            (summed[i] - total[i] as f64).abs() < 1e-4,
            "thickness.tif is the sum of the eruptions'"
        );
    }
    let gained: f64 = total.iter().map(|&v| v as f64).sum::<f64>() * 100.0;
    eprintln!(
        "St Helens: 5 eruptions deposited {gained:.0} m3, max |dem_final - input - thickness| = {max_dev:.2e} m"
    );
    assert!(gained > 0.0);
    assert!(
        max_dev < 1e-3,
        "dem_final - input = summed deposits, up to f32 rounding: {max_dev}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    for e in report["eruptions"].as_array().expect("list") {
        assert!(e["volume_error"].as_f64().expect("number") < 0.01);
    }
    if !have_gdal() {
        return;
    }
    let (a, b) = (gdalinfo(&out.join("dem_final.tif")), gdalinfo(&input));
    assert_eq!(a["geoTransform"], b["geoTransform"]);
    assert!(
        a["coordinateSystem"]["wkt"]
            .as_str()
            .expect("wkt")
            .contains("ID[\"EPSG\",26910]]")
    );
    assert_eq!(a["size"], b["size"]);
}

#[test]
fn a_killed_campaign_resumes_to_the_same_dem() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let mut scene = format!(
        "[terrain]\ndem = \"{}\"\n[output]\ncheckpoint_every = 1500\n",
        root.join("terrains/paper_cone.tif").display()
    );
    for _ in 0..2 {
        scene.push_str("[[eruption]]\nvent_cell = [99.5, 99.5]\nparticles_per_burst = 25\nburst_interval_steps = 250\nsteps = 4000\n");
    }
    let scene_path = dir.path().join("s.toml");
    std::fs::write(&scene_path, &scene).expect("write");
    let bin = env!("CARGO_BIN_EXE_lavascape");
    let whole = dir.path().join("whole");
    let killed = dir.path().join("killed");
    let st = Command::new(bin)
        .args([
            "run",
            scene_path.to_str().expect("u"),
            "--out",
            whole.to_str().expect("u"),
            "-q",
        ])
        .status()
        .expect("run");
    assert!(st.success());
    let mut child = Command::new(bin)
        .args([
            "run",
            scene_path.to_str().expect("u"),
            "--out",
            killed.to_str().expect("u"),
            "-q",
        ])
        .spawn()
        .expect("spawn");
    let ckpt = killed.join("checkpoint.bin");
    let start = Instant::now();
    while !ckpt.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let c = Checkpoint::load(&ckpt).expect("the checkpoint survives SIGKILL intact");
    assert_eq!(c.eruption, 0, "killed during the first eruption");
    assert!(c.in_progress.is_some(), "mid-eruption state saved");
    assert!(!killed.join("dem_final.tif").exists());
    let st = Command::new(bin)
        .args([
            "run",
            scene_path.to_str().expect("u"),
            "--out",
            killed.to_str().expect("u"),
            "-q",
            "--resume",
        ])
        .status()
        .expect("resume");
    assert!(st.success());
    assert_eq!(
        values(&killed.join("dem_final.tif")),
        values(&whole.join("dem_final.tif")),
        "resumed DEM differs"
    );
    let strip = |p: &Path| common::report_without_wall_times(p);
    assert_eq!(
        strip(&killed.join("report.json")),
        strip(&whole.join("report.json"))
    );
    // A different scene refuses the checkpoint.
    std::fs::write(&scene_path, scene.replace("steps = 4000", "steps = 4001")).expect("write");
    let o = common::lavascape(&[
        "run",
        scene_path.to_str().expect("u"),
        "--out",
        killed.to_str().expect("u"),
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another scene"));
}

/// A campaign stopped after its first eruption and resumed draws the same `deposits.png` as
/// one never stopped: the eruptions before the resume are read back from their
/// `eruption_K/thickness.tif`, the later ones taken from the run.
#[test]
fn a_campaign_resumed_after_an_eruption_draws_the_same_deposit_map() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let mut scene = format!(
        "[terrain]\ndem = \"{}\"\n[output]\ncheckpoint_every = 500\nviews = []\nterrain_mesh = false\n",
        root.join("terrains/paper_cone.tif").display()
    );
    for vent in ["[99.5, 99.5]", "[105.5, 95.5]"] {
        scene.push_str(&format!(
            "[[eruption]]\nvent_cell = {vent}\nparticles_per_burst = 25\nburst_interval_steps = 250\nsteps = 3000\n"
        ));
    }
    let scene_path = dir.path().join("s.toml");
    std::fs::write(&scene_path, &scene).expect("write");
    let bin = env!("CARGO_BIN_EXE_lavascape");
    let run = |out: &Path, resume: bool| {
        let mut c = Command::new(bin);
        c.args(["run", scene_path.to_str().expect("u"), "-q", "--out"])
            .arg(out);
        if resume {
            c.arg("--resume");
        }
        c
    };
    let whole = dir.path().join("whole");
    assert!(run(&whole, false).status().expect("run").success());
    let stopped = dir.path().join("stopped");
    let mut child = run(&stopped, false).spawn().expect("spawn");
    let ckpt = stopped.join("checkpoint.bin");
    let start = Instant::now();
    loop {
        let done = ckpt.exists() && Checkpoint::load(&ckpt).is_ok_and(|c| c.eruption >= 1);
        if done {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the first eruption did not end"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    child.wait().expect("reaped");
    assert!(stopped.join("eruption_1/thickness.tif").is_file());
    assert!(run(&stopped, true).status().expect("resume").success());
    assert_eq!(
        values(&stopped.join("dem_final.tif")),
        values(&whole.join("dem_final.tif"))
    );
    let png = |p: &Path| std::fs::read(p.join("deposits.png")).expect("deposits.png");
    assert_eq!(png(&stopped), png(&whole), "the deposit maps differ");
    // Both eruptions laid lava for the map to colour.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("report.json")).expect("report"))
            .expect("json");
    for e in 0..2 {
        let area = report["eruptions"][e]["footprint_area_m2"].as_f64();
        assert!(
            area.is_some_and(|a| a > 10.0),
            "eruption {}: {area:?}",
            e + 1
        );
    }
}
