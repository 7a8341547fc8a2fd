//! The campaign: a scene's eruptions in order, each on the DEM the earlier ones built.
//!
//! The loop is explicit and short (fastscapelib's rule): the particle stage returns the
//! particles, the fit returns a thickness, and only this loop changes the DEM.
//!
//! Writes, atomically: `DIR/eruption_K/{dem,thickness,footprint}.tif` after eruption K,
//! `DIR/report.json` after every eruption, `DIR/checkpoint.bin` (see [`checkpoint`]), and at
//! the end `DIR/dem_final.tif`, `DIR/thickness.tif` and `DIR/deposits.png` (hillshade with
//! each eruption's deposit in its colour). Every GeoTIFF carries the input
//! DEM's georeferencing, CRS and nodata.

use std::path::Path;
use std::time::Instant;

use crate::campaign::checkpoint::{self, Checkpoint, InProgress};
use crate::campaign::run::{
    EruptionReport, RunOptions, RunReport, load_terrain, run_eruption, units,
};
use crate::campaign::scene::Scene;
use crate::dem;
use crate::deposit::{FitSolver, Thickness, splat};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// Options of a campaign run.
#[derive(Clone, Debug, Default)]
pub struct CampaignOptions {
    pub run: RunOptions,
    /// Continue from `DIR/checkpoint.bin`.
    pub resume: bool,
}

/// A raster on `dem`'s grid: `value(col, row)` at valid nodes, nodata where `dem` has none.
fn raster_like(dem: &Heightfield, value: impl Fn(usize, usize) -> f32) -> Result<Heightfield> {
    let mut z = Vec::with_capacity(dem.rows() * dem.cols());
    for r in 0..dem.rows() {
        for c in 0..dem.cols() {
            z.push(if dem.is_valid(c, r) {
                value(c, r)
            } else {
                f32::NAN
            });
        }
    }
    let nodata = dem
        .nodata_value
        .or_else(|| (dem.nodata_count() > 0).then_some(-9999.0));
    let mut h = Heightfield::new(
        dem.rows(),
        dem.cols(),
        z,
        dem.transform,
        dem.crs.clone(),
        None,
    )?;
    h.nodata_value = nodata;
    Ok(h)
}

/// Runs the campaign and returns its report.
pub fn run_campaign(
    scene: &Scene,
    dir: &Path,
    opts: &CampaignOptions,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<RunReport> {
    let ckpt_path = dir.join("checkpoint.bin");
    let digest = checkpoint::digest(&scene.source);
    let (mut dem, mut total, mut reports, first, mut resume) = if opts.resume {
        let c = Checkpoint::load(&ckpt_path)?;
        if c.scene_digest != digest {
            return Err(Error::format(
                &ckpt_path,
                "this checkpoint belongs to another scene (the scene file changed); rerun without --resume",
            ));
        }
        (
            c.dem,
            c.total_thickness,
            c.reports,
            c.eruption,
            c.in_progress,
        )
    } else {
        let dem = load_terrain(scene)?;
        let n = dem.rows() * dem.cols();
        (dem, vec![0.0f32; n], Vec::new(), 0, None)
    };
    let units = units(scene, &dem)?;
    let mut fitter = FitSolver::new(scene.fit.clone());
    let footprint_threshold = 0.01 * units.length_m;
    for k in first..scene.eruption.len() {
        let (sim, _, mut report) = run_eruption(
            scene,
            k,
            &dem,
            &opts.run,
            resume.take(),
            &mut |f| progress(k, f),
            &mut |sim, emitter, wall_s| {
                Checkpoint {
                    scene_digest: digest,
                    eruption: k,
                    dem: dem.clone(),
                    total_thickness: total.clone(),
                    reports: reports.clone(),
                    in_progress: Some(InProgress {
                        sim: sim.snapshot(),
                        emitter: emitter.clone(),
                        wall_s,
                    }),
                }
                .save(&ckpt_path)
            },
        )?;
        // The particle stage returned particles; the fit returns a thickness.
        let fit_start = Instant::now();
        let xy: Vec<[f64; 2]> = sim
            .particles
            .pos
            .iter()
            .map(|p| {
                let (x, y) = sim.ground.to_map(p[0], p[1]);
                [x, y]
            })
            .collect();
        let thickness: Option<Thickness> = match splat(&dem, &xy, units.particle_volume_m3, 0) {
            Some((window, target, volume)) => Some(fitter.fit(&dem, window, &target, volume)?),
            None => None,
        };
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
        }
        write_eruption_outputs(
            dir,
            k,
            &dem,
            thickness.as_ref(),
            footprint_threshold,
            &mut total,
        )?;
        reports.push(report);
        Checkpoint {
            scene_digest: digest,
            eruption: k + 1,
            dem: dem.clone(),
            total_thickness: total.clone(),
            reports: reports.clone(),
            in_progress: None,
        }
        .save(&ckpt_path)?;
        write_report(
            dir,
            &RunReport {
                units,
                eruptions: reports.clone(),
            },
        )?;
    }
    dem::write_dem(&dem, &dir.join("dem_final.tif"))?;
    write_deposit_map(dir, &dem, scene.eruption.len(), footprint_threshold)?;
    let total_raster = raster_like(&dem, |c, r| total[r * dem.cols() + c])?;
    dem::write_dem(&total_raster, &dir.join("thickness.tif"))?;
    let report = RunReport {
        units,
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
    r.max_thickness_m = t.max();
}

fn write_eruption_outputs(
    dir: &Path,
    k: usize,
    dem: &Heightfield,
    t: Option<&Thickness>,
    threshold: f64,
    total: &mut [f32],
) -> Result<()> {
    let sub = dir.join(format!("eruption_{}", k + 1));
    std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
    let at = |c: usize, r: usize| t.map_or(0.0, |t| t.at(c, r));
    for r in 0..dem.rows() {
        for c in 0..dem.cols() {
            total[r * dem.cols() + c] += at(c, r) as f32;
        }
    }
    dem::write_dem(dem, &sub.join("dem.tif"))?;
    dem::write_dem(
        &raster_like(dem, |c, r| at(c, r) as f32)?,
        &sub.join("thickness.tif"),
    )?;
    dem::write_dem(
        &raster_like(dem, |c, r| if at(c, r) > threshold { 1.0 } else { 0.0 })?,
        &sub.join("footprint.tif"),
    )?;
    Ok(())
}

/// `DIR/deposits.png`: the final DEM's hillshade with each eruption's deposit in its colour.
fn write_deposit_map(
    dir: &Path,
    dem: &Heightfield,
    eruptions: usize,
    threshold: f64,
) -> Result<()> {
    let mut deposits = Vec::with_capacity(eruptions);
    for k in 1..=eruptions {
        let p = dir.join(format!("eruption_{k}/thickness.tif"));
        let t = dem::read_dem(&p, &dem::ReadOptions::default())?.dem;
        deposits.push(
            t.values()
                .iter()
                .map(|v| if v.is_nan() { 0.0 } else { *v })
                .collect(),
        );
    }
    let scale = (1200 / dem.cols().max(dem.rows())).clamp(1, 4) as u32;
    let img = crate::render::maps::deposit_map(dem, &deposits, threshold as f32, scale);
    let path = dir.join("deposits.png");
    dem::atomic::write_atomic(&path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        img.write_to(&mut buf, image::ImageFormat::Png)
            .map_err(|e| Error::format(&path, format!("could not encode PNG: {e}")))?;
        std::io::Write::write_all(w, buf.get_ref()).map_err(|e| Error::io(&path, e))
    })
}

fn write_report(dir: &Path, report: &RunReport) -> Result<()> {
    let path = dir.join("report.json");
    let json =
        serde_json::to_string_pretty(report).map_err(|e| Error::format(&path, e.to_string()))?;
    dem::atomic::write_bytes_atomic(&path, json.as_bytes())
}
