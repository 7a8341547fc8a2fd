//! `lavascape new-scene`: a drafted scene runs, its vent where the DEM's crater is, the
//! reader's flags kept as `[terrain]` keys; nothing is written over a file or for a DEM a
//! scene cannot take.

mod common;

use std::path::Path;

use common::{lavascape, paper_cone, s};
use lavascape::campaign::Scene;
use lavascape::dem::{ReadOptions, read_dem};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// On the paper cone the vent is the crater's floor, at its centre, below the rim; the
/// scene runs (`--quick`) and erupts at the paper's pace, 25 particles every 250 units.
#[test]
fn a_drafted_scene_erupts_from_the_cones_crater_and_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("cone.toml");
    let o = lavascape(&["new-scene", s(&paper_cone()), "--out", s(&scene)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let parsed = Scene::load(&scene).expect("the drafted scene loads");
    assert_eq!(parsed.eruption.len(), 1);
    let vent = parsed.eruption[0].vent.expect("a point vent");
    let cone = read_dem(&paper_cone(), &ReadOptions::default())
        .expect("cone")
        .dem;
    let (_, top) = cone.min_max().expect("heights");
    let floor = cone.height_at(vent[0], vent[1]).expect("on the terrain");
    // The cone's crater is at its centre (100, 100), 1 m cells; its floor below the rim.
    assert!(
        (vent[0] - 100.0).abs() <= 2.0 && (vent[1] - 100.0).abs() <= 2.0,
        "{vent:?}"
    );
    assert!(floor < top - 1.0, "{floor} against the summit's {top}");
    let out = dir.path().join("out");
    let o = lavascape(&["run", s(&scene), "--quick", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report"))
            .expect("json");
    let e = &report["eruptions"][0];
    let emitted = e["particles_emitted"].as_u64().expect("emitted");
    // 5,000 units at 25 per 250: 500 particles (the duration is rounded to two digits).
    assert!((450..=510).contains(&emitted), "{emitted}");
    assert!(e["volume_error"].as_f64().expect("error").abs() < 1e-6);
    assert!(e["deposited_volume_m3"].as_f64().expect("deposit") > 50.0);
}

/// A DEM without a crater (the committed incline) gets its summit as the vent, and the draft
/// says what crater it looked for (a fiftieth of the relief) and how to put the vent
/// elsewhere, on the terminal and in the scene.
#[test]
fn a_summit_vent_says_what_crater_was_looked_for() {
    let dem_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/incline.tif");
    let dem = read_dem(&dem_path, &ReadOptions::default())
        .expect("incline")
        .dem;
    let (lo, hi) = dem.min_max().expect("heights");
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("incline.toml");
    let o = lavascape(&["new-scene", s(&dem_path), "--out", s(&scene)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    let depth = format!("{:.1}", (hi - lo) / 50.0);
    assert!(
        said.contains(&format!(
            "the summit (no crater by it deeper than {depth} m: give --vent X,Y"
        )),
        "{said}"
    );
    let text = std::fs::read_to_string(&scene).expect("scene");
    assert!(
        text.contains(&format!("no crater by it\n# deeper than {depth} m")),
        "{text}"
    );
    assert!(text.contains("new-scene --vent X,Y"), "{text}");
    // The vent is the highest cell at least a twentieth of the grid from its edges.
    let parsed = Scene::load(&scene).expect("the drafted scene loads");
    let vent = parsed.eruption[0].vent.expect("a point vent");
    let (mc, mr) = (dem.cols() / 20, dem.rows() / 20);
    let highest = (mr..dem.rows() - mr)
        .flat_map(|r| (mc..dem.cols() - mc).map(move |c| (c, r)))
        .filter_map(|(c, r)| dem.get(c, r))
        .fold(f64::MIN, f64::max);
    let at_vent = dem.height_at(vent[0], vent[1]).expect("on the terrain");
    assert!(
        (at_vent - highest).abs() < 1e-6,
        "{at_vent} against {highest}"
    );
}

/// On Piton de la Fournaise's SRTM DEM the draft's vent is the island's summit, Piton des
/// Neiges (no crater by it), and the first other summit it lists, on the terminal and as a
/// vent line in the scene, is the Fournaise's: within 6 km of the vent of the mapped flow
/// (`vent.csv`; the draft's own vent is over 20 km from it), standing hundreds of metres
/// above its saddle, with its summit crater as a closed depression by it.
#[test]
fn on_reunion_the_fournaise_is_listed_with_its_crater() {
    let Some(t) = common::terrains() else { return };
    let folder = t.join("piton-de-la-fournaise");
    let csv = std::fs::read_to_string(folder.join("vent.csv")).expect("vent.csv");
    let mapped: Vec<f64> = csv
        .lines()
        .nth(1)
        .expect("a vent")
        .split(';')
        .skip(1)
        .map(|v| v.trim().parse().expect("a coordinate"))
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("piton.toml");
    let dem = folder.join("srtm_48_17_utm.asc");
    let o = lavascape(&["new-scene", s(&dem), "--out", s(&scene)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("other summits (their vent lines are in the scene's comments): "),
        "{said}"
    );
    let text = std::fs::read_to_string(&scene).expect("scene");
    let far = |v: &[f64]| ((v[0] - mapped[0]).powi(2) + (v[1] - mapped[1]).powi(2)).sqrt();
    let vent = Scene::load(&scene).expect("loads").eruption[0]
        .vent
        .expect("a point vent");
    assert!(far(&vent) > 20_000.0, "{vent:?}");
    // The comment lines `# vent = [x, y]    # a summit H m high, P m prominent`, each
    // followed by its depression's where it has one.
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("# vent = "))
        .collect();
    let xy = |l: &str| -> Vec<f64> {
        let inner = &l[l.find('[').expect("[") + 1..l.find(']').expect("]")];
        inner
            .split(',')
            .map(|v| v.trim().parse().expect("number"))
            .collect()
    };
    let number_before = |l: &str, what: &str| -> f64 {
        let head = &l[..l.find(what).expect(what)];
        head.rsplit(' ')
            .nth(1)
            .expect("a number")
            .parse()
            .expect("number")
    };
    assert!(lines[0].contains("# a summit "), "{text}");
    let summit = xy(lines[0]);
    assert!(
        far(&summit) < 6_000.0,
        "{summit:?} against the mapped vent {mapped:?}"
    );
    let prominence = number_before(lines[0], "m prominent");
    assert!(prominence > 500.0, "{}", lines[0]);
    assert!(
        lines[1].contains("the floor of a closed depression by it"),
        "{text}"
    );
    let floor = xy(lines[1]);
    let depth = number_before(lines[1], "m deep");
    let apart = ((floor[0] - summit[0]).powi(2) + (floor[1] - summit[1]).powi(2)).sqrt();
    assert!(apart < 1_500.0 && depth >= 10.0, "{}", lines[1]);
}

/// A heightmap read with flags (a cell size, a vertical scale) gets them as `[terrain]`
/// keys, so that `run` reads it as `new-scene` did; `--preset` is the scene's preset.
#[test]
fn the_readers_flags_become_the_scenes_terrain_keys() {
    let dir = tempfile::tempdir().expect("tempdir");
    let png = dir.path().join("cone.png");
    let o = lavascape(&["convert", s(&paper_cone()), s(&png)]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A terrain tool's heightmap: no world file, no scale.
    std::fs::remove_file(dir.path().join("cone.pgw")).expect("pgw");
    std::fs::remove_file(dir.path().join("cone.png.json")).expect("json");
    let scene = dir.path().join("map.toml");
    let o = lavascape(&[
        "new-scene",
        s(&png),
        "--out",
        s(&scene),
        "--cell-size",
        "2",
        "--z-scale",
        "0.001",
        "--z-offset",
        "-5",
        "--origin",
        "1000,2000",
        "--preset",
        "paper",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let parsed = Scene::load(&scene).expect("loads");
    let text = std::fs::read_to_string(&scene).expect("text");
    for key in [
        "preset = \"paper\"",
        "cell_size = 2.0",
        "z_scale = 0.001",
        "z_offset = -5.0",
        "origin = [1000.0, 2000.0]",
    ] {
        assert!(text.contains(key), "{key} in {text}");
    }
    assert_eq!(parsed.terrain.dem.as_deref(), Some(Path::new("cone.png")));
    // The vent lies in the grid the flags place: 400 m across from (1000, 2000).
    let vent = parsed.eruption[0].vent.expect("vent");
    assert!((1000.0..1400.0).contains(&vent[0]) && (2000.0..2400.0).contains(&vent[1]));
}

/// Refused, with nothing written: an existing file (left as it was), a name without .toml,
/// a vent off the DEM, a volume or particle count that makes no eruption or one too large
/// for the machine, and a DEM in degrees (with run's own message and its command).
#[test]
fn new_scene_refuses_what_it_should_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cone = paper_cone();
    let taken = dir.path().join("mine.toml");
    std::fs::write(&taken, "# my own scene\n").expect("w");
    let o = lavascape(&["new-scene", s(&cone), "--out", s(&taken)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("exists"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&taken).expect("r"),
        "# my own scene\n"
    );
    let txt = dir.path().join("scene.txt");
    let o = lavascape(&["new-scene", s(&cone), "--out", s(&txt)]);
    assert!(stderr(&o).contains(".toml"), "{}", stderr(&o));
    let off = dir.path().join("off.toml");
    let o = lavascape(&["new-scene", s(&cone), "--out", s(&off), "--vent", "-50,300"]);
    assert!(stderr(&o).contains("off the DEM"), "{}", stderr(&o));
    for (flag, value, says) in [
        ("--volume-m3", "-5", "a positive number of m^3"),
        ("--particles", "0", "at least one particle"),
        (
            "--particles",
            "1000000000",
            "--particles and --volume-m3 set",
        ),
        ("--preset", "lava", "unknown model preset 'lava'"),
    ] {
        let o = lavascape(&["new-scene", s(&cone), "--out", s(&off), flag, value]);
        assert!(stderr(&o).contains(says), "{flag} {value}: {}", stderr(&o));
    }
    assert!(!off.exists() && !txt.exists());
    // The cone declared in degrees.
    let o = lavascape(&["new-scene", s(&cone), "--out", s(&off), "--epsg", "4326"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("in degrees") && stderr(&o).contains("gdalwarp"),
        "{}",
        stderr(&o)
    );
    assert!(!off.exists());
}
