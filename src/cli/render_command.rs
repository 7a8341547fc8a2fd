//! `render`: a saved state as a PNG.

use std::path::PathBuf;

use anyhow::{Result, bail};
use lavascape::campaign::checkpoint::Checkpoint;
use lavascape::dem::{self, ReadOptions};
use lavascape::render::{self, ParticleLayer, View};

#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// A run folder (its checkpoint.bin, else, or where this version cannot read that, its
    /// dem_final.tif) or a checkpoint file.
    path: PathBuf,
    #[arg(long, value_enum, default_value = "bird")]
    view: View,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Particles to draw instead of the checkpoint's (a lavascape PLY).
    #[arg(long)]
    particles: Option<PathBuf>,
    /// The terrain to draw instead of the saved one (any DEM lavascape reads; the reader's
    /// flags below tell it what the file does not say, e.g. a PNG's --z-scale).
    #[arg(long)]
    dem: Option<PathBuf>,
    #[command(flatten)]
    read: crate::cli::dem_commands::ReadArgs,
    /// Bird's-eye camera position "X,Y,Z" (map coordinates, metres).
    #[arg(long, value_parser = parse_xyz, requires = "target")]
    eye: Option<[f64; 3]>,
    /// Bird's-eye camera target "X,Y,Z".
    #[arg(long, value_parser = parse_xyz, requires = "eye")]
    target: Option<[f64; 3]>,
    /// Bird's-eye vertical field of view, degrees (more than 0, less than 180; default 40),
    /// with --eye and --target.
    #[arg(long, value_parser = parse_fov, requires = "eye")]
    fov: Option<f64>,
    #[arg(long, default_value_t = 1280)]
    width: u32,
    #[arg(long, default_value_t = 720)]
    height: u32,
}

/// An image the user names: its folder exists, it is none of `inputs`, and it is called
/// `.png`, which is what lavascape writes (a `.jpg` name would hold PNG bytes).
pub fn check_png_output(out: &std::path::Path, inputs: &[&std::path::Path]) -> Result<()> {
    dem::atomic::check_output_path(out, inputs)?;
    let png = out
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        bail!(
            "{}: lavascape writes images as PNG; name the output .png",
            out.display()
        );
    }
    Ok(())
}

fn parse_xyz(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(crate::cli::dem_commands::parse_finite)
        .collect::<std::result::Result<_, _>>()?;
    <[f64; 3]>::try_from(v).map_err(|_| "expected X,Y,Z".to_string())
}

fn parse_fov(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v < 180.0 => Ok(v),
        _ => Err(format!(
            "'{s}' is not a field of view: give degrees, more than 0 and less than 180 (40 by default)"
        )),
    }
}

pub fn render(a: &RenderArgs, quiet: bool) -> Result<()> {
    if let (Some(eye), Some(target)) = (a.eye, a.target) {
        if a.view != View::Bird {
            bail!(
                "--eye, --target and --fov place the bird view's camera; the {} view has its own: \
                 drop them or give --view bird",
                a.view.name()
            );
        }
        if eye == target {
            bail!("--eye and --target are the same point; the camera needs a direction to look in");
        }
    }
    if !(16..=8192).contains(&a.width) || !(16..=8192).contains(&a.height) {
        bail!("--width and --height must be 16..=8192 pixels");
    }
    let mut inputs = vec![a.path.as_path()];
    inputs.extend(a.particles.as_deref());
    inputs.extend(a.dem.as_deref());
    check_png_output(&a.out, &inputs)?;
    let ckpt = if a.path.is_dir() {
        a.path.join("checkpoint.bin")
    } else {
        a.path.clone()
    };
    // A checkpoint between eruptions holds no particles: the lava is in its terrain.
    let mut between_eruptions = false;
    let final_dem = a.path.join("dem_final.tif");
    let checkpoint = if ckpt.is_file() {
        match Checkpoint::load(&ckpt) {
            Ok(c) => Some(c),
            // A run folder of another version still has its final terrain to draw.
            Err(e) if a.path.is_dir() && final_dem.is_file() => {
                tracing::warn!(
                    "{e}; drawing the folder's dem_final.tif (the final terrain) instead, without \
                     the particles of an eruption in progress"
                );
                None
            }
            Err(e) => return Err(e.into()),
        }
    } else {
        None
    };
    let (mut terrain, mut pos, mut temp, mut spacing, mut t_max) = if let Some(c) = checkpoint {
        between_eruptions = c.in_progress.is_none();
        let (pos, temp) = match &c.in_progress {
            Some(p) => {
                let (x0, y0, _, _) = c.dem.bounds();
                let l = c.spacing_m;
                // Active and dormant particles (dormant ones at the temperature they had
                // when set aside: the checkpoint does not hold the scene's cooling rates).
                let mut ps = p.sim.particles.clone();
                ps.append(p.sim.dormant.stored());
                (
                    ps.pos
                        .iter()
                        .map(|q| [x0 + q[0] * l, y0 + q[1] * l, q[2] * l])
                        .collect(),
                    ps.temp.clone(),
                )
            }
            None => (Vec::new(), Vec::new()),
        };
        (c.dem, pos, temp, c.spacing_m, c.t_max)
    } else if a.path.is_dir() {
        let d = dem::read_dem(&final_dem, &ReadOptions::default())?.dem;
        (d, Vec::new(), Vec::new(), 1.0, 1000.0)
    } else {
        bail!(
            "{}: neither a run folder nor a checkpoint",
            a.path.display()
        );
    };
    if let Some(ply) = &a.particles {
        let cloud = lavascape::export::read_particles(ply)?;
        pos = cloud.map_positions();
        temp = cloud.temp.iter().map(|&t| t as f64).collect();
        spacing = cloud.spacing_m;
        t_max = cloud.t_max;
    }
    if let Some(d) = &a.dem {
        terrain = crate::cli::dem_commands::load(d, &a.read)?.dem;
    }
    let bird = match (a.eye, a.target) {
        (Some(eye), Some(target)) => Some(render::BirdCamera {
            eye,
            target,
            fov_deg: a.fov.unwrap_or(40.0),
        }),
        _ => None,
    };
    let (x0, y0, x1, y1) = terrain.bounds();
    let over = pos
        .iter()
        .filter(|p| (x0..=x1).contains(&p[0]) && (y0..=y1).contains(&p[1]))
        .count();
    if !pos.is_empty() && over == 0 {
        tracing::warn!(
            "none of the {} particles lies over the terrain drawn (x {x0:.1}..{x1:.1}, y \
             {y0:.1}..{y1:.1}): the particles and the DEM are of different places, or in \
             different CRSs",
            pos.len()
        );
    }
    let layer = ParticleLayer {
        pos: &pos,
        temp: &temp,
        radius_m: 0.5 * spacing,
        t_max,
    };
    let img = render::render_view(
        &terrain,
        (!pos.is_empty()).then_some(&layer),
        a.view,
        a.width,
        a.height,
        bird.as_ref(),
    );
    lavascape::campaign::outputs::write_png(&a.out, &img)?;
    if !quiet {
        println!(
            "wrote {} ({} particles, {} view)",
            a.out.display(),
            pos.len(),
            a.view.name()
        );
        if between_eruptions && a.particles.is_none() {
            println!(
                "the saved state is between eruptions: its lava is part of the terrain drawn \
                 (an eruption's last particles are in its eruption_K/particles.ply, for --particles)"
            );
        }
    }
    Ok(())
}
