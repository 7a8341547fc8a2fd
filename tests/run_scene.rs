//! `lavascape run`: the report, determinism across thread counts, and scene errors.

mod common;

use common::lavascape;
use serde_json::Value;

fn run(threads: &str, out: &std::path::Path) -> Value {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper_fig4.toml");
    let o = lavascape(&[
        "run",
        scene,
        "--quick",
        "--threads",
        threads,
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("report.json")).expect("report.json written");
    let mut v: Value = serde_json::from_str(&text).expect("json");
    for e in v["eruptions"].as_array_mut().expect("eruptions") {
        let e = e.as_object_mut().expect("object");
        e.remove("wall_s");
        e.remove("fit_s");
    }
    v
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
}

#[test]
fn bad_scenes_fail_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        p
    };
    let base = "[terrain]\nsynthetic = \"plane\"\nsize = 20\n";
    let cases = [
        (
            write(
                "r.toml",
                &format!(
                    "{base}[model]\nR = 0.9\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "model.R",
        ),
        (
            write(
                "v.toml",
                &format!(
                    "{base}[[eruption]]\nvent = [500.0, 5.0]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "outside the DEM",
        ),
        (write("e.toml", base), "no [[eruption]]"),
        (
            write(
                "k.toml",
                &format!(
                    "{base}[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nstep = 100\n"
                ),
            ),
            "step",
        ),
    ];
    for (path, what) in cases {
        let out = dir.path().join("out");
        let o = lavascape(&[
            "run",
            path.to_str().expect("u"),
            "--out",
            out.to_str().expect("u"),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{}: {err}", path.display());
        assert!(
            err.contains(what),
            "{}: expected '{what}' in {err}",
            path.display()
        );
        assert!(!err.contains("panicked"));
        assert!(!out.join("report.json").exists());
    }
}
