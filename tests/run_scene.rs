//! `lavascape run`: the report, determinism across thread counts, the flags that edit a scene,
//! resuming, physical schedules and the heightmap scene (what a run writes and keeps:
//! tests/run_outputs.rs).

mod common;

use common::lavascape;
use serde_json::Value;

const PAPER_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper_fig4.toml");

/// The README's main command at `threads`: its report, and it warns of nothing (the
/// bundled cone's local CRS is a CRS).
fn run(threads: &str, out: &std::path::Path) -> Value {
    let (report, stderr) = run_with_stderr(PAPER_SCENE, threads, out, &[]);
    assert!(!stderr.contains("WARN"), "{stderr}");
    report
}

/// `lavascape run SCENE --quick --threads T --out OUT EXTRA...`: its report without the
/// wall times.
fn run_with(scene: &str, threads: &str, out: &std::path::Path, extra: &[&str]) -> Value {
    run_with_stderr(scene, threads, out, extra).0
}

/// [`run_with`], and what the run wrote to stderr.
fn run_with_stderr(
    scene: &str,
    threads: &str,
    out: &std::path::Path,
    extra: &[&str],
) -> (Value, String) {
    let mut args = vec![
        "run",
        scene,
        "--quick",
        "--threads",
        threads,
        "--out",
        out.to_str().expect("utf8"),
    ];
    args.extend_from_slice(extra);
    let o = lavascape(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = common::report_without_wall_times(&out.join("report.json"));
    (v, String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn the_paper_scene_is_bit_identical_with_one_and_two_threads() {
    let dir = tempfile::tempdir().expect("tempdir");
    let one = run("1", &dir.path().join("one"));
    let two = run("2", &dir.path().join("two"));
    assert_eq!(one, two, "reports differ between 1 and 2 threads");
    let dem = |d: &str| {
        lavascape::dem::read_dem(
            &dir.path().join(d).join("dem_final.tif"),
            &Default::default(),
        )
        .expect("dem_final.tif")
        .dem
    };
    assert_eq!(
        dem("one").values(),
        dem("two").values(),
        "final DEMs differ"
    );
    // The scene's own numerics, recorded.
    assert_eq!(one["kernel"], "exact");
    assert_eq!(one["ground_heights"], "points");
    assert_eq!(one["dt"], "auto");
    // The solidification rule: the defaults (the scene has no [solid]).
    assert_eq!(one["solid"]["temperature"], 850.0);
    assert_eq!(one["solid"]["steps"], 200);
    assert_eq!(one["solid"]["wake_force"], 0.08);
    let e = &one["eruptions"][0];
    assert_eq!(
        e["particles_emitted"], 500,
        "25 every 250 steps for 5000 steps"
    );
    assert_eq!(e["particles_below_ground"], 0);
    assert_eq!(e["nonfinite_events"], 0);
    assert_eq!(e["particles_lost"], 0);
    for key in [
        "steps",
        "particles_solid",
        "max_speed",
        "dt_min",
        "dt_max",
        "footprint_cells",
        "runout_m",
        "particles_final",
    ] {
        assert!(e.get(key).is_some(), "report has {key}");
    }
    // The crater (radius 8 m) fills and overflows into the valley.
    let runout = e["runout_m"].as_f64().expect("number");
    assert!(runout > 8.0, "runout {runout}");
    // The deposit reaches past the crater's rim too, and (no particle strays on its own
    // here) about as far as the farthest particle: the footprint (nodes thicker than 1 cm)
    // ends a node or two (1 m cells) past it, the fit's smooth edge.
    let flow = e["flow_length_m"].as_f64().expect("number");
    assert!(
        flow >= runout - 0.5 && flow <= runout + 3.0,
        "flow length {flow}, runout {runout}"
    );
    // The timeline: a sample at every 1 % of the 5,000 units (the first step at or past
    // it) and the last state; nothing is lost, so every emitted particle is in one count.
    let timeline = e["timeline"].as_array().expect("timeline");
    assert_eq!(timeline.len(), 100);
    let num = |s: &Value, k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    for (k, s) in timeline[..99].iter().enumerate() {
        let due = 50.0 * (k + 1) as f64;
        let t = num(s, "model_time");
        assert!(t >= due && t < due + 0.5, "sample {k} at {t}, due {due}");
    }
    let last = &timeline[99];
    assert_eq!(last["steps"], e["steps"]);
    assert_eq!(num(last, "model_time"), num(e, "model_time"));
    let counted = num(last, "fluid") + num(last, "solid_active") + num(last, "dormant");
    assert_eq!(counted, num(e, "particles_final"));
    assert_eq!(
        num(last, "solid_active") + num(last, "dormant"),
        num(e, "particles_solid")
    );
    // Emission is steady, so the particles carried grow along the timeline.
    let carried = |s: &Value| num(s, "fluid") + num(s, "solid_active") + num(s, "dormant");
    assert!(carried(&timeline[49]) < carried(last));
    // Every burst of particles forces a rebuild: at least 20 in 5,000 units.
    assert!(num(last, "list_rebuilds") >= 20.0);
    assert!(
        timeline
            .windows(2)
            .all(|w| num(&w[0], "list_rebuilds") <= num(&w[1], "list_rebuilds"))
    );
}

/// `run PAPER_SCENE --quick --resume --out OUT EXTRA...`.
fn resume_quick(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "run",
        PAPER_SCENE,
        "--quick",
        "--resume",
        "--out",
        out.to_str().expect("utf8"),
    ];
    args.extend_from_slice(extra);
    lavascape(&args)
}

/// `run --kernel fast --dt 0.5` is the scene with `kernel = "fast"` and `dt = 0.5` written
/// into it: the same report, bit for bit, with the settings recorded; and it differs from
/// the scene's own settings (so the flags do reach the run).
#[test]
fn kernel_and_dt_flags_run_what_the_scene_would_with_them_written_in() {
    let dir = tempfile::tempdir().expect("tempdir");
    let flags = run_with(
        PAPER_SCENE,
        "2",
        &dir.path().join("flags"),
        &["--kernel", "fast", "--dt", "0.5"],
    );
    let text = std::fs::read_to_string(PAPER_SCENE).expect("scene");
    let dem = concat!(env!("CARGO_MANIFEST_DIR"), "/terrains/paper_cone.tif");
    let edited = text
        .replace("\"../terrains/paper_cone.tif\"", &format!("{dem:?}"))
        .replace(
            "preset = \"paper\"",
            "preset = \"paper\"\nkernel = \"fast\"",
        )
        .replace("dt = \"auto\"", "dt = 0.5");
    assert_ne!(edited, text);
    let copy = dir.path().join("fast.toml");
    std::fs::write(&copy, edited).expect("write scene");
    let written = run_with(
        copy.to_str().expect("utf8"),
        "2",
        &dir.path().join("written"),
        &[],
    );
    assert_eq!(
        flags, written,
        "flags and the edited scene give different runs"
    );
    assert_eq!(flags["kernel"], "fast");
    assert_eq!(flags["dt"], 0.5);
    let e = &flags["eruptions"][0];
    assert_eq!(e["steps"], 10_000, "5,000 units at dt = 0.5");
    assert_eq!(e["dt_min"], 0.5);
    assert_eq!(e["dt_max"], 0.5);
    // dt = "auto" (the scene's own) takes other steps.
    let own = run_with(PAPER_SCENE, "2", &dir.path().join("own"), &[]);
    assert_ne!(own["eruptions"][0]["steps"], e["steps"]);
    // Its checkpoint resumes with the same flags only.
    let out = dir.path().join("flags");
    let resume = |extra: &[&str]| resume_quick(&out, extra);
    let refused = resume(&[]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{err}");
    assert!(
        err.contains("checkpoint.bin") && err.contains("--kernel / --dt / --coarsen"),
        "{err}"
    );
    let again = resume(&["--kernel", "fast", "--dt", "0.5"]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    // And with the same cap only: the run was --quick, a resume without it would end the
    // campaign with full eruptions after capped ones.
    let full = lavascape(&[
        "run",
        PAPER_SCENE,
        "--resume",
        "--out",
        out.to_str().expect("utf8"),
        "--kernel",
        "fast",
        "--dt",
        "0.5",
    ]);
    let err = String::from_utf8_lossy(&full.stderr);
    assert_eq!(full.status.code(), Some(1), "{err}");
    assert!(
        err.contains("checkpoint.bin") && err.contains("--quick flags of the run"),
        "{err}"
    );
}

/// `[model] similar_to_spacing_m`: the run says what it rescaled and its report records the
/// parameters it ran with.
/// `run --coarsen 8` is the scene at twice the spacing with the rescaled bursts and
/// `similar_to_spacing_m` written into it: the same report, bit for bit; it erupts the
/// fine run's cubic metres over the same seconds with an eighth of the particles.
#[test]
fn coarsen_runs_what_the_scene_would_with_the_coarse_spacing_written_in() {
    let dir = tempfile::tempdir().expect("tempdir");
    let extra = ["--kernel", "fast", "--dt", "0.5"];
    let coarse = ["--kernel", "fast", "--dt", "0.5", "--coarsen", "8"];
    let flags = run_with(PAPER_SCENE, "2", &dir.path().join("flags"), &coarse);
    let fine = run_with(PAPER_SCENE, "2", &dir.path().join("fine"), &extra);
    let text = std::fs::read_to_string(PAPER_SCENE).expect("scene");
    let dem = concat!(env!("CARGO_MANIFEST_DIR"), "/terrains/paper_cone.tif");
    // --quick caps 5,000 units of the scene's 1 m particles: 5000 / sqrt(2) at 2 m.
    let steps = 5000.0 / 8f64.powf(1.0 / 6.0);
    let interval = 250.0 * 0.5f64.sqrt() * (3.0 / 3.125);
    let edited = text
        .replace("\"../terrains/paper_cone.tif\"", &format!("{dem:?}"))
        .replace(
            "preset = \"paper\"",
            "preset = \"paper\"\nspacing_m = 2.0\nsimilar_to_spacing_m = 1.0",
        )
        .replace("particles_per_burst = 25", "particles_per_burst = 3")
        .replace(
            "burst_interval_steps = 250",
            &format!("burst_interval_steps = {interval:?}"),
        )
        .replace("steps = 1006000", &format!("steps = {steps:?}"));
    let copy = dir.path().join("coarse.toml");
    std::fs::write(&copy, edited).expect("write scene");
    let written = run_with(
        copy.to_str().expect("utf8"),
        "2",
        &dir.path().join("written"),
        &extra,
    );
    assert_eq!(flags, written, "--coarsen and the edited scene differ");
    assert_eq!(flags["units"]["length_m"], 2.0);
    // The solidification rule rescaled with the parameters (s = 1 / 2): the wake force
    // x s, the speed x s^0.5, the window of 200 steps x s^0.5 rounded up.
    assert_eq!(flags["solid"]["wake_force"], 0.04);
    assert_eq!(flags["solid"]["speed"], 2e-3 * 0.5f64.sqrt());
    assert_eq!(flags["solid"]["steps"], 142);
    assert_eq!(fine["solid"]["wake_force"], 0.08);
    let (c, f) = (&flags["eruptions"][0], &fine["eruptions"][0]);
    let n = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    // About an eighth of the particles (bursts of 3 for 25), the same m^3 within the
    // bursts' rounding in time (21 bursts of 3 at 2 m, 20 of 25 at 1 m), the same seconds.
    let (pc, pf) = (n(c, "particles_emitted"), n(f, "particles_emitted"));
    assert!(pc > 0.0 && (pc / pf - 0.125).abs() < 0.01, "{pc} of {pf}");
    let (vc, vf) = (n(c, "erupted_volume_m3"), n(f, "erupted_volume_m3"));
    assert!((vc - vf).abs() < 0.02 * vf, "{vc} against {vf} m^3");
    let secs = |r: &Value, e: &Value| {
        n(e, "model_time") * r["units"]["time_s"].as_f64().unwrap_or(f64::NAN)
    };
    let (sc, sf) = (secs(&flags, c), secs(&fine, f));
    // To within a step of dt = 0.5 at 2 m.
    let step_s = 0.5 * flags["units"]["time_s"].as_f64().unwrap_or(f64::NAN);
    assert!((sc - sf).abs() <= step_s, "{sc} against {sf} s");
    // Its checkpoint resumes with the same flags only.
    let out = dir.path().join("flags");
    let resume = |extra: &[&str]| resume_quick(&out, extra);
    assert_eq!(resume(&extra).status.code(), Some(1));
    let again = resume(&coarse);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}

#[test]
fn a_rescaled_scene_says_so_and_records_its_parameters() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.toml");
    let out = dir.path().join("out");
    std::fs::write(
        &scene,
        "[terrain]\nsynthetic = \"plane\"\nsize = 30\n[model]\nspacing_m = 2.0\n\
         similar_to_spacing_m = 0.5\n[[eruption]]\nvent_cell = [15, 15]\n\
         particles_per_burst = 5\nburst_interval_steps = 50\nsteps = 200\n",
    )
    .expect("write");
    let o = lavascape(&[
        "run",
        scene.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("from particles of 0.5 m to 2 m")
            && stdout
                .contains("b_d x 0.2500, b_v and k_h x 0.1250, ground b_v, k_ha and k_hg x 0.5000"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(out.join("report.json")).expect("report");
    let v: Value = serde_json::from_str(&text).expect("json");
    let paper = lavascape::particles::params::ModelParams::paper();
    let b_d = v["model"]["b_d"].as_f64().expect("b_d");
    assert!((b_d - paper.b_d * 0.25).abs() < 1e-15, "b_d {b_d}");
    let k_hg = v["model"]["ground"]["k_hg"].as_f64().expect("k_hg");
    assert!(
        (k_hg - paper.ground.k_hg * 0.5).abs() < 1e-18,
        "k_hg {k_hg}"
    );
}

/// The first eruption of the scene `text` (paths relative to the working folder): its
/// report and the scene's units.
fn run_first_eruption(
    text: &str,
) -> (
    lavascape::campaign::EruptionReport,
    lavascape::campaign::units::Units,
) {
    use lavascape::campaign::run::{load_terrain, units};
    use lavascape::campaign::{RunOptions, Scene, run_eruption};
    let scene = Scene::from_toml(text, std::path::Path::new(".")).expect("scene");
    let dem = load_terrain(&scene).expect("dem");
    let u = units(&scene, &dem).expect("units");
    let (_, _, r) = run_eruption(
        &scene,
        0,
        &dem,
        &RunOptions::default(),
        None,
        &mut |_| {},
        &mut |_, _, _, _| Ok(()),
    )
    .expect("run");
    (r, u)
}

/// Physical schedules: a volume over a duration erupts that volume; a rate schedule emits the
/// integral of its rates; bad schedules are refused with the key named.
#[test]
fn physical_schedules_erupt_their_volume() {
    use lavascape::campaign::Scene;
    let base = std::path::Path::new(".");
    let run = |eruption: &str| {
        run_first_eruption(&format!(
            "[terrain]\nsynthetic = \"plane\"\nsize = 60\n[model]\nspacing_m = 0.5\n[[eruption]]\n{eruption}"
        ))
    };
    // 20 m^3 over 20 s from one vent; the run lasts long enough for all of it.
    let (r, u) = run("vent_cell = [30, 30]\nvolume_m3 = 20.0\nduration_s = 20.0\nsteps = 3000\n");
    assert!(20.0 / u.time_s < 3000.0, "the run outlasts the emission");
    assert!(
        (r.erupted_volume_m3 - 20.0).abs() <= u.particle_volume_m3,
        "erupted {} m^3",
        r.erupted_volume_m3
    );
    // Two vents, [1, 0, 2] m^3/s for 5 s each, split = "total": 15 m^3 in all.
    let (r, u) = run(
        "vents = [[20.0, 30.0], [40.0, 30.0]]\nrate_m3_s = [1.0, 0.0, 2.0]\nrate_interval_s = 5.0\nsplit = \"total\"\nsteps = 3000\n",
    );
    assert!(15.0 / u.time_s < 3000.0);
    assert!(
        (r.erupted_volume_m3 - 15.0).abs() <= u.particle_volume_m3,
        "erupted {} m^3",
        r.erupted_volume_m3
    );
    // The same per vent: twice that.
    let (r, u) = run(
        "vents = [[20.0, 30.0], [40.0, 30.0]]\nrate_m3_s = [1.0, 0.0, 2.0]\nrate_interval_s = 5.0\nsteps = 3000\n",
    );
    assert!((r.erupted_volume_m3 - 30.0).abs() <= u.particle_volume_m3);
    for (bad, says) in [
        (
            "rate_m3_s = [1.0, -2.0]\nrate_interval_s = 5.0\n",
            "rate_m3_s[1] = -2",
        ),
        (
            "rate_m3_s = [1.0, nan]\nrate_interval_s = 5.0\n",
            "rate_m3_s[1] = NaN",
        ),
        ("rate_m3_s = [1.0, 2.0]\n", "needs rate_interval_s"),
        ("rate_m3_s = []\nrate_interval_s = 5.0\n", "empty"),
        ("volume_m3 = 10.0\n", "volume_m3 and duration_s"),
        (
            "volume_m3 = 10.0\nduration_s = 5.0\nrate_m3_s = 1.0\n",
            "one emission schedule",
        ),
    ] {
        let text = format!(
            "[terrain]\nsynthetic = \"plane\"\n[[eruption]]\nvent_cell = [10, 10]\nsteps = 100\n{bad}"
        );
        let e = Scene::from_toml(&text, base).expect_err(bad);
        assert!(e.to_string().contains(says), "{bad}: {e}");
    }
}

/// `run_s`: an eruption's length in seconds lasts as many seconds at any spacing (and under
/// compression, real seconds as `duration_s`), and is the same run as the `steps` it
/// converts to; bad lengths are refused with the key named.
#[test]
fn a_run_length_in_seconds_lasts_as_long_at_any_spacing() {
    use lavascape::campaign::Scene;
    let base = std::path::Path::new(".");
    let run = |model: &str, length: &str| {
        run_first_eruption(&format!(
            "[terrain]\nsynthetic = \"plane\"\nsize = 40\n{model}[[eruption]]\nvent_cell = [20, 20]\nvolume_m3 = 4.0\nduration_s = 5.0\n{length}"
        ))
    };
    let fine = "[model]\nspacing_m = 0.5\n";
    let (a, ua) = run(fine, "run_s = 12.0\n");
    let (b, ub) = run("", "run_s = 12.0\n");
    for (r, u) in [(&a, &ua), (&b, &ub)] {
        let seconds = r.model_time * u.time_s;
        assert!(
            (12.0..12.0 + r.dt_max * u.time_s + 1e-9).contains(&seconds),
            "ran {seconds} s at {} m",
            u.length_m
        );
        assert!((r.erupted_volume_m3 - 4.0).abs() <= u.particle_volume_m3);
    }
    let ratio = a.model_time / b.model_time;
    assert!((ratio - 2f64.sqrt()).abs() < 0.01, "model times {ratio}");
    // The same run as its length in steps.
    let (c, _) = run(fine, &format!("steps = {}\n", 12.0 / ua.time_s));
    assert_eq!(
        (
            c.steps,
            c.model_time,
            c.particles_emitted,
            c.footprint_cells,
            c.runout_m
        ),
        (
            a.steps,
            a.model_time,
            a.particles_emitted,
            a.footprint_cells,
            a.runout_m
        )
    );
    // Compressed 3 times: 12 real seconds run in 4 model seconds.
    let (d, ud) = run(
        &format!("{fine}[time]\ncompression = 3\n"),
        "run_s = 12.0\n",
    );
    let seconds = d.model_time * ud.time_s;
    assert!(
        (4.0..4.0 + d.dt_max * ud.time_s + 1e-9).contains(&seconds),
        "{seconds} s"
    );
    for (bad, says) in [
        (
            "run_s = 12.0\nsteps = 100\n",
            "one of steps (model time units) or run_s",
        ),
        ("", "one of steps (model time units) or run_s"),
        ("run_s = 0.0\n", "run_s must be positive (seconds), got 0"),
        ("run_s = -5.0\n", "run_s must be positive (seconds), got -5"),
        ("run_s = nan\n", "run_s must be positive (seconds), got NaN"),
    ] {
        let text = format!(
            "[terrain]\nsynthetic = \"plane\"\n[[eruption]]\nvent_cell = [10, 10]\nvolume_m3 = 4.0\nduration_s = 5.0\n{bad}"
        );
        let e = Scene::from_toml(&text, base).expect_err(bad);
        assert!(e.to_string().contains(says), "{bad}: {e}");
    }
}

/// `--resume` of a folder that holds no checkpoint says so and creates nothing.
#[test]
fn resuming_without_a_checkpoint_is_refused_and_creates_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("never_ran");
    let o = resume_quick(&out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("nothing to resume"), "{err}");
    assert!(!out.exists(), "the folder was created");
}

/// The heightmap path end to end: `examples/fuji_heightmap.toml` (a 16-bit PNG with no
/// georeferencing, placed and scaled by its `[terrain]` keys), its first 5,000 units. The
/// evolved DEM is GeoTIFF in metres on the scene's 120 m grid; the summit stays at 3,776 m,
/// the lava lands on the north-west flank, and the deposit holds the erupted volume.
#[test]
fn the_fuji_heightmap_scene_runs_in_metres() {
    if common::terrains().is_none() {
        return;
    }
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/fuji_heightmap.toml");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fuji");
    let report = run_with(scene, "2", &out, &[]);
    let e = &report["eruptions"][0];
    let erupted = e["erupted_volume_m3"].as_f64().expect("erupted");
    let deposited = e["deposited_volume_m3"].as_f64().expect("deposited");
    assert!(erupted > 9.9e6, "{erupted}");
    assert!(
        (deposited - erupted).abs() < 1e-4 * erupted,
        "{deposited} vs {erupted}"
    );
    let dem = lavascape::dem::read_dem(&out.join("dem_final.tif"), &Default::default())
        .expect("dem_final.tif")
        .dem;
    assert_eq!((dem.cols(), dem.rows()), (400, 400));
    assert_eq!(dem.transform.cell_width, 120.0);
    let (_, hi) = dem.min_max().expect("data");
    assert!((hi - 3776.0).abs() < 0.01, "summit {hi}");
    let t = lavascape::dem::read_dem(&out.join("thickness.tif"), &Default::default())
        .expect("thickness.tif")
        .dem;
    // The deposit's centre of mass: west and north of the summit (col 196, row 202).
    let (mut w, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for r in 0..t.rows() {
        for c in 0..t.cols() {
            let z = t.get(c, r).unwrap_or(0.0) as f64;
            if z > 0.0 {
                w += z;
                cx += z * c as f64;
                cy += z * r as f64;
            }
        }
    }
    let (cx, cy) = (cx / w, cy / w);
    assert!(
        cx < 190.0 && cy < 195.0,
        "deposit centred at col {cx:.1}, row {cy:.1}"
    );
}
