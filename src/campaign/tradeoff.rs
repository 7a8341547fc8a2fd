//! Speed against accuracy: one scene at several particle spacings, time steps and pair
//! kernels, each run compared with the finest.
//!
//! Reads: a [`Scene`]. Writes: one campaign per setting under `DIR/runs/` (each with its
//! checkpoint: an interrupted trade-off continues with [`TradeoffPlan::resume`]),
//! `DIR/tradeoff.csv` and `DIR/tradeoff.png` (wall time against footprint Jaccard). Every run keeps the scene's
//! physical eruption: the spacing `L` changes the particle volume (L^3 x packing) and the
//! model time unit (sqrt(g L / 9.81) s, see [`crate::campaign::units`]), and
//! [`crate::campaign::rescale::at_spacing`] rescales the bursts, run lengths and vents so
//! that each run emits the same cubic metres over the same seconds from the same vents.
//!
//! Level k has spacing L0 2^(-k/3): twice the particles of level k - 1. With
//! [`Similarity::Physical`] the coarser levels also rescale the cohesion, viscosity and heat
//! exchange to the finest level's physical values (`[model] similar_to_spacing_m`). The
//! reference is the finest spacing with the smallest fixed dt and the first kernel and
//! similarity of the plan. Errors
//! against it: footprint Jaccard ([`crate::validation::score()`] on nodes with total
//! thickness above 1 % of L0), runout-length error (relative, largest over the eruptions),
//! thickness RMSE (metres, over the union of the two footprints), deposited-volume error
//! (relative) and flow-length error (relative, largest over the eruptions: the deposit's
//! reach from its vent, [`crate::deposit::flow_length_m`], which one stray particle does not
//! set as it sets the runout).
//!
//! The noise floor: with `noise = N` the reference's setting runs N more times, its vents
//! [`NOISE_KELVIN`] x k hotter (k = 1..N). These flows are chaotic (a change in the sixth
//! decimal of one input moves their lobes), so the Jaccard of those runs against the
//! reference is the agreement two equally good runs have: a setting within it is as good as
//! the reference.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crate::campaign::driver::{CampaignOptions, run_campaign};
use crate::campaign::ensemble::hotter;
use crate::campaign::lava_lost::LavaLost;
use crate::campaign::run::{EruptionReport, RunReport, load_terrain, units};
use crate::campaign::scene::{DtSpec, Scene};
use crate::dem;
use crate::error::{Error, Result};
use crate::particles::PairKernel;
use crate::terrain::Heightfield;
use crate::validation::score::{Agreement, ScoreOptions, score_cells};

/// Which settings to run.
#[derive(Clone, Debug)]
pub struct TradeoffPlan {
    /// Spacing levels (level k: the scene's spacing x 2^(-k/3)); at least 1.
    pub levels: usize,
    /// Time-step settings ("auto" or fixed numbers).
    pub dts: Vec<DtSpec>,
    /// Pair kernels; the first is the reference's.
    pub kernels: Vec<PairKernel>,
    /// Cap every eruption at this much model time at the scene's own spacing (`--quick`).
    pub max_model_time: Option<f64>,
    /// How the parameters follow the spacing; the first is the reference's.
    pub similarities: Vec<Similarity>,
    /// Perturbed copies of the reference to run (the noise floor); 0 for none.
    pub noise: usize,
    /// Continue each run from its checkpoint where it has one: a finished run is read back
    /// from it, not rerun (its wall time the one it took), an interrupted one goes on.
    pub resume: bool,
    /// Set to stop: the running run saves a checkpoint and [`Error::Interrupted`] returns.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// The step of the noise floor's perturbation: copy k of the reference erupts this many
/// kelvin x k hotter.
pub const NOISE_KELVIN: f64 = 1e-6;

/// How a level's model parameters follow its spacing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Similarity {
    /// The scene's parameters at every spacing: per-particle strengths, as in the paper.
    #[default]
    Particle,
    /// The coarser levels' cohesion, viscosity and heat exchange rescaled to the finest
    /// level's physical values ([`crate::campaign::units::physically_similar`]).
    Physical,
}

impl Similarity {
    pub fn name(self) -> &'static str {
        match self {
            Similarity::Particle => "particle",
            Similarity::Physical => "physical",
        }
    }
}

impl std::str::FromStr for Similarity {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "particle" => Ok(Similarity::Particle),
            "physical" => Ok(Similarity::Physical),
            other => Err(format!(
                "unknown similarity '{other}': use particle or physical"
            )),
        }
    }
}

impl Default for TradeoffPlan {
    fn default() -> Self {
        TradeoffPlan {
            levels: 4,
            dts: vec![
                DtSpec::Fixed(0.5),
                DtSpec::Word("auto".into()),
                DtSpec::Fixed(0.25),
            ],
            kernels: vec![PairKernel::Exact],
            max_model_time: None,
            similarities: vec![Similarity::Particle],
            noise: 0,
            resume: false,
            interrupt: None,
        }
    }
}

impl TradeoffPlan {
    /// Refuses a plan with nothing to run, or a setting named twice (it would run twice into
    /// one folder and give two identical rows).
    pub fn check(&self) -> Result<()> {
        if self.levels == 0
            || self.dts.is_empty()
            || self.kernels.is_empty()
            || self.similarities.is_empty()
        {
            return Err(Error::invalid(
                "the trade-off needs at least one spacing level, one dt, one kernel and one similarity",
            ));
        }
        // A setting named twice would run twice into one folder and give two identical rows.
        fn twice<T: PartialEq>(items: &[T]) -> Option<&T> {
            items
                .iter()
                .enumerate()
                .find(|(k, a)| items[..*k].contains(a))
                .map(|(_, a)| a)
        }
        if let Some(dt) = twice(&self.dts) {
            return Err(Error::invalid(format!("--dts names {dt} twice")));
        }
        if let Some(k) = twice(&self.kernels) {
            return Err(Error::invalid(format!(
                "--kernels names {} twice",
                k.name()
            )));
        }
        if let Some(m) = twice(&self.similarities) {
            return Err(Error::invalid(format!(
                "--similarity names {} twice",
                m.name()
            )));
        }
        Ok(())
    }
}

/// One setting's result (errors against the reference).
#[derive(Clone, Debug, PartialEq)]
pub struct TradeoffRow {
    pub level: usize,
    pub spacing_m: f64,
    pub dt: String,
    pub kernel: PairKernel,
    pub similarity: Similarity,
    pub particles: u64,
    pub steps: u64,
    /// Simulation and fit wall time, summed over the eruptions.
    pub wall_s: f64,
    pub speedup: f64,
    pub footprint_jaccard: f64,
    pub runout_m: f64,
    pub runout_error: f64,
    pub thickness_rmse_m: f64,
    pub volume_m3: f64,
    pub volume_error: f64,
    /// The deposit's reach from its vent (largest over the eruptions; `flow_length_m` of
    /// the report) and its relative error.
    pub flow_length_m: f64,
    pub flow_length_error: f64,
    /// How much hotter (K) this run's vents were than the scene's: non-zero for the
    /// reference's perturbed copies (the noise floor), zero for the settings.
    pub perturbed_k: f64,
    /// The lava its eruptions lost off the DEM: not in its deposit, so its errors count it
    /// as missing.
    pub lava_lost: LavaLost,
}

/// One setting of the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub spacing_m: f64,
    pub dt: DtSpec,
    pub kernel: PairKernel,
    /// Where the parameters are rescaled ([`Similarity::Physical`]): the spacing they keep the
    /// physical values of.
    pub similar_to_m: Option<f64>,
}

/// `scene` at `setting`, the same eruption in physical units, its parameters rescaled as
/// `setting.similar_to_m` says.
pub fn variant(scene: &Scene, base_spacing: f64, setting: &Setting, cap: Option<f64>) -> Scene {
    let Setting {
        spacing_m,
        ref dt,
        kernel,
        similar_to_m,
    } = *setting;
    let mut s =
        crate::campaign::rescale::at_spacing(scene, base_spacing, spacing_m, similar_to_m, cap);
    s.model.kernel = Some(kernel.name().to_string());
    s.time.dt = dt.clone();
    s.output.rasters_only();
    // The cap too: a run of `--quick` does not resume as a full one (`--resume`).
    s.source = format!(
        "{}\n# tradeoff: spacing {spacing_m} dt {dt:?} kernel {} parameters similar to {:?} m, eruptions capped at {cap:?}",
        scene.source,
        kernel.name(),
        s.model.similar_to_spacing_m
    );
    s
}

#[derive(Clone)]
struct Done {
    level: usize,
    spacing_m: f64,
    dt: DtSpec,
    kernel: PairKernel,
    similarity: Similarity,
    /// The rescaling the run had (none where it is the identity: at the finest level).
    similar_to_m: Option<f64>,
    /// Kelvin added to every vent's temperature (the noise floor's copies).
    perturbed_k: f64,
    report: RunReport,
    thickness: Heightfield,
}

/// Runs the plan; `progress(k, n, label, f)` is called as run k of n starts (f = 0) and
/// as it goes (f: the fraction of its model time run, over its eruptions).
pub fn run_tradeoff(
    scene: &Scene,
    dir: &Path,
    plan: &TradeoffPlan,
    progress: &mut dyn FnMut(usize, usize, &str, f64),
) -> Result<Vec<TradeoffRow>> {
    plan.check()?;
    let dem = load_terrain(scene)?;
    let units0 = units(scene, &dem)?;
    // The folder only once the plan and the terrain hold: a refused trade-off leaves nothing.
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let base = units0.length_m;
    let scene = &scene.with_run_lengths_in_steps(&units0);
    let spacing_of = |level: usize| base * 2f64.powf(-(level as f64) / 3.0);
    let finest = spacing_of(plan.levels - 1);
    let total =
        plan.levels * plan.dts.len() * plan.kernels.len() * plan.similarities.len() + plan.noise;
    let mut done = Vec::with_capacity(total);
    // The caller has seen the DEM reader's warnings once; the runs keep quiet about them.
    let opts = CampaignOptions {
        run: crate::campaign::run::RunOptions {
            quiet_terrain: true,
            ..Default::default()
        },
        resume: plan.resume,
        interrupt: plan.interrupt.clone(),
    };
    // Finest first: the CSV lists the reference's level at the top.
    for level in (0..plan.levels).rev() {
        let spacing = spacing_of(level);
        for (dt, &kernel, &similarity) in plan.dts.iter().flat_map(|dt| {
            plan.kernels
                .iter()
                .flat_map(move |k| plan.similarities.iter().map(move |m| (dt, k, m)))
        }) {
            let similar_to_m = match similarity {
                Similarity::Physical if spacing != finest => Some(finest),
                _ => None,
            };
            // A scene with its own similar_to_spacing_m keeps it.
            let similar_to_m = scene.model.similar_to_spacing_m.or(similar_to_m);
            // At the finest level the physical rescaling is the identity: a run already made
            // with the same parameters is reused.
            if let Some(same) = done.iter().find(|d: &&Done| {
                d.level == level
                    && d.dt == *dt
                    && d.kernel == kernel
                    && d.similar_to_m == similar_to_m
            }) {
                let same = Done {
                    similarity,
                    ..same.clone()
                };
                done.push(same);
                continue;
            }
            let label = format!(
                "spacing {spacing:.3} m, dt {}, {} kernel, {} similarity",
                dt,
                kernel.name(),
                similarity.name()
            );
            let k = done.len();
            progress(k, total, &label, 0.0);
            let setting = Setting {
                spacing_m: spacing,
                dt: dt.clone(),
                kernel,
                similar_to_m,
            };
            let v = variant(scene, base, &setting, plan.max_model_time);
            // The exact kernel and the particle similarity keep the folder names of the runs
            // before kernels and similarities existed.
            let mut suffix = match kernel {
                PairKernel::Exact => String::new(),
                other => format!("_{}", other.name()),
            };
            if similarity != Similarity::Particle {
                suffix.push_str(&format!("_{}", similarity.name()));
            }
            let run_dir: PathBuf = dir
                .join("runs")
                .join(format!("level{level}_dt{dt}{suffix}"));
            let (report, thickness) =
                run_one(&v, &run_dir, &opts, &mut |f| progress(k, total, &label, f))?;
            done.push(Done {
                level,
                spacing_m: spacing,
                dt: dt.clone(),
                kernel,
                similarity,
                similar_to_m,
                perturbed_k: 0.0,
                report,
                thickness,
            });
        }
    }
    let fixed = |d: &DtSpec| match d {
        DtSpec::Fixed(v) => *v,
        DtSpec::Word(_) => f64::INFINITY,
    };
    let reference = done
        .iter()
        .filter(|d| {
            d.level == plan.levels - 1
                && d.kernel == plan.kernels[0]
                && d.similarity == plan.similarities[0]
        })
        .min_by(|a, b| fixed(&a.dt).total_cmp(&fixed(&b.dt)))
        .ok_or_else(|| Error::invalid("no reference run"))?;
    let mut noise = Vec::with_capacity(plan.noise);
    for k in 1..=plan.noise {
        let perturbed_k = k as f64 * NOISE_KELVIN;
        let at = done.len() + noise.len();
        let label = format!("the reference, {perturbed_k:e} K hotter (noise floor)");
        progress(at, total, &label, 0.0);
        let setting = Setting {
            spacing_m: reference.spacing_m,
            dt: reference.dt.clone(),
            kernel: reference.kernel,
            similar_to_m: reference.similar_to_m,
        };
        let v = hotter(
            &variant(scene, base, &setting, plan.max_model_time),
            perturbed_k,
        )?;
        let (report, thickness) = run_one(
            &v,
            &dir.join("runs").join(format!("noise{k}")),
            &opts,
            &mut |f| progress(at, total, &label, f),
        )?;
        noise.push(Done {
            level: reference.level,
            spacing_m: reference.spacing_m,
            dt: reference.dt.clone(),
            kernel: reference.kernel,
            similarity: reference.similarity,
            similar_to_m: reference.similar_to_m,
            perturbed_k,
            report,
            thickness,
        });
    }
    let threshold = 0.01 * base;
    let footprint = ScoreOptions {
        sim_threshold: threshold,
        real_threshold: threshold,
    };
    let wall = |d: &Done| -> f64 { d.report.eruptions.iter().map(|e| e.wall_s + e.fit_s).sum() };
    // The largest of a length over the eruptions.
    let longest = |d: &Done, of: fn(&EruptionReport) -> f64| -> f64 {
        d.report.eruptions.iter().map(of).fold(0.0, f64::max)
    };
    let runout = |d: &Done| longest(d, |e| e.runout_m);
    let flow_length = |d: &Done| longest(d, |e| e.flow_length_m);
    let volume = |d: &Done| -> f64 {
        d.report
            .eruptions
            .iter()
            .map(|e| e.deposited_volume_m3)
            .sum()
    };
    let (ref_wall, ref_runout, ref_volume, ref_flow) = (
        wall(reference),
        runout(reference),
        volume(reference),
        flow_length(reference),
    );
    let rows = done
        .iter()
        .chain(&noise)
        .map(|d| {
            // Both rasters are on the DEM's grid: the cells line up.
            let (s, cells) = score_cells(&d.thickness, &reference.thickness, &footprint)?;
            let either = s.true_positive + s.false_positive + s.false_negative;
            let zero_nan = |v: f32| if v.is_nan() { 0.0 } else { v as f64 };
            let sq: f64 = cells
                .iter()
                .zip(
                    d.thickness
                        .values()
                        .iter()
                        .zip(reference.thickness.values()),
                )
                .filter(|(c, _)| {
                    matches!(
                        c,
                        Agreement::Both | Agreement::SimOnly | Agreement::RealOnly
                    )
                })
                .map(|(_, (a, b))| (zero_nan(*a) - zero_nan(*b)).powi(2))
                .sum();
            Ok(TradeoffRow {
                level: d.level,
                spacing_m: d.spacing_m,
                dt: d.dt.to_string(),
                kernel: d.kernel,
                similarity: d.similarity,
                particles: d.report.eruptions.iter().map(|e| e.particles_emitted).sum(),
                steps: d.report.eruptions.iter().map(|e| e.steps).sum(),
                wall_s: wall(d),
                speedup: ref_wall / wall(d).max(1e-9),
                footprint_jaccard: if either > 0 { s.jaccard } else { 1.0 },
                runout_m: runout(d),
                runout_error: (runout(d) - ref_runout).abs() / ref_runout.max(1e-12),
                thickness_rmse_m: if either > 0 {
                    (sq / either as f64).sqrt()
                } else {
                    0.0
                },
                volume_m3: volume(d),
                volume_error: (volume(d) - ref_volume).abs() / ref_volume.max(1e-12),
                flow_length_m: flow_length(d),
                flow_length_error: (flow_length(d) - ref_flow).abs() / ref_flow.max(1e-12),
                perturbed_k: d.perturbed_k,
                lava_lost: LavaLost::of_run(&d.report.eruptions),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(rows)
}

/// One run of the plan in `run_dir`: its report and its thickness raster. With
/// `opts.resume`, from the run's checkpoint where it has one. `progress(f)`: the fraction
/// of its model time run, over its eruptions.
fn run_one(
    scene: &Scene,
    run_dir: &Path,
    opts: &CampaignOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<(RunReport, Heightfield)> {
    std::fs::create_dir_all(run_dir).map_err(|e| Error::io(run_dir, e))?;
    let opts = CampaignOptions {
        resume: CampaignOptions::resume_in(opts.resume, run_dir),
        ..opts.clone()
    };
    let eruptions = scene.eruption.len().max(1) as f64;
    let report = run_campaign(scene, run_dir, &opts, &mut |e, f| {
        progress((e as f64 + f.clamp(0.0, 1.0)) / eruptions)
    })?;
    let thickness = dem::read_dem(&run_dir.join("thickness.tif"), &Default::default())?.dem;
    Ok((report, thickness))
}

/// The Jaccards of the reference's perturbed copies against it (the noise floor): the
/// lowest and the highest, None without copies.
pub fn noise_floor(rows: &[TradeoffRow]) -> Option<(f64, f64)> {
    rows.iter()
        .filter(|r| r.perturbed_k > 0.0)
        .map(|r| r.footprint_jaccard)
        .fold(None, |acc, j| match acc {
            None => Some((j, j)),
            Some((lo, hi)) => Some((lo.min(j), hi.max(j))),
        })
}

/// The CSV of `rows` (a header line, then one line per setting).
pub fn to_csv(rows: &[TradeoffRow]) -> String {
    let mut s = String::from(
        "level,spacing_m,dt,kernel,similarity,particles,steps,wall_s,speedup,footprint_jaccard,runout_m,runout_error,thickness_rmse_m,volume_m3,volume_error,flow_length_m,flow_length_error,perturbed_k,particles_lost\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{:.4},{},{},{},{},{},{:.3},{:.2},{:.4},{:.3},{:.4},{:.4},{:.3},{:.5},{:.3},{:.4},{},{}\n",
            r.level,
            r.spacing_m,
            r.dt,
            r.kernel.name(),
            r.similarity.name(),
            r.particles,
            r.steps,
            r.wall_s,
            r.speedup,
            r.footprint_jaccard,
            r.runout_m,
            r.runout_error,
            r.thickness_rmse_m,
            r.volume_m3,
            r.volume_error,
            r.flow_length_m,
            r.flow_length_error,
            if r.perturbed_k == 0.0 {
                "0".to_string()
            } else {
                format!("{:e}", r.perturbed_k)
            },
            r.lava_lost.particles
        ));
    }
    s
}

/// The plot: wall time (log) against footprint Jaccard, one colour per dt setting and
/// kernel, each point labelled with its particle count; the noise floor's runs in grey.
pub fn plot(rows: &[TradeoffRow], title: &str) -> image::RgbImage {
    use crate::render::plot::{Axes, Series, scatter_log_x};
    const COLOURS: [[u8; 3]; 5] = [
        [215, 48, 39],
        [69, 117, 180],
        [26, 152, 80],
        [152, 78, 163],
        [255, 127, 0],
    ];
    const NOISE_GREY: [u8; 3] = [120, 120, 120];
    // One colour per dt and kernel; the physical similarity in rings of the same colour.
    let colour_name = |r: &TradeoffRow| match r.kernel {
        PairKernel::Exact => format!("DT {}", r.dt),
        k => format!("DT {} {}", r.dt, k.name().to_uppercase()),
    };
    let name = |r: &TradeoffRow| match r.similarity {
        _ if r.perturbed_k > 0.0 => "NOISE FLOOR".to_string(),
        Similarity::Particle => colour_name(r),
        m => format!("{} {}", colour_name(r), m.name().to_uppercase()),
    };
    let mut colours: Vec<String> = Vec::new();
    let mut series: Vec<Series> = Vec::new();
    for r in rows {
        let point = (r.wall_s, r.footprint_jaccard, format!("{}", r.particles));
        if let Some(s) = series.iter_mut().find(|s| s.name == name(r)) {
            s.points.push(point);
            continue;
        }
        let c = colour_name(r);
        let colour = if r.perturbed_k > 0.0 {
            NOISE_GREY
        } else {
            let k = colours.iter().position(|x| *x == c).unwrap_or_else(|| {
                colours.push(c);
                colours.len() - 1
            });
            COLOURS[k % COLOURS.len()]
        };
        series.push(Series {
            name: name(r),
            colour,
            hollow: r.similarity != Similarity::Particle,
            points: vec![point],
        });
    }
    scatter_log_x(
        &series,
        &Axes {
            title: title.to_string(),
            x_label: "WALL TIME S (LOG)".into(),
            y_label: "FOOTPRINT JACCARD VS FINEST".into(),
            y_range: (0.0, 1.0),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_variant_keeps_the_physical_eruption() {
        let text = "[terrain]\nsynthetic = \"plane\"\nsize = 40\n[[eruption]]\nvent_cell = [20, 20]\nparticles_per_burst = 25\nburst_interval_steps = 250\nsteps = 8000\nemission_steps = 4000\n";
        let s = Scene::from_toml(text, Path::new(".")).expect("scene");
        let setting = Setting {
            spacing_m: 0.5,
            dt: DtSpec::Fixed(0.25),
            kernel: PairKernel::Fast,
            similar_to_m: None,
        };
        let half = variant(&s, 1.0, &setting, Some(5000.0));
        let e = &half.eruption[0];
        // Half the spacing: 8 x the particles per burst, time unit sqrt(1/2) as long.
        assert_eq!(e.particles_per_burst, Some(200));
        let t = 2f64.sqrt();
        assert!((e.burst_interval_steps.expect("interval") - 250.0 * t).abs() < 1e-9);
        assert!(
            (e.steps.expect("steps") - 5000.0 * t).abs() < 1e-9,
            "capped, then rescaled"
        );
        assert!((e.emission_steps.expect("emission") - 4000.0 * t).abs() < 1e-9);
        assert_eq!(half.model.spacing_m, Some(0.5));
        assert_eq!(
            e.vent_radius_m,
            Some(2.0 * 2f64.sqrt()),
            "the vent of the scene's own spacing, in metres"
        );
        assert_eq!(half.time.dt, DtSpec::Fixed(0.25));
        assert_eq!(half.pair_kernel().expect("kernel"), PairKernel::Fast);
        // A length in seconds: in steps of the scene's own spacing first, then the same
        // rescaling and cap.
        let u1 = crate::campaign::units::Units::new(1.0, 0.005, 0.77);
        let in_s = Scene::from_toml(
            &text.replace(
                "steps = 8000\n",
                &format!("run_s = {}\n", 8000.0 * u1.time_s),
            ),
            Path::new("."),
        )
        .expect("scene in seconds")
        .with_run_lengths_in_steps(&u1);
        assert_eq!(in_s.eruption[0].run_s, None);
        let e_s = variant(&in_s, 1.0, &setting, Some(5000.0)).eruption[0].clone();
        assert!((e_s.steps.expect("steps") - 5000.0 * t).abs() < 1e-9);
        assert_eq!(e_s.emission_steps, e.emission_steps);
        // Same volume per second: particles x L^3 per (interval x time unit).
        let units = |l: f64| crate::campaign::units::Units::new(l, 0.005, 0.77);
        let rate = |n: f64, k: f64, l: f64| n * units(l).particle_volume_m3 / (k * units(l).time_s);
        let r0 = rate(25.0, 250.0, 1.0);
        let r1 = rate(200.0, 250.0 * t, 0.5);
        assert!((r0 - r1).abs() / r0 < 1e-12);
        assert!(half.output.views.is_empty());
        assert_eq!(
            half.model_params().expect("params"),
            s.model_params().expect("p")
        );
        // Rescaled to a finer spacing's physical values: the rescaling of units.rs.
        let coarse = Setting {
            spacing_m: 2.0,
            similar_to_m: Some(0.5),
            ..setting
        };
        let v = variant(&s, 1.0, &coarse, None);
        let want = crate::campaign::units::physically_similar(
            &Scene {
                model: crate::campaign::scene::ModelSpec {
                    spacing_m: Some(2.0),
                    ..s.model.clone()
                },
                ..s.clone()
            }
            .model_params()
            .expect("p"),
            0.5,
            2.0,
        );
        assert_eq!(v.model_params().expect("params"), want);
        assert!(v.source.contains("similar to Some(0.5) m"));
    }

    #[test]
    fn similarity_names_parse_and_bad_ones_are_refused() {
        for m in [Similarity::Particle, Similarity::Physical] {
            assert_eq!(m.name().parse::<Similarity>(), Ok(m));
        }
        let err = "froude".parse::<Similarity>().expect_err("unknown");
        assert!(err.contains("use particle or physical"));
    }
}
