//! `lavascape tradeoff`: every setting keeps the physical eruption (same erupted volume), the
//! finest run is the reference, and the CSV and plot are written (`bench`: tests/bench.rs).

mod common;

use common::lavascape;

const SCENE: &str = "[terrain]\nsynthetic = \"incline\"\nsize = 60\nslope = 12\n[[eruption]]\nvent_cell = [15, 30]\nparticles_per_burst = 4\nburst_interval_steps = 200\nsteps = 2500\n";

/// Runs `lavascape tradeoff` on SCENE with `args`; returns the temporary folder (kept alive),
/// the output folder, the CSV header and its rows.
fn run_tradeoff(
    args: &[&str],
) -> (
    tempfile::TempDir,
    std::path::PathBuf,
    Vec<String>,
    Vec<Vec<String>>,
) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let out = dir.path().join("to");
    let mut all = vec![
        "tradeoff",
        scene.to_str().expect("u"),
        "--out",
        out.to_str().expect("u"),
        "-q",
    ];
    all.extend_from_slice(args);
    let o = lavascape(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("tradeoff.csv")).expect("csv");
    let mut lines = csv.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (dir, out, header, rows)
}

#[test]
fn tradeoff_keeps_the_volume_and_compares_with_the_finest_run() {
    let (_dir, out, header, rows) = run_tradeoff(&["--levels", "3", "--dts", "0.5,0.25"]);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    assert_eq!(rows.len(), 6, "3 levels x 2 dts");
    let f = |r: &Vec<String>, name: &str| -> f64 { r[col(name)].parse().expect(name) };
    let reference = rows
        .iter()
        .find(|r| r[col("level")] == "2" && r[col("dt")] == "0.25")
        .expect("reference row");
    assert_eq!(f(reference, "footprint_jaccard"), 1.0);
    assert_eq!(f(reference, "runout_error"), 0.0);
    assert_eq!(f(reference, "thickness_rmse_m"), 0.0);
    assert_eq!(f(reference, "flow_length_error"), 0.0);
    let p0 = rows
        .iter()
        .find(|r| r[col("level")] == "0")
        .map(|r| f(r, "particles"))
        .expect("level 0");
    for r in &rows {
        let j = f(r, "footprint_jaccard");
        assert!((0.0..=1.0).contains(&j), "jaccard {j}");
        // Every setting erupts the same cubic metres.
        assert!(
            f(r, "volume_error") < 1e-3,
            "volume error {}",
            f(r, "volume_error")
        );
        // Level k has 2^k times the particles of level 0.
        let k: i32 = r[col("level")].parse().expect("level");
        assert_eq!(f(r, "particles"), p0 * 2f64.powi(k));
        assert!(f(r, "wall_s") > 0.0);
    }
    let png = image::open(out.join("tradeoff.png"))
        .expect("plot")
        .to_rgb8();
    assert_eq!((png.width(), png.height()), (960, 600));
    // The plot shows coloured points (not only the white background and grey grid).
    let coloured = png
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0;
            r.max(g).max(b) - r.min(g).min(b) > 80
        })
        .count();
    assert!(coloured > 6 * 50, "{coloured} coloured pixels");
}

/// `--noise N` runs the reference N more times, k x 1e-6 K hotter: rows with perturbed_k
/// 1e-6 .. N x 1e-6 at the reference's setting, the same cubic metres, a flow that the
/// perturbation did move, and the noise floor (their lowest and highest Jaccard) printed.
#[test]
fn tradeoff_measures_the_noise_floor_of_its_reference() {
    let (_dir, out, header, rows) =
        run_tradeoff(&["--levels", "1", "--dts", "0.5", "--noise", "3"]);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let f = |r: &Vec<String>, name: &str| -> f64 { r[col(name)].parse().expect(name) };
    assert_eq!(rows.len(), 4, "the reference and 3 copies");
    assert_eq!(f(&rows[0], "perturbed_k"), 0.0);
    assert_eq!(f(&rows[0], "footprint_jaccard"), 1.0);
    let mut moved = 0;
    for (k, r) in rows.iter().enumerate().skip(1) {
        assert_eq!(f(r, "perturbed_k"), k as f64 * 1e-6);
        for same in ["level", "spacing_m", "dt", "kernel", "particles", "steps"] {
            assert_eq!(r[col(same)], rows[0][col(same)], "{same}");
        }
        assert!(f(r, "volume_error") < 1e-9, "the same eruption");
        let j = f(r, "footprint_jaccard");
        assert!((0.0..=1.0).contains(&j), "{j}");
        moved += usize::from(f(r, "thickness_rmse_m") > 0.0);
    }
    assert!(
        moved >= 2,
        "the perturbation moved {moved} of 3 copies' lava"
    );
    assert!(out.join("runs/noise3/thickness.tif").is_file());
    // The text output names the floor: the copies' lowest and highest Jaccard.
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let o = lavascape(&[
        "tradeoff",
        scene.to_str().expect("u"),
        "--out",
        dir.path().join("to").to_str().expect("u"),
        "--levels",
        "1",
        "--dts",
        "0.5",
        "--noise",
        "3",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    let js: Vec<f64> = rows[1..]
        .iter()
        .map(|r| f(r, "footprint_jaccard"))
        .collect();
    let (lo, hi) = js
        .iter()
        .fold((f64::INFINITY, 0f64), |(lo, hi), &j| (lo.min(j), hi.max(j)));
    assert!(
        text.contains(&format!(
            "noise floor: the reference's 3 perturbed copies agree with it at Jaccard {lo:.4}-{hi:.4}"
        )),
        "{text}"
    );
    let o = lavascape(&[
        "tradeoff",
        scene.to_str().expect("u"),
        "--out",
        "x",
        "--noise",
        "17",
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--noise must be 0..=16"));
}

#[test]
fn tradeoff_compares_the_fast_kernel_with_the_exact_reference() {
    let (_dir, out, header, rows) =
        run_tradeoff(&["--levels", "2", "--dts", "0.5", "--kernels", "exact,fast"]);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    assert_eq!(rows.len(), 4, "2 levels x 1 dt x 2 kernels");
    let f = |r: &Vec<String>, name: &str| -> f64 { r[col(name)].parse().expect(name) };
    let row = |level: &str, kernel: &str| {
        rows.iter()
            .find(|r| r[col("level")] == level && r[col("kernel")] == kernel)
            .unwrap_or_else(|| panic!("row {level} {kernel}"))
    };
    assert_eq!(f(row("1", "exact"), "footprint_jaccard"), 1.0);
    let fast = row("1", "fast");
    // Not the same bits, but the same flow: most of the footprint is shared (measured: the
    // same footprint nodes, 1.0).
    let j = f(fast, "footprint_jaccard");
    assert!((0.8..=1.0).contains(&j), "fast kernel jaccard {j}");
    assert!(f(fast, "volume_error") < 1e-3);
    assert_eq!(f(fast, "particles"), f(row("1", "exact"), "particles"));
    assert!(
        out.join("runs")
            .join("level1_dt0.5_fast")
            .join("thickness.tif")
            .is_file()
    );
    assert!(
        out.join("runs")
            .join("level1_dt0.5")
            .join("thickness.tif")
            .is_file()
    );
}

/// `--similarity particle,physical`: a row per similarity; at the finest level the physical
/// rescaling is the identity, so its row is the particle run's (one run, reused); at the
/// coarser level the rescaled run is another flow with the same volume.
#[test]
fn tradeoff_compares_physically_rescaled_coarse_runs() {
    let (_dir, out, header, rows) = run_tradeoff(&[
        "--levels",
        "2",
        "--dts",
        "0.5",
        "--similarity",
        "particle,physical",
    ]);
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    assert_eq!(rows.len(), 4, "2 levels x 1 dt x 2 similarities");
    let row = |level: &str, similarity: &str| {
        rows.iter()
            .find(|r| r[col("level")] == level && r[col("similarity")] == similarity)
            .unwrap_or_else(|| panic!("row {level} {similarity}"))
    };
    let f = |r: &Vec<String>, name: &str| -> f64 { r[col(name)].parse().expect(name) };
    let (fine, fine_phys) = (row("1", "particle"), row("1", "physical"));
    for name in [
        "footprint_jaccard",
        "wall_s",
        "runout_m",
        "volume_m3",
        "steps",
        "flow_length_m",
    ] {
        assert_eq!(f(fine, name), f(fine_phys, name), "{name}");
    }
    assert_eq!(f(fine, "footprint_jaccard"), 1.0);
    let (coarse, coarse_phys) = (row("0", "particle"), row("0", "physical"));
    assert_eq!(f(coarse, "particles"), f(coarse_phys, "particles"));
    assert!(f(coarse_phys, "volume_error") < 1e-3);
    assert!(
        f(coarse, "thickness_rmse_m") != f(coarse_phys, "thickness_rmse_m")
            || f(coarse, "runout_m") != f(coarse_phys, "runout_m"),
        "the rescaled parameters change the coarse flow"
    );
    let runs = out.join("runs");
    assert!(
        runs.join("level0_dt0.5_physical")
            .join("thickness.tif")
            .is_file()
    );
    assert!(
        !runs.join("level1_dt0.5_physical").exists(),
        "the finest run is reused"
    );
    // Each run's report records the parameters it ran with: the coarse rescaled run's
    // cohesion is the scene's times s = finest / coarse = 2^(-1/3), its viscosity times s^1.5.
    let model = |dir: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(runs.join(dir).join("report.json")).expect("report");
        let v: serde_json::Value = serde_json::from_str(&text).expect("json");
        v["model"].clone()
    };
    let (plain, similar) = (model("level0_dt0.5"), model("level0_dt0.5_physical"));
    let ratio = |k: &str| similar[k].as_f64().expect(k) / plain[k].as_f64().expect(k);
    let s = 2f64.powf(-1.0 / 3.0);
    assert!(
        (ratio("b_d") - s).abs() < 1e-12,
        "b_d ratio {}",
        ratio("b_d")
    );
    assert!((ratio("b_v") - s.powf(1.5)).abs() < 1e-12);
    assert_eq!(ratio("k1"), 1.0);
    // The finest level ran with the scene's own parameters.
    assert_eq!(model("level1_dt0.5"), plain);
    let bad = lavascape(&["tradeoff", "x.toml", "--out", "o", "--similarity", "froude"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("use particle or physical"));
}

/// Where stderr is not a terminal (a log), `tradeoff` prints a line as each run starts and
/// at each tenth of it, and `run` one per tenth of an eruption, with the elapsed time and, from the first tenth to
/// the ninth, about how long the rest of the eruption will take; `-q` prints neither.
#[test]
fn long_commands_log_their_progress_where_stderr_is_not_a_terminal() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let scene = scene.to_str().expect("u");
    let out = dir.path().join("to");
    let out = out.to_str().expect("u");
    let o = lavascape(&[
        "tradeoff", scene, "--out", out, "--levels", "2", "--dts", "0.5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let runs: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("run ") && !l.contains(" %"))
        .collect();
    assert_eq!(runs.len(), 2, "{err}");
    // And one at each tenth of a run.
    for k in 1..=2 {
        let tenths: Vec<&str> = err
            .lines()
            .filter_map(|l| l.strip_prefix(&format!("run {k}/2: ")))
            .filter_map(|l| l.split_once(" %").map(|(p, _)| p))
            .collect();
        let expected: Vec<String> = (1..=10).map(|t| (10 * t).to_string()).collect();
        assert_eq!(tenths, expected, "{err}");
    }
    assert!(
        runs[0].starts_with("run 1/2: spacing 0.794 m, dt 0.5"),
        "{}",
        runs[0]
    );
    assert!(runs[1].starts_with("run 2/2: spacing 1.000 m") && runs[1].ends_with(" s)"));

    let run_out = dir.path().join("r");
    let o = lavascape(&["run", scene, "--out", run_out.to_str().expect("u")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let tenths: Vec<String> = err
        .lines()
        .filter_map(|l| l.strip_prefix("eruption 1/1: "))
        .map(|l| l.split(' ').next().unwrap_or_default().to_string())
        .collect();
    let expected: Vec<String> = (0..=10).map(|k| (10 * k).to_string()).collect();
    assert_eq!(tenths, expected, "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("eruption 1/1: "))
        .collect();
    for (k, l) in lines.iter().enumerate() {
        let estimate = l.contains(" s, about ") && l.ends_with(" s left in this eruption)");
        assert_eq!(estimate, (1..=9).contains(&k), "line {k}: {l}");
    }

    let quiet = lavascape(&["run", scene, "-q", "--out", run_out.to_str().expect("u")]);
    assert!(quiet.status.success());
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
}

/// A scene whose DEM lies in a run folder of the trade-off's --out is refused before any
/// run, the DEM unchanged.
#[test]
fn tradeoff_never_writes_over_its_terrain() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cone = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif");
    let bytes = std::fs::read(&cone).expect("cone");
    let dem = dir.path().join("runs/earlier/cone.tif");
    std::fs::create_dir_all(dem.parent().expect("parent")).expect("mkdir");
    std::fs::write(&dem, &bytes).expect("copy");
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "[terrain]\ndem = \"runs/earlier/cone.tif\"\n[[eruption]]\nvent = [100.0, 100.0]\n\
         particles_per_burst = 5\nburst_interval_steps = 100\nsteps = 300\n",
    )
    .expect("scene");
    let o = lavascape(&[
        "tradeoff",
        scene.to_str().expect("utf8"),
        "--out",
        dir.path().to_str().expect("utf8"),
        "--levels",
        "1",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("over its input"), "{err}");
    assert_eq!(std::fs::read(&dem).expect("kept"), bytes);
    assert!(!dir.path().join("tradeoff.csv").exists());
}

/// A setting named twice ran twice into one folder and gave two identical rows: refused,
/// before anything is written.
#[test]
fn tradeoff_refuses_a_setting_named_twice() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let out = dir.path().join("to");
    for (flag, list, says) in [
        ("--dts", "0.5,auto,0.50", "--dts names 0.5 twice"),
        (
            "--kernels",
            "exact,fast,exact",
            "--kernels names exact twice",
        ),
        (
            "--similarity",
            "physical,particle,physical",
            "--similarity names physical twice",
        ),
    ] {
        let o = lavascape(&[
            "tradeoff",
            scene.to_str().expect("u"),
            "--out",
            out.to_str().expect("u"),
            "--levels",
            "1",
            flag,
            list,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(says), "{err}");
        assert!(!out.exists(), "{flag} {list} wrote its folder");
    }
    // Nor does a scene whose DEM cannot be read leave an empty folder.
    let no_dem = dir.path().join("no_dem.toml");
    std::fs::write(
        &no_dem,
        SCENE.replace("synthetic = \"incline\"", "dem = \"nope.tif\""),
    )
    .expect("write");
    let o = lavascape(&[
        "tradeoff",
        no_dem.to_str().expect("u"),
        "--out",
        out.to_str().expect("u"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("nope.tif: the file does not exist"), "{err}");
    assert!(!out.exists(), "a refused trade-off made its folder");
}

/// An interrupted trade-off (Ctrl-C sets the flag; here the progress callback sets it as
/// the third run starts) saves that run's checkpoint and stops; `--resume` reads the
/// finished runs back (their reports as they were, wall times included) and goes on: the
/// rows of an uninterrupted trade-off, but for the wall times, and the same rasters.
#[test]
fn an_interrupted_tradeoff_resumes_to_the_same_rows() {
    use lavascape::campaign::scene::{DtSpec, Scene};
    use lavascape::campaign::tradeoff::{TradeoffPlan, TradeoffRow, run_tradeoff};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = Scene::from_toml(SCENE, dir.path()).expect("scene");
    let plan = TradeoffPlan {
        levels: 2,
        dts: vec![DtSpec::Fixed(0.5), DtSpec::Fixed(0.25)],
        ..Default::default()
    };
    let straight = run_tradeoff(&scene, &dir.path().join("a"), &plan, &mut |_, _, _, _| {})
        .expect("uninterrupted");
    let out = dir.path().join("b");
    let stop = Arc::new(AtomicBool::new(false));
    let stopping = TradeoffPlan {
        interrupt: Some(Arc::clone(&stop)),
        ..plan.clone()
    };
    let err = run_tradeoff(&scene, &out, &stopping, &mut |k, _, _, _| {
        if k == 2 {
            stop.store(true, Ordering::Relaxed);
        }
    })
    .expect_err("interrupted");
    let third = out.join("runs/level0_dt0.5/checkpoint.bin");
    match err {
        lavascape::Error::Interrupted { checkpoint } => assert_eq!(checkpoint, third),
        other => panic!("{other}"),
    }
    assert!(!out.join("runs/level0_dt0.5/thickness.tif").exists());
    assert!(!out.join("runs/level0_dt0.25").exists());
    let first = out.join("runs/level1_dt0.5/report.json");
    let before = std::fs::read(&first).expect("first run's report");
    let resumed = TradeoffPlan {
        resume: true,
        ..plan.clone()
    };
    let rows = run_tradeoff(&scene, &out, &resumed, &mut |_, _, _, _| {}).expect("resumed");
    assert_eq!(std::fs::read(&first).expect("report"), before, "rerun");
    let without_wall = |rows: &[TradeoffRow]| -> Vec<TradeoffRow> {
        rows.iter()
            .map(|r| TradeoffRow {
                wall_s: 0.0,
                speedup: 0.0,
                ..r.clone()
            })
            .collect()
    };
    assert_eq!(without_wall(&rows), without_wall(&straight));
    assert_eq!(rows.len(), 4);
    for run in [
        "level1_dt0.5",
        "level1_dt0.25",
        "level0_dt0.5",
        "level0_dt0.25",
    ] {
        let tif = |d: &str| {
            std::fs::read(
                dir.path()
                    .join(d)
                    .join("runs")
                    .join(run)
                    .join("thickness.tif"),
            )
        };
        assert_eq!(tif("a").expect("a"), tif("b").expect("b"), "{run}");
    }
    // A resume with another cap (here --quick's, where the runs had none) is refused.
    let capped = TradeoffPlan {
        resume: true,
        max_model_time: Some(1000.0),
        ..plan
    };
    let err = run_tradeoff(&scene, &out, &capped, &mut |_, _, _, _| {}).expect_err("another cap");
    assert!(
        err.to_string().contains("belongs to another scene"),
        "{err}"
    );
}
