//! `lavascape ensemble`: the members are the scene's runs a millionth of a kelvin apart, the
//! inundation raster counts their footprints node by node, the mean thickness keeps their
//! volume, the pairwise Jaccards are `score`'s, and the result does not depend on the thread
//! count or on resuming.

mod common;

use std::path::Path;

use common::lavascape;
use lavascape::dem::read_dem;
use lavascape::validation::score::{ScoreOptions, score};
use serde_json::Value;

const PAPER_SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/paper_fig4.toml");

fn ensemble(out: &Path, threads: &str, extra: &[&str]) -> Value {
    let mut args = vec![
        "--threads",
        threads,
        "ensemble",
        PAPER_SCENE,
        "--quick",
        "--out",
        out.to_str().expect("utf8"),
    ];
    args.extend_from_slice(extra);
    let o = lavascape(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("ensemble.json")).expect("ensemble.json");
    serde_json::from_str(&text).expect("json")
}

/// A run folder's report without its wall times.
fn report(dir: &Path) -> Value {
    common::report_without_wall_times(&dir.join("report.json"))
}

/// The summary without what depends on how the members ran: their wall times and the
/// record of how many ran at a time on how many threads.
fn without_wall(mut v: Value) -> Value {
    for m in v["members"].as_array_mut().expect("members") {
        m.as_object_mut().expect("member").remove("wall_s");
    }
    let top = v.as_object_mut().expect("summary");
    top.remove("side_by_side");
    top.remove("threads_per_member");
    v
}

#[test]
fn an_ensemble_counts_its_members_footprints_and_keeps_their_volume() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("ens");
    let summary = ensemble(&out, "2", &["--members", "3"]);
    let members = summary["members"].as_array().expect("members");
    assert_eq!(members.len(), 3);
    let thr = summary["threshold_m"].as_f64().expect("threshold");
    let spacing = report(&out.join("members/0"))["units"]["length_m"]
        .as_f64()
        .expect("spacing");
    assert_eq!(thr, 0.01 * spacing, "the report's footprint threshold");

    // Member 0 is the scene's own run; the others are hotter by a millionth of a kelvin
    // each, and differ from it.
    let plain = dir.path().join("plain");
    let o = lavascape(&[
        "run",
        PAPER_SCENE,
        "--quick",
        "--out",
        plain.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(report(&out.join("members/0")), report(&plain));
    assert_ne!(report(&out.join("members/1")), report(&plain));
    for (k, m) in members.iter().enumerate() {
        assert_eq!(m["perturbed_k"].as_f64(), Some(k as f64 * 1e-6));
    }

    let thick: Vec<_> = (0..3)
        .map(|k| {
            read_dem(
                &out.join(format!("members/{k}/thickness.tif")),
                &Default::default(),
            )
            .expect("member thickness")
            .dem
        })
        .collect();
    let inundation = read_dem(&out.join("inundation.tif"), &Default::default())
        .expect("inundation")
        .dem;
    let mean = read_dem(&out.join("mean_thickness.tif"), &Default::default())
        .expect("mean thickness")
        .dem;
    let terrain = read_dem(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif"),
        &Default::default(),
    )
    .expect("terrain")
    .dem;
    assert_eq!(inundation.transform, terrain.transform);
    assert_eq!(inundation.crs, terrain.crs);
    let cell_area = terrain.transform.cell_width * terrain.transform.cell_height;

    // Node by node: the fraction of members thicker than the threshold, and their mean.
    let mut fractions = [0usize; 4];
    for n in 0..inundation.values().len() {
        let ts: Vec<f32> = thick.iter().map(|t| t.values()[n]).collect();
        let covering = ts.iter().filter(|&&t| t as f64 > thr).count();
        assert_eq!(
            inundation.values()[n],
            (covering as f64 / 3.0) as f32,
            "node {n}"
        );
        let m = ts.iter().map(|&t| t as f64).sum::<f64>() / 3.0;
        assert!(
            (mean.values()[n] as f64 - m).abs() <= 1e-6 * m.max(1.0),
            "node {n}"
        );
        fractions[covering] += 1;
    }
    assert!(fractions[1] + fractions[2] > 0, "the members' edges differ");
    let area = |at_least: usize| fractions[at_least..].iter().sum::<usize>() as f64 * cell_area;
    assert_eq!(summary["area_any_m2"].as_f64(), Some(area(1)));
    assert_eq!(summary["area_half_m2"].as_f64(), Some(area(2)));
    assert_eq!(summary["area_all_m2"].as_f64(), Some(area(3)));

    // The mean thickness holds the members' mean deposited volume (m^3).
    let volume: f64 = mean.values().iter().map(|&t| t as f64).sum::<f64>() * cell_area;
    let deposited: f64 = members
        .iter()
        .map(|m| m["deposited_volume_m3"].as_f64().expect("volume"))
        .sum::<f64>()
        / 3.0;
    assert!(
        (volume - deposited).abs() < 1e-5 * deposited,
        "{volume} m^3 against {deposited}"
    );

    // Each member's area is its report's footprint; the Jaccards are score's.
    let opts = ScoreOptions {
        sim_threshold: thr,
        real_threshold: thr,
    };
    let jaccard = summary["jaccard"].as_array().expect("jaccard");
    let mut pairs = Vec::new();
    for a in 0..3 {
        let r = report(&out.join(format!("members/{a}")));
        assert_eq!(
            members[a]["footprint_area_m2"].as_f64(),
            r["campaign"]["footprint_area_m2"].as_f64()
        );
        for b in 0..3 {
            let j = jaccard[a][b].as_f64().expect("j");
            if a == b {
                assert_eq!(j, 1.0);
                continue;
            }
            assert_eq!(j, jaccard[b][a].as_f64().expect("j"));
            let s = score(&thick[a], &thick[b], &opts).expect("score");
            // Within serde_json's float parsing (not round-trip exact by default).
            assert!(
                (j - s.jaccard).abs() < 1e-12,
                "members {a} and {b}: {j} {}",
                s.jaccard
            );
            assert!(j > 0.5 && j < 1.0, "members {a} and {b}: {j}");
            if a < b {
                pairs.push(j);
            }
        }
    }
    let lo = pairs.iter().copied().fold(f64::INFINITY, f64::min);
    let mean_j = pairs.iter().sum::<f64>() / pairs.len() as f64;
    let near = |key: &str, x: f64| (summary[key].as_f64().expect(key) - x).abs() < 1e-12;
    assert!(
        near("jaccard_min", lo) && near("jaccard_mean", mean_j),
        "{summary}"
    );
    let png = image::open(out.join("inundation.png")).expect("map");
    assert!(png.width() >= 200 && png.height() >= 200);

    // A second ensemble of the same scene against this one: its two members are this one's
    // first two, so the cross Jaccards are this one's own, 1 for a member with itself.
    let second = dir.path().join("second");
    let against = ensemble(
        &second,
        "2",
        &["--members", "2", "--against", out.to_str().expect("utf8")],
    );
    let c = &against["against"];
    let pairs2: Vec<f64> = (0..2)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| jaccard[i][j].as_f64().expect("j"))
        .collect();
    let near_c = |key: &str, x: f64| (c[key].as_f64().expect(key) - x).abs() < 1e-12;
    assert!(near_c("cross_jaccard_max", 1.0), "{c}");
    assert!(near_c("cross_jaccard_min", lo), "{c}");
    assert!(
        near_c(
            "cross_jaccard_mean",
            pairs2.iter().sum::<f64>() / pairs2.len() as f64
        ),
        "{c}"
    );
    assert_eq!(c["their_jaccard_min"], summary["jaccard_min"]);
    assert_eq!(c["their_jaccard_mean"], summary["jaccard_mean"]);
    // The footprints of half the members or more: one of two here, two of three there.
    let theirs: Vec<bool> = inundation.values().iter().map(|&f| f >= 0.6).collect();
    let ours = read_dem(&second.join("inundation.tif"), &Default::default())
        .expect("inundation")
        .dem;
    let (mut both, mut either) = (0, 0);
    for (&f, &t) in ours.values().iter().zip(&theirs) {
        both += (f > 0.0 && t) as usize;
        either += (f > 0.0 || t) as usize;
    }
    assert!(near_c("half_jaccard", both as f64 / either as f64), "{c}");

    // An ensemble of another terrain is refused, with the file and why.
    let plane = dir.path().join("plane.toml");
    std::fs::write(
        &plane,
        "[terrain]\nsynthetic = \"plane\"\nsize = 20\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
    )
    .expect("write");
    let o = lavascape(&[
        "ensemble",
        plane.to_str().expect("utf8"),
        "--members",
        "2",
        "--out",
        dir.path().join("plane_ens").to_str().expect("utf8"),
        "--against",
        out.to_str().expect("utf8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(
            "thickness.tif: its grid (200 x 200 cells) is not this ensemble's terrain's (20 x 20"
        ),
        "{err}"
    );
    assert!(
        !dir.path().join("plane_ens").exists(),
        "it ran before refusing"
    );
}

#[test]
fn an_ensemble_is_the_same_at_any_thread_count_and_when_resumed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let after = dir.path().join("after");
    let a = ensemble(&one, "1", &["--members", "2"]);
    // Two threads: the members side by side, one thread each (the default), and one after
    // the other on both threads.
    let b = ensemble(&two, "2", &["--members", "2"]);
    let c = ensemble(&after, "2", &["--members", "2", "--side-by-side", "1"]);
    let how = |v: &Value| (v["side_by_side"].as_u64(), v["threads_per_member"].as_u64());
    assert_eq!(how(&a), (Some(1), Some(1)));
    assert_eq!(how(&b), (Some(2), Some(1)));
    assert_eq!(how(&c), (Some(1), Some(2)));
    assert_eq!(without_wall(a), without_wall(b.clone()));
    assert_eq!(without_wall(c), without_wall(b.clone()));
    let bytes = |d: &Path, f: &str| std::fs::read(d.join(f)).expect(f);
    for f in ["inundation.tif", "mean_thickness.tif", "inundation.png"] {
        assert_eq!(bytes(&one, f), bytes(&two, f), "{f}");
        assert_eq!(bytes(&after, f), bytes(&two, f), "{f}");
    }
    let before = bytes(&two, "inundation.tif");
    let resumed = ensemble(&two, "2", &["--members", "2", "--resume"]);
    assert_eq!(without_wall(resumed), without_wall(b));
    assert_eq!(bytes(&two, "inundation.tif"), before);
}

#[test]
fn bad_ensembles_are_refused_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("a_file");
    std::fs::write(&file, "x").expect("write");
    // A scene inside the folder the members are written to.
    let inside = dir.path().join("ens/members/0");
    std::fs::create_dir_all(&inside).expect("mkdir");
    let scene = std::fs::read_to_string(PAPER_SCENE)
        .expect("scene")
        .replace(
            "../terrains/paper_cone.tif",
            concat!(env!("CARGO_MANIFEST_DIR"), "/terrains/paper_cone.tif"),
        );
    std::fs::write(inside.join("scene.toml"), scene).expect("write");
    let inside_scene = inside.join("scene.toml");
    let ens = dir.path().join("ens");
    let fresh = dir.path().join("fresh");
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    let cases: [(Vec<String>, &str); 11] = [
        (
            vec![PAPER_SCENE.into(), "--members".into(), "1".into()],
            "--members must be 2..=",
        ),
        (
            vec![PAPER_SCENE.into(), "--members".into(), "100000".into()],
            "--members must be 2..=",
        ),
        (
            vec![PAPER_SCENE.into(), "--kelvin-step".into(), "-1".into()],
            "--kelvin-step must be a positive number of kelvin, got -1",
        ),
        (
            // Member 1 would erupt at 11,000 K: past ten times the laws' t_max.
            vec![PAPER_SCENE.into(), "--kelvin-step".into(), "1e4".into()],
            "a member 1e4 K hotter than the scene: eruption 1: temperature 11000 is more than 10 times",
        ),
        (
            vec![PAPER_SCENE.into(), "--threshold".into(), "-1".into()],
            "--threshold must be a thickness of 0 m or more, got -1",
        ),
        (
            vec![PAPER_SCENE.into(), "--side-by-side".into(), "0".into()],
            "--side-by-side must be 1..=",
        ),
        (
            vec![PAPER_SCENE.into(), "--side-by-side".into(), "100000".into()],
            "--side-by-side must be 1..=",
        ),
        (
            vec![PAPER_SCENE.into(), "--vent-spread".into(), "-1".into()],
            "--vent-spread must be a distance of 0 m or more, got -1",
        ),
        (
            // The paper cone is 200 m across: member 1's vents would leave it.
            vec![PAPER_SCENE.into(), "--vent-spread".into(), "500".into()],
            "is outside the DEM or on nodata; give a smaller --vent-spread",
        ),
        (
            vec![PAPER_SCENE.into(), "--out".into(), s(&file)],
            "the output folder is a file",
        ),
        (
            vec![s(&inside_scene), "--out".into(), s(&ens)],
            "ensemble writes there over its input",
        ),
    ];
    for (args, says) in cases {
        let mut all = vec!["ensemble".to_string(), "--quick".to_string()];
        all.extend(args.iter().cloned());
        if !args.iter().any(|a| a == "--out") {
            all.extend(["--out".to_string(), s(&fresh)]);
        }
        let refs: Vec<&str> = all.iter().map(String::as_str).collect();
        let o = lavascape(&refs);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: expected '{says}' in {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!fresh.exists(), "{args:?} created the output folder");
    }
}

#[test]
fn a_member_that_fails_stops_the_one_beside_it_which_resumes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (out, whole) = (dir.path().join("ens"), dir.path().join("whole"));
    // Member 1 cannot write its folder (a file is in the way): it fails at once, and
    // member 0, running beside it, stops at its next step and saves its state.
    std::fs::create_dir_all(out.join("members")).expect("mkdir");
    std::fs::write(out.join("members/1"), "x").expect("write");
    let out_s = out.to_str().expect("utf8");
    let o = lavascape(&[
        "--threads",
        "2",
        "ensemble",
        PAPER_SCENE,
        "--quick",
        "--members",
        "2",
        "--out",
        out_s,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("members/1"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.join("members/0/checkpoint.bin").is_file(), "{err}");
    assert!(
        !out.join("members/0/report.json").exists(),
        "member 0 was stopped"
    );
    assert!(
        !out.join("ensemble.json").exists(),
        "no summary of a failed ensemble"
    );
    // With the file gone, --resume finishes both: the ensemble of an uninterrupted run.
    std::fs::remove_file(out.join("members/1")).expect("rm");
    let resumed = ensemble(&out, "2", &["--members", "2", "--resume"]);
    let straight = ensemble(&whole, "2", &["--members", "2"]);
    assert_eq!(without_wall(resumed), without_wall(straight));
    let bytes = |d: &Path| std::fs::read(d.join("inundation.tif")).expect("inundation.tif");
    assert_eq!(bytes(&out), bytes(&whole));
}

/// The thickness-weighted centre (map x, y) of a member's deposit.
fn deposit_centre(path: &Path) -> [f64; 2] {
    let t = read_dem(path, &Default::default()).expect("thickness").dem;
    let (mut w, mut x, mut y) = (0.0, 0.0, 0.0);
    for r in 0..t.rows() {
        for c in 0..t.cols() {
            let h = t.values()[r * t.cols() + c] as f64;
            if h.is_finite() && h > 0.0 {
                let (mx, my) = t.transform.cell_center(c as f64, r as f64);
                w += h;
                x += h * mx;
                y += h * my;
            }
        }
    }
    [x / w, y / w]
}

#[test]
fn a_vent_spread_moves_each_members_lava_by_its_offset() {
    // Lava on a flat plane spreads round its vent, so a member's deposit is member 0's moved
    // by the member's vent offset.
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("plane.toml");
    std::fs::write(
        &scene,
        "[terrain]\nsynthetic = \"plane\"\nsize = 40\n[[eruption]]\nvent_cell = [20, 20]\n\
         particles_per_burst = 5\nburst_interval_steps = 100\nsteps = 1500\n[output]\nviews = []\n",
    )
    .expect("write");
    let out = dir.path().join("ens");
    let o = lavascape(&[
        "--threads",
        "2",
        "ensemble",
        scene.to_str().expect("utf8"),
        "--members",
        "4",
        "--vent-spread",
        "6",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("ensemble.json")).expect("ensemble.json");
    let summary: Value = serde_json::from_str(&text).expect("json");
    assert_eq!(summary["vent_spread_m"].as_f64(), Some(6.0));
    let base = deposit_centre(&out.join("members/0/thickness.tif"));
    for k in 0..4 {
        let off = &summary["members"][k]["vent_offset_m"];
        let off = [
            off[0].as_f64().expect("east"),
            off[1].as_f64().expect("north"),
        ];
        let r = off[0].hypot(off[1]);
        if k == 0 {
            assert_eq!(r, 0.0);
        } else {
            assert!(r > 0.5 && r <= 6.0, "member {k}: offset {off:?}");
        }
        let c = deposit_centre(&out.join(format!("members/{k}/thickness.tif")));
        let moved = [c[0] - base[0], c[1] - base[1]];
        // To about a particle spacing (1 m): new lava fills the ground lattice's nodes
        // (half a spacing apart) within the vent's radius, the fit cells are 1 m, and the
        // flow is not quite round (0.3-1.0 m over 7 members of an 8-member ensemble).
        assert!(
            (moved[0] - off[0]).hypot(moved[1] - off[1]) < 1.25,
            "member {k}: its lava moved {moved:?}, its vent {off:?}"
        );
    }
}
