//! Solidified lava becomes terrain, and later lava flows over and around it.

mod common;

use std::path::Path;

use lavascape::campaign::run::{RunOptions, run_eruption};
use lavascape::campaign::{CampaignOptions, Scene, run_campaign};
use lavascape::dem::{ReadOptions, read_dem};
use lavascape::deposit::{FitOptions, FitSolver, splat};
use lavascape::terrain::{Crs, GeoTransform, Heightfield};

fn campaign(scene: &str, base: &Path, out: &Path) -> lavascape::campaign::RunReport {
    let s = Scene::from_toml(scene, base).expect("valid scene");
    std::fs::create_dir_all(out).expect("mkdir");
    run_campaign(&s, out, &CampaignOptions::default(), &mut |_, _| {}).expect("campaign runs")
}

fn footprint(path: &Path) -> Vec<bool> {
    read_dem(path, &ReadOptions::default())
        .expect("footprint.tif")
        .dem
        .values()
        .iter()
        .map(|&v| v > 0.5)
        .collect()
}

fn eruption(vent: &str, steps: u32) -> String {
    format!(
        "[[eruption]]\n{vent}\nparticles_per_burst = 25\nburst_interval_steps = 250\nsteps = {steps}\n"
    )
}

#[test]
fn volume_is_conserved_on_the_paper_terrain_and_on_kilauea() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let paper = format!(
        "[terrain]\ndem = \"terrains/paper_cone.tif\"\n{}{}",
        eruption("vent_cell = [99.5, 99.5]", 4000),
        eruption("vent_cell = [99.5, 99.5]", 4000)
    );
    let r = campaign(&paper, root, &dir.path().join("paper"));
    for (k, e) in r.eruptions.iter().enumerate() {
        eprintln!(
            "paper eruption {}: erupted {:.1} m3, deposited {:.4} m3, error {:.2e}",
            k + 1,
            e.erupted_volume_m3,
            e.deposited_volume_m3,
            e.volume_error
        );
        assert!(
            e.volume_error < 0.01,
            "eruption {}: {}",
            k + 1,
            e.volume_error
        );
        assert_eq!(e.particles_lost, 0);
        assert!((e.deposited_volume_m3 - e.erupted_volume_m3).abs() / e.erupted_volume_m3 < 0.01);
    }
    let Some(t) = common::terrains() else { return };
    let kilauea = format!(
        "[terrain]\ndem = \"{}\"\n{}{}",
        t.join("kilauea/topo.asc").display(),
        eruption("vent_cell = [25, 25]", 3000),
        eruption("vent_cell = [20, 30]", 3000)
    );
    let r = campaign(&kilauea, root, &dir.path().join("kilauea"));
    for (k, e) in r.eruptions.iter().enumerate() {
        eprintln!(
            "kilauea eruption {}: erupted {:.0} m3, deposited {:.1} m3, lost {}, error {:.2e}",
            k + 1,
            e.erupted_volume_m3,
            e.deposited_volume_m3,
            e.particles_lost,
            e.volume_error
        );
        assert!(
            e.volume_error < 0.01,
            "eruption {}: {}",
            k + 1,
            e.volume_error
        );
        assert!(e.deposited_volume_m3 > 0.0);
    }
}

#[test]
fn a_second_eruption_flows_over_the_first_ones_deposit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let vent = "vent_cell = [99.5, 99.5]";
    let both = format!(
        "[terrain]\ndem = \"terrains/paper_cone.tif\"\n{}{}",
        eruption(vent, 5000),
        eruption(vent, 5000)
    );
    let alone = format!(
        "[terrain]\ndem = \"terrains/paper_cone.tif\"\n{}",
        eruption(vent, 5000)
    );
    let r2 = campaign(&both, root, &dir.path().join("updated"));
    campaign(&alone, root, &dir.path().join("pristine"));
    let on_updated = footprint(&dir.path().join("updated/eruption_2/footprint.tif"));
    let on_pristine = footprint(&dir.path().join("pristine/eruption_1/footprint.tif"));
    let inter = on_updated
        .iter()
        .zip(&on_pristine)
        .filter(|(a, b)| **a && **b)
        .count();
    let union = on_updated
        .iter()
        .zip(&on_pristine)
        .filter(|(a, b)| **a || **b)
        .count();
    let jaccard = inter as f64 / union as f64;
    let (n_up, n_pr) = (
        on_updated.iter().filter(|&&a| a).count(),
        on_pristine.iter().filter(|&&a| a).count(),
    );
    eprintln!(
        "eruption 2 footprint: {n_up} nodes on the updated DEM, {n_pr} on the pristine one, Jaccard {jaccard:.3}; runout {:.1} vs first {:.1} m",
        r2.eruptions[1].runout_m, r2.eruptions[0].runout_m
    );
    assert!(
        jaccard < 0.9,
        "the footprints should differ: Jaccard {jaccard}"
    );
    assert!(
        r2.eruptions[1].runout_m > r2.eruptions[0].runout_m,
        "the filled crater sends the second flow further"
    );
    // The report says how much of the second flow lies on the first: the nodes of both
    // footprint rasters (1 m cells), and none for the first.
    let first = footprint(&dir.path().join("updated/eruption_1/footprint.tif"));
    let on_first = on_updated
        .iter()
        .zip(&first)
        .filter(|(a, b)| **a && **b)
        .count();
    let (e1, e2) = (&r2.eruptions[0], &r2.eruptions[1]);
    assert_eq!(e1.area_on_earlier_lava_m2, 0.0);
    assert_eq!(e2.area_on_earlier_lava_m2, on_first as f64);
    assert!(on_first > 0 && e2.area_on_earlier_lava_m2 < e2.footprint_area_m2);
    // The campaign's summary: the volumes add up; the covered area is the union of the
    // footprints (each footprint less its part on earlier lava, plus any node that only the
    // sum of thin deposits takes past the threshold), and the thickest node is
    // thickness.tif's.
    let c = r2.campaign.as_ref().expect("a campaign summary");
    assert_eq!(c.eruptions, 2);
    assert!((c.deposited_volume_m3 - e1.deposited_volume_m3 - e2.deposited_volume_m3).abs() < 1e-9);
    let disjoint = e1.footprint_area_m2 + e2.footprint_area_m2 - e2.area_on_earlier_lava_m2;
    assert!(
        c.footprint_area_m2 >= disjoint && c.footprint_area_m2 <= disjoint * 1.02,
        "{} against {disjoint}",
        c.footprint_area_m2
    );
    let total = read_dem(
        &dir.path().join("updated/thickness.tif"),
        &ReadOptions::default(),
    )
    .expect("thickness.tif")
    .dem;
    let thickest = total.values().iter().copied().fold(0.0f32, f32::max);
    assert_eq!(c.max_thickness_m, thickest as f64);
    // Eruption 2 on the updated DEM: every particle on or above the new surface.
    let scene = Scene::from_toml(&both, root).expect("scene");
    let updated = read_dem(
        &dir.path().join("updated/eruption_1/dem.tif"),
        &ReadOptions::default(),
    )
    .expect("dem")
    .dem;
    let (sim, _, rep) = run_eruption(
        &scene,
        1,
        &updated,
        &RunOptions::default(),
        None,
        &mut |_| {},
        &mut |_, _, _, _| Ok(()),
    )
    .expect("eruption 2");
    assert_eq!(rep.particles_below_ground, 0);
    for p in &sim.all_particles().pos {
        let (x, y) = sim.ground.to_map(p[0], p[1]);
        let z = updated.height_at(x, y).expect("on the DEM") / sim.ground.length_m();
        assert!(p[2] >= z - 1e-9, "a particle passed into the first deposit");
    }
}

/// An incline falling east at `slope` degrees with a Gaussian valley along y = 50.
fn valley(n: usize, slope: f64) -> Heightfield {
    let t = GeoTransform::new(0.0, n as f64, 1.0, 1.0).expect("t");
    let tan = slope.to_radians().tan();
    let mut z = Vec::with_capacity(n * n);
    for r in 0..n {
        for c in 0..n {
            let (x, y) = t.cell_center(c as f64, r as f64);
            z.push(((n as f64 - x) * tan - 3.0 * (-((y - 50.0) / 5.0).powi(2)).exp()) as f32);
        }
    }
    Heightfield::new(n, n, z, t, Crs::default(), None).expect("dem")
}

#[test]
fn a_crust_wall_across_a_valley_deflects_the_flow() {
    let pristine = valley(100, 25.0);
    // A wall of solidified lava (about 7 m high, 3 m thick) across the valley floor and its north
    // flank at x = 30, built by the deposit fit from stacked particles.
    let mut xy = Vec::new();
    for j in 0..30 {
        for i in 0..6 {
            for _ in 0..8 {
                xy.push([28.75 + i as f64 * 0.5, 47.0 + j as f64 * 0.5]);
            }
        }
    }
    let (w, target, vol) = splat(&pristine, &xy, 0.25, 0.5, 0).expect("splat");
    let wall = FitSolver::new(FitOptions {
        smoothness: 0.2,
        ..Default::default()
    })
    .fit(&pristine, w, &target, vol)
    .expect("fit");
    let walled = wall.apply_to(&pristine).expect("apply");
    eprintln!("wall: {:.0} m3, max {:.2} m", wall.volume_m3, wall.max());
    let scene = Scene::from_toml(
        &format!(
            "[terrain]\nsynthetic = \"plane\"\n{}",
            eruption("vent = [15.0, 50.0]", 6000)
        ),
        Path::new("."),
    )
    .expect("scene");
    let run = |dem: &Heightfield| {
        let (sim, _, _) = run_eruption(
            &scene,
            0,
            dem,
            &RunOptions::default(),
            None,
            &mut |_| {},
            &mut |_, _, _, _| Ok(()),
        )
        .expect("eruption");
        let beyond: Vec<[f64; 2]> = sim
            .all_particles()
            .pos
            .iter()
            .map(|p| {
                let (x, y) = sim.ground.to_map(p[0], p[1]);
                [x, y]
            })
            .filter(|p| p[0] > 33.0)
            .collect();
        let mean_y = beyond.iter().map(|p| p[1]).sum::<f64>() / beyond.len().max(1) as f64;
        (beyond.len(), mean_y, sim.len())
    };
    let (n0, y0, total0) = run(&pristine);
    let (n1, y1, total1) = run(&walled);
    eprintln!(
        "past the wall line: pristine {n0}/{total0} particles at mean y {y0:.2}; walled {n1}/{total1} at mean y {y1:.2}"
    );
    assert!(
        n0 > 20,
        "without the wall the flow runs down the valley past x = 33"
    );
    assert!((y0 - 50.0).abs() < 2.0, "and stays in it: mean y {y0}");
    assert!(
        y1 < y0 - 2.0 || n1 * 2 < n0,
        "the wall deflects (mean y {y1} vs {y0}) or holds back ({n1} vs {n0}) the flow"
    );
}

#[test]
fn the_same_eruption_on_a_dem_ten_times_finer_builds_the_same_deposit() {
    // The paper cone over 200 m at 2 m cells and at 0.2 m cells (a hundred times the nodes),
    // 2 m particles from its crater: the same lava, and the same deposit: the footprint
    // within a quarter, the thickest node within 40 % (960 against 1,108 m^2, 6.83 against
    // 5.93 m; with the ground on the fine DEM's window means 914 m^2 and 7.85 m; over six
    // runs on the fine DEM and on it with up to 0.4 or 1 m of noise per node, with either
    // ground, 914-960 m^2 and 6.8-7.9 m: the flow is chaotic), where the finer DEM's was
    // spikes 43 m tall on 365 m^2 when each particle's volume went to the four nodes
    // around it.
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |size: usize, cell: f64, ground: &str| {
        let scene = format!(
            "[terrain]\nsynthetic = \"paper-cone\"\nsize = {size}\ncell = {cell}\n\
             [model]\nspacing_m = 2.0\nground_heights = \"{ground}\"\n{}[output]\nviews = []\n",
            eruption("vent = [100.0, 100.0]", 3000)
        );
        let r = campaign(
            &scene,
            dir.path(),
            &dir.path().join(format!("{size}_{ground}")),
        );
        assert_eq!(r.ground_heights.as_deref(), Some(ground));
        r.eruptions[0].clone()
    };
    let coarse = run(100, 2.0, "points");
    for fine in [run(1000, 0.2, "points"), run(1000, 0.2, "window-means")] {
        check_same_deposit(&coarse, &fine);
    }
}

fn check_same_deposit(
    coarse: &lavascape::campaign::EruptionReport,
    fine: &lavascape::campaign::EruptionReport,
) {
    for e in [coarse, fine] {
        eprintln!(
            "{} particles, {} lost: {:.1} m3 deposited of {:.1}, {:.0} m2, {:.2} m thick at most",
            e.particles_emitted,
            e.particles_lost,
            e.deposited_volume_m3,
            e.erupted_volume_m3,
            e.footprint_area_m2,
            e.max_thickness_m
        );
        assert_eq!(e.particles_lost, 0);
        assert!(e.volume_error < 1e-6);
        assert!((e.deposited_volume_m3 - e.erupted_volume_m3).abs() < 1e-6 * e.erupted_volume_m3);
    }
    assert_eq!(coarse.particles_emitted, fine.particles_emitted);
    let near = |a: f64, b: f64| (a - b).abs() < 0.25 * b;
    assert!(
        (fine.max_thickness_m - coarse.max_thickness_m).abs() < 0.4 * coarse.max_thickness_m,
        "thickest {:.2} m on the finer DEM, {:.2} m on the coarser",
        fine.max_thickness_m,
        coarse.max_thickness_m
    );
    assert!(
        near(fine.footprint_area_m2, coarse.footprint_area_m2),
        "footprint {:.0} m^2 on the finer DEM, {:.0} m^2 on the coarser",
        fine.footprint_area_m2,
        coarse.footprint_area_m2
    );
}
