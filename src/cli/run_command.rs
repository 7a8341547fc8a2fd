//! `run`: a scene's eruptions, with a progress bar on a terminal and a line per tenth of an
//! eruption in a log (the time so far and about how long the rest of the eruption takes).

use std::path::{Path, PathBuf};

use anyhow::Result;
use lavascape::campaign::{
    CampaignOptions, Overrides, RunOptions, Scene, run::output_dir, run_campaign,
};

use crate::cli::progress::Progress;

/// Model time that `--quick` caps each eruption at.
pub const QUICK_MODEL_TIME: f64 = 5000.0;

/// The flags that run a scene with other settings than its own, without editing it
/// (`run`, `ensemble`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SceneFlags {
    /// Lava pair kernel instead of the scene's `[model] kernel`: exact or fast (f32
    /// SIMD, 1.3-1.7x per step; docs/tradeoff.md).
    #[arg(long, value_name = "exact|fast")]
    kernel: Option<lavascape::particles::PairKernel>,
    /// Time step instead of the scene's `[time] dt`: auto or a number of model time
    /// units (0.5 is the largest stable one at the paper's parameters).
    #[arg(long, value_name = "auto|DT", value_parser = Overrides::parse_dt)]
    dt: Option<lavascape::campaign::scene::DtSpec>,
    /// Run with F times fewer particles than the scene's: spacing x F^(1/3), the same
    /// eruption in m^3 and seconds, the parameters physically similar to the scene's
    /// (docs/tradeoff.md: 2.83 costs a tenth and keeps a footprint Jaccard of 0.9 on
    /// 5,000 units of a finely resolved paper cone, not the outline of a whole run).
    #[arg(long, value_name = "F", value_parser = Overrides::parse_coarsen)]
    coarsen: Option<f64>,
}

impl SceneFlags {
    pub fn overrides(&self) -> Overrides {
        Overrides {
            kernel: self.kernel,
            dt: self.dt.clone(),
            coarsen: self.coarsen,
        }
    }
}

/// The model time `--quick` caps each eruption at under `overrides`: 5,000 units of the
/// scene's own spacing, the same seconds of lava at any --coarsen (whose time unit is
/// F^(1/6) times shorter).
pub fn quick_model_time(overrides: &Overrides) -> f64 {
    QUICK_MODEL_TIME / overrides.coarsen.map_or(1.0, |f| f.powf(1.0 / 6.0))
}

/// A flag set by Ctrl-C (SIGINT) or SIGTERM; the campaign checks it after every step.
pub fn interrupt_flag() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f = flag.clone();
    if let Err(e) = ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::Relaxed))
    {
        tracing::warn!("Ctrl-C will not save a checkpoint: {e}");
    }
    flag
}

/// Warns where eruption `k` lost [`LOST_WARNING_SHARE`] of its particles or more off the
/// DEM, naming the ends of the DEM its deposit reaches.
///
/// [`LOST_WARNING_SHARE`]: lavascape::campaign::lava_lost::LOST_WARNING_SHARE
fn warn_of_lava_lost(k: usize, e: &lavascape::campaign::run::EruptionReport) {
    let lost = lavascape::campaign::lava_lost::LavaLost::of_eruption(e);
    if lost.worth_a_warning() {
        tracing::warn!(
            "eruption {}: {lost} and are not in its deposit; a DEM that reaches farther, or a vent farther from its end, keeps them",
            k + 1
        );
    }
}

/// An earlier run of more eruptions into the same folder left `eruption_K/` folders this
/// run will not write: say so (they are the user's files; nothing is deleted).
fn warn_of_stale_eruptions(dir: &Path, eruptions: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut stale: Vec<usize> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| {
            e.file_name()
                .to_str()
                .and_then(|n| n.strip_prefix("eruption_"))
                .and_then(|k| k.parse::<usize>().ok())
        })
        .filter(|&k| k > eruptions)
        .collect();
    stale.sort_unstable();
    if let (Some(first), Some(last)) = (stale.first(), stale.last()) {
        let which = if first == last {
            format!("eruption_{first}/ is")
        } else {
            format!("eruption_{first}/ .. eruption_{last}/ are")
        };
        tracing::warn!(
            "{}: {which} from an earlier run of more eruptions; this scene has {eruptions} and leaves them as they are",
            dir.display()
        );
    }
}

/// A `terrain_final.ply` in `dir` that this run, with `[output] terrain_mesh = false`, does
/// not write: an earlier run's mesh, kept, and said so (it would pass for this run's).
fn warn_of_a_stale_mesh(dir: &Path, writes_mesh: bool) {
    let mesh = dir.join("terrain_final.ply");
    if !writes_mesh && mesh.is_file() {
        tracing::warn!(
            "{}: from an earlier run; this scene has [output] terrain_mesh = false, writes none and leaves it as it is",
            mesh.display()
        );
    }
}

/// A length for a message: four decimals at most, no trailing zeros (1.4145, 2, 0.5).
fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

pub fn run(
    scene_path: &Path,
    out: Option<&PathBuf>,
    quick: bool,
    resume: bool,
    overrides: &Overrides,
    quiet: bool,
) -> Result<()> {
    let scene = Scene::load(scene_path)?;
    let scene = overrides
        .apply(&scene)
        .map_err(|e| lavascape::Error::format(scene_path, e.to_string()))?;
    if !quiet && *overrides != Overrides::default() {
        let from = |flag: bool| if flag { "command line" } else { "scene" };
        println!(
            "kernel {} ({}), dt {} ({})",
            scene.pair_kernel()?.name(),
            from(overrides.kernel.is_some()),
            scene.time.dt,
            from(overrides.dt.is_some())
        );
        if let (Some(f), Some(l)) = (overrides.coarsen, scene.model.spacing_m) {
            let bursts: Vec<String> = scene
                .eruption
                .iter()
                .filter_map(|e| Some((e.particles_per_burst?, e.burst_interval_steps?)))
                .map(|(n, k)| format!("{n} particles every {k:.1} units"))
                .collect();
            let bursts = if bursts.is_empty() {
                String::new()
            } else {
                format!("; bursts of {}", bursts.join(", "))
            };
            println!(
                "--coarsen {f}: {f} times fewer particles, spacing {} m, the same m^3 and seconds{bursts}",
                short(l)
            );
        }
    }
    let dir = output_dir(&scene, out.map(PathBuf::as_path), resume)?;
    warn_of_stale_eruptions(&dir, scene.eruption.len());
    warn_of_a_stale_mesh(&dir, scene.output.terrain_mesh);
    if !quiet
        && let (Some(from), Some(to)) = (scene.model.similar_to_spacing_m, scene.model.spacing_m)
    {
        // Scene::load has checked both.
        let f = lavascape::campaign::units::SimilarityFactors::new(from, to);
        let (from, to) = (short(from), short(to));
        println!(
            "parameters rescaled from particles of {from} m to {to} m (similar_to_spacing_m): \
             b_d x {:.4}, b_v and k_h x {:.4}, ground b_v, k_ha and k_hg x {:.4}",
            f.cohesion, f.bulk, f.surface
        );
    }
    let opts = CampaignOptions {
        run: RunOptions {
            max_model_time: quick.then(|| quick_model_time(overrides)),
            quiet_terrain: false,
        },
        resume,
        interrupt: Some(interrupt_flag()),
    };
    let mut progress = Progress::new(quiet, 1000, "{msg} [{bar:40}] {percent}% eta {eta}")?
        .with_time_left(" in this eruption");
    let n = scene.eruption.len();
    let report = run_campaign(&scene, &dir, &opts, &mut |k, f| {
        let tenth = (f.clamp(0.0, 1.0) * 10.0).floor() as u64;
        progress.update(
            (f * 1000.0) as u64,
            || format!("eruption {}/{n}", k + 1),
            // A line per tenth, 0 % to 100 %: eleven keys per eruption.
            k as u64 * 11 + tenth,
            || format!("eruption {}/{n}: {} %", k + 1, tenth * 10),
        );
    })
    .map_err(|e| match e {
        // Scene-level problems found while running name the scene file.
        lavascape::Error::Invalid(m) => lavascape::Error::format(scene_path, m),
        other => other,
    });
    progress.finish();
    let report = report?;
    if !quiet {
        for (k, e) in report.eruptions.iter().enumerate() {
            println!(
                "eruption {}: {} steps ({:.0} model time), {} particles emitted, {} solid, {} lost, runout {:.1} m (flow length {:.1} m), deposit {:.1} m^3 (volume error {:.2e}), max {:.2} m thick, {:.1} s",
                k + 1,
                e.steps,
                e.model_time,
                e.particles_emitted,
                e.particles_solid,
                e.particles_lost,
                e.runout_m,
                e.flow_length_m,
                e.deposited_volume_m3,
                e.volume_error,
                e.max_thickness_m,
                e.wall_s
            );
            warn_of_lava_lost(k, e);
            if k > 0 {
                let earlier = match k {
                    1 => "eruption 1".to_string(),
                    _ => format!("eruptions 1-{k}"),
                };
                println!(
                    "  {:.0} of its {:.0} m^2 over the lava of {earlier}",
                    e.area_on_earlier_lava_m2, e.footprint_area_m2
                );
            }
        }
        if let Some(c) = report.campaign.as_ref().filter(|c| c.eruptions > 1) {
            println!(
                "campaign: {} eruptions, {:.1} m^3 deposited over {:.0} m^2, up to {:.2} m thick",
                c.eruptions, c.deposited_volume_m3, c.footprint_area_m2, c.max_thickness_m
            );
        }
        let eruptions = match report.eruptions.len() {
            1 => "eruption_1/".to_string(),
            k => format!("eruption_1/ .. eruption_{k}/"),
        };
        let animation = match scene.output.views.first() {
            Some(v) if scene.output.animation => format!(", animation_{}.gif", v.name()),
            _ => String::new(),
        };
        let mesh = if scene.output.terrain_mesh {
            ", terrain_final.ply"
        } else {
            ""
        };
        println!(
            "wrote {}/: report.json, dem_final.tif (the terrain with the new lava), thickness.tif, \
             deposits.png, maps/, particles_final.ply{mesh}{animation}, {eruptions}",
            dir.display()
        );
    }
    Ok(())
}
