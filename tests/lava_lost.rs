//! Lava carried off the DEM: every command that runs eruptions (`run`, `ensemble`,
//! `tradeoff`, `calibrate`) counts it, records it and warns of it, naming the edge the
//! deposit reaches; a flow that stays on the DEM is warned of by none.

mod common;

use std::path::{Path, PathBuf};

use common::lavascape;
use serde_json::Value;

/// A 30 x 30 incline of `slope` degrees falling east, a vent in column `vent_col` of row 15.
fn incline_scene(dir: &Path, vent_col: u32, slope: u32) -> PathBuf {
    let scene = dir.join(format!("s{vent_col}_{slope}.toml"));
    std::fs::write(
        &scene,
        format!(
            "[terrain]\nsynthetic = \"incline\"\nsize = 30\nslope = {slope}\n\
             [[eruption]]\nvent_cell = [{vent_col}, 15]\nparticles_per_burst = 5\n\
             burst_interval_steps = 50\nsteps = 3000\n[output]\nviews = []\n"
        ),
    )
    .expect("write");
    scene
}

/// `lavascape ARGS...`, which must succeed: its stderr.
fn stderr_of(args: &[&str]) -> String {
    let o = lavascape(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf8")
}

/// What the warnings say of `lost` of `emitted` particles out of `m3` erupted, past the
/// east edge.
fn lost_east(lost: u64, emitted: u64, m3: f64) -> String {
    let share = lost as f64 / emitted as f64;
    format!(
        "{lost} of its {emitted} particles ({:.1} %, {:.0} of the {m3:.0} m^3 erupted) left the DEM (its deposit reaches the DEM's east edge)",
        100.0 * share,
        m3 * share
    )
}

/// `run --quick` (5,000 model units: the whole eruption): its first eruption's report and
/// its stderr.
fn run(scene: &Path, out: &Path) -> (Value, String) {
    let err = stderr_of(&["run", path(scene), "--quick", "--out", path(out)]);
    let report = common::report_without_wall_times(&out.join("report.json"));
    (report["eruptions"][0].clone(), err)
}

#[test]
fn lava_that_leaves_the_dem_is_warned_about_with_the_edge_it_reached() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Near the east edge of a 30-degree incline that falls east.
    let (e, err) = run(&incline_scene(dir.path(), 24, 30), &dir.path().join("out"));
    let (lost, emitted) = (
        e["particles_lost"].as_u64().expect("lost"),
        e["particles_emitted"].as_u64().expect("emitted"),
    );
    assert!(lost * 10 > emitted, "{lost} of {emitted} lost");
    assert_eq!(e["edges_reached"], serde_json::json!(["east"]));
    let m3 = e["erupted_volume_m3"].as_f64().expect("m3");
    let want = format!(
        "eruption 1: {} and are not in its deposit",
        lost_east(lost, emitted, m3)
    );
    assert!(err.contains(&want), "{err}\nwanted: {want}");
    // On the flat plane's middle (an incline of 0 degrees) the lava stays.
    let (e, err) = run(&incline_scene(dir.path(), 15, 0), &dir.path().join("flat"));
    assert_eq!(e["particles_lost"], 0);
    assert_eq!(e["edges_reached"], serde_json::json!([]));
    assert!(!err.contains("left the DEM"), "{err}");
}

/// An ensemble records each member's lost lava in ensemble.json and warns of each member
/// that lost 1 % or more; member 0 is the scene's own run, so it lost what `run` lost.
#[test]
fn an_ensemble_warns_of_the_members_whose_lava_left_the_dem() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = incline_scene(dir.path(), 24, 30);
    let (e, _) = run(&scene, &dir.path().join("run"));
    let out = dir.path().join("ens");
    let err = stderr_of(&[
        "ensemble",
        path(&scene),
        "--quick",
        "--members",
        "2",
        "--out",
        path(&out),
    ]);
    let text = std::fs::read_to_string(out.join("ensemble.json")).expect("ensemble.json");
    let summary: Value = serde_json::from_str(&text).expect("json");
    for (k, m) in summary["members"]
        .as_array()
        .expect("members")
        .iter()
        .enumerate()
    {
        let lost = &m["lava_lost"];
        let (n, emitted) = (
            lost["particles"].as_u64().expect("particles"),
            lost["emitted"].as_u64().expect("emitted"),
        );
        assert_eq!(m["particles_lost"].as_u64(), Some(n));
        assert_eq!(lost["edges"], serde_json::json!(["east"]), "member {k}");
        assert!(n * 10 > emitted, "member {k}: {n} of {emitted}");
        let want = format!(
            "member {k}: {} and are not in its deposit",
            lost_east(n, emitted, lost["erupted_m3"].as_f64().expect("m3"))
        );
        assert!(err.contains(&want), "{err}\nwanted: {want}");
    }
    let member0 = &summary["members"][0]["lava_lost"];
    assert_eq!(member0["particles"], e["particles_lost"]);
    assert_eq!(member0["emitted"], e["particles_emitted"]);
}

/// `tradeoff` writes each run's lost particles in its CSV's last column and warns of a run
/// that lost 1 % or more, by its setting.
#[test]
fn tradeoff_counts_and_warns_of_lava_that_left_the_dem() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = incline_scene(dir.path(), 24, 30);
    let out = dir.path().join("trade");
    let err = stderr_of(&[
        "tradeoff",
        path(&scene),
        "--quick",
        "--levels",
        "1",
        "--dts",
        "0.5",
        "--out",
        path(&out),
    ]);
    let csv = std::fs::read_to_string(out.join("tradeoff.csv")).expect("csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header.last(), Some(&"particles_lost"), "{csv}");
    let row: Vec<&str> = lines.next().expect("a row").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let lost: u64 = row[col("particles_lost")].parse().expect("lost");
    let particles: u64 = row[col("particles")].parse().expect("particles");
    assert!(lost * 10 > particles, "{csv}");
    let report = common::report_without_wall_times(&out.join("runs/level0_dt0.5/report.json"));
    let e = &report["eruptions"][0];
    assert_eq!(e["particles_lost"].as_u64(), Some(lost));
    let want = format!(
        "level 0 ({:.3} m particles, dt 0.5, exact kernel, particle similarity): {} and are not in its deposit",
        row[col("spacing_m")].parse::<f64>().expect("spacing"),
        lost_east(
            lost,
            particles,
            e["erupted_volume_m3"].as_f64().expect("m3")
        )
    );
    assert!(err.contains(&want), "{err}\nwanted: {want}");
}

/// `calibrate` writes each trial's lost particles in trials.csv and warns where its best
/// trial's deposit lacks lava that left the DEM (trial 0 is the scene itself, the mapped
/// flow here, so it scores 1 and is the best).
#[test]
fn calibrate_warns_when_its_best_trial_lost_lava_off_the_dem() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = incline_scene(dir.path(), 24, 30);
    let (e, _) = run(&scene, &dir.path().join("truth"));
    let out = dir.path().join("cal");
    let err = stderr_of(&[
        "calibrate",
        path(&scene),
        "--real",
        path(&dir.path().join("truth/thickness.tif")),
        "--params",
        "b_v",
        "--budget",
        "2",
        "--quick",
        "--out",
        path(&out),
    ]);
    let csv = std::fs::read_to_string(out.join("trials.csv")).expect("csv");
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows[0],
        ["trial", "b_v", "jaccard", "wall_s", "particles_lost"]
    );
    assert_eq!(rows[1][2], "1.0000", "{csv}");
    let lost = e["particles_lost"].as_u64().expect("lost");
    assert_eq!(rows[1][4].parse::<u64>().ok(), Some(lost), "{csv}");
    let want = format!(
        "the best trial (0): {} and are not in its deposit, so were not scored",
        lost_east(
            lost,
            e["particles_emitted"].as_u64().expect("emitted"),
            e["erupted_volume_m3"].as_f64().expect("m3")
        )
    );
    assert!(err.contains(&want), "{err}\nwanted: {want}");
}
