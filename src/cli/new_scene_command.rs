//! `lavascape new-scene`: a first scene for a DEM, checked as `run` checks one, written only
//! where no file is.

use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result, bail};
use lavascape::campaign::scene::{DraftOptions, VentChoice, check_metres, draft};

use super::dem_commands::{ReadArgs, load, parse_xy};

#[derive(clap::Args, Debug)]
pub struct NewSceneArgs {
    /// The DEM the scene runs on (.tif, .asc or .png), in metres.
    dem: PathBuf,
    /// The scene file to write (.toml); never an existing file.
    #[arg(long)]
    out: PathBuf,
    /// The vent "X,Y" in the DEM's map coordinates (default: the crater by the summit where
    /// there is one, else the summit, the highest cell away from the DEM's edges).
    #[arg(long, value_parser = parse_xy, allow_hyphen_values = true)]
    vent: Option<(f64, f64)>,
    /// The lava to erupt, m^3 (default: sized to the DEM: a flow over a twentieth of it).
    #[arg(long, allow_hyphen_values = true)]
    volume_m3: Option<f64>,
    /// The particles the eruption emits (default 3000); the particle spacing follows from
    /// the volume.
    #[arg(long)]
    particles: Option<usize>,
    /// The model preset: basalt (the paper's model with the gravity calibrated on mapped
    /// flows), paper or paper-fig6.
    #[arg(long, default_value = "basalt")]
    preset: String,
    #[command(flatten)]
    read: ReadArgs,
}

/// `target` as a path relative to the folder `base` (both made absolute first), as a scene
/// names its DEM; `target` itself where they share no root.
fn relative_to(target: &Path, base: &Path) -> PathBuf {
    let absolute = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (t, b) = (absolute(target), absolute(base));
    let (tc, bc): (Vec<Component>, Vec<Component>) =
        (t.components().collect(), b.components().collect());
    let common = tc.iter().zip(&bc).take_while(|(a, b)| a == b).count();
    // Nothing shared but the root (or a drive): the absolute path says more than ../../..
    let shared_folder = tc[..common]
        .iter()
        .any(|c| matches!(c, Component::Normal(_)));
    if !shared_folder {
        return t;
    }
    let mut rel = PathBuf::new();
    for _ in common..bc.len() {
        rel.push("..");
    }
    for c in &tc[common..] {
        rel.push(c.as_os_str());
    }
    rel
}

pub fn new_scene(args: &NewSceneArgs, quiet: bool) -> Result<()> {
    let out = &args.out;
    if out.exists() {
        bail!(
            "{}: exists; new-scene writes a new file only (choose another --out, or remove it)",
            out.display()
        );
    }
    if out.extension().and_then(|e| e.to_str()) != Some("toml") {
        bail!(
            "{}: a scene file ends in .toml; give --out NAME.toml",
            out.display()
        );
    }
    lavascape::dem::atomic::check_output_path(out, &[&args.dem])?;
    let loaded = load(&args.dem, &args.read)?;
    let dem = &loaded.dem;
    check_metres(&args.dem, dem)?;
    let scene_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let dem_ref = relative_to(&args.dem, &scene_dir);
    let dem_ref = dem_ref
        .to_str()
        .with_context(|| format!("{}: the path is not UTF-8", args.dem.display()))?;
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("scene");
    let opts = DraftOptions {
        vent: args.vent,
        volume_m3: args.volume_m3,
        particles: args.particles,
        preset: Some(args.preset.clone()),
    };
    let d = draft(
        dem_ref,
        dem,
        &args.read.options(),
        &format!("out/{stem}"),
        &opts,
    )
    .with_context(|| format!("{}", args.dem.display()))?;
    // The checks `run` makes before any work, on the scene as written.
    let scene = lavascape::campaign::Scene::from_toml(&d.toml, &scene_dir)
        .context("the drafted scene (a lavascape bug: please report it)")?;
    scene.check_vent_temperatures()?;
    lavascape::campaign::run::preflight(&scene, dem, None)
        .with_context(|| {
            format!(
                "the scene drafted for {} (--particles and --volume-m3 set its particles and their spacing)",
                args.dem.display()
            )
        })?;
    lavascape::dem::atomic::write_bytes_atomic(out, d.toml.as_bytes())?;
    if !quiet {
        let [x, y, z] = d.vent;
        println!(
            "wrote {}: {} m^3 of lava ({} preset) from ({x:.2}, {y:.2}, {z:.1} m){}, {} m particles, erupting for {} s, the run {} s",
            out.display(),
            d.volume_m3,
            args.preset,
            match d.vent_chosen {
                VentChoice::Summit { crater_depth } => format!(
                    ", the summit (no crater by it deeper than {crater_depth:.1} m: give --vent X,Y where the volcano's vent is elsewhere)"
                ),
                VentChoice::Crater { depth } =>
                    format!(", the floor of the crater by the summit, {depth:.1} m deep"),
                VentChoice::Given => String::new(),
            },
            d.spacing_m,
            d.duration_s,
            d.run_s
        );
        if !d.other_summits.is_empty() {
            let list: Vec<String> = d
                .other_summits
                .iter()
                .map(|o| {
                    let [x, y, z] = o.at;
                    let by = o.depression.map_or(String::new(), |[dx, dy, depth]| {
                        format!(
                            ", a closed depression {depth:.1} m deep by it at ({dx:.2}, {dy:.2})"
                        )
                    });
                    format!(
                        "{z:.1} m at ({x:.2}, {y:.2}), {:.1} m prominent{by}",
                        o.prominence
                    )
                })
                .collect();
            println!(
                "other summits (their vent lines are in the scene's comments): {}",
                list.join("; ")
            );
        }
        println!(
            "run it: lavascape run {} --quick (its first 5,000 model time units), then without --quick",
            out.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::relative_to;
    use std::path::Path;

    #[test]
    fn a_dem_is_named_from_the_scenes_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        let dems = dir.path().join("dems");
        let scenes = dir.path().join("scenes/mine");
        std::fs::create_dir_all(&dems).expect("dems");
        std::fs::create_dir_all(&scenes).expect("scenes");
        std::fs::write(dems.join("a.tif"), b"x").expect("a");
        assert_eq!(
            relative_to(&dems.join("a.tif"), &scenes),
            Path::new("../../dems/a.tif")
        );
        assert_eq!(relative_to(&dems.join("a.tif"), &dems), Path::new("a.tif"));
        // Only the root in common: the absolute path.
        let here = std::fs::canonicalize(dems.join("a.tif")).expect("canonical");
        assert_eq!(relative_to(&here, Path::new("/")), here);
    }
}
