//! Running one eruption of a scene and reporting it.
//!
//! Reads: a [`Scene`] and the DEM the eruption runs on. Returns: the finished simulation
//! and its [`EruptionReport`]; writes nothing (the campaign driver does). An eruption runs
//! until its model time `steps` is spent, or earlier once emission has ended and every
//! particle is solid.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::campaign::checkpoint::InProgress;
use crate::campaign::report::TIMELINE_SAMPLES;
pub use crate::campaign::report::{CampaignSummary, EruptionReport, RunReport, TimelineSample};
use crate::campaign::scene::{EruptionSpec, RateSpec, Scene, Split};
use crate::campaign::units::Units;
use crate::dem;
use crate::error::{Error, Result};
use crate::particles::ground::GroundModel;
use crate::particles::{Emitter, Phase, Schedule, Simulation, TimeStep, VentShape};
use crate::terrain::{Heightfield, synthetic};

/// Options of a run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Cap every eruption at this much model time (the `--quick` flag).
    pub max_model_time: Option<f64>,
    /// Do not log what the DEM reader had to assume (a caller that runs one scene many
    /// times, like `calibrate` and `tradeoff`, logs it once itself).
    pub quiet_terrain: bool,
}

/// Loads the scene's terrain and logs what the reader had to assume.
pub fn load_terrain(scene: &Scene) -> Result<Heightfield> {
    load_terrain_logged(scene, true)
}

/// Loads the scene's terrain; `log_warnings` false keeps the reader's warnings quiet.
pub fn load_terrain_logged(scene: &Scene, log_warnings: bool) -> Result<Heightfield> {
    let t = &scene.terrain;
    if let Some(rel) = &t.dem {
        let path = scene.base_dir.join(rel);
        let loaded = dem::read_dem(&path, &t.read_options())?;
        crate::campaign::scene::check_metres(&path, &loaded.dem)?;
        if log_warnings {
            for w in &loaded.warnings {
                tracing::warn!("{}: {}", path.display(), w.with_scene_keys());
            }
        }
        return Ok(loaded.dem);
    }
    let kind = t.synthetic.as_deref().unwrap_or_default();
    let size = t.size.unwrap_or(200);
    let cell = t.cell.unwrap_or(1.0);
    match kind {
        "paper-cone" => synthetic::PaperCone::over(size, cell).build(),
        "plane" => synthetic::plane(size, cell, t.elevation.unwrap_or(0.0)),
        "incline" => synthetic::incline(size, cell, t.slope.unwrap_or(25.0)),
        other => Err(Error::invalid(format!(
            "[terrain] synthetic = \"{other}\" is not known; use paper-cone, plane or incline"
        ))),
    }
}

/// The unit system of a scene on its terrain.
pub fn units(scene: &Scene, dem: &Heightfield) -> Result<Units> {
    units_at(
        scene,
        scene.model.spacing_m.unwrap_or(dem.transform.cell_width),
    )
}

/// The unit system of a scene at a particle spacing of `length_m` metres.
pub fn units_at(scene: &Scene, length_m: f64) -> Result<Units> {
    let p = scene.model_params()?;
    if !(length_m.is_finite() && length_m > 0.0) {
        return Err(Error::invalid(format!(
            "[model] spacing_m must be positive, got {length_m}"
        )));
    }
    Ok(Units::new(length_m, p.g, crate::campaign::units::PACKING).compressed(scene.compression()?))
}

/// The emitter of an eruption, in model coordinates; checks that vents are on data.
pub fn emitter(
    e: &EruptionSpec,
    ground: &GroundModel,
    units: &Units,
    t_max: f64,
    index: usize,
) -> Result<Emitter> {
    let dem = ground.dem();
    let model_xy = |p: [f64; 2]| {
        let (x, y) = ground.from_map(p[0], p[1]);
        [x, y]
    };
    let cell_xy = |c: [f64; 2]| {
        let (x, y) = dem.transform.cell_center(c[0], c[1]);
        model_xy([x, y])
    };
    let shape = if let Some(v) = e.vent {
        VentShape::Points(vec![model_xy(v)])
    } else if let Some(c) = e.vent_cell {
        VentShape::Points(vec![cell_xy(c)])
    } else if let Some(vs) = &e.vents {
        VentShape::Points(vs.iter().map(|&v| model_xy(v)).collect())
    } else if let Some([a, b]) = e.fissure {
        VentShape::Fissure(model_xy(a), model_xy(b))
    } else {
        return Err(Error::invalid(format!("eruption {}: no vent", index + 1)));
    };
    let check: Vec<[f64; 2]> = match &shape {
        VentShape::Points(p) => p.clone(),
        VentShape::Fissure(a, b) => vec![*a, *b],
    };
    for v in check {
        if ground.surface(v[0], v[1]).is_none() {
            let (mx, my) = ground.to_map(v[0], v[1]);
            return Err(Error::invalid(format!(
                "eruption {}: the vent at map ({mx:.2}, {my:.2}) is outside the DEM or on nodata",
                index + 1
            )));
        }
    }
    let vents = match &shape {
        VentShape::Points(p) => p.len() as f64,
        VentShape::Fissure(..) => 1.0,
    };
    let schedule = schedule(e, units, vents, index)?;
    let run = e.run_length(units);
    let until = e.emission_steps.unwrap_or(run).min(run);
    let emitter = Emitter::new(shape, schedule, e.temperature.unwrap_or(t_max), until, 0);
    let Some(radius_m) = e.vent_radius_m else {
        return Ok(emitter);
    };
    let r = radius_m / units.length_m;
    if r > MAX_VENT_RADIUS {
        return Err(Error::invalid(format!(
            "eruption {}: vent_radius_m = {radius_m} is {r:.0} particle spacings of {} m; at \
             most {MAX_VENT_RADIUS} (a vent of more nodes is a lava lake: give several vents \
             or a coarser spacing_m)",
            index + 1,
            units.length_m
        )));
    }
    Ok(emitter.with_radius(r))
}

/// The largest point vent radius, in particle spacings (about 31,000 lattice nodes).
pub const MAX_VENT_RADIUS: f64 = 100.0;

/// Bytes one particle costs while it flows: its arrays (about 100 B) and the per-step
/// gather buffers (about 130 B).
pub const BYTES_PER_PARTICLE: u64 = 256;

/// The emission schedule of an eruption in model units (`vents`: how many point vents; a
/// fissure counts as one). Rates in m^3/s apply to each vent unless `split = "total"`.
pub fn schedule(e: &EruptionSpec, units: &Units, vents: f64, index: usize) -> Result<Schedule> {
    let per_vent = |rate: f64| match e.split {
        Split::Each => units.particle_rate(rate) * vents,
        Split::Total => units.particle_rate(rate),
    };
    if let (Some(n), Some(k)) = (e.particles_per_burst, e.burst_interval_steps) {
        return Ok(Schedule::Bursts {
            per_burst: n,
            interval: k,
        });
    }
    match (&e.rate_m3_s, e.volume_m3, e.duration_s) {
        (Some(RateSpec::One(r)), _, _) => Ok(Schedule::Rate(per_vent(*r))),
        (Some(RateSpec::Schedule(rates)), _, _) => Ok(Schedule::Rates {
            rates: rates.iter().map(|&r| per_vent(r)).collect(),
            interval: units.model_time(e.rate_interval_s.unwrap_or(1.0)),
        }),
        (None, Some(v), Some(d)) => Ok(Schedule::Rates {
            // A total volume: divided among the vents whatever `split` says.
            rates: vec![units.particle_rate(v / d)],
            interval: units.model_time(d),
        }),
        _ => Err(Error::invalid(format!(
            "eruption {}: no emission schedule",
            index + 1
        ))),
    }
}

/// The most particles an eruption's schedule can emit.
pub fn max_particles(e: &EruptionSpec, units: &Units) -> f64 {
    let run = e.run_length(units);
    let emit = e.emission_steps.unwrap_or(run).min(run);
    let vents = e.vents.as_ref().map_or(1, Vec::len) as f64;
    match schedule(e, units, vents, 0) {
        Ok(Schedule::Bursts {
            per_burst,
            interval,
        }) => per_burst as f64 * (emit / interval).ceil(),
        Ok(Schedule::Rate(r)) => r * emit,
        Ok(Schedule::Rates { rates, interval }) => {
            let full = (emit / interval).floor() as usize;
            rates.iter().take(full).sum::<f64>() * interval
                + rates
                    .get(full)
                    .map_or(0.0, |r| r * (emit - full as f64 * interval))
        }
        Err(_) => 0.0,
    }
}

/// Everything that can be checked before any work starts: a DEM of at least 2 x 2 nodes,
/// a particle spacing that suits it, every eruption's vent on data, a fixed dt's steps, and
/// enough memory for the largest eruption; `max_model_time` caps the eruptions as
/// [`RunOptions::max_model_time`] does.
pub fn preflight(scene: &Scene, dem: &Heightfield, max_model_time: Option<f64>) -> Result<()> {
    if dem.cols() < 2 || dem.rows() < 2 {
        return Err(Error::invalid(format!(
            "the DEM is {} x {} nodes; lava needs at least 2 x 2 to flow on",
            dem.cols(),
            dem.rows()
        )));
    }
    let params = scene.model_params()?;
    let units = units(scene, dem)?;
    check_spacing(units.length_m, dem)?;
    let ground = GroundModel::new(dem.clone(), units.length_m, params.ground.spacing)
        .reading(scene.ground_heights()?);
    let dem_bytes = crate::dem::dem_bytes((dem.rows() * dem.cols()) as u64);
    let time_step = scene.time_step()?;
    for (k, e) in scene.eruption.iter().enumerate() {
        emitter(e, &ground, &units, params.t_max, k)?;
        if let TimeStep::Fixed(dt) = time_step {
            let run = max_model_time.map_or(e.run_length(&units), |m| m.min(e.run_length(&units)));
            let steps = run / dt;
            if steps > MAX_FIXED_STEPS {
                return Err(Error::invalid(format!(
                    "eruption {}: [time] dt = {} would take {steps:.3e} steps for its {} model \
                     units, more than {MAX_FIXED_STEPS:.0e} (the paper's whole run is 2e6 at dt = \
                     0.5); use dt = \"auto\" or 0.5",
                    k + 1,
                    number(dt),
                    number(run)
                )));
            }
        }
        let n = max_particles(e, &units);
        let need = n * BYTES_PER_PARTICLE as f64 + dem_bytes as f64;
        if let Some((need, avail)) = crate::dem::memory_short(need) {
            return Err(Error::invalid(format!(
                "eruption {}: its schedule emits up to {n:.0} particles and needs about {need:.1} GiB, the machine has {avail:.1} GiB available; lower particles_per_burst or steps, raise burst_interval_steps, or raise [model] spacing_m",
                k + 1
            )));
        }
    }
    Ok(())
}

/// The most steps a fixed `[time] dt` may take for one eruption: 500 times the paper's whole
/// run (about 2e6 steps), weeks of computing for the smallest scene.
const MAX_FIXED_STEPS: f64 = 1e9;

/// The particle spacing (m) must suit the DEM: at least a ten-thousandth of a cell (finer,
/// and the particles' volumes go to nothing: 1e-300 m ran and deposited 0 m^3) and at most
/// a quarter of the DEM's width and height (coarser, and no flow fits on it: a particle
/// larger than the DEM ended in a NaN elevation).
fn check_spacing(spacing_m: f64, dem: &Heightfield) -> Result<()> {
    let t = &dem.transform;
    let cell = t.cell_width.min(t.cell_height);
    let across = (dem.cols() as f64 * t.cell_width).min(dem.rows() as f64 * t.cell_height);
    if spacing_m < 1e-4 * cell {
        return Err(Error::invalid(format!(
            "[model] spacing_m = {} m is under a ten-thousandth of the DEM's {cell} m cells; \
             give a spacing near the cell size (the default is the cell size)",
            number(spacing_m)
        )));
    }
    if spacing_m > across / 4.0 {
        return Err(Error::invalid(format!(
            "[model] spacing_m = {} m: the DEM is {across} m across, not 4 particles; give a \
             spacing near the cell size ({cell} m, the default) or a larger DEM",
            number(spacing_m)
        )));
    }
    Ok(())
}

/// A number for a message: as written in a scene where it is of everyday size, else in
/// exponent form (1e-300, not three hundred zeros).
pub(crate) fn number(x: f64) -> String {
    if x == 0.0 || (1e-4..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Eruption `index` of the scene on `dem`, before its first step: the simulation and its
/// emitter.
pub fn new_eruption(
    scene: &Scene,
    index: usize,
    dem: &Heightfield,
) -> Result<(Simulation, Emitter)> {
    let e = &scene.eruption[index];
    let params = scene.model_params()?;
    let units = units(scene, dem)?;
    let ground = GroundModel::new(dem.clone(), units.length_m, params.ground.spacing)
        .reading(scene.ground_heights()?);
    let emitter = emitter(e, &ground, &units, params.t_max, index)?;
    let mut sim = Simulation::new(params, scene.solid_params()?, ground, scene.time_step()?);
    sim.kernel = scene.pair_kernel()?;
    Ok((sim, emitter))
}

/// The eruption a checkpoint of `scene` stopped in, as it was (what `--resume` continues);
/// `max_model_time`: the cap on every eruption the run had (`--quick`), None for none.
pub fn restore_eruption(
    scene: &Scene,
    max_model_time: Option<f64>,
    ckpt: crate::campaign::checkpoint::Checkpoint,
    path: &Path,
) -> Result<(Simulation, Emitter)> {
    ckpt.check_scene(scene, max_model_time, path, "save one with this scene")?;
    let Some(state) = ckpt.in_progress else {
        return Err(Error::format(
            path,
            "this checkpoint was saved between eruptions, not during one; use one saved mid-eruption (`[output] checkpoint_every`, or an interrupted run)",
        ));
    };
    let (mut sim, _) = new_eruption(scene, ckpt.eruption, &ckpt.dem)?;
    sim.restore(state.sim);
    Ok((sim, state.emitter))
}

/// A hook called after every step, except the last, with the simulation, its emitter, the
/// wall time spent so far and the timeline so far (the campaign saves checkpoints, frames
/// and particle files).
pub type StepHook<'a> = dyn FnMut(&Simulation, &Emitter, f64, &[TimelineSample]) -> Result<()> + 'a;

/// One eruption on `dem`, from the start or from a saved state: returns the finished
/// simulation, its emitter and its report (deposit fields still zero).
pub fn run_eruption(
    scene: &Scene,
    index: usize,
    dem: &Heightfield,
    opts: &RunOptions,
    resume: Option<InProgress>,
    progress: &mut dyn FnMut(f64),
    on_step: &mut StepHook<'_>,
) -> Result<(Simulation, Emitter, EruptionReport)> {
    let start = Instant::now();
    let e = &scene.eruption[index];
    let units = units(scene, dem)?;
    if let TimeStep::Fixed(dt) = scene.time_step()?
        && dt > crate::particles::stepper::STABLE_DT
        && resume.is_none()
    {
        tracing::warn!(
            "dt = {dt} exceeds the stable bound {} (MODEL.md section 5): the run stays bounded (speeds are clamped) but is not accurate; use dt = \"auto\"",
            crate::particles::stepper::STABLE_DT
        );
    }
    let (mut sim, mut emitter) = new_eruption(scene, index, dem)?;
    let mut wall_before = 0.0;
    let mut timeline = Vec::with_capacity(TIMELINE_SAMPLES + 1);
    if let Some(state) = resume {
        sim.restore(state.sim);
        emitter = state.emitter;
        wall_before = state.wall_s;
        timeline = state.timeline;
    }
    let run = e.run_length(&units);
    let t_end = opts.max_model_time.map_or(run, |m| run.min(m));
    let sample_every = t_end / TIMELINE_SAMPLES as f64;
    // Where the eruption starts (0, or where a resumed one stands): the first progress
    // line, and the start of the first estimate of the time left.
    progress(sim.time / t_end);
    while sim.time < t_end {
        let dt = sim.next_dt();
        emitter.emit(&mut sim, dt);
        sim.step();
        if sim.counters.steps.is_multiple_of(256) {
            progress(sim.time / t_end);
        }
        if sim.time >= (timeline.len() + 1) as f64 * sample_every && sim.time < t_end {
            let wall = wall_before + start.elapsed().as_secs_f64();
            timeline.push(TimelineSample::of(&sim, wall));
        }
        if emitter.finished(sim.time)
            && !sim.is_empty()
            && sim.particles().phase.iter().all(|&p| p == Phase::Solid)
        {
            break;
        }
        if sim.time < t_end {
            let wall = wall_before + start.elapsed().as_secs_f64();
            on_step(&sim, &emitter, wall, &timeline)?;
        }
    }
    progress(1.0);
    let wall = wall_before + start.elapsed().as_secs_f64();
    timeline.push(TimelineSample::of(&sim, wall));
    let mut report = EruptionReport::of(&sim, &emitter, &units, wall);
    report.timeline = timeline;
    Ok((sim, emitter, report))
}

/// The vent's sites in map coordinates (metres), for measuring distances from the vent:
/// each point vent, or points along a fissure at most `step_m` apart (both ends included).
pub(crate) fn vent_sites_map(
    emitter: &Emitter,
    ground: &GroundModel,
    step_m: f64,
) -> Vec<[f64; 2]> {
    let map = |p: [f64; 2]| {
        let (x, y) = ground.to_map(p[0], p[1]);
        [x, y]
    };
    match &emitter.shape {
        VentShape::Points(v) => v.iter().map(|&p| map(p)).collect(),
        VentShape::Fissure(a, b) => {
            let (a, b) = (map(*a), map(*b));
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let n = ((len / step_m.max(1e-9)).ceil() as usize).clamp(1, 100_000);
            (0..=n)
                .map(|k| {
                    let f = k as f64 / n as f64;
                    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
                })
                .collect()
        }
    }
}

/// What a run of `eruptions` eruptions into `dir` writes at `path`, if it writes there: the
/// files of [`crate::campaign::run_campaign`] (and `campaign::outputs`) at the folder's top,
/// and everything under `eruption_1/` to `eruption_N/`, `maps/`, `frames/` and `particles/`.
fn written_by_a_run(dir: &Path, path: &Path, eruptions: usize) -> Option<String> {
    const TOP: [&str; 7] = [
        "report.json",
        "checkpoint.bin",
        "dem_final.tif",
        "thickness.tif",
        "deposits.png",
        "particles_final.ply",
        "terrain_final.ply",
    ];
    let (dir, path) = (
        std::fs::canonicalize(dir).ok()?,
        std::fs::canonicalize(path).ok()?,
    );
    let rel = path.strip_prefix(&dir).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let nested = rel.components().count() > 1;
    let written = if nested {
        let eruption = first
            .strip_prefix("eruption_")
            .and_then(|k| k.parse::<usize>().ok());
        eruption.is_some_and(|k| (1..=eruptions).contains(&k))
            || ["maps", "frames", "particles"].contains(&first.as_str())
    } else {
        TOP.contains(&first.as_str()) || first.starts_with("animation_")
    };
    written.then(|| rel.display().to_string())
}

/// The output folder: `--out`, else the scene's `[output] dir` (relative to the scene),
/// else `out/`; an existing file there is an error, and so is a `resume` of a folder
/// without a checkpoint. Not created here: [`crate::campaign::run_campaign`] creates it once
/// the scene has passed its checks, so a refused scene leaves nothing behind.
pub fn output_dir(scene: &Scene, out: Option<&Path>, resume: bool) -> Result<PathBuf> {
    let dir = match (out, &scene.output.dir) {
        (Some(o), _) => o.to_path_buf(),
        (None, Some(d)) => scene.base_dir.join(d),
        (None, None) => PathBuf::from("out"),
    };
    if dir.exists() && !dir.is_dir() {
        return Err(Error::format(
            &dir,
            "the output folder is a file; choose another --out",
        ));
    }
    if let Some(dem) = &scene.terrain.dem {
        let input = scene.base_dir.join(dem);
        if let Some(written) = written_by_a_run(&dir, &input, scene.eruption.len()) {
            return Err(Error::format(
                &dir,
                format!(
                    "the run would write over its own terrain, {}, with its {written}; copy the DEM out of the folder or choose another --out",
                    input.display()
                ),
            ));
        }
    }
    if resume && !dir.join("checkpoint.bin").is_file() {
        return Err(Error::format(
            &dir,
            "nothing to resume: no checkpoint.bin here (a run saves one after every eruption, every [output] checkpoint_every steps and on Ctrl-C); run without --resume to start, or give the --out of the run to resume",
        ));
    }
    Ok(dir)
}
