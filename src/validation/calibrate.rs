//! Calibration: search model parameters to maximise the Jaccard index of a scene's footprint
//! against a mapped flow.
//!
//! Reads: a [`Scene`] (the campaign's total deposit is scored), a mapped mask, and parameter
//! names by the paper's symbols (`b_v`, `k_ha`, ... and `ground.b_v` for the ground table). Writes: one run per trial under `DIR/trials/`,
//! `DIR/trials.csv` (every trial: its parameters, Jaccard, wall time) and `DIR/best.toml`
//! (the scene with the best parameters as `[model]` overrides).
//!
//! Optimiser: Nelder-Mead on the logarithms of the parameters (they are all positive and
//! span decades), starting from the scene's values with a simplex of steps of x3 along each
//! axis; reflection 1, expansion 2, contraction 1/2, shrink 1/2; stops after `budget`
//! trials. The n + 1 trials of the first simplex run in parallel. A trial whose parameters
//! the model refuses (e.g. R0 > R) scores 0.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rayon::prelude::*;

use crate::campaign::driver::{CampaignOptions, run_campaign};
use crate::campaign::lava_lost::LavaLost;
use crate::campaign::run::RunOptions;
use crate::campaign::scene::Scene;
use crate::dem;
use crate::error::{Error, Result};
use crate::terrain::Heightfield;
use crate::validation::score::{ScoreOptions, score};

/// What to calibrate and how long.
#[derive(Clone, Debug)]
pub struct CalibrationPlan {
    pub params: Vec<String>,
    /// Trials in all (at least n + 1).
    pub budget: usize,
    /// Cap every eruption at this much model time (a faster, rougher calibration).
    pub max_model_time: Option<f64>,
    pub score: ScoreOptions,
    /// Continue each trial from its checkpoint where it has one: a finished trial is read
    /// back, not rerun, an interrupted one goes on. The search takes the same path (it is
    /// deterministic), so the trials are those of a calibration never stopped.
    pub resume: bool,
    /// Set to stop: the running trials save their checkpoints and [`Error::Interrupted`]
    /// returns.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// What a calibration tells its caller as it goes.
#[derive(Clone, Copy, Debug)]
pub enum TrialProgress<'a> {
    /// Trial `index` has run `fraction` of its model time (over its eruptions).
    Running { index: usize, fraction: f64 },
    /// A trial has ended.
    Done(&'a Trial),
}

/// One trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    pub index: usize,
    pub values: Vec<f64>,
    pub jaccard: f64,
    /// The trial's simulation and fit time (the time it took where it was read back from
    /// its checkpoint); where its parameters were refused, the time that took.
    pub wall_s: f64,
    /// The lava its eruptions lost off the DEM (none where its parameters were refused and
    /// nothing ran): not in its deposit, so not scored.
    pub lava_lost: LavaLost,
}

/// The parameter's value in the scene's model (preset + overrides).
fn current_value(scene: &Scene, name: &str) -> Result<f64> {
    let p = scene.model_params()?;
    let table = toml::Table::try_from(&p).map_err(|e| Error::invalid(e.to_string()))?;
    let v = match name.split_once('.') {
        Some(("ground", key)) => table
            .get("ground")
            .and_then(|g| g.as_table())
            .and_then(|g| g.get(key)),
        Some(_) => None,
        None => table.get(name),
    };
    v.and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .ok_or_else(|| {
            Error::invalid(format!(
                "--params: '{name}' is not a model parameter (use the paper's symbols, e.g. b_v, k_ha, ground.b_v)"
            ))
        })
}

/// Sets parameter `name` (`b_v`, or `ground.b_v` for the ground table) in a `[model]` table.
fn set_param(model: &mut toml::Table, name: &str, value: f64) {
    match name.split_once('.') {
        Some(("ground", key)) => {
            let g = model
                .entry("ground")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(t) = g {
                t.insert(key.to_string(), toml::Value::Float(value));
            }
        }
        _ => {
            model.insert(name.to_string(), toml::Value::Float(value));
        }
    }
}

/// `scene` with `names` set to `values` in `[model]`.
fn with_params(scene: &Scene, names: &[String], values: &[f64]) -> Scene {
    let mut s = scene.clone();
    for (n, v) in names.iter().zip(values) {
        set_param(&mut s.model.overrides, n, *v);
    }
    s.output.rasters_only();
    s.source = format!("{}\n# calibrate: {names:?} = {values:?}", scene.source);
    s
}

fn evaluate(
    scene: &Scene,
    real: &Heightfield,
    plan: &CalibrationPlan,
    dir: &Path,
    (index, values): (usize, &[f64]),
    progress: &(dyn Fn(TrialProgress) + Sync),
) -> Result<Trial> {
    let start = Instant::now();
    let s = with_params(scene, &plan.params, values);
    let (jaccard, lava_lost, wall_s) = if s.model_params().is_err() {
        (0.0, LavaLost::default(), start.elapsed().as_secs_f64())
    } else {
        let run_dir: PathBuf = dir.join("trials").join(format!("{index:04}"));
        std::fs::create_dir_all(&run_dir).map_err(|e| Error::io(&run_dir, e))?;
        let opts = CampaignOptions {
            run: RunOptions {
                max_model_time: plan.max_model_time,
                quiet_terrain: true,
            },
            resume: CampaignOptions::resume_in(plan.resume, &run_dir),
            interrupt: plan.interrupt.clone(),
        };
        let eruptions = s.eruption.len().max(1) as f64;
        let report = run_campaign(&s, &run_dir, &opts, &mut |e, f| {
            progress(TrialProgress::Running {
                index,
                fraction: (e as f64 + f.clamp(0.0, 1.0)) / eruptions,
            })
        })?;
        let sim = dem::read_dem(&run_dir.join("thickness.tif"), &Default::default())?.dem;
        let jaccard = score(&sim, real, &plan.score)?.jaccard;
        let wall_s = report.eruptions.iter().map(|e| e.wall_s + e.fit_s).sum();
        (jaccard, LavaLost::of_run(&report.eruptions), wall_s)
    };
    Ok(Trial {
        index,
        values: values.to_vec(),
        jaccard,
        wall_s,
        lava_lost,
    })
}

/// Runs the calibration; `progress` as each trial runs and when it ends. Returns every
/// trial, in order.
pub fn calibrate(
    scene: &Scene,
    real: &Heightfield,
    plan: &CalibrationPlan,
    dir: &Path,
    progress: &(dyn Fn(TrialProgress) + Sync),
) -> Result<Vec<Trial>> {
    plan.score.check()?;
    let n = plan.params.len();
    if let Some((k, p)) = plan
        .params
        .iter()
        .enumerate()
        .find(|(k, p)| plan.params[..*k].contains(p))
    {
        return Err(Error::invalid(format!(
            "--params names {p} twice (as parameter {} and {})",
            plan.params.iter().position(|q| q == p).unwrap_or(0) + 1,
            k + 1
        )));
    }
    if n == 0 {
        return Err(Error::invalid("--params: name at least one parameter"));
    }
    if plan.budget < n + 1 {
        return Err(Error::invalid(format!(
            "--budget {} is less than the {} trials of the first simplex",
            plan.budget,
            n + 1
        )));
    }
    let originals: Vec<f64> = plan
        .params
        .iter()
        .map(|p| {
            let v = current_value(scene, p)?;
            if v > 0.0 {
                Ok(v)
            } else {
                Err(Error::invalid(format!(
                    "--params: {p} = {v} is not positive; only positive parameters can be calibrated"
                )))
            }
        })
        .collect::<Result<_>>()?;
    // The terrain once, before any trial: a bad DEM fails here, and what the reader had to
    // assume is logged once rather than once per trial.
    let dem = crate::campaign::run::load_terrain(scene)?;
    // Every trial's deposit is on the DEM's grid, in its CRS: a mapped flow that scoring
    // would refuse (another CRS, another place) is refused now, not after the first trials.
    score(&dem, real, &plan.score).map_err(|e| match e {
        Error::Invalid(m) => Error::invalid(format!(
            "the mapped flow (--real) cannot be scored against this scene's DEM, so no trial \
             ran: {m}"
        )),
        other => other,
    })?;
    // The output folder only once everything above holds: a refused plan leaves nothing.
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let x0: Vec<f64> = originals.iter().map(|v| v.ln()).collect();
    let step = 3f64.ln();
    let mut simplex: Vec<Vec<f64>> = vec![x0.clone()];
    for k in 0..n {
        let mut x = x0.clone();
        x[k] += step;
        simplex.push(x);
    }
    // Back from logarithms; a coordinate still at its start takes the scene's own value
    // exactly (exp(ln v) may miss v by an ulp, and these flows are chaotic enough for an
    // ulp to move a footprint).
    let exp = |x: &[f64]| {
        x.iter()
            .zip(&x0)
            .zip(&originals)
            .map(|((v, l0), o)| if v == l0 { *o } else { v.exp() })
            .collect::<Vec<_>>()
    };
    // The first simplex in parallel, each trial on one thread: a simulation's step runs its
    // loops on a team as large as the pool it runs in (`particles::team`), and teams of
    // simulations that already run side by side would only contend for the cores.
    let mut trials: Vec<Trial> = simplex
        .par_iter()
        .enumerate()
        .map(|(i, x)| {
            let one = rayon::ThreadPoolBuilder::new().num_threads(1).build();
            let trial = || evaluate(scene, real, plan, dir, (i, &exp(x)), progress);
            let t = match one {
                Ok(pool) => pool.install(trial),
                Err(_) => trial(),
            }?;
            progress(TrialProgress::Done(&t));
            Ok(t)
        })
        .collect::<Result<_>>()
        .map_err(|e| match e {
            // Several trials ran at once, each saved its own: the folder of them all.
            Error::Interrupted { .. } => Error::Interrupted {
                checkpoint: dir.join("trials"),
            },
            other => other,
        })?;
    // Nelder-Mead minimises f = -Jaccard.
    let mut f: Vec<f64> = trials.iter().map(|t| -t.jaccard).collect();
    let run = |x: &[f64], trials: &mut Vec<Trial>| -> Result<f64> {
        let t = evaluate(scene, real, plan, dir, (trials.len(), &exp(x)), progress)?;
        progress(TrialProgress::Done(&t));
        let v = -t.jaccard;
        trials.push(t);
        Ok(v)
    };
    while trials.len() < plan.budget {
        let mut order: Vec<usize> = (0..=n).collect();
        order.sort_by(|&a, &b| f[a].total_cmp(&f[b]).then(a.cmp(&b)));
        let (best, worst, second) = (order[0], order[n], order[n - 1]);
        let centroid: Vec<f64> = (0..n)
            .map(|k| order[..n].iter().map(|&i| simplex[i][k]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|k| centroid[k] + t * (simplex[worst][k] - centroid[k]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = run(&xr, &mut trials)?;
        if fr < f[best] {
            if trials.len() >= plan.budget {
                (simplex[worst], f[worst]) = (xr, fr);
                break;
            }
            let xe = along(-2.0);
            let fe = run(&xe, &mut trials)?;
            (simplex[worst], f[worst]) = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < f[second] {
            (simplex[worst], f[worst]) = (xr, fr);
        } else {
            if trials.len() >= plan.budget {
                break;
            }
            let (xc, fc) = if fr < f[worst] {
                let x = along(-0.5);
                let v = run(&x, &mut trials)?;
                (x, v)
            } else {
                let x = along(0.5);
                let v = run(&x, &mut trials)?;
                (x, v)
            };
            if fc < f[worst].min(fr) {
                (simplex[worst], f[worst]) = (xc, fc);
            } else {
                // Shrink toward the best, one trial per moved vertex while the budget lasts.
                for &i in &order[1..] {
                    if trials.len() >= plan.budget {
                        break;
                    }
                    let x: Vec<f64> = (0..n)
                        .map(|k| simplex[best][k] + 0.5 * (simplex[i][k] - simplex[best][k]))
                        .collect();
                    f[i] = run(&x, &mut trials)?;
                    simplex[i] = x;
                }
            }
        }
    }
    Ok(trials)
}

/// The CSV of the trials: index, one column per parameter, jaccard, wall_s, particles_lost.
pub fn trials_csv(names: &[String], trials: &[Trial]) -> String {
    let mut s = format!("trial,{},jaccard,wall_s,particles_lost\n", names.join(","));
    for t in trials {
        let vals: Vec<String> = t.values.iter().map(|v| format!("{v:.6e}")).collect();
        s.push_str(&format!(
            "{},{},{:.4},{:.2},{}\n",
            t.index,
            vals.join(","),
            t.jaccard,
            t.wall_s,
            t.lava_lost.particles
        ));
    }
    s
}

/// The scene file text with the best trial's parameters as `[model]` overrides, to be
/// written into the folder `dest`: the terrain path is rewritten relative to `dest` (so the
/// file keeps working when the project moves), and the output folder becomes the scene's
/// with `_calibrated` appended (so running it does not overwrite the original's outputs).
pub fn best_scene_toml(
    scene: &Scene,
    names: &[String],
    best: &Trial,
    dest: &Path,
) -> Result<String> {
    let mut table: toml::Table =
        toml::from_str(&scene.source).map_err(|e| Error::invalid(e.to_string()))?;
    let dest = dest.canonicalize().ok();
    // A path of the scene (relative to its folder) as seen from `dest`.
    let relocate = |p: &Path| -> PathBuf {
        let abs = scene.base_dir.join(p);
        let abs = abs.canonicalize().unwrap_or(abs);
        match &dest {
            Some(d) => relative_path(&abs, d),
            None => abs,
        }
    };
    let text = |p: PathBuf| toml::Value::String(p.to_string_lossy().into_owned());
    if let Some(toml::Value::Table(t)) = table.get_mut("terrain")
        && let Some(toml::Value::String(p)) = t.get("dem").cloned()
    {
        t.insert("dem".into(), text(relocate(Path::new(&p))));
    }
    if let Some(toml::Value::Table(t)) = table.get_mut("output")
        && let Some(toml::Value::String(p)) = t.get("dir").cloned()
    {
        let dir = PathBuf::from(format!("{}_calibrated", p.trim_end_matches(['/', '\\'])));
        // The folder may not exist yet: relative to its parent, which usually does.
        let moved = match (dir.parent(), dir.file_name()) {
            (Some(parent), Some(name)) => relocate(parent).join(name),
            _ => relocate(&dir),
        };
        t.insert("dir".into(), text(moved));
    }
    let model = table
        .entry("model")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(m) = model {
        for (n, v) in names.iter().zip(&best.values) {
            set_param(m, n, *v);
        }
    }
    let body = toml::to_string(&table).map_err(|e| Error::invalid(e.to_string()))?;
    Ok(format!(
        "# Calibrated by lavascape calibrate: Jaccard {:.4} at trial {}.\n{body}",
        best.jaccard, best.index
    ))
}

/// `target` relative to the folder `base` (both absolute and canonical), with `..` where
/// needed; `target` itself when they share no root (another drive).
fn relative_path(target: &Path, base: &Path) -> PathBuf {
    let t: Vec<_> = target.components().collect();
    let b: Vec<_> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return target.to_path_buf();
    }
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// best.toml names the terrain relative to its own folder, and its outputs go beside
    /// the original's instead of over them.
    #[test]
    fn best_scene_keeps_working_from_its_folder() {
        let root = tempfile::tempdir().expect("tempdir");
        let root = root.path().canonicalize().expect("canonical");
        for d in ["examples", "terrains", "out/cal"] {
            std::fs::create_dir_all(root.join(d)).expect("mkdir");
        }
        std::fs::write(root.join("terrains/cone.asc"), "not read here").expect("write");
        let text = "[terrain]\ndem = \"../terrains/cone.asc\"\n[[eruption]]\nvent_cell = [1, 1]\nsteps = 100\nparticles_per_burst = 4\nburst_interval_steps = 50\n[output]\ndir = \"../out/run\"\n";
        let scene = Scene::from_toml(text, &root.join("examples")).expect("scene");
        let trial = Trial {
            index: 3,
            values: vec![1.5],
            jaccard: 0.9,
            wall_s: 1.0,
            lava_lost: Default::default(),
        };
        let dest = root.join("out/cal");
        let best = best_scene_toml(&scene, &["b_v".to_string()], &trial, &dest).expect("toml");
        let table: toml::Table = toml::from_str(&best).expect("parses");
        assert_eq!(
            table["terrain"]["dem"].as_str(),
            Some("../../terrains/cone.asc")
        );
        assert_eq!(table["output"]["dir"].as_str(), Some("../run_calibrated"));
        assert_eq!(table["model"]["b_v"].as_float(), Some(1.5));
        let again = Scene::from_toml(&best, &dest).expect("scene");
        assert_eq!(
            again
                .base_dir
                .join(again.terrain.dem.as_ref().expect("dem"))
                .canonicalize()
                .expect("exists"),
            root.join("terrains/cone.asc")
        );
        assert_eq!(
            relative_path(&root.join("a/b"), &root.join("a/b")),
            PathBuf::from(".")
        );
    }
}
