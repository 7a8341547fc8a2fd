//! The campaign: a scene's eruptions in order, each on the DEM the earlier ones built.
//!
//! The loop is explicit and short (fastscapelib's rule): the particle stage returns the
//! particles, the fit returns a thickness, and only this loop changes the DEM.
//!
//! Writes, atomically: `DIR/eruption_K/{dem,thickness,footprint}.tif` after eruption K,
//! `DIR/eruption_K/particles.ply` and `render_VIEW.png` (its last state),
//! `DIR/report.json` after every eruption, `DIR/checkpoint.bin` (see [`checkpoint`]), frames
//! and particle snapshots when asked (`[output]`), and at the end `DIR/dem_final.tif`,
//! `DIR/thickness.tif`, `DIR/deposits.png`, `DIR/particles_final.ply`,
//! `DIR/terrain_final.ply` and, when asked, `DIR/animation_VIEW.gif`. See [`outputs`]. Every GeoTIFF carries the input
//! DEM's georeferencing, CRS and nodata.

use std::path::Path;
use std::time::Instant;

use crate::campaign::checkpoint::{self, Checkpoint, CheckpointOf, InProgress};
use crate::campaign::outputs;
use crate::campaign::run::{
    CampaignSummary, EruptionReport, RunOptions, RunReport, load_terrain_logged, run_eruption,
    units, vent_sites_map,
};
use crate::campaign::scene::Scene;
use crate::dem;
use crate::deposit::{FitSolver, Thickness, deposit, flow_length_m};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// Options of a campaign run.
#[derive(Clone, Debug, Default)]
pub struct CampaignOptions {
    pub run: RunOptions,
    /// Continue from `DIR/checkpoint.bin`.
    pub resume: bool,
    /// Set (by a signal handler) to stop: the campaign saves a checkpoint at the next step
    /// and returns [`Error::Interrupted`].
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl CampaignOptions {
    /// Whether to resume in `dir`: where asked (a study's `--resume`) and where `dir` holds a
    /// checkpoint; a run of the study that never started starts.
    pub fn resume_in(asked: bool, dir: &Path) -> bool {
        asked && dir.join("checkpoint.bin").is_file()
    }
}

/// Runs the campaign and returns its report.
pub fn run_campaign(
    scene: &Scene,
    dir: &Path,
    opts: &CampaignOptions,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<RunReport> {
    let ckpt_path = dir.join("checkpoint.bin");
    let digest = checkpoint::run_digest(&scene.source, opts.run.max_model_time);
    let (mut dem, mut total, mut reports, first, mut resume) = if opts.resume {
        let c = Checkpoint::load(&ckpt_path)?;
        c.check_scene(
            scene,
            opts.run.max_model_time,
            &ckpt_path,
            "resume with the flags it ran with, or rerun without --resume to start again",
        )?;
        (
            c.dem,
            c.total_thickness,
            c.reports,
            c.eruption,
            c.in_progress,
        )
    } else {
        let dem = load_terrain_logged(scene, !opts.run.quiet_terrain)?;
        let n = dem.rows() * dem.cols();
        (dem, vec![0.0f32; n], Vec::new(), 0, None)
    };
    crate::campaign::run::preflight(scene, &dem, opts.run.max_model_time)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let units = units(scene, &dem)?;
    let model = Some(scene.model_params()?);
    let kernel = Some(scene.pair_kernel()?.name().to_string());
    let ground_heights = Some(scene.ground_heights()?.name().to_string());
    let dt = Some(scene.time.dt.clone());
    let solid = Some(scene.solid_params()?);
    let mut fitter = FitSolver::new(scene.fit.clone());
    let footprint_threshold = 0.01 * units.length_m;
    let cell_area = dem.transform.cell_width * dem.transform.cell_height;
    // The DEM the last eruption run here left, as written to its eruption_K/dem.tif.
    let mut last_dem_written = None;
    // What deposits.png colours, the eruptions before a resume read back from their files.
    let mut deposits = crate::render::maps::ThickestDeposit::new(&dem, footprint_threshold as f32);
    outputs::read_earlier_deposits(dir, first, &mut deposits)?;
    for k in first..scene.eruption.len() {
        let prior_steps: u64 = reports.iter().map(|r: &EruptionReport| r.steps).sum();
        let o = &scene.output;
        let (sim, emitter, mut report) = run_eruption(
            scene,
            k,
            &dem,
            &opts.run,
            resume.take(),
            &mut |f| progress(k, f),
            &mut |sim, emitter, wall_s, timeline| {
                let step = sim.counters.steps;
                if o.frames_every > 0 && step.is_multiple_of(o.frames_every) {
                    outputs::write_frames(dir, sim, &units, scene, prior_steps + step)?;
                }
                if o.particles_every > 0 && step.is_multiple_of(o.particles_every) {
                    outputs::write_particle_snapshot(dir, sim, &units, prior_steps + step)?;
                }
                let interrupted = opts
                    .interrupt
                    .as_ref()
                    .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
                let due = o.checkpoint_every > 0 && step.is_multiple_of(o.checkpoint_every);
                if !(due || interrupted) {
                    return Ok(());
                }
                CheckpointOf {
                    scene_digest: digest,
                    eruption: k,
                    dem: &dem,
                    total_thickness: &total,
                    reports: &reports,
                    in_progress: Some(InProgress::of(sim, emitter, wall_s, timeline)),
                    spacing_m: units.length_m,
                    t_max: sim.params.t_max,
                }
                .save(&ckpt_path)?;
                if interrupted {
                    return Err(Error::Interrupted {
                        checkpoint: ckpt_path.clone(),
                    });
                }
                Ok(())
            },
        )?;
        // The eruption's last state, for other tools and eyes.
        let cloud = outputs::particle_cloud(&sim, &units);
        crate::export::write_particles(
            &outputs::eruption_dir(dir, k)?.join("particles.ply"),
            &cloud,
        )?;
        crate::export::write_particles(&dir.join("particles_final.ply"), &cloud)?;
        outputs::write_surface_temperature(dir, k, &sim, &units)?;
        for &view in &o.views {
            let img = outputs::render_sim(&sim, &units, scene, view);
            outputs::write_png(
                &outputs::eruption_dir(dir, k)?.join(format!("render_{}.png", view.name())),
                &img,
            )?;
        }
        // The particle stage returned particles; the fit returns a thickness.
        let fit_start = Instant::now();
        let xy: Vec<[f64; 2]> = sim
            .all_particles()
            .pos
            .iter()
            .map(|p| {
                let (x, y) = sim.ground.to_map(p[0], p[1]);
                [x, y]
            })
            .collect();
        let thickness: Option<Thickness> = deposit(
            &dem,
            &xy,
            units.particle_volume_m3,
            units.length_m,
            &mut fitter,
        )?;
        report.fit_s = fit_start.elapsed().as_secs_f64();
        // The campaign applies it.
        if let Some(t) = &thickness {
            let before = dem;
            dem = t.apply_to(&before)?;
            fill_deposit_fields(
                &mut report,
                t,
                &before,
                &dem,
                footprint_threshold,
                units.particle_volume_m3,
            );
            let cell = before
                .transform
                .cell_width
                .min(before.transform.cell_height);
            let vents = vent_sites_map(&emitter, &sim.ground, 0.5 * cell);
            report.flow_length_m = flow_length_m(t, footprint_threshold, &before, &vents);
            // `total` holds the earlier eruptions' thickness until the rasters add this one.
            report.area_on_earlier_lava_m2 =
                t.footprint_nodes_over(footprint_threshold, &total, before.cols()) as f64
                    * cell_area;
        }
        last_dem_written = Some(outputs::write_eruption_rasters(
            dir,
            k,
            &dem,
            thickness.as_ref(),
            footprint_threshold,
            &mut total,
            &mut deposits,
        )?);
        reports.push(report);
        CheckpointOf {
            scene_digest: digest,
            eruption: k + 1,
            dem: &dem,
            total_thickness: &total,
            reports: &reports,
            in_progress: None,
            spacing_m: units.length_m,
            t_max: sim.params.t_max,
        }
        .save(&ckpt_path)?;
        write_report(
            dir,
            &RunReport {
                units,
                model: model.clone(),
                kernel: kernel.clone(),
                ground_heights: ground_heights.clone(),
                dt: dt.clone(),
                solid: solid.clone(),
                campaign: Some(CampaignSummary::of(
                    &reports,
                    &total,
                    cell_area,
                    footprint_threshold,
                )),
                eruptions: reports.clone(),
            },
        )?;
    }
    // The final DEM is the last eruption's: copied where this run wrote that (the same
    // bytes; encoding a large DEM again took seconds).
    match &last_dem_written {
        Some(written) => dem::copy_written_geotiff(written, &dir.join("dem_final.tif"))?,
        None => dem::write_dem(&dem, &dir.join("dem_final.tif"))?,
    };
    // The final DEM's map grid and hillshade, for deposits.png and the maps.
    let grid = crate::render::maps::MapGrid::new(&dem)?;
    outputs::write_deposit_map(dir, &grid, &deposits)?;
    if scene.output.terrain_mesh {
        let max_side = scene.output.terrain_mesh_max_side;
        let mesh = crate::terrain::window_means::fitted(&dem, max_side)?;
        if mesh.cols() != dem.cols() || mesh.rows() != dem.rows() {
            tracing::info!(
                "terrain_final.ply: the final DEM's window means, {} x {} nodes of its {} x {} \
                 ([output] terrain_mesh_max_side = {max_side})",
                mesh.cols(),
                mesh.rows(),
                dem.cols(),
                dem.rows()
            );
        }
        let (x0, y0, _, _) = dem.bounds();
        crate::export::write_terrain_mesh(&dir.join("terrain_final.ply"), &mesh, [x0, y0])?;
    }
    if scene.output.animation
        && let Some(&view) = scene.output.views.first()
    {
        outputs::write_animation(dir, view)?;
    }
    outputs::write_final_maps(dir, &grid, &total, footprint_threshold)?;
    drop(grid);
    let total_raster = dem.raster_like(|c, r| total[r * dem.cols() + c])?;
    dem::write_dem(&total_raster, &dir.join("thickness.tif"))?;
    let report = RunReport {
        units,
        model,
        kernel,
        ground_heights,
        dt,
        solid,
        campaign: Some(CampaignSummary::of(
            &reports,
            &total,
            cell_area,
            footprint_threshold,
        )),
        eruptions: reports,
    };
    write_report(dir, &report)?;
    Ok(report)
}

/// Report fields of a deposit. The deposited volume is measured on the DEM itself (after
/// the elevations were stored), not taken from the fit.
fn fill_deposit_fields(
    r: &mut EruptionReport,
    t: &Thickness,
    before: &Heightfield,
    after: &Heightfield,
    threshold: f64,
    particle_m3: f64,
) {
    let area = before.transform.cell_width * before.transform.cell_height;
    let gained: f64 = after
        .values()
        .iter()
        .zip(before.values())
        .filter(|(a, b)| !a.is_nan() && !b.is_nan())
        .map(|(a, b)| *a as f64 - *b as f64)
        .sum::<f64>()
        * area;
    r.particles_deposited = (t.target_volume_m3 / particle_m3).round() as u64;
    r.deposited_volume_m3 = gained;
    r.volume_error = if t.target_volume_m3 > 0.0 {
        (gained - t.target_volume_m3).abs() / t.target_volume_m3
    } else {
        0.0
    };
    r.footprint_area_m2 = t.footprint_nodes(threshold) as f64 * area;
    r.edges_reached = t.edges_reached(threshold, before);
    r.max_thickness_m = t.max();
}

fn write_report(dir: &Path, report: &RunReport) -> Result<()> {
    let path = dir.join("report.json");
    let json =
        serde_json::to_string_pretty(report).map_err(|e| Error::format(&path, e.to_string()))?;
    dem::atomic::write_bytes_atomic(&path, json.as_bytes())
}
