//! `lavascape calibrate` recovers a parameter from a footprint made with it: the "mapped"
//! flow is a run at b_v = 1.5 (3x the paper's 0.5); the first simplex's step of x3 lands on
//! it, so the best trial must score Jaccard 1 with b_v = 1.5, and best.toml must reproduce it.

mod common;

use common::lavascape;

const SCENE: &str = "[terrain]\nsynthetic = \"incline\"\nsize = 50\nslope = 15\n[[eruption]]\nvent_cell = [12, 25]\nparticles_per_burst = 4\nburst_interval_steps = 150\nsteps = 2000\n[output]\nviews = []\n";

/// Runs SCENE with `[model] b_v = B_V` into DIR/truth and returns its thickness.tif: the
/// "mapped" flow the calibrations are scored against.
fn mapped_flow(dir: &std::path::Path, b_v: f64) -> std::path::PathBuf {
    let truth = dir.join("truth.toml");
    std::fs::write(&truth, format!("{SCENE}[model]\nb_v = {b_v:?}\n")).expect("write");
    let truth_out = dir.join("truth");
    let o = lavascape(&[
        "run",
        truth.to_str().expect("u"),
        "--out",
        truth_out.to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    truth_out.join("thickness.tif")
}

#[test]
fn calibrate_finds_the_viscosity_that_made_the_flow() {
    let dir = tempfile::tempdir().expect("tempdir");
    let real = mapped_flow(dir.path(), 1.5);
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let out = dir.path().join("cal");
    let o = lavascape(&[
        "calibrate",
        scene.to_str().expect("u"),
        "--real",
        real.to_str().expect("u"),
        "--params",
        "b_v",
        "--budget",
        "4",
        "--sim-threshold",
        "0.01",
        "--real-threshold",
        "0.01",
        "--out",
        out.to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("trials.csv")).expect("csv");
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 4, "{csv}");
    let jac = |r: &Vec<&str>| r[2].parse::<f64>().expect("jaccard");
    let start = jac(&rows[0]);
    let (best_row, best) = rows
        .iter()
        .map(|r| (r, jac(r)))
        .fold((&rows[0], -1.0), |a, b| if b.1 > a.1 { b } else { a });
    assert_eq!(best, 1.0, "{csv}");
    assert!(start < 1.0, "the paper's b_v gives another flow: {csv}");
    let bv: f64 = best_row[1].parse().expect("b_v");
    assert!((bv - 1.5).abs() < 1e-9, "{csv}");
    let best_toml = std::fs::read_to_string(out.join("best.toml")).expect("best");
    assert!(best_toml.contains("b_v = 1.5"), "{best_toml}");
}

/// Calibrating again from an earlier `best.toml` into the same folder would replace the
/// scene it reads: refused, the scene unchanged.
#[test]
fn calibrate_never_writes_over_its_scene() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cone = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif");
    let scene = dir.path().join("best.toml");
    let text = format!(
        "[terrain]\ndem = {:?}\n[[eruption]]\nvent = [100.0, 100.0]\n\
         particles_per_burst = 5\nburst_interval_steps = 100\nsteps = 300\n",
        cone.to_str().expect("utf8")
    );
    std::fs::write(&scene, &text).expect("scene");
    let o = lavascape(&[
        "calibrate",
        scene.to_str().expect("utf8"),
        "--real",
        cone.to_str().expect("utf8"),
        "--params",
        "b_v",
        "--budget",
        "2",
        "--out",
        dir.path().to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("which is its input"), "{err}");
    assert_eq!(std::fs::read_to_string(&scene).expect("kept"), text);
    assert!(!dir.path().join("trials").exists());
}

/// A mapped flow that no trial's deposit could be scored against (here another place) is
/// refused before the first trial runs, and nothing is written.
#[test]
fn calibrate_refuses_a_mapped_flow_off_its_dem_before_any_trial() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    // A 4 x 4 outline 10 km east of the 50 x 50 incline.
    let real = dir.path().join("far.asc");
    std::fs::write(
        &real,
        "ncols 4\nnrows 4\nxllcorner 10000\nyllcorner 0\ncellsize 1\n\
         1 1 0 0\n1 1 0 0\n0 0 0 0\n0 0 0 0\n",
    )
    .expect("write");
    let out = dir.path().join("cal");
    let o = lavascape(&[
        "calibrate",
        scene.to_str().expect("u"),
        "--real",
        real.to_str().expect("u"),
        "--params",
        "b_v",
        "--budget",
        "2",
        "--out",
        out.to_str().expect("u"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot be scored against this scene's DEM, so no trial ran")
            && err.contains("do not overlap"),
        "{err}"
    );
    assert!(!out.exists(), "a refused calibration writes nothing");
}

/// A threshold that is not a number (NaN scored every trial 0, so any trial was "best") is
/// refused before any file is read, as `score` refuses it.
#[test]
fn calibrate_refuses_a_threshold_that_is_not_a_number() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("cal");
    for (flag, value) in [("--sim-threshold", "NaN"), ("--real-threshold", "inf")] {
        let o = lavascape(&[
            "calibrate",
            "no-such-scene.toml",
            "--real",
            "no-such-mask.tif",
            "--params",
            "b_v",
            flag,
            value,
            "--out",
            out.to_str().expect("u"),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&format!(
                "{flag} {value}: a cell is lava where its value exceeds"
            )),
            "{err}"
        );
        assert!(!out.exists());
    }
}

/// A parameter named twice (its second value overwrote the first in every trial) is
/// refused before any trial runs; "b_v, k_ha" with a space is "b_v,k_ha".
#[test]
fn calibrate_refuses_a_parameter_named_twice_and_trims_the_names() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let truth = dir.path().join("truth");
    let o = lavascape(&[
        "run",
        scene.to_str().expect("u"),
        "--out",
        truth.to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let real = truth.join("thickness.tif");
    let calibrate = |params: &str, out: &std::path::Path| {
        lavascape(&[
            "calibrate",
            scene.to_str().expect("u"),
            "--real",
            real.to_str().expect("u"),
            "--params",
            params,
            "--budget",
            "3",
            "--quick",
            "--out",
            out.to_str().expect("u"),
            "-q",
        ])
    };
    let twice = dir.path().join("twice");
    let o = calibrate("b_v,b_v", &twice);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--params names b_v twice (as parameter 1 and 2)"),
        "{err}"
    );
    assert!(!twice.exists());
    let spaced = dir.path().join("spaced");
    let o = calibrate("b_v, k_ha", &spaced);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(spaced.join("trials.csv")).expect("csv");
    assert!(csv.starts_with("trial,b_v,k_ha,jaccard"), "{csv}");
}

/// An interrupted calibration (Ctrl-C sets the flag; here the progress callback sets it as
/// trial 2 ends) saves the running trial's checkpoint and stops; `--resume` reads the
/// finished trials back (their wall times those they took) and goes on along the same
/// path: the trials of a calibration never stopped.
#[test]
fn an_interrupted_calibration_resumes_to_the_same_trials() {
    use lavascape::campaign::Scene;
    use lavascape::validation::ScoreOptions;
    use lavascape::validation::calibrate::{CalibrationPlan, Trial, TrialProgress, calibrate};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let dir = tempfile::tempdir().expect("tempdir");
    let mapped = mapped_flow(dir.path(), 1.2);
    let real = lavascape::dem::read_dem(&mapped, &Default::default())
        .expect("mapped flow")
        .dem;
    let scene = Scene::from_toml(SCENE, dir.path()).expect("scene");
    let plan = CalibrationPlan {
        params: vec!["b_v".into()],
        budget: 5,
        max_model_time: None,
        score: ScoreOptions {
            sim_threshold: 0.01,
            real_threshold: 0.01,
        },
        resume: false,
        interrupt: None,
    };
    let straight = calibrate(&scene, &real, &plan, &dir.path().join("a"), &|_| {}).expect("a");
    assert_eq!(straight.len(), 5);
    let out = dir.path().join("b");
    let stop = Arc::new(AtomicBool::new(false));
    let stopping = CalibrationPlan {
        interrupt: Some(Arc::clone(&stop)),
        ..plan.clone()
    };
    let err = calibrate(&scene, &real, &stopping, &out, &|p| {
        if let TrialProgress::Done(t) = p
            && t.index == 2
        {
            stop.store(true, Ordering::Relaxed);
        }
    })
    .expect_err("interrupted");
    match err {
        lavascape::Error::Interrupted { checkpoint } => {
            assert_eq!(checkpoint, out.join("trials/0003/checkpoint.bin"))
        }
        other => panic!("{other}"),
    }
    assert!(!out.join("trials/0003/thickness.tif").exists());
    assert!(!out.join("trials/0004").exists());
    // The wall times of the first attempt's finished trials, to compare after the resume.
    let first: Vec<f64> = (0..3)
        .map(|k| {
            let report = out.join(format!("trials/{k:04}/report.json"));
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(report).expect("report"))
                    .expect("json");
            v["eruptions"][0]["wall_s"].as_f64().expect("wall")
                + v["eruptions"][0]["fit_s"].as_f64().expect("fit")
        })
        .collect();
    let resumed = CalibrationPlan {
        resume: true,
        ..plan
    };
    let seen = std::sync::Mutex::new(Vec::new());
    let trials = calibrate(&scene, &real, &resumed, &out, &|p| {
        if let TrialProgress::Done(t) = p {
            seen.lock().expect("lock").push(t.clone())
        }
    })
    .expect("resumed");
    let without_wall = |t: &[Trial]| -> Vec<Trial> {
        t.iter()
            .map(|t| Trial {
                wall_s: 0.0,
                ..t.clone()
            })
            .collect()
    };
    assert_eq!(without_wall(&trials), without_wall(&straight));
    // The finished trials were read back, not rerun: the wall times they took.
    for (t, w) in trials.iter().zip(&first) {
        assert_eq!(t.wall_s, *w, "trial {}", t.index);
    }
    assert_eq!(seen.lock().expect("lock").len(), 5);
}

/// Where stderr is a log (not a terminal), `calibrate` says once what it runs and prints a
/// line as each trial ends, with its values, Jaccard and wall time; `-q` prints none.
#[test]
fn calibrate_logs_a_line_per_trial() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mapped = mapped_flow(dir.path(), 1.2);
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, SCENE).expect("write");
    let real = mapped;
    let run = |out: &str, quiet: bool| {
        let out = dir.path().join(out);
        let mut args = vec![
            "calibrate",
            scene.to_str().expect("u"),
            "--real",
            real.to_str().expect("u"),
            "--params",
            "b_v",
            "--budget",
            "3",
            "--out",
            out.to_str().expect("u"),
        ];
        if quiet {
            args.push("-q");
        }
        let o = lavascape(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = run("cal", false);
    let lines: Vec<&str> = err.lines().collect();
    assert!(
        lines[0].starts_with("calibrate: 3 trials of b_v ("),
        "{err}"
    );
    let mut ended: Vec<usize> = lines
        .iter()
        .filter_map(|l| l.strip_prefix("trial "))
        .map(|l| {
            assert!(l.contains(": b_v = [") && l.contains("-> Jaccard "), "{l}");
            l.split(':')
                .next()
                .unwrap_or("")
                .trim()
                .parse()
                .expect("index")
        })
        .collect();
    // The first simplex's two trials end in either order, the third after them.
    assert_eq!(ended.len(), 3, "{err}");
    assert_eq!(ended[2], 2, "{err}");
    ended.sort_unstable();
    assert_eq!(ended, [0, 1, 2]);
    assert_eq!(lines.len(), 4, "{err}");
    assert_eq!(run("quiet", true), "");
}
