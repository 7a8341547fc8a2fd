//! Scenes judged before any work: the refusals of `Scene::load` and of `run`'s preflight
//! (each with the file, what is wrong and what to do), and every example scene passing them.

mod common;

use common::lavascape;

#[test]
fn bad_scenes_fail_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        p
    };
    let base = "[terrain]\nsynthetic = \"plane\"\nsize = 20\n";
    // A flat grid at State Plane coordinates, 3 units a cell.
    let state_plane_grid = format!(
        "ncols 20\nnrows 20\nxllcorner 6000000\nyllcorner 2000000\ncellsize 3\n{}",
        "0 ".repeat(400)
    );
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
            // A camera on its own target drew blank pictures at the end of the run.
            write(
                "cam.toml",
                &format!(
                    "{base}[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n[output]\ncamera = {{ eye = [5.0, 5.0, 9.0], target = [5.0, 5.0, 9.0] }}\n"
                ),
            ),
            "[output] camera: the camera's eye and target are the same point",
        ),
        (
            write(
                "dt_nan.toml",
                &format!(
                    "{base}[time]\ndt = nan\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "[time] dt must be \"auto\" or a positive number, got NaN",
        ),
        (
            // Lava at 20 times the laws' temperature scale: every exp(-a T) is 0.
            write(
                "hot.toml",
                &format!(
                    "{base}[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\ntemperature = 20000\n"
                ),
            ),
            "eruption 1: temperature 20000 is more than 10 times the model's t_max (1000)",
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
            // Particles of nothing: it ran and deposited 0 m^3.
            write(
                "tiny.toml",
                &format!(
                    "{base}[model]\nspacing_m = 1e-300\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "spacing_m = 1e-300 m is under a ten-thousandth of the DEM's 1 m cells",
        ),
        (
            // Particles of a third of the DEM: ten of them made a pile over half of it.
            write(
                "huge.toml",
                &format!(
                    "{base}[model]\nspacing_m = 6.0\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "spacing_m = 6 m: the DEM is 20 m across, not 4 particles",
        ),
        (
            // A run that would never end (it ran until killed).
            write(
                "dt.toml",
                &format!(
                    "{base}[time]\ndt = 1e-12\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "[time] dt = 1e-12 would take 1.000e14 steps for its 100 model units",
        ),
        (
            write(
                "k.toml",
                &format!(
                    "{base}[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nstep = 100\n"
                ),
            ),
            "step",
        ),
        (
            write(
                "vr.toml",
                &format!(
                    "{base}[[eruption]]\nfissure = [[2.0, 5.0], [12.0, 5.0]]\nvent_radius_m = 3.0\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "vent_radius_m is for point vents",
        ),
        (
            write(
                "vn.toml",
                &format!(
                    "{base}[[eruption]]\nvent_cell = [5, 5]\nvent_radius_m = -1.0\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "vent_radius_m must be positive",
        ),
        (
            write(
                "vb.toml",
                &format!(
                    "{base}[[eruption]]\nvent_cell = [5, 5]\nvent_radius_m = 500.0\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n"
                ),
            ),
            "at most 100",
        ),
        (
            dir.path().join("missing.toml"),
            "the scene file does not exist",
        ),
        (
            write(
                "deg.toml",
                &format!(
                    "[terrain]\ndem = {:?}\nepsg = 4326\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
                    concat!(env!("CARGO_MANIFEST_DIR"), "/terrains/plane.tif")
                ),
            ),
            "the DEM is in degrees (EPSG:4326",
        ),
        (
            {
                // A State Plane grid in US survey feet, its CRS in an ESRI .prj.
                write("ft.asc", &state_plane_grid);
                write(
                    "ft.prj",
                    r#"PROJCS["NAD_1983_StatePlane_California_III_FIPS_0403_Feet",GEOGCS["GCS_North_American_1983",UNIT["Degree",0.0174532925199433]],PROJECTION["Lambert_Conformal_Conic"],UNIT["Foot_US",0.3048006096012192]]"#,
                );
                write(
                    "ft.toml",
                    "[terrain]\ndem = \"ft.asc\"\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
                )
            },
            "the DEM's horizontal unit is the Foot_US (0.3048006096012192 m)",
        ),
        (
            // The same grid with no .prj, its CRS given as an EPSG code alone.
            {
                write("ftcode.asc", &state_plane_grid);
                write(
                    "ftcode.toml",
                    "[terrain]\ndem = \"ftcode.asc\"\nepsg = 2227\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
                )
            },
            "the DEM's horizontal unit is the US survey foot (0.30480060960121924 m)",
        ),
        (
            // GDA2020, a geographic CRS outside EPSG's 4000s.
            write(
                "gda.toml",
                &format!(
                    "[terrain]\ndem = {:?}\nepsg = 7844\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
                    concat!(env!("CARGO_MANIFEST_DIR"), "/terrains/plane.tif")
                ),
            ),
            "the DEM is in degrees (EPSG:7844",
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

/// Every scene in examples/ parses, reads its terrain and passes the checks made before a
/// run (vents on data, memory), so that a scene the docs point to cannot rot. Scenes on the
/// shared real terrains need ../shared beside the project.
#[test]
fn every_example_scene_loads_and_passes_preflight() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let have_shared = common::terrains().is_some();
    let mut checked = Vec::new();
    let mut scenes: Vec<_> = std::fs::read_dir(root.join("examples"))
        .expect("examples/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    for path in &scenes {
        let scene = lavascape::campaign::Scene::load(path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let on_shared = scene
            .terrain
            .dem
            .as_ref()
            .is_some_and(|d| d.to_string_lossy().contains("shared/terrains"));
        if on_shared && !have_shared {
            continue;
        }
        let dem = lavascape::campaign::run::load_terrain(&scene)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        lavascape::campaign::run::preflight(&scene, &dem, None)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if path.ends_with("fuji_heightmap.toml") {
            // The scene's vertical scale gives the real summit; its cell size the 48 km square.
            let (_, hi) = dem.min_max().expect("data");
            assert!((hi - 3776.0).abs() < 0.01, "Fuji's summit at {hi} m");
            assert_eq!(dem.transform.cell_width, 120.0);
        }
        checked.push(
            path.file_name()
                .expect("name")
                .to_string_lossy()
                .to_string(),
        );
    }
    let expected = if have_shared { scenes.len() } else { 1 };
    assert!(
        checked.len() >= expected && checked.contains(&"paper_fig4.toml".to_string()),
        "checked {checked:?} of {} scenes",
        scenes.len()
    );
}

/// A fixed dt's steps are counted over the eruption as it will run: the whole of it, or the
/// part `--quick` (`RunOptions::max_model_time`) keeps.
#[test]
fn a_fixed_dt_is_judged_by_the_steps_the_run_will_take() {
    let scene = lavascape::campaign::Scene::from_toml(
        "[terrain]\nsynthetic = \"plane\"\nsize = 20\n[time]\ndt = 1e-4\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 1000000\n",
        std::path::Path::new("."),
    )
    .expect("scene");
    let dem = lavascape::campaign::run::load_terrain(&scene).expect("terrain");
    let whole = lavascape::campaign::run::preflight(&scene, &dem, None);
    let err = whole.expect_err("1e10 steps").to_string();
    assert!(
        err.contains("dt = 0.0001 would take 1.000e10 steps"),
        "{err}"
    );
    assert!(lavascape::campaign::run::preflight(&scene, &dem, Some(5000.0)).is_ok());
}

/// A folder or a binary file given as the scene is named for what it is.
#[test]
fn a_folder_or_an_image_is_no_scene() {
    let dir = tempfile::tempdir().expect("tempdir");
    let folder = dir.path().join("scene.toml");
    std::fs::create_dir(&folder).expect("mkdir");
    let png = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/images/campaign_cone_deposits.png"
    );
    for (path, says) in [
        (folder.to_str().expect("u"), "a folder, not a scene file"),
        (png, "not a scene file: it is not text"),
    ] {
        let out = dir.path().join("out");
        let o = lavascape(&["run", path, "--out", out.to_str().expect("u")]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(says), "{err}");
        assert!(!out.exists());
    }
}
