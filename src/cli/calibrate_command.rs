//! `calibrate`: search model parameters against a mapped flow
//! ([`lavascape::validation::calibrate`]).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};

use anyhow::{Context, Result};
use clap::Args;
use lavascape::campaign::Scene;
use lavascape::validation::ScoreOptions;
use lavascape::validation::calibrate::{
    CalibrationPlan, TrialProgress, best_scene_toml, calibrate, trials_csv,
};

use crate::cli::dem_commands::load;
use crate::cli::progress::Progress;
use crate::cli::run_command::{QUICK_MODEL_TIME, interrupt_flag};

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The scene to calibrate (TOML); the best parameters are written as DIR/best.toml.
    scene: PathBuf,
    /// The mapped flow (0/1 mask or thickness raster). The reader's flags (--cell-size,
    /// --origin, --epsg, ...) apply to it, for a mask without georeferencing.
    #[arg(long)]
    real: PathBuf,
    #[command(flatten)]
    real_read: crate::cli::dem_commands::ReadArgs,
    /// Parameters to search, by the paper's symbols: e.g. b_v,b_d,k_ha or ground.b_v.
    #[arg(long, value_delimiter = ',', required = true)]
    params: Vec<String>,
    /// Trials in all.
    #[arg(long, default_value_t = 20)]
    budget: usize,
    /// Cap each eruption at 5000 model time units (rougher, faster trials).
    #[arg(long)]
    quick: bool,
    /// A simulated cell is lava where the deposit is thicker than this, metres.
    #[arg(long, default_value_t = 0.0)]
    sim_threshold: f64,
    /// A mapped cell is lava where its value exceeds this.
    #[arg(long, default_value_t = 0.0)]
    real_threshold: f64,
    /// Output folder: trials/, trials.csv, best.toml.
    #[arg(long)]
    out: PathBuf,
    /// Continue an interrupted calibration in --out: each trial from its checkpoint
    /// (finished trials are read back, not rerun); the same flags as before.
    #[arg(long)]
    resume: bool,
}

pub fn run(a: &CalibrateArgs, quiet: bool) -> Result<()> {
    let score = ScoreOptions {
        sim_threshold: a.sim_threshold,
        real_threshold: a.real_threshold,
    };
    // Before any file is read.
    score.check()?;
    // "b_v, k_ha" as "b_v,k_ha".
    let params: Vec<String> = a.params.iter().map(|p| p.trim().to_string()).collect();
    // Its own files are written at the end: none may be an input (calibrating again from
    // an earlier best.toml into the same folder would replace it).
    for name in ["best.toml", "trials.csv"] {
        let written = a.out.join(name);
        let inputs = [&a.scene, &a.real];
        if let Some(input) = inputs
            .into_iter()
            .find(|i| lavascape::dem::atomic::would_overwrite(&written, i))
        {
            anyhow::bail!(
                "{}: calibrate writes its {name} there, which is its input {}; choose another --out",
                a.out.display(),
                input.display()
            );
        }
    }
    let scene = Scene::load(&a.scene)?;
    let real = load(&a.real, &a.real_read)?.dem;
    if a.out.is_file() {
        anyhow::bail!(
            "{}: the output folder is a file; choose another --out",
            a.out.display()
        );
    }
    let plan = CalibrationPlan {
        params: params.clone(),
        budget: a.budget,
        max_model_time: a.quick.then_some(QUICK_MODEL_TIME),
        score,
        resume: a.resume,
        interrupt: Some(interrupt_flag()),
    };
    let names = params.join(", ");
    // A bar over the budget's trials, moving within them (a trial may take minutes), and a
    // line as each trial ends.
    let bar = Progress::new(
        quiet,
        a.budget as u64 * 100,
        "[{bar:30}] {elapsed_precise} {wide_msg}",
    )?;
    let board = Mutex::new((TrialBoard::default(), bar));
    let trials = calibrate(&scene, &real, &plan, &a.out, &|p| {
        let mut guard = board.lock().unwrap_or_else(PoisonError::into_inner);
        let (b, progress) = &mut *guard;
        match p {
            TrialProgress::Running { index, fraction } => {
                b.running.insert(index, fraction.clamp(0.0, 1.0));
            }
            TrialProgress::Done(t) => {
                b.running.remove(&t.index);
                b.done += 1;
                b.best = b.best.max(t.jaccard);
                progress.println(&format!(
                    "trial {:>3}: {names} = {:?} -> Jaccard {:.4} ({:.0} s)",
                    t.index,
                    t.values
                        .iter()
                        .map(|v| format!("{v:.4e}"))
                        .collect::<Vec<_>>(),
                    t.jaccard,
                    t.wall_s
                ));
            }
        }
        let pos = (b.done as f64 + b.running.values().sum::<f64>()) * 100.0;
        progress.update(
            pos as u64,
            || b.message(a.budget),
            // No lines of its own in a log: the trials' lines say how far it is.
            0,
            || format!("calibrate: {} trials of {names}", a.budget),
        );
    })
    .map_err(|e| match e {
        lavascape::Error::Invalid(m) => lavascape::Error::format(&a.scene, m),
        other => other,
    });
    board
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .1
        .finish();
    let trials = trials?;
    let csv = a.out.join("trials.csv");
    let text = trials_csv(&params, &trials);
    lavascape::dem::atomic::write_bytes_atomic(&csv, text.as_bytes())?;
    let best = trials
        .iter()
        .max_by(|x, y| x.jaccard.total_cmp(&y.jaccard).then(y.index.cmp(&x.index)))
        .context("no trial ran")?;
    let toml = best_scene_toml(&scene, &params, best, &a.out)?;
    let best_path = a.out.join("best.toml");
    lavascape::dem::atomic::write_bytes_atomic(&best_path, toml.as_bytes())?;
    let losing = trials
        .iter()
        .filter(|t| t.lava_lost.worth_a_warning())
        .count();
    if best.lava_lost.worth_a_warning() {
        tracing::warn!(
            "the best trial ({}): {} and are not in its deposit, so were not scored ({losing} of \
             the {} trials lost 1 % or more); a DEM that reaches farther keeps that lava",
            best.index,
            best.lava_lost,
            trials.len()
        );
    } else if losing > 0 {
        tracing::warn!(
            "{losing} of the {} trials lost 1 % or more of their particles off the DEM (not the \
             best, trial {}); their deposits, and so their scores, leave that lava out",
            trials.len(),
            best.index
        );
    }
    if !quiet {
        println!(
            "best: trial {} with Jaccard {:.4} (start {:.4}); wrote {}, {}",
            best.index,
            best.jaccard,
            trials[0].jaccard,
            csv.display(),
            best_path.display()
        );
    }
    Ok(())
}

/// The trials that ended and those running, for the bar.
#[derive(Default)]
struct TrialBoard {
    done: usize,
    best: f64,
    /// Trial index -> the fraction of its model time run.
    running: BTreeMap<usize, f64>,
}

impl TrialBoard {
    /// "3/20 trials, best Jaccard 0.8120; running 3 (40 %), 4 (10 %)".
    fn message(&self, budget: usize) -> String {
        let mut m = format!("{}/{budget} trials", self.done);
        if self.done > 0 {
            m.push_str(&format!(", best Jaccard {:.4}", self.best));
        }
        if !self.running.is_empty() {
            let running: Vec<String> = self
                .running
                .iter()
                .map(|(k, f)| format!("{k} ({:.0} %)", f * 100.0))
                .collect();
            m.push_str(&format!("; running {}", running.join(", ")));
        }
        m
    }
}
