//! What a campaign writes besides its report: rasters on the DEM's grid, the deposit map,
//! frames, animations and particle files. Every file is written atomically.

use std::path::{Path, PathBuf};

use crate::campaign::scene::Scene;
use crate::campaign::units::Units;
use crate::dem;
use crate::deposit::Thickness;
use crate::error::{Error, Result};
use crate::export::{self, ParticleCloud};
use crate::particles::{Phase, Simulation};
use crate::render::maps::MapGrid;
use crate::render::{self, ParticleLayer, View};
use crate::terrain::Heightfield;

/// `DIR/eruption_K/{dem,thickness,footprint}.tif`; adds the thickness to `total` and to
/// `deposits` (what `deposits.png` colours). Returns the path of the DEM written.
pub fn write_eruption_rasters(
    dir: &Path,
    k: usize,
    dem: &Heightfield,
    t: Option<&Thickness>,
    threshold: f64,
    total: &mut [f32],
    deposits: &mut render::maps::ThickestDeposit,
) -> Result<PathBuf> {
    let sub = eruption_dir(dir, k)?;
    let at = |c: usize, r: usize| t.map_or(0.0, |t| t.at(c, r));
    for r in 0..dem.rows() {
        for c in 0..dem.cols() {
            total[r * dem.cols() + c] += at(c, r) as f32;
        }
    }
    dem::write_dem(dem, &sub.join("dem.tif"))?;
    // In a block: a large DEM's thickness raster is gone before the footprint's is made.
    {
        let thickness = dem.raster_like(|c, r| at(c, r) as f32)?;
        dem::write_dem(&thickness, &sub.join("thickness.tif"))?;
        deposits.add(thickness.values())?;
    }
    dem::write_dem(
        &dem.raster_like(|c, r| if at(c, r) > threshold { 1.0 } else { 0.0 })?,
        &sub.join("footprint.tif"),
    )?;
    Ok(sub.join("dem.tif"))
}

/// `DIR/eruption_K/`, created.
pub fn eruption_dir(dir: &Path, k: usize) -> Result<PathBuf> {
    let sub = dir.join(format!("eruption_{}", k + 1));
    std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
    Ok(sub)
}

/// Writes an RGB image as PNG, atomically.
pub fn write_png(path: &Path, img: &image::RgbImage) -> Result<()> {
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("could not encode PNG: {e}")))?;
    dem::atomic::write_bytes_atomic(path, buf.get_ref())
}

/// Adds eruptions `0..n` to `deposits` from their `eruption_K/thickness.tif`: those a resumed
/// campaign ran before the resume.
pub fn read_earlier_deposits(
    dir: &Path,
    n: usize,
    deposits: &mut render::maps::ThickestDeposit,
) -> Result<()> {
    for k in 1..=n {
        let p = dir.join(format!("eruption_{k}/thickness.tif"));
        deposits.add(
            dem::read_dem(&p, &dem::ReadOptions::default())?
                .dem
                .values(),
        )?;
    }
    Ok(())
}

/// `DIR/deposits.png`: the final DEM's hillshade, each node in the colour of the eruption
/// that laid the most lava there (`deposits`, every eruption added).
pub fn write_deposit_map(
    dir: &Path,
    grid: &MapGrid,
    deposits: &render::maps::ThickestDeposit,
) -> Result<()> {
    let img = render::maps::deposit_map(grid.dem(), grid.shade(), deposits, grid.scale());
    write_png(&dir.join("deposits.png"), &img)
}

/// A fraction per node (an ensemble's inundation) as a map over `dem`'s hillshade.
pub fn write_fraction_map(path: &Path, dem: &Heightfield, fraction: &[f32]) -> Result<()> {
    let grid = MapGrid::new(dem)?;
    write_png(
        path,
        &render::maps::fraction_map(
            grid.dem(),
            grid.shade(),
            &grid.layer(fraction)?,
            grid.scale(),
        ),
    )
}

/// `DIR/maps/{elevation,thickness,footprint}.png` of the total thickness, on `grid` (the final
/// DEM's).
pub fn write_final_maps(dir: &Path, grid: &MapGrid, total: &[f32], threshold: f64) -> Result<()> {
    let maps = dir.join("maps");
    std::fs::create_dir_all(&maps).map_err(|e| Error::io(&maps, e))?;
    let (dem, shade) = (grid.dem(), grid.shade());
    let (total, s) = (grid.layer(total)?, grid.scale());
    write_png(
        &maps.join("elevation.png"),
        &render::maps::elevation_map(dem, shade, s),
    )?;
    write_png(
        &maps.join("thickness.png"),
        &render::maps::thickness_map(dem, shade, &total, threshold as f32, s),
    )?;
    write_png(
        &maps.join("footprint.png"),
        &render::maps::footprint_map(dem, shade, &total, threshold as f32, s),
    )
}

/// `DIR/eruption_K/surface_temperature.png`: the top-most particle's temperature per node.
pub fn write_surface_temperature(
    dir: &Path,
    k: usize,
    sim: &Simulation,
    units: &Units,
) -> Result<()> {
    let cloud = particle_cloud(sim, units);
    let pos = cloud.map_positions();
    let grid = MapGrid::new(sim.ground.dem())?;
    let img = render::maps::surface_temperature_map(
        grid.dem(),
        grid.shade(),
        &pos,
        &sim.all_particles().temp,
        sim.params.t_max,
        0.5 * units.length_m,
        grid.scale(),
    );
    write_png(&eruption_dir(dir, k)?.join("surface_temperature.png"), &img)
}

/// The simulation's particles in the export frame (metres from the DEM's lower-left corner).
pub fn particle_cloud(sim: &Simulation, units: &Units) -> ParticleCloud {
    let l = units.length_m;
    let v = l / units.time_s;
    let dem = sim.ground.dem();
    let (x0, y0, _, _) = dem.bounds();
    let p = sim.all_particles();
    ParticleCloud {
        origin: [x0, y0],
        epsg: dem.crs.epsg,
        t_max: sim.params.t_max,
        spacing_m: l,
        pos: p.pos.iter().map(|q| q.map(|c| (c * l) as f32)).collect(),
        vel: p.vel.iter().map(|q| q.map(|c| (c * v) as f32)).collect(),
        temp: p.temp.iter().map(|&t| t as f32).collect(),
        state: p.phase.iter().map(|&s| (s == Phase::Solid) as u8).collect(),
    }
}

/// Renders `view` of the simulation (its DEM and particles).
pub fn render_sim(sim: &Simulation, units: &Units, scene: &Scene, view: View) -> image::RgbImage {
    let cloud = particle_cloud(sim, units);
    let pos = cloud.map_positions();
    let temp: Vec<f64> = sim.all_particles().temp.clone();
    let layer = ParticleLayer {
        pos: &pos,
        temp: &temp,
        radius_m: 0.5 * units.length_m,
        t_max: sim.params.t_max,
    };
    let o = &scene.output;
    render::render_view(
        sim.ground.dem(),
        Some(&layer),
        view,
        o.width,
        o.height,
        o.camera.as_ref(),
    )
}

/// Frames of every view at a global step: `DIR/frames/VIEW_NNNNNN.png`.
pub fn write_frames(
    dir: &Path,
    sim: &Simulation,
    units: &Units,
    scene: &Scene,
    global_step: u64,
) -> Result<()> {
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).map_err(|e| Error::io(&frames, e))?;
    for &view in &scene.output.views {
        let img = render_sim(sim, units, scene, view);
        write_png(
            &frames.join(format!("{}_{global_step:06}.png", view.name())),
            &img,
        )?;
    }
    Ok(())
}

/// `DIR/particles/NNNNNN.ply`.
pub fn write_particle_snapshot(
    dir: &Path,
    sim: &Simulation,
    units: &Units,
    global_step: u64,
) -> Result<()> {
    let d = dir.join("particles");
    std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    export::write_particles(
        &d.join(format!("{global_step:06}.ply")),
        &particle_cloud(sim, units),
    )
}

/// `DIR/animation_VIEW.gif` from the frames of `view`, in step order.
pub fn write_animation(dir: &Path, view: View) -> Result<()> {
    let frames_dir = dir.join("frames");
    let mut names: Vec<PathBuf> = match std::fs::read_dir(&frames_dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                    n.starts_with(&format!("{}_", view.name())) && n.ends_with(".png")
                })
            })
            .collect(),
        Err(_) => return Ok(()),
    };
    names.sort();
    if names.is_empty() {
        return Ok(());
    }
    let path = dir.join(format!("animation_{}.gif", view.name()));
    dem::atomic::write_atomic(&path, |w| {
        let mut enc = image::codecs::gif::GifEncoder::new_with_speed(w, 10);
        enc.set_repeat(image::codecs::gif::Repeat::Infinite)
            .map_err(|e| Error::format(&path, e.to_string()))?;
        for n in &names {
            let img = image::open(n)
                .map_err(|e| Error::format(n, e.to_string()))?
                .to_rgba8();
            let frame =
                image::Frame::from_parts(img, 0, 0, image::Delay::from_numer_denom_ms(100, 1));
            enc.encode_frame(frame)
                .map_err(|e| Error::format(&path, e.to_string()))?;
        }
        Ok(())
    })
}
