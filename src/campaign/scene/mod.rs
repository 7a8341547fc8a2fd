//! The scene file (TOML): terrain, model, time step, eruptions, output.
//!
//! ```toml
//! [terrain]
//! dem = "../terrains/paper_cone.tif"      # relative to the scene file; or
//! # synthetic = "paper-cone" | "plane" | "incline", with size, cell, slope, elevation
//! # (the paper-cone scaled to the grid of size x cell metres: 200 nodes of 1 m by default)
//! # For a file without georeferencing or vertical scale (a heightmap PNG, a plain TIFF):
//! # cell_size = 90.0 (or [w, h]), origin = [x, y] (lower-left corner), epsg = 32610,
//! # z_scale = 0.0577, z_offset = -7.8 (PNG: metres = grey level x z_scale + z_offset)
//! [model]
//! preset = "paper"                        # or "paper-fig6", "basalt"
//! spacing_m = 1.0                         # particle spacing c in metres (default: DEM cell)
//! R = 1.5                                 # any parameter by the paper's symbol
//! # ground_heights = "window-means"       # a DEM finer than the ground lattice through its
//!                                         #   window means (default "points": its heights)
//! [model.ground]
//! k_hg = 1e-6
//! [time]
//! dt = "auto"                             # or a number (model time units)
//! compression = 1                         # emit physical schedules K times faster and
//!                                         # cool K times faster (campaign::units)
//! [[eruption]]
//! vent = [100.0, 100.0]                   # map coordinates; or vent_cell = [col, row],
//!                                         # vents = [[x, y], ...], fissure = [[x, y], [x, y]]
//! particles_per_burst = 25               # the paper's schedule; or, in physical units:
//! burst_interval_steps = 250              #   rate_m3_s = 5.0 (per vent; split = "total"
//!                                         #   divides it among vents), or a schedule
//!                                         #   rate_m3_s = [5.0, 12.0, 3.0] with
//!                                         #   rate_interval_s = 3600, or
//!                                         #   volume_m3 = 1e5 with duration_s = 7200
//! steps = 1006000                         # model time units (the paper's steps at dt = 1);
//!                                         #   or run_s = 7200 (seconds, as duration_s)
//! temperature = 1000
//! # vent_radius_m = 3.0                   # a point vent's radius (default: 2 sqrt 2 spacings)
//! [output]
//! dir = "out/paper"
//! # terrain_mesh = false                  # no DIR/terrain_final.ply (the final DEM as a
//!                                         #   mesh: 38 bytes a node)
//! # terrain_mesh_max_side = 4096          # a larger DEM's mesh through its window means
//!                                         #   (the DEM's side: full resolution)
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::campaign::units::Units;
use crate::error::{Error, Result};
use crate::particles::ground::GroundHeights;
use crate::particles::{ModelParams, PairKernel, SolidParams, TimeStep};

mod draft;
mod metres;
mod output;
mod terrain;
mod vent_search;

pub use draft::{DEFAULT_PARTICLES, Draft, DraftOptions, VentChoice, default_volume_m3, draft};
pub use metres::check_metres;
pub use output::{DEFAULT_MESH_MAX_SIDE, OutputSpec};
pub use terrain::{CellSizeSpec, TerrainSpec};
pub use vent_search::{OTHER_SUMMITS, OtherSummit};

/// The hottest vent a scene may have, in multiples of the model's t_max
/// ([`Scene::check_vent_temperatures`]).
pub const MAX_TEMPERATURE_OF_T_MAX: f64 = 10.0;

/// A parsed scene.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub terrain: TerrainSpec,
    #[serde(default)]
    pub model: ModelSpec,
    #[serde(default)]
    pub solid: SolidParams,
    #[serde(default)]
    pub time: TimeSpec,
    #[serde(default)]
    pub eruption: Vec<EruptionSpec>,
    #[serde(default)]
    pub output: OutputSpec,
    /// The deposit fit (`[fit]`: smoothness, margin, max_rounds).
    #[serde(default)]
    pub fit: crate::deposit::FitOptions,
    /// The folder the scene file is in (paths are relative to it).
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The scene file's text (its digest ties checkpoints to it).
    #[serde(skip)]
    pub source: String,
}

#[derive(Debug, Clone, Deserialize)]
pub struct ModelSpec {
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Particle spacing c in metres; default the DEM's cell width.
    pub spacing_m: Option<f64>,
    /// Lava pair kernel: "exact" (default) or "fast" ([`crate::particles::PairKernel`]).
    pub kernel: Option<String>,
    /// How the ground reads a DEM finer than its lattice: "points" (default: the DEM's
    /// bilinear heights) or "window-means" ([`crate::particles::ground::GroundHeights`]).
    pub ground_heights: Option<String>,
    /// The spacing (m) the parameters are meant for: at another `spacing_m` the cohesion,
    /// viscosity and heat exchange are rescaled to give the lava the same physical yield
    /// stress, viscosity and heat loss ([`crate::campaign::units::physically_similar`]).
    /// Default none: the parameters are per particle at any spacing, as in the paper.
    pub similar_to_spacing_m: Option<f64>,
    /// Overrides by the paper's symbols (and a `[model.ground]` table).
    #[serde(flatten)]
    pub overrides: toml::Table,
}

fn default_preset() -> String {
    "paper".to_string()
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec {
            preset: default_preset(),
            spacing_m: None,
            kernel: None,
            ground_heights: None,
            similar_to_spacing_m: None,
            overrides: toml::Table::new(),
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    #[serde(default)]
    pub dt: DtSpec,
    /// Time compression K: physical schedules run K times faster, cooling K times faster
    /// (`campaign::units`). Default 1.
    pub compression: Option<f64>,
}

/// `dt = "auto"` or a number.
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(untagged)]
pub enum DtSpec {
    Fixed(f64),
    Word(String),
}

/// As a scene or the command line writes it: `auto` or the number.
impl std::fmt::Display for DtSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DtSpec::Fixed(v) => write!(f, "{v}"),
            DtSpec::Word(w) => f.write_str(w),
        }
    }
}

impl Default for DtSpec {
    fn default() -> Self {
        DtSpec::Word("auto".to_string())
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EruptionSpec {
    pub vent: Option<[f64; 2]>,
    pub vent_cell: Option<[f64; 2]>,
    pub vents: Option<Vec<[f64; 2]>>,
    pub fissure: Option<[[f64; 2]; 2]>,
    pub particles_per_burst: Option<u32>,
    pub burst_interval_steps: Option<f64>,
    /// Volume rate, m^3/s (converted with the unit system of `units`): one number, or a
    /// schedule `[r0, r1, ...]` of rates that each last `rate_interval_s` seconds (emission
    /// ends after the last). Per vent unless `split = "total"`.
    pub rate_m3_s: Option<RateSpec>,
    /// Seconds each rate of a `rate_m3_s` schedule lasts.
    pub rate_interval_s: Option<f64>,
    /// Erupted volume, m^3, emitted at a steady rate over `duration_s` seconds (instead of
    /// `rate_m3_s`).
    pub volume_m3: Option<f64>,
    pub duration_s: Option<f64>,
    /// How a rate applies to several vents: "each" (default) or "total" (divided among them).
    #[serde(default)]
    pub split: Split,
    /// Length of the eruption's run, model time units (the paper's steps at dt = 1); or
    /// `run_s`.
    pub steps: Option<f64>,
    /// Length of the eruption's run in seconds, instead of `steps`: real seconds, as
    /// `duration_s` and `rate_interval_s` are (converted with the scene's units and
    /// compression), so the run lasts as long at any particle spacing.
    pub run_s: Option<f64>,
    /// When emission stops, model time units (default: the run's end).
    pub emission_steps: Option<f64>,
    /// Vent temperature (default: the model's t_max).
    pub temperature: Option<f64>,
    /// Radius of each point vent, metres (default: 2 sqrt 2 particle spacings, the 5 x 5
    /// lattice nodes around the vent); new lava fills the lattice nodes within it from below.
    pub vent_radius_m: Option<f64>,
}

/// `rate_m3_s = 5.0` or `rate_m3_s = [5.0, 12.0, 3.0]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum RateSpec {
    One(f64),
    Schedule(Vec<f64>),
}

/// How a volume rate applies to several vents.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Every vent erupts the rate.
    #[default]
    Each,
    /// The rate is the total, divided equally among the vents.
    Total,
}

/// Levenshtein distance (for "did you mean").
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Adds "did you mean `x`?" to serde's "unknown field `y`, expected one of ..." messages.
pub fn with_suggestion(message: &str) -> String {
    let Some(rest) = message.split("unknown field `").nth(1) else {
        return message.to_string();
    };
    let Some(unknown) = rest.split('`').next() else {
        return message.to_string();
    };
    let expected: Vec<&str> = rest.split('`').skip(2).step_by(2).collect();
    match expected.iter().min_by_key(|k| edit_distance(unknown, k)) {
        Some(best) if edit_distance(unknown, best) <= 3.max(unknown.len() / 2) => {
            format!("{}; did you mean `{best}`?", message.trim_end())
        }
        _ => message.to_string(),
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl EruptionSpec {
    /// The run's length in model time units: `steps`, or `run_s` seconds in `units`.
    pub fn run_length(&self, units: &Units) -> f64 {
        match (self.steps, self.run_s) {
            (Some(t), _) => t,
            (None, Some(s)) => units.model_time(s),
            (None, None) => 0.0,
        }
    }

    /// Exactly one emission schedule, with valid values.
    fn check_schedule(&self, n: usize) -> Result<()> {
        let bursts = self.particles_per_burst.is_some() || self.burst_interval_steps.is_some();
        let volume = self.volume_m3.is_some() || self.duration_s.is_some();
        let given = [bursts, self.rate_m3_s.is_some(), volume]
            .iter()
            .filter(|g| **g)
            .count();
        let bad = |what: String| Err(Error::invalid(format!("eruption {n}: {what}")));
        if given != 1 {
            return bad("give one emission schedule: particles_per_burst with burst_interval_steps, or rate_m3_s (a number or a list with rate_interval_s), or volume_m3 with duration_s".into());
        }
        if bursts {
            match (self.particles_per_burst, self.burst_interval_steps) {
                (Some(p), Some(i)) if p > 0 && positive(i) => {}
                _ => return bad("give particles_per_burst and burst_interval_steps (both positive), or a positive rate_m3_s".into()),
            }
        }
        match &self.rate_m3_s {
            Some(RateSpec::One(r)) if !positive(*r) => {
                return bad(format!("rate_m3_s = {r} m^3/s: give a positive rate_m3_s"));
            }
            Some(RateSpec::Schedule(rates)) => {
                if rates.is_empty() {
                    return bad("the rate_m3_s schedule is empty".into());
                }
                if let Some((k, r)) = rates
                    .iter()
                    .enumerate()
                    .find(|(_, r)| !(r.is_finite() && **r >= 0.0))
                {
                    return bad(format!(
                        "rate_m3_s[{k}] = {r}: every rate of the schedule must be >= 0 m^3/s"
                    ));
                }
                if !rates.iter().any(|r| *r > 0.0) {
                    return bad("every rate of the rate_m3_s schedule is 0".into());
                }
                if !self.rate_interval_s.is_some_and(positive) {
                    return bad(
                        "a rate_m3_s schedule needs rate_interval_s > 0 (seconds per rate)".into(),
                    );
                }
            }
            _ => {}
        }
        if self.rate_interval_s.is_some() && !matches!(self.rate_m3_s, Some(RateSpec::Schedule(_)))
        {
            return bad("rate_interval_s goes with a rate_m3_s list".into());
        }
        if volume {
            match (self.volume_m3, self.duration_s) {
                (Some(v), Some(d)) if positive(v) && positive(d) => {}
                _ => return bad("give volume_m3 and duration_s, both positive".into()),
            }
        }
        Ok(())
    }
}

impl Scene {
    /// Reads and checks a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        if !path.exists() {
            return Err(Error::format(
                path,
                "the scene file does not exist (examples/*.toml are scenes to start from; `lavascape new-scene DEM --out SCENE.toml` drafts one for a DEM)",
            ));
        }
        if path.is_dir() {
            return Err(Error::format(
                path,
                "a folder, not a scene file (a scene is a TOML file; examples/*.toml are scenes \
                 to start from)",
            ));
        }
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = String::from_utf8(bytes).map_err(|_| {
            Error::format(
                path,
                "not a scene file: it is not text (a scene is a TOML file naming its DEM under \
                 [terrain] dem; examples/*.toml are scenes to start from)",
            )
        })?;
        let mut scene: Scene = toml::from_str(&text).map_err(|e| {
            Error::format(
                path,
                format!("invalid scene: {}", with_suggestion(e.message())),
            )
        })?;
        scene.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        scene.source = text;
        scene
            .validate()
            .map_err(|e| Error::format(path, e.to_string()))?;
        Ok(scene)
    }

    /// Parses a scene from text (paths relative to `base_dir`).
    pub fn from_toml(text: &str, base_dir: &Path) -> Result<Scene> {
        let mut scene: Scene = toml::from_str(text).map_err(|e| {
            Error::invalid(format!("invalid scene: {}", with_suggestion(e.message())))
        })?;
        scene.base_dir = base_dir.to_path_buf();
        scene.source = text.to_string();
        scene.validate()?;
        Ok(scene)
    }

    /// Every eruption's temperature is a number from 0 to [`MAX_TEMPERATURE_OF_T_MAX`] x
    /// the model's t_max (the scale of its laws: at the paper's a_d, exp(-a_d T) is 0.004
    /// at t_max and 1e-24 at ten times it).
    pub fn check_vent_temperatures(&self) -> Result<()> {
        let t_max = self.model_params()?.t_max;
        let most = MAX_TEMPERATURE_OF_T_MAX * t_max;
        for (k, e) in self.eruption.iter().enumerate() {
            let Some(t) = e.temperature else { continue };
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::invalid(format!(
                    "eruption {}: temperature must be >= 0, got {t}",
                    k + 1
                )));
            }
            if t > most {
                return Err(Error::invalid(format!(
                    "eruption {}: temperature {} is more than {MAX_TEMPERATURE_OF_T_MAX} times \
                     the model's t_max ({t_max}), the scale its laws are written on; give the \
                     vent's temperature in the model's units (t_max is the eruption \
                     temperature of the paper)",
                    k + 1,
                    crate::campaign::run::number(t)
                )));
            }
        }
        Ok(())
    }

    fn validate(&self) -> Result<()> {
        self.model_params()?;
        self.solid.validate()?;
        self.time_step()?;
        self.compression()?;
        self.pair_kernel()?;
        self.ground_heights()?;
        if self.eruption.is_empty() {
            return Err(Error::invalid(
                "the scene has no [[eruption]]; add at least one",
            ));
        }
        for (k, e) in self.eruption.iter().enumerate() {
            let n = k + 1;
            let shapes = [
                e.vent.is_some(),
                e.vent_cell.is_some(),
                e.vents.is_some(),
                e.fissure.is_some(),
            ];
            if shapes.iter().filter(|&&s| s).count() != 1 {
                return Err(Error::invalid(format!(
                    "eruption {n}: give exactly one of vent, vent_cell, vents, fissure"
                )));
            }
            match (e.steps, e.run_s) {
                (Some(_), Some(_)) | (None, None) => {
                    return Err(Error::invalid(format!(
                        "eruption {n}: give the run's length as one of steps (model time \
                         units) or run_s (seconds)"
                    )));
                }
                (Some(t), None) if !positive(t) => {
                    return Err(Error::invalid(format!(
                        "eruption {n}: steps must be positive, got {t}"
                    )));
                }
                (None, Some(t)) if !positive(t) => {
                    return Err(Error::invalid(format!(
                        "eruption {n}: run_s must be positive (seconds), got {t}"
                    )));
                }
                _ => {}
            }
            e.check_schedule(n)?;
            if let Some(r) = e.vent_radius_m {
                if !(r.is_finite() && r > 0.0) {
                    return Err(Error::invalid(format!(
                        "eruption {n}: vent_radius_m must be positive (metres), got {r}"
                    )));
                }
                if e.fissure.is_some() {
                    return Err(Error::invalid(format!(
                        "eruption {n}: vent_radius_m is for point vents (vent, vent_cell, \
                         vents); a fissure emits along its line"
                    )));
                }
            }
        }
        self.check_vent_temperatures()?;
        let o = &self.output;
        if !(16..=8192).contains(&o.width) || !(16..=8192).contains(&o.height) {
            return Err(Error::invalid(format!(
                "[output] width and height must be 16..=8192 pixels, got {} x {}",
                o.width, o.height
            )));
        }
        if o.terrain_mesh_max_side < 2 {
            return Err(Error::invalid(format!(
                "[output] terrain_mesh_max_side must be at least 2 nodes, got {}; set \
                 terrain_mesh = false for no mesh",
                o.terrain_mesh_max_side
            )));
        }
        if let Some(problem) = o.camera.as_ref().and_then(|c| c.problem()) {
            return Err(Error::invalid(format!("[output] camera: {problem}")));
        }
        if o.views.is_empty() && (o.frames_every > 0 || o.animation) {
            return Err(Error::invalid(
                "[output] frames need at least one view in views",
            ));
        }
        self.terrain.validate()
    }

    /// The scene with every eruption's run length in model time units (`run_s` converted
    /// with `units`, the units of the scene's own spacing): what a caller that changes the
    /// spacing rescales ([`crate::campaign::tradeoff`]).
    pub fn with_run_lengths_in_steps(&self, units: &Units) -> Scene {
        let mut s = self.clone();
        for e in &mut s.eruption {
            e.steps = Some(e.run_length(units));
            e.run_s = None;
        }
        s
    }

    /// The model parameters: the preset with the scene's overrides, checked.
    pub fn model_params(&self) -> Result<ModelParams> {
        let base = ModelParams::preset(&self.model.preset)?;
        let mut table = toml::Table::try_from(&base).map_err(|e| Error::invalid(e.to_string()))?;
        for (k, v) in &self.model.overrides {
            match (k.as_str(), v) {
                ("ground", toml::Value::Table(g)) => {
                    if let Some(toml::Value::Table(dst)) = table.get_mut("ground") {
                        for (gk, gv) in g {
                            dst.insert(gk.clone(), gv.clone());
                        }
                    }
                }
                _ => {
                    table.insert(k.clone(), v.clone());
                }
            }
        }
        let mut p: ModelParams = table.try_into().map_err(|e: toml::de::Error| {
            Error::invalid(format!("[model]: {}", with_suggestion(e.message())))
        })?;
        if let Some((from, to)) = self.similarity()? {
            p = crate::campaign::units::physically_similar(&p, from, to);
        }
        let k = self.compression()?;
        p.k_h *= k;
        p.k_ha *= k;
        p.ground.k_hg *= k;
        p.validate()?;
        Ok(p)
    }

    /// The solidification rule the run uses: `[solid]`, rescaled like the model's
    /// parameters where `[model] similar_to_spacing_m` is set
    /// ([`crate::campaign::units::similar_solid`]).
    pub fn solid_params(&self) -> Result<SolidParams> {
        self.solid.validate()?;
        Ok(match self.similarity()? {
            Some((from, to)) => crate::campaign::units::similar_solid(&self.solid, from, to),
            None => self.solid.clone(),
        })
    }

    /// `[model] similar_to_spacing_m` and `spacing_m`, checked: the spacings (metres) the
    /// parameters and the solidification rule are rescaled from and to, if any.
    fn similarity(&self) -> Result<Option<(f64, f64)>> {
        let Some(from) = self.model.similar_to_spacing_m else {
            return Ok(None);
        };
        let to = match self.model.spacing_m {
            Some(to) if to.is_finite() && to > 0.0 => to,
            _ => {
                return Err(Error::invalid(
                    "[model] similar_to_spacing_m needs [model] spacing_m (the spacing to \
                     rescale the parameters to)",
                ));
            }
        };
        if !(from.is_finite() && from > 0.0) {
            return Err(Error::invalid(format!(
                "[model] similar_to_spacing_m must be a positive number of metres, got {from}"
            )));
        }
        Ok(Some((from, to)))
    }

    /// The time compression K (`[time] compression`, default 1), checked.
    pub fn compression(&self) -> Result<f64> {
        match self.time.compression {
            None => Ok(1.0),
            Some(k) if k.is_finite() && k > 0.0 => Ok(k),
            Some(k) => Err(Error::invalid(format!(
                "[time] compression must be a positive number (1 = real time), got {k}"
            ))),
        }
    }

    /// The lava pair kernel (`[model] kernel`, default exact), checked.
    pub fn pair_kernel(&self) -> Result<PairKernel> {
        match self.model.kernel.as_deref() {
            None => Ok(PairKernel::Exact),
            Some(k) => k.parse().map_err(|_| {
                Error::invalid(format!(
                    "[model] kernel must be \"exact\" or \"fast\", got {k:?}"
                ))
            }),
        }
    }

    /// How the ground reads the DEM (`[model] ground_heights`, default points), checked.
    pub fn ground_heights(&self) -> Result<GroundHeights> {
        match self.model.ground_heights.as_deref() {
            None => Ok(GroundHeights::Points),
            Some(h) => h.parse().map_err(|_| {
                Error::invalid(format!(
                    "[model] ground_heights must be \"points\" or \"window-means\", got {h:?}"
                ))
            }),
        }
    }

    /// The time-step mode.
    pub fn time_step(&self) -> Result<TimeStep> {
        match &self.time.dt {
            DtSpec::Word(w) if w == "auto" => Ok(TimeStep::Auto),
            DtSpec::Fixed(dt) if dt.is_finite() && *dt > 0.0 => Ok(TimeStep::Fixed(*dt)),
            other => {
                let got = match other {
                    DtSpec::Word(w) => format!("{w:?}"),
                    DtSpec::Fixed(v) => v.to_string(),
                };
                Err(Error::invalid(format!(
                    "[time] dt must be \"auto\" or a positive number, got {got}"
                )))
            }
        }
    }
}

#[cfg(test)]
mod tests;
