//! `lavascape bench`: the kernel figures as JSON, and a saved eruption's steps timed from
//! its checkpoint (refused where the checkpoint was made under other laws).

mod common;

use common::lavascape;

/// The trade-off tests' small incline scene (tests/tradeoff.rs).
const SCENE: &str = "[terrain]\nsynthetic = \"incline\"\nsize = 60\nslope = 12\n[[eruption]]\nvent_cell = [15, 30]\nparticles_per_burst = 4\nburst_interval_steps = 200\nsteps = 2500\n";

/// `lavascape bench --particles 4000 --steps 5 --json` with `extra` arguments, parsed.
fn bench_json(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["bench", "--particles", "4000", "--steps", "5", "--json"];
    args.extend_from_slice(extra);
    let o = lavascape(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("json")
}

#[test]
fn bench_prints_the_kernel_figures_as_json() {
    let v = bench_json(&["--solid", "1000"]);
    assert_eq!(v["particles"], 5000);
    assert_eq!(v["solid_particles"], 1000);
    let pairs = v["pairs_per_step"].as_f64().expect("pairs");
    // The block at spacing 0.95 c has about 15 neighbours per particle within R.
    assert!((4000.0 * 8.0..4000.0 * 20.0).contains(&pairs), "{pairs}");
    assert!(v["ns_per_pair_per_core"].as_f64().expect("ns") > 0.0);
    assert!(v["particle_steps_per_s"].as_f64().expect("rate") > 0.0);
    assert!(v["threads"].as_u64().expect("threads") >= 1);
    assert_eq!(v["kernel"], "exact");
    // The machine the figures were measured on: the CPU's model name and the SIMD paths.
    let cpu = v["cpu"].as_str().expect("cpu");
    assert!(!cpu.is_empty());
    if let Ok(info) = std::fs::read_to_string("/proc/cpuinfo") {
        assert!(
            info.contains(&format!(": {cpu}")),
            "{cpu:?} not in /proc/cpuinfo"
        );
    }
    let simd = v["simd"].as_str().expect("simd");
    assert!(["avx512", "avx2", "baseline"].contains(&simd), "{simd}");
    // The fast kernel times the same block: same particles, same pairs at the start.
    let f = bench_json(&["--kernel", "fast"]);
    assert_eq!(f["kernel"], "fast");
    assert_eq!(f["fluid_particles"], 4000);
    let fast_pairs = f["pairs_per_step"].as_f64().expect("pairs");
    assert!(
        (fast_pairs - pairs).abs() / pairs < 0.01,
        "{fast_pairs} vs {pairs}"
    );
    let bad = lavascape(&["bench", "--kernel", "turbo"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("use exact or fast"));
    // A --dem-size too small for the block is overridden, and said so.
    let small = lavascape(&[
        "bench",
        "--particles",
        "4000",
        "--steps",
        "1",
        "--dem-size",
        "5",
        "--json",
    ]);
    assert!(small.status.success());
    let v: serde_json::Value = serde_json::from_slice(&small.stdout).expect("json");
    let cols = v["dem_cols"].as_u64().expect("cols");
    assert!(cols > 5);
    let err = String::from_utf8_lossy(&small.stderr);
    assert!(
        err.contains(&format!(
            "--dem-size 5 is smaller than the block needs: it runs on a {cols} x {cols} DEM"
        )),
        "{err}"
    );
}

/// `--kernels exact,fast`: a row per kernel, the reference is the exact kernel's, and the
/// fast runs keep the volume and land in the same place.
/// Runs `scene`'s first eruption to 1,500 model units and saves a checkpoint there, as an
/// interrupted `run` would; returns the particles saved.
fn save_mid_eruption(scene: &lavascape::campaign::scene::Scene, ckpt: &std::path::Path) -> usize {
    use lavascape::campaign::checkpoint::{Checkpoint, InProgress, digest};
    use lavascape::campaign::run::{RunOptions, load_terrain, run_eruption, units};
    let dem = load_terrain(scene).expect("terrain");
    let mut saved = 0;
    let stopped = run_eruption(
        scene,
        0,
        &dem,
        &RunOptions::default(),
        None,
        &mut |_| {},
        &mut |sim, emitter, wall_s, timeline| {
            if sim.time < 1500.0 {
                return Ok(());
            }
            saved = sim.len();
            Checkpoint {
                scene_digest: digest(&scene.source),
                eruption: 0,
                dem: dem.clone(),
                total_thickness: vec![0.0; dem.rows() * dem.cols()],
                reports: Vec::new(),
                in_progress: Some(InProgress::of(sim, emitter, wall_s, timeline)),
                spacing_m: units(scene, &dem)?.length_m,
                t_max: sim.params.t_max,
            }
            .save(ckpt)?;
            Err(lavascape::Error::Interrupted {
                checkpoint: ckpt.to_path_buf(),
            })
        },
    );
    assert!(matches!(stopped, Err(lavascape::Error::Interrupted { .. })));
    saved
}

/// `bench --scene S --checkpoint F` times the steps of a saved eruption: its particles, its
/// kernel, its bursts; a checkpoint of another scene is refused.
#[test]
fn bench_times_a_saved_eruption() {
    use lavascape::campaign::checkpoint::{Checkpoint, digest};
    use lavascape::campaign::scene::Scene;
    let dir = tempfile::tempdir().expect("tempdir");
    let scene_path = dir.path().join("scene.toml");
    std::fs::write(&scene_path, format!("{SCENE}[model]\nkernel = \"fast\"\n")).expect("write");
    let scene = Scene::load(&scene_path).expect("scene");
    let ckpt = dir.path().join("checkpoint.bin");
    let saved = save_mid_eruption(&scene, &ckpt);
    assert!(saved > 20, "{saved} particles at the checkpoint");
    let (s, c) = (
        scene_path.to_str().expect("utf8"),
        ckpt.to_str().expect("utf8"),
    );
    let o = lavascape(&[
        "bench",
        "--scene",
        s,
        "--checkpoint",
        c,
        "--steps",
        "10",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["kernel"], "fast", "the scene's kernel");
    // 13 steps of at most 0.5 units: at most one burst of 4 comes out.
    let n = v["particles"].as_u64().expect("particles") as usize;
    assert!((saved..=saved + 4).contains(&n), "{n} vs {saved}");
    assert!(v["pairs_per_step"].as_f64().expect("pairs") > n as f64);
    // --kernel overrides the scene's.
    let o = lavascape(&[
        "bench",
        "--scene",
        s,
        "--checkpoint",
        c,
        "--steps",
        "2",
        "--kernel",
        "exact",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["kernel"], "exact");
    // --dt times the state at another step (the scene's is "auto").
    let json = |extra: &[&str]| {
        let mut args = vec!["bench", "--scene", s, "--steps", "4", "--json"];
        args.extend_from_slice(extra);
        let o = lavascape(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).expect("json")
    };
    assert_eq!(json(&["--checkpoint", c, "--dt", "0.25"])["dt_mean"], 0.25);
    assert_ne!(json(&["--checkpoint", c])["dt_mean"], 0.25);
    // A checkpoint of `run --kernel exact --dt 0.5` is found with those flags, and only so.
    let flagged = lavascape::campaign::Overrides {
        kernel: Some(lavascape::particles::PairKernel::Exact),
        dt: Some(lavascape::campaign::scene::DtSpec::Fixed(0.5)),
        coarsen: None,
    }
    .apply(&scene)
    .expect("flags");
    let mut by_run = Checkpoint::load(&ckpt).expect("load");
    by_run.scene_digest = digest(&flagged.source);
    let run_ckpt = dir.path().join("by_run.bin");
    by_run.save(&run_ckpt).expect("save");
    let r = run_ckpt.to_str().expect("utf8");
    let v = json(&["--checkpoint", r, "--kernel", "exact", "--dt", "0.5"]);
    assert_eq!(v["kernel"], "exact");
    assert_eq!(v["dt_mean"], 0.5);
    let o = lavascape(&[
        "bench",
        "--scene",
        s,
        "--checkpoint",
        r,
        "--kernel",
        "exact",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--kernel / --dt / --coarsen"));
    // Another scene's checkpoint, and a checkpoint without its scene.
    let other = dir.path().join("other.toml");
    std::fs::write(&other, SCENE).expect("write");
    let o = lavascape(&[
        "bench",
        "--scene",
        other.to_str().expect("utf8"),
        "--checkpoint",
        c,
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another scene"));
    assert!(!lavascape(&["bench", "--checkpoint", c]).status.success());
    // The block's options do not apply to a saved eruption.
    let o = lavascape(&[
        "bench",
        "--scene",
        s,
        "--checkpoint",
        c,
        "--particles",
        "10",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot be used with"));
    // A checkpoint of `run --coarsen 2` is found with that flag, and only so: the state's
    // spacing is the coarsened scene's, which the scene as written cannot stand in for.
    let coarse = lavascape::campaign::Overrides {
        coarsen: Some(2.0),
        ..Default::default()
    }
    .apply(&scene)
    .expect("coarsen");
    let coarse_ckpt = dir.path().join("coarse.bin");
    let coarse_saved = save_mid_eruption(&coarse, &coarse_ckpt);
    assert!(
        coarse_saved > 10 && coarse_saved < saved,
        "{coarse_saved} coarse particles against {saved}"
    );
    let k = coarse_ckpt.to_str().expect("utf8");
    let v = json(&["--checkpoint", k, "--coarsen", "2"]);
    let n = v["particles"].as_u64().expect("particles") as usize;
    assert!(
        (coarse_saved..=coarse_saved + 2).contains(&n),
        "{n} vs {coarse_saved}"
    );
    for flags in [&[][..], &["--coarsen", "3"][..]] {
        let mut args = vec!["bench", "--scene", s, "--checkpoint", k, "--steps", "2"];
        args.extend_from_slice(flags);
        let o = lavascape(&args);
        assert_eq!(o.status.code(), Some(1), "{flags:?}");
    }
}

/// A checkpoint whose eruption ran under other parameters or another solidification rule
/// than this lavascape derives from the scene (one written by another version) is refused by
/// `run --resume` and by `bench`, with what differs; the checkpoint as saved resumes.
#[test]
fn a_checkpoint_under_other_laws_is_refused() {
    use lavascape::campaign::checkpoint::Checkpoint;
    use lavascape::campaign::scene::Scene;
    let dir = tempfile::tempdir().expect("tempdir");
    let scene_path = dir.path().join("scene.toml");
    std::fs::write(&scene_path, SCENE).expect("write");
    let scene = Scene::load(&scene_path).expect("scene");
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    let ckpt = out.join("checkpoint.bin");
    save_mid_eruption(&scene, &ckpt);
    let saved = Checkpoint::load(&ckpt).expect("load");
    let (s, o, c) = (
        scene_path.to_str().expect("utf8"),
        out.to_str().expect("utf8"),
        ckpt.to_str().expect("utf8"),
    );
    let attempt = |edit: &dyn Fn(&mut Checkpoint)| {
        let mut other = saved.clone();
        edit(&mut other);
        other.save(&ckpt).expect("save");
        // bench first: a resume that succeeds replaces the checkpoint with the finished one.
        let bench = lavascape(&["bench", "--scene", s, "--checkpoint", c, "--steps", "2"]);
        let resumed = lavascape(&["run", s, "--resume", "-q", "--out", o]);
        (resumed, bench)
    };
    let rule = |c: &mut Checkpoint| {
        if let Some(p) = c.in_progress.as_mut() {
            p.solid.speed *= 2.0;
        }
    };
    let model = |c: &mut Checkpoint| {
        if let Some(p) = c.in_progress.as_mut() {
            p.model.k_ha *= 1.5;
        }
    };
    for (edit, says) in [
        (
            &rule as &dyn Fn(&mut Checkpoint),
            "the solidification rule (saved colder than 850 and slower than 0.004 for 200 steps",
        ),
        (&model, "the model parameters"),
    ] {
        let (resumed, bench) = attempt(edit);
        for out in [resumed, bench] {
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{err}");
            assert!(
                err.contains("checkpoint.bin")
                    && err.contains(says)
                    && err.contains("another version of lavascape"),
                "{err}"
            );
        }
    }
    assert!(
        !out.join("report.json").exists(),
        "a refused resume wrote its outputs"
    );
    let (resumed, bench) = attempt(&|_| {});
    for out in [resumed, bench] {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(out.join("report.json").is_file());
}
