//! `lavascape run`: what a run writes and keeps: earlier runs' folders named and left as they
//! were, its own terrain never written over, the terrain mesh (off, or of window means past
//! its max side).

mod common;

use common::lavascape;
use lavascape::dem::{ReadOptions, read_dem};

const PAPER_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper_fig4.toml");

/// A folder that holds an earlier run of more eruptions: the run says which `eruption_K/`
/// folders it leaves as they were, and deletes nothing.
#[test]
fn stale_eruption_folders_are_named_and_kept() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let stale = out.join("eruption_7");
    std::fs::create_dir_all(&stale).expect("mkdir");
    std::fs::write(stale.join("dem.tif"), b"earlier").expect("write");
    let o = lavascape(&[
        "run",
        PAPER_SCENE,
        "--quick",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("eruption_7/ is from an earlier run"), "{err}");
    assert!(!err.contains("eruption_1/ is"), "{err}");
    assert_eq!(
        std::fs::read(stale.join("dem.tif")).expect("kept"),
        b"earlier"
    );
}

/// A scene whose DEM lies where its run would write (a campaign continued from an earlier
/// run's `dem_final.tif` or `eruption_K/dem.tif`, into the same folder) is refused before
/// anything is written: the input stays as it was.
#[test]
fn a_run_never_writes_over_its_own_terrain() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cone = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif");
    let bytes = std::fs::read(&cone).expect("cone");
    let out = dir.path().join("out");
    // A scene on a copy of the cone at `rel` inside the output folder, run into it.
    let run_on = |rel: &str| {
        let dem = out.join(rel);
        std::fs::create_dir_all(dem.parent().expect("parent")).expect("mkdir");
        std::fs::write(&dem, &bytes).expect("copy");
        let scene = dir.path().join("scene.toml");
        std::fs::write(
            &scene,
            format!(
                "[terrain]\ndem = {:?}\n[[eruption]]\nvent = [100.0, 100.0]\n\
                 particles_per_burst = 5\nburst_interval_steps = 100\nsteps = 300\n",
                dem.to_str().expect("utf8")
            ),
        )
        .expect("scene");
        let o = lavascape(&[
            "run",
            scene.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
        ]);
        assert_eq!(
            std::fs::read(&dem).expect("kept"),
            bytes,
            "{rel} was modified"
        );
        o
    };
    for rel in ["dem_final.tif", "eruption_1/dem.tif"] {
        let o = run_on(rel);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{rel}: {err}");
        assert!(
            err.contains("would write over its own terrain"),
            "{rel}: {err}"
        );
        assert!(!out.join("report.json").exists());
        std::fs::remove_file(out.join(rel)).expect("rm");
    }
    // Where the run does not write (an eruption this scene does not have), it runs.
    let o = run_on("eruption_9/dem.tif");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("report.json").exists());
}

/// `lavascape run SCENE --out OUT`.
fn run_to(scene: &std::path::Path, out: &std::path::Path) -> std::process::Output {
    lavascape(&["run", common::s(scene), "--out", common::s(out)])
}

/// `[output] terrain_mesh = false`: no terrain_final.ply; an earlier run's is named and kept.
#[test]
fn a_scene_without_the_terrain_mesh_writes_none_and_keeps_an_earlier_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[terrain]\nsynthetic = \"plane\"\nsize = 30\n[[eruption]]\nvent_cell = [15, 15]\n\
         particles_per_burst = 5\nburst_interval_steps = 50\nsteps = 300\n\
         [output]\nviews = []\nterrain_mesh = false\n",
    )
    .expect("scene");
    let o = run_to(&scene, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("dem_final.tif").is_file());
    assert!(!out.join("terrain_final.ply").exists());
    assert!(!String::from_utf8_lossy(&o.stdout).contains("terrain_final.ply"));
    std::fs::write(out.join("terrain_final.ply"), b"earlier").expect("write");
    let o = run_to(&scene, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("terrain_final.ply: from an earlier run"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(out.join("terrain_final.ply")).expect("kept"),
        b"earlier"
    );
}

/// `[output] terrain_mesh_max_side = 50` on a 200 x 200 DEM: terrain_final.ply is the final
/// DEM's window means every 5 nodes (41 x 41 vertices, 3,200 triangles), each vertex the mean
/// of the 5 x 5 nodes of dem_final.tif around it; 1 is refused before the run.
#[test]
fn a_mesh_of_a_dem_larger_than_its_max_side_is_made_of_window_means() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let scene = dir.path().join("s.toml");
    let text = |max_side: usize| {
        format!(
            "[terrain]\nsynthetic = \"paper-cone\"\n[[eruption]]\nvent_cell = [99.5, 99.5]\n\
             particles_per_burst = 5\nburst_interval_steps = 50\nsteps = 300\n\
             [output]\nviews = []\nterrain_mesh_max_side = {max_side}\n"
        )
    };
    std::fs::write(&scene, text(50)).expect("scene");
    let o = run_to(&scene, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ply = std::fs::read(out.join("terrain_final.ply")).expect("mesh");
    let end = b"end_header\n";
    let body = ply
        .windows(end.len())
        .position(|w| w == end)
        .expect("a PLY header")
        + end.len();
    let head = String::from_utf8_lossy(&ply[..body]);
    assert!(head.contains("element vertex 1681\n"), "{head}");
    assert!(head.contains("element face 3200\n"), "{head}");
    let dem = read_dem(&out.join("dem_final.tif"), &ReadOptions::default())
        .expect("dem_final.tif")
        .dem;
    let vertex = |k: usize| {
        let f = |i: usize| {
            let at = body + 12 * k + 4 * i;
            f32::from_le_bytes(ply[at..at + 4].try_into().expect("4 bytes")) as f64
        };
        [f(0), f(1), f(2)]
    };
    // Vertex 42: row 1, column 1 of the mesh, on the DEM's node (5, 5), its window 3..=7.
    let mut sum = 0.0;
    for r in 3..=7 {
        for c in 3..=7 {
            sum += dem.get(c, r).expect("valid");
        }
    }
    let v = vertex(42);
    assert!(
        (v[2] - sum / 25.0).abs() < 1e-4,
        "{v:?} against {}",
        sum / 25.0
    );
    let (x, y) = dem.node_xy(5, 5);
    let (x0, y0, _, _) = dem.bounds();
    assert!(
        (v[0] - (x - x0)).abs() < 1e-4 && (v[1] - (y - y0)).abs() < 1e-4,
        "{v:?}"
    );
    std::fs::write(&scene, text(1)).expect("scene");
    let o = run_to(&scene, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("terrain_mesh_max_side must be at least 2"),
        "{err}"
    );
}
