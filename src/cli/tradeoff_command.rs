//! `tradeoff`: a scene at several particle spacings and time steps, each compared with the
//! finest (see [`lavascape::campaign::tradeoff`]); writes DIR/tradeoff.csv and DIR/tradeoff.png.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use lavascape::campaign::Scene;
use lavascape::campaign::scene::DtSpec;
use lavascape::campaign::tradeoff::{TradeoffPlan, noise_floor, plot, run_tradeoff, to_csv};

use crate::cli::progress::Progress;
use crate::cli::run_command::{QUICK_MODEL_TIME, interrupt_flag};

#[derive(Args, Debug)]
pub struct TradeoffArgs {
    /// The scene to run at each setting (TOML).
    scene: PathBuf,
    /// Output folder (runs/, tradeoff.csv, tradeoff.png).
    #[arg(long)]
    out: PathBuf,
    /// Spacing levels: level k runs at the scene's spacing x 2^(-k/3) (2^k x the particles).
    #[arg(long, default_value_t = 4)]
    levels: usize,
    /// Time-step settings, comma-separated: "auto" or numbers (model time units).
    #[arg(long, value_delimiter = ',', default_value = "0.5,auto,0.25")]
    dts: Vec<String>,
    /// Pair kernels, comma-separated: exact, fast (the first is the reference's).
    #[arg(long, value_delimiter = ',', default_value = "exact")]
    kernels: Vec<lavascape::particles::PairKernel>,
    /// How the parameters follow the spacing, comma-separated: particle (the scene's
    /// parameters at every spacing) or physical (the coarser levels' cohesion, viscosity and
    /// heat exchange rescaled to the finest level's physical values); the first is the
    /// reference's.
    #[arg(long, value_delimiter = ',', default_value = "particle")]
    similarity: Vec<lavascape::campaign::tradeoff::Similarity>,
    /// Cap each eruption at 5000 model time units of the scene's own spacing.
    #[arg(long)]
    quick: bool,
    /// Also run the reference N more times, its vents k x 1e-6 K hotter (k = 1..N): their
    /// footprint Jaccard against it is the noise floor, the agreement of two equally good
    /// runs of a chaotic flow (rows with perturbed_k > 0; grey in the plot).
    #[arg(long, default_value_t = 0)]
    noise: usize,
    /// Continue an interrupted trade-off in --out: each run from its checkpoint (finished
    /// runs are read back with the wall times they took, not rerun); the same flags as
    /// before.
    #[arg(long)]
    resume: bool,
}

fn parse_dt(s: &str) -> Result<DtSpec> {
    if s == "auto" {
        return Ok(DtSpec::Word(s.into()));
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(DtSpec::Fixed(v)),
        _ => anyhow::bail!("--dts: '{s}' is neither \"auto\" nor a positive number"),
    }
}

pub fn tradeoff(a: &TradeoffArgs, quiet: bool) -> Result<()> {
    let scene = Scene::load(&a.scene)?;
    let dts = a
        .dts
        .iter()
        .map(|s| parse_dt(s))
        .collect::<Result<Vec<_>>>()?;
    if a.levels == 0 || a.levels > 8 {
        anyhow::bail!("--levels must be 1..=8, got {}", a.levels);
    }
    if a.noise > 16 {
        anyhow::bail!("--noise must be 0..=16 perturbed copies, got {}", a.noise);
    }
    // Its runs go in runs/LABEL/, its table and plot at the top: none may be an input.
    crate::cli::refuse_writing_over_inputs(&a.scene, &scene, &a.out, "tradeoff", |i, o| {
        let in_a_run = i
            .strip_prefix(o.join("runs"))
            .is_ok_and(|rel| rel.components().count() > 1);
        in_a_run || i == o.join("tradeoff.csv") || i == o.join("tradeoff.png")
    })?;
    let plan = TradeoffPlan {
        levels: a.levels,
        dts,
        kernels: a.kernels.clone(),
        max_model_time: a.quick.then_some(QUICK_MODEL_TIME),
        similarities: a.similarity.clone(),
        noise: a.noise,
        resume: a.resume,
        interrupt: Some(interrupt_flag()),
    };
    // The plan's own checks (run_tradeoff makes the folder once the terrain is read too):
    // a refused plan leaves nothing.
    plan.check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.scene.display()))?;
    let runs =
        plan.levels * plan.dts.len() * plan.kernels.len() * plan.similarities.len() + plan.noise;
    // A hundredth of a run per position: the bar moves within a run (a fine one may take
    // hours), a log has a line as each run starts and at each tenth of it.
    let mut progress = Progress::new(
        quiet,
        runs as u64 * 100,
        "[{bar:30}] {elapsed_precise} {wide_msg}",
    )?;
    let rows = run_tradeoff(&scene, &a.out, &plan, &mut |k, total, label, f| {
        let percent = (f.clamp(0.0, 1.0) * 100.0).floor() as u64;
        let tenth = percent / 10;
        progress.update(
            k as u64 * 100 + percent,
            || format!("run {}/{total} ({percent} %): {label}", k + 1),
            k as u64 * 11 + tenth,
            || {
                if tenth == 0 {
                    format!("run {}/{total}: {label}", k + 1)
                } else {
                    format!("run {}/{total}: {} %", k + 1, tenth * 10)
                }
            },
        );
    })
    .map_err(|e| match e {
        lavascape::Error::Invalid(m) => lavascape::Error::format(&a.scene, m),
        other => other,
    });
    progress.finish();
    let rows = rows?;
    let csv = a.out.join("tradeoff.csv");
    let text = to_csv(&rows);
    lavascape::dem::atomic::write_bytes_atomic(&csv, text.as_bytes())?;
    let name = scene_name(&a.scene);
    let png = a.out.join("tradeoff.png");
    lavascape::campaign::outputs::write_png(
        &png,
        &plot(&rows, &format!("SPEED VS ACCURACY: {name}")),
    )?;
    for r in rows.iter().filter(|r| r.lava_lost.worth_a_warning()) {
        let what = if r.perturbed_k != 0.0 {
            format!("the reference {:e} K hotter", r.perturbed_k)
        } else {
            format!(
                "level {} ({:.3} m particles, dt {}, {} kernel, {} similarity)",
                r.level,
                r.spacing_m,
                r.dt,
                r.kernel.name(),
                r.similarity.name()
            )
        };
        tracing::warn!(
            "{what}: {} and are not in its deposit, nor in the errors measured with it; a DEM \
             that reaches farther keeps that lava",
            r.lava_lost
        );
    }
    if !quiet {
        print!("{text}");
        if let Some((lo, hi)) = noise_floor(&rows) {
            println!(
                "noise floor: the reference's {} perturbed copies agree with it at Jaccard {lo:.4}-{hi:.4}",
                a.noise
            );
        }
        println!("wrote {} and {}", csv.display(), png.display());
    }
    Ok(())
}

fn scene_name(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}
