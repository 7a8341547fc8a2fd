//! The renderer: known particles land where and how they should; terrain hides what is behind
//! it; PLY exports are read by an independent reader.

mod common;

use lavascape::render::colour::{lava_colour, to_bytes};
use lavascape::render::{ParticleLayer, View, render_view};
use lavascape::terrain::{Crs, GeoTransform, Heightfield, synthetic};

#[test]
fn a_known_particle_lands_on_its_pixel_with_the_equation_12_colour() {
    let dem = synthetic::plane(100, 1.0, 0.0).expect("dem");
    let pos = [[25.0, 75.0, 1.0]];
    let temp = [900.0];
    let layer = ParticleLayer {
        pos: &pos,
        temp: &temp,
        radius_m: 2.0,
        t_max: 1000.0,
    };
    let img = render_view(&dem, Some(&layer), View::Top, 400, 400, None);
    // Top view: the 100 m square fills 400 px less a 4 % margin, centred: 400 / 104 px per m.
    let s = 400.0 / 100.0 / 1.04;
    let (px, py) = (200.0 + (25.0 - 50.0) * s, 200.0 - (75.0 - 50.0) * s);
    let want = to_bytes(lava_colour(900.0, 1000.0));
    assert_eq!(want, [230, 122, 0]);
    assert_eq!(img.get_pixel(px as u32, py as u32).0, want, "centre pixel");
    // The disk is 2 m in radius: 7.7 px. Inside at 6 px, terrain at 10 px.
    assert_eq!(img.get_pixel((px + 6.0) as u32, py as u32).0, want);
    assert_ne!(img.get_pixel((px + 10.0) as u32, py as u32).0, want);
}

#[test]
fn terrain_hides_particles_behind_it() {
    // A 20 m wall along y = 50 (rows 45..55) on a flat plane; seen from the south (side view).
    let n = 100;
    let z: Vec<f32> = (0..n * n)
        .map(|i| {
            if (45..55).contains(&(i / n)) {
                20.0
            } else {
                0.0
            }
        })
        .collect();
    let dem = Heightfield::new(
        n,
        n,
        z,
        GeoTransform::new(0.0, n as f64, 1.0, 1.0).expect("t"),
        Crs::default(),
        None,
    )
    .expect("dem");
    // Rows 45..55 are y = 45..55 from the top (north edge y = 100): the wall is at y 45..55.
    let hidden = [[30.0, 80.0, 5.0]]; // north of the wall, below its top: hidden
    let seen = [[70.0, 20.0, 5.0]]; // south of the wall: visible
    let count = |pos: &[[f64; 3]], t: f64| {
        let temp = vec![t; pos.len()];
        let layer = ParticleLayer {
            pos,
            temp: &temp,
            radius_m: 2.0,
            t_max: 1000.0,
        };
        let img = render_view(&dem, Some(&layer), View::Side, 400, 300, None);
        let c = to_bytes(lava_colour(t, 1000.0));
        img.pixels().filter(|p| p.0 == c).count()
    };
    assert_eq!(count(&hidden, 950.0), 0, "a particle behind the wall shows");
    assert!(
        count(&seen, 950.0) > 20,
        "a particle in front of the wall is drawn"
    );
}

#[test]
fn an_empty_scene_renders_only_terrain() {
    let dem = synthetic::PaperCone::default().build().expect("dem");
    let empty: [[f64; 3]; 0] = [];
    let layer = ParticleLayer {
        pos: &empty,
        temp: &[],
        radius_m: 0.5,
        t_max: 1000.0,
    };
    for view in [View::Top, View::Side, View::Front, View::Bird] {
        let a = render_view(&dem, None, view, 320, 200, None);
        let b = render_view(&dem, Some(&layer), view, 320, 200, None);
        assert_eq!(a, b, "{view:?}");
        // Terrain and sky only: no pixel has the red-over-blue of lava.
        let max_red = a
            .pixels()
            .map(|p| p.0[0] as i32 - p.0[2] as i32)
            .max()
            .expect("pixels");
        assert!(max_red < 60, "{view:?}: a lava-coloured pixel ({max_red})");
        let terrain = a
            .pixels()
            .filter(|p| p.0 != to_bytes(lavascape::render::SKY))
            .count();
        assert!(
            terrain > 320 * 200 / 10,
            "{view:?}: the terrain is in the picture"
        );
    }
}

#[test]
fn a_dem_finer_than_the_frame_renders_as_the_same_terrain() {
    // The paper cone at 200 x 200 nodes and 25 times as many (1000 x 1000 of 0.2 m): in a
    // 320 x 200 frame the fine one is drawn through every fourth node, and both show the
    // same cone: the same pixels are terrain, and their shades agree.
    let coarse = synthetic::PaperCone::over(200, 1.0).build().expect("dem");
    let fine = synthetic::PaperCone::over(1000, 0.2).build().expect("dem");
    let sky = to_bytes(lavascape::render::SKY);
    for view in [View::Top, View::Bird] {
        let a = render_view(&coarse, None, view, 320, 200, None);
        let b = render_view(&fine, None, view, 320, 200, None);
        let (mut both, mut differ, mut diff) = (0usize, 0usize, 0.0f64);
        for (p, q) in a.pixels().zip(b.pixels()) {
            match (p.0 == sky, q.0 == sky) {
                (false, false) => {
                    both += 1;
                    diff += (0..3)
                        .map(|i| (p.0[i] as f64 - q.0[i] as f64).abs())
                        .sum::<f64>()
                        / 3.0;
                }
                (true, true) => {}
                _ => differ += 1,
            }
        }
        assert!(both > 320 * 200 / 10, "{view:?}: terrain in both ({both})");
        assert!(
            differ * 100 < both,
            "{view:?}: {differ} pixels terrain in one and sky in the other, of {both}"
        );
        let mean = diff / both as f64;
        assert!(
            mean < 4.0,
            "{view:?}: mean shade difference {mean:.2} of 255"
        );
        eprintln!("{view:?}: {both} terrain pixels, {differ} differ, mean shade diff {mean:.2}");
    }
}

#[test]
fn particle_ply_files_read_in_python_plyfile() {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import plyfile"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install plyfile (.ci/run does)"
        );
        eprintln!("SKIPPED: python3 with plyfile not found (pip install plyfile)");
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper_fig4.toml");
    let out = dir.path().join("run");
    let o = common::lavascape(&[
        "run",
        scene,
        "--quick",
        "--out",
        out.to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ply = out.join("particles_final.ply");
    let ours = lavascape::export::read_particles(&ply).expect("our reader");
    let script = format!(
        "import plyfile\nd = plyfile.PlyData.read({:?})\nv = d['vertex']\nprint(len(v))\nprint(v['x'][0], v['y'][0], v['z'][0], v['temperature'][0], v['state'][0])\nprint(float(v['temperature'].max()), int(v['state'].sum()))\nprint(len(d.comments))",
        ply.to_str().expect("u")
    );
    let text = common::run_ok(std::process::Command::new("python3").args(["-c", &script]));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0].parse::<usize>().expect("count"), ours.pos.len());
    let first: Vec<f32> = lines[1]
        .split_whitespace()
        .map(|t| t.parse().expect("number"))
        .collect();
    assert_eq!(
        &first[..5],
        &[
            ours.pos[0][0],
            ours.pos[0][1],
            ours.pos[0][2],
            ours.temp[0],
            ours.state[0] as f32
        ]
    );
    let tmax: f64 = lines[2]
        .split_whitespace()
        .next()
        .expect("max")
        .parse()
        .expect("number");
    assert!((tmax - ours.temp.iter().cloned().fold(0.0, f32::max) as f64).abs() < 1e-3);
    assert!(
        lines[3].parse::<usize>().expect("comments") >= 5,
        "coordinates documented in comments"
    );
    // The terrain mesh too.
    let mesh = format!(
        "import plyfile\nd = plyfile.PlyData.read({:?})\nprint(len(d['vertex']), len(d['face']))",
        out.join("terrain_final.ply").to_str().expect("u")
    );
    let text = common::run_ok(std::process::Command::new("python3").args(["-c", &mesh]));
    assert_eq!(text.trim(), format!("{} {}", 200 * 200, 2 * 199 * 199));
}

#[test]
fn the_render_command_draws_a_saved_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper_fig4.toml");
    let out = dir.path().join("run");
    let o = common::lavascape(&[
        "run",
        scene,
        "--quick",
        "--out",
        out.to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lava_pixels = |png: &std::path::Path| {
        let img = image::open(png).expect("png").to_rgb8();
        assert_eq!(img.dimensions(), (640, 360));
        img.pixels()
            .filter(|p| p.0[0] as i32 - p.0[2] as i32 > 100)
            .count()
    };
    let with = dir.path().join("with.png");
    let ply = out.join("particles_final.ply");
    let args = [
        "render",
        out.to_str().expect("u"),
        "--view",
        "top",
        "--width",
        "640",
        "--height",
        "360",
    ];
    let o = common::lavascape(
        &[
            &args[..],
            &[
                "--particles",
                ply.to_str().expect("u"),
                "--out",
                with.to_str().expect("u"),
            ],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(lava_pixels(&with) > 100, "the particles are drawn");
    // The terrain mesh is no particle file (its vertices were drawn as 40,000 particles).
    let mesh = out.join("terrain_final.ply");
    let refused = dir.path().join("mesh.png");
    let o = common::lavascape(
        &[
            &args[..],
            &[
                "--particles",
                mesh.to_str().expect("u"),
                "--out",
                refused.to_str().expect("u"),
            ],
        ]
        .concat(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not a lavascape particle PLY: a mesh"),
        "{err}"
    );
    assert!(!refused.exists());
    // Particles over another place's DEM are drawn nowhere, and that is said.
    let far = dir.path().join("far.asc");
    std::fs::write(
        &far,
        format!(
            "ncols 10\nnrows 10\nxllcorner 10000\nyllcorner 0\ncellsize 1\n{}",
            "0 ".repeat(100)
        ),
    )
    .expect("write");
    let elsewhere = dir.path().join("elsewhere.png");
    let o = common::lavascape(
        &[
            &args[..],
            &[
                "--particles",
                ply.to_str().expect("u"),
                "--dem",
                far.to_str().expect("u"),
                "--out",
                elsewhere.to_str().expect("u"),
            ],
        ]
        .concat(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("particles lies over the terrain drawn (x 10000.0..10010.0"),
        "{err}"
    );
    let without = dir.path().join("without.png");
    let o = common::lavascape(&[&args[..], &["--out", without.to_str().expect("u")]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        lava_pixels(&without),
        0,
        "the finished run's checkpoint holds the terrain only"
    );
    // --dem with the reader's flags: the final terrain as a PNG without its sidecar, given
    // the scale and offset the sidecar held, draws as the GeoTIFF does; without them its
    // grey levels are heights and the picture differs.
    let tif = out.join("dem_final.tif");
    let png = dir.path().join("dem.png");
    let o = common::lavascape(&[
        "convert",
        tif.to_str().expect("u"),
        png.to_str().expect("u"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let side: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("dem.png.json")).expect("sidecar"),
    )
    .expect("json");
    std::fs::remove_file(dir.path().join("dem.png.json")).expect("rm sidecar");
    let draw = |dem: &std::path::Path, extra: &[&str], name: &str| -> image::RgbImage {
        let path = dir.path().join(name);
        let o = common::lavascape(
            &[
                &args[..],
                &[
                    "--dem",
                    dem.to_str().expect("u"),
                    "--out",
                    path.to_str().expect("u"),
                ],
                extra,
            ]
            .concat(),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        image::open(&path).expect("png").to_rgb8()
    };
    let (scale, offset) = (side["z_scale"].to_string(), side["z_offset"].to_string());
    let from_tif = draw(&tif, &[], "tif.png");
    let scaled = draw(
        &png,
        &["--z-scale", &scale, "--z-offset", &offset],
        "scaled.png",
    );
    let raw = draw(&png, &[], "raw.png");
    let differing = |a: &image::RgbImage, b: &image::RgbImage| {
        a.pixels()
            .zip(b.pixels())
            .filter(|(p, q)| p.0.iter().zip(q.0).any(|(x, y)| x.abs_diff(y) > 8))
            .count()
    };
    let n = (640 * 360) as usize;
    assert!(
        differing(&from_tif, &scaled) < n / 100,
        "the scaled PNG draws as the GeoTIFF"
    );
    assert!(
        differing(&from_tif, &raw) > n / 10,
        "the unscaled PNG does not"
    );
}

/// `render --eye --target` looking straight down draws the terrain (its up vector cannot
/// be z there), and a camera that cannot draw a picture is refused before anything is
/// written: a coordinate or a field of view that is not a number, the eye on its target,
/// --fov without a camera, a camera for a view that has its own.
#[test]
fn the_render_command_refuses_cameras_that_draw_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = dir.path().join("run");
    std::fs::create_dir(&run).expect("mkdir");
    let o = common::lavascape(&[
        "terrain",
        "plane",
        "--size",
        "40",
        run.join("dem_final.tif").to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("x.png");
    let render = |extra: &[&str]| {
        let mut args = vec![
            "render",
            run.to_str().expect("u"),
            "--out",
            out.to_str().expect("u"),
            "--width",
            "64",
            "--height",
            "48",
        ];
        args.extend_from_slice(extra);
        common::lavascape(&args)
    };
    // 30 m above the middle of a 40 m plane: the plane fills the 40-degree view.
    let o = render(&["--eye", "20,20,30", "--target", "20,20,0"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&out).expect("png").to_rgb8();
    // Terrain is brown (red over blue), the sky light blue (blue over red).
    let terrain = img.pixels().filter(|p| p.0[0] > p.0[2]).count();
    assert_eq!(terrain, 64 * 48, "the plane fills the view");
    std::fs::remove_file(&out).expect("rm");
    for (extra, expected) in [
        (
            &["--eye", "nan,0,0", "--target", "1,1,1"][..],
            "'nan' is not a finite number",
        ),
        (
            &["--eye", "1,2,3", "--target", "1,2,3"][..],
            "--eye and --target are the same point",
        ),
        (
            &["--eye", "0,0,50", "--target", "20,20,0", "--fov", "0"][..],
            "is not a field of view",
        ),
        (&["--fov", "60"][..], "--eye"),
        (
            &["--view", "top", "--eye", "0,0,50", "--target", "20,20,0"][..],
            "the top view has its own",
        ),
    ] {
        let o = render(extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} ran");
        assert!(err.contains(expected), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote its picture");
    }
}

/// A run folder whose checkpoint this lavascape cannot read (another version's, or broken)
/// still has its final terrain: `render DIR` draws dem_final.tif with a warning, while
/// `render DIR/checkpoint.bin` itself is refused.
#[test]
fn a_run_folder_with_an_unreadable_checkpoint_draws_its_final_terrain() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = dir.path().join("run");
    std::fs::create_dir(&run).expect("mkdir");
    let o = common::lavascape(&[
        "terrain",
        "plane",
        "--size",
        "20",
        run.join("dem_final.tif").to_str().expect("u"),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(run.join("checkpoint.bin"), b"not a checkpoint at all").expect("write");
    let out = dir.path().join("x.png");
    let render = |what: &std::path::Path| {
        common::lavascape(&[
            "render",
            what.to_str().expect("u"),
            "--view",
            "top",
            "--out",
            out.to_str().expect("u"),
            "--width",
            "32",
            "--height",
            "32",
        ])
    };
    let o = render(&run.join("checkpoint.bin"));
    assert_eq!(o.status.code(), Some(1));
    assert!(!out.exists());
    let o = render(&run);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("drawing the folder's dem_final.tif"), "{err}");
    let img = image::open(&out).expect("png").to_rgb8();
    let terrain = img.pixels().filter(|p| p.0[0] > p.0[2]).count();
    assert!(
        terrain > 32 * 32 / 2,
        "the plane is drawn: {terrain} pixels"
    );
}
