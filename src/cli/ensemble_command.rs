//! `ensemble`: a scene run several times a millionth of a kelvin apart (see
//! [`lavascape::campaign::ensemble`]); writes DIR/members/K/, DIR/inundation.tif,
//! DIR/mean_thickness.tif, DIR/inundation.png and DIR/ensemble.json.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use lavascape::campaign::Scene;
use lavascape::campaign::ensemble::{EnsemblePlan, MAX_MEMBERS, run_ensemble};

use crate::cli::progress::Progress;
use crate::cli::run_command::{SceneFlags, interrupt_flag, quick_model_time};

#[derive(Args, Debug)]
pub struct EnsembleArgs {
    /// The scene to run (TOML).
    scene: PathBuf,
    /// Output folder (members/K/ and the ensemble's rasters, map and summary).
    #[arg(long)]
    out: PathBuf,
    /// How many runs: member k erupts k x --kelvin-step hotter (member 0 is the scene).
    #[arg(long, default_value_t = 8)]
    members: usize,
    /// Kelvin between consecutive members' vent temperatures. The default, a millionth of a
    /// kelvin, samples the flow's chaos and nothing else; larger steps add the sensitivity
    /// to the eruption temperature.
    #[arg(
        long,
        default_value_t = 1e-6,
        value_name = "K",
        allow_negative_numbers = true
    )]
    kelvin_step: f64,
    /// Lava thicker than this many metres covers a node (default: 1 % of the particle
    /// spacing, the footprint of a run's report).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    threshold: Option<f64>,
    /// Cap each eruption at 5000 model time units (of the scene's own spacing with
    /// --coarsen).
    #[arg(long)]
    quick: bool,
    /// Continue each member from its checkpoint, where it has one (finished members are read
    /// back, not rerun).
    #[arg(long)]
    resume: bool,
    /// Compare with the ensemble in this folder (of the same terrain: a reference setting's,
    /// say): every member against every one of its members, beside its own members' spread.
    #[arg(long, value_name = "DIR")]
    against: Option<PathBuf>,
    /// Members run at once, each on --threads / N threads (default: one member per thread).
    /// The outcome is the same bits for any N; the members' wall times are not.
    #[arg(long, value_name = "N")]
    side_by_side: Option<usize>,
    /// Metres: members 1.. erupt from the scene's vents moved over a disc of this radius,
    /// evenly spread (member 0 at the scene's own), for a vent whose place is uncertain.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    vent_spread: f64,
    #[command(flatten)]
    flags: SceneFlags,
}

pub fn ensemble(a: &EnsembleArgs, quiet: bool) -> Result<()> {
    if !(2..=MAX_MEMBERS).contains(&a.members) {
        anyhow::bail!(
            "--members must be 2..={MAX_MEMBERS} (an ensemble compares runs), got {}",
            a.members
        );
    }
    let overrides = a.flags.overrides();
    let scene = Scene::load(&a.scene)?;
    let scene = overrides
        .apply(&scene)
        .map_err(|e| lavascape::Error::format(&a.scene, e.to_string()))?;
    // Its members go in members/K/, its rasters, map and summary at the top: none may be
    // an input.
    const TOP: [&str; 4] = [
        "inundation.tif",
        "mean_thickness.tif",
        "inundation.png",
        "ensemble.json",
    ];
    crate::cli::refuse_writing_over_inputs(&a.scene, &scene, &a.out, "ensemble", |i, o| {
        i.starts_with(o.join("members")) || TOP.iter().any(|f| i == o.join(f))
    })?;
    // The plan's own check (`EnsemblePlan::check`), with the flags' names.
    if !(a.kelvin_step.is_finite() && a.kelvin_step > 0.0) {
        anyhow::bail!(
            "--kelvin-step must be a positive number of kelvin, got {}",
            a.kelvin_step
        );
    }
    if let Some(t) = a.threshold.filter(|t| !(t.is_finite() && *t >= 0.0)) {
        anyhow::bail!("--threshold must be a thickness of 0 m or more, got {t}");
    }
    if !(a.vent_spread.is_finite() && a.vent_spread >= 0.0) {
        anyhow::bail!(
            "--vent-spread must be a distance of 0 m or more, got {}",
            a.vent_spread
        );
    }
    let threads = rayon::current_num_threads();
    if let Some(n) = a.side_by_side.filter(|&n| n == 0 || n > threads) {
        anyhow::bail!(
            "--side-by-side must be 1..={threads} (members run at once, each on at least one \
             of the {threads} threads), got {n}"
        );
    }
    let plan = EnsemblePlan {
        members: a.members,
        kelvin_step: a.kelvin_step,
        threshold_m: a.threshold,
        max_model_time: a.quick.then(|| quick_model_time(&overrides)),
        resume: a.resume,
        interrupt: Some(interrupt_flag()),
        against: a.against.clone(),
        side_by_side: a.side_by_side,
        vent_spread_m: a.vent_spread,
    };
    let dem = lavascape::campaign::run::load_terrain(&scene)?;
    let mut progress = Progress::new(
        quiet,
        (a.members * 1000) as u64,
        "{msg} [{bar:40}] {percent}% eta {eta}",
    )?
    .with_time_left(" in this ensemble");
    let n = a.members;
    // The members' runs create the folder, after the plan's checks.
    let result = run_ensemble(&scene, &dem, &a.out, &plan, &mut |p| {
        let tenth = (p.done * 10.0).floor() as u64;
        let running = running_members(&p.running, n);
        progress.update(
            (p.done * 1000.0 * n as f64) as u64,
            || running.clone(),
            tenth,
            || format!("ensemble: {} % ({running})", tenth * 10),
        );
    })
    .map_err(|e| match e {
        lavascape::Error::Invalid(m) => lavascape::Error::format(&a.scene, m),
        other => other,
    });
    progress.finish();
    let ens = result?;
    lavascape::dem::write_dem(&ens.inundation, &a.out.join("inundation.tif"))?;
    lavascape::dem::write_dem(&ens.mean_thickness, &a.out.join("mean_thickness.tif"))?;
    lavascape::campaign::outputs::write_fraction_map(
        &a.out.join("inundation.png"),
        &dem,
        ens.inundation.values(),
    )?;
    let json = serde_json::to_string_pretty(&ens.summary)?;
    lavascape::dem::atomic::write_bytes_atomic(&a.out.join("ensemble.json"), json.as_bytes())?;
    for (k, m) in ens.summary.members.iter().enumerate() {
        if m.lava_lost.worth_a_warning() {
            tracing::warn!(
                "member {k}: {} and are not in its deposit; the ensemble's maps stop at the DEM's end, \
                 and a DEM that reaches farther keeps that lava",
                m.lava_lost
            );
        }
    }
    if !quiet {
        let s = &ens.summary;
        for (k, m) in s.members.iter().enumerate() {
            let [east, north] = m.vent_offset_m;
            let vents = match (m.perturbed_k == 0.0, east == 0.0 && north == 0.0) {
                (true, true) => "the scene's vents".to_string(),
                (false, true) => format!("vents +{:.3e} K", m.perturbed_k),
                (_, false) => format!(
                    "vents +{:.3e} K, moved {east:.1} m east and {north:.1} m north",
                    m.perturbed_k
                ),
            };
            println!(
                "member {k}: {vents}, {:.1} m^3 over {:.0} m^2, flow length {:.1} m, {} lost, {:.1} s",
                m.deposited_volume_m3,
                m.footprint_area_m2,
                m.flow_length_m,
                m.particles_lost,
                m.wall_s
            );
        }
        println!(
            "footprints (lava over {:.3} m) agree pairwise at Jaccard {:.3}-{:.3} (mean {:.3}); \
             covered by any member {:.0} m^2, by half or more {:.0} m^2, by all {:.0} m^2",
            s.threshold_m,
            s.jaccard_min,
            s.jaccard_max,
            s.jaccard_mean,
            s.area_any_m2,
            s.area_half_m2,
            s.area_all_m2
        );
        if let Some(c) = &s.against {
            println!(
                "against {}: its members agree with these at Jaccard {:.3}-{:.3} (mean {:.3}), \
                 with each other at {:.3}-{:.3} (mean {:.3}); the footprints of half the members \
                 or more at {:.3}",
                c.dir,
                c.cross_jaccard_min,
                c.cross_jaccard_max,
                c.cross_jaccard_mean,
                c.their_jaccard_min,
                c.their_jaccard_max,
                c.their_jaccard_mean,
                c.half_jaccard
            );
        }
        println!(
            "wrote {}/: inundation.tif (the fraction of members covering each node), \
             mean_thickness.tif, inundation.png, ensemble.json, members/0 .. members/{}",
            a.out.display(),
            n - 1
        );
    }
    Ok(())
}

/// "member 3 (4 of 8)", "members 2, 3 (of 8)" for a progress line.
fn running_members(running: &[usize], n: usize) -> String {
    match running {
        [] => format!("{n} members"),
        [k] => format!("member {k} ({} of {n})", k + 1),
        ks => {
            let names: Vec<String> = ks.iter().map(usize::to_string).collect();
            format!("members {} (of {n})", names.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::running_members;

    #[test]
    fn the_progress_line_names_the_running_members() {
        assert_eq!(running_members(&[3], 8), "member 3 (4 of 8)");
        assert_eq!(running_members(&[2, 3], 8), "members 2, 3 (of 8)");
        assert_eq!(running_members(&[], 8), "8 members");
    }
}
