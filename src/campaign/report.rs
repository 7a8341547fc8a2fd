//! What a run reports (`DIR/report.json`): each eruption's [`EruptionReport`] with its
//! [`TimelineSample`]s, and the whole run's [`RunReport`] with the campaign's
//! [`CampaignSummary`].
//!
//! Reads: a finished eruption's simulation and emitter. Values are deterministic (same
//! scene, any thread count) except the wall times.

use serde::Serialize;

use crate::campaign::scene::DtSpec;
use crate::campaign::units::Units;
use crate::particles::{Emitter, ModelParams, Simulation, SolidParams, VentShape};

/// What one eruption did. Values are deterministic (same scene, any thread count) except
/// `wall_s`.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct EruptionReport {
    pub steps: u64,
    pub model_time: f64,
    pub particles_emitted: u64,
    pub particles_solid: u64,
    pub particles_final: u64,
    pub particles_lost: u64,
    pub particles_below_ground: u64,
    pub nonfinite_events: u64,
    pub particles_woken: u64,
    pub speed_clamps: u64,
    pub max_speed: f64,
    pub dt_min: f64,
    pub dt_max: f64,
    pub footprint_cells: u64,
    pub runout_m: f64,
    pub wall_s: f64,
    /// Particles fitted into the terrain (solid, or still fluid at the step limit).
    pub particles_deposited: u64,
    /// Emitted particles x the volume of one particle.
    pub erupted_volume_m3: f64,
    /// Volume of the fitted thickness.
    pub deposited_volume_m3: f64,
    /// |fitted volume - volume of the deposited particles| / the latter.
    pub volume_error: f64,
    pub footprint_area_m2: f64,
    /// The part of `footprint_area_m2` on lava of the campaign's earlier eruptions (nodes
    /// their summed thickness covers past the same threshold), m^2; 0 for the first.
    pub area_on_earlier_lava_m2: f64,
    pub max_thickness_m: f64,
    /// How far the deposit reaches from its vent: the farthest node of the footprint
    /// connected to a vent ([`crate::deposit::flow_length_m`]), metres. Unlike `runout_m`
    /// (the farthest particle) a particle at rest on its own does not set it.
    #[serde(default)]
    pub flow_length_m: f64,
    /// Where the deposit meets the end of the DEM: its "north", "south", "east" and
    /// "west" edges and its "nodata" ([`crate::deposit::Thickness::edges_reached`]); lava
    /// carried past them is in `particles_lost`, not in the deposit.
    #[serde(default)]
    pub edges_reached: Vec<crate::deposit::DemEnd>,
    /// Wall time of the fit.
    pub fit_s: f64,
    /// The eruption's course: a sample every 1 % of its model time and one at its end.
    #[serde(default)]
    pub timeline: Vec<TimelineSample>,
}

/// One sample of an eruption's course: what the step loop carried then and what the run had
/// cost so far (everything but `wall_s` is deterministic). The cost of a step follows
/// `fluid` and `solid_active`; dormant particles cost memory only.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct TimelineSample {
    pub model_time: f64,
    pub steps: u64,
    /// Fluid particles (they gather pair forces, integrate and exchange heat).
    pub fluid: u64,
    /// Solid particles in the per-step arrays (neighbours of fluid ones).
    pub solid_active: u64,
    /// Solid particles set aside (`particles::dormant`).
    pub dormant: u64,
    /// Neighbour-list rebuilds so far.
    pub list_rebuilds: u64,
    /// Wall time spent on the eruption so far, seconds.
    pub wall_s: f64,
}

impl TimelineSample {
    pub(crate) fn of(sim: &Simulation, wall_s: f64) -> Self {
        let solid_active = sim.particles().solid_count() as u64;
        TimelineSample {
            model_time: sim.time,
            steps: sim.counters.steps,
            fluid: sim.particles().len() as u64 - solid_active,
            solid_active,
            dormant: sim.dormant_count() as u64,
            list_rebuilds: sim.counters.list_builds,
            wall_s,
        }
    }
}

/// Samples in a timeline (plus the last state).
pub(crate) const TIMELINE_SAMPLES: usize = 100;

/// The whole run.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct RunReport {
    pub units: Units,
    /// The model parameters the eruptions ran with: the preset, the scene's overrides, the
    /// rescaling of `similar_to_spacing_m` and the time compression applied (none in
    /// reports written before it was recorded).
    #[serde(default)]
    pub model: Option<ModelParams>,
    /// The lava pair kernel the eruptions ran with, "exact" or "fast" (`[model] kernel` or
    /// `run --kernel`; none in reports written before it was recorded).
    #[serde(default)]
    pub kernel: Option<String>,
    /// How the ground read the DEM, "points" or "window-means" (`[model] ground_heights`;
    /// none in reports written before it was recorded).
    #[serde(default)]
    pub ground_heights: Option<String>,
    /// The time step: "auto" or the fixed step in model time units (`[time] dt` or `run
    /// --dt`; none in reports written before it was recorded).
    #[serde(default)]
    pub dt: Option<DtSpec>,
    /// The solidification rule the eruptions ran with (`[solid]`; none in reports written
    /// before it was recorded).
    #[serde(default)]
    pub solid: Option<SolidParams>,
    pub eruptions: Vec<EruptionReport>,
    /// What the eruptions so far did together (none in reports written before it was
    /// recorded).
    #[serde(default)]
    pub campaign: Option<CampaignSummary>,
}

/// The campaign's deposits together: the landscape's change so far.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct CampaignSummary {
    /// Eruptions finished.
    pub eruptions: usize,
    /// The sum of the eruptions' deposited volumes, m^3.
    pub deposited_volume_m3: f64,
    /// Nodes whose summed thickness exceeds the footprint threshold (1 % of the spacing)
    /// times the cell area: the area the campaign's lava covers (`thickness.tif`, the
    /// footprint map), m^2.
    pub footprint_area_m2: f64,
    /// The largest summed thickness, m.
    pub max_thickness_m: f64,
}

impl CampaignSummary {
    /// The summary of `eruptions` whose summed thickness is `total` (row-major over the
    /// DEM, cells of `cell_area_m2`).
    pub fn of(
        eruptions: &[EruptionReport],
        total: &[f32],
        cell_area_m2: f64,
        threshold: f64,
    ) -> Self {
        CampaignSummary {
            eruptions: eruptions.len(),
            deposited_volume_m3: eruptions.iter().map(|e| e.deposited_volume_m3).sum(),
            footprint_area_m2: total.iter().filter(|&&t| t as f64 > threshold).count() as f64
                * cell_area_m2,
            max_thickness_m: total.iter().copied().fold(0.0f32, f32::max) as f64,
        }
    }
}

impl EruptionReport {
    /// The report of a finished eruption's simulation, before its deposit is fitted (the
    /// campaign fills the deposit's fields).
    pub(crate) fn of(sim: &Simulation, emitter: &Emitter, units: &Units, wall_s: f64) -> Self {
        let c = &sim.counters;
        let p = sim.all_particles();
        let dem = sim.ground.dem();
        let mut cells: Vec<u64> = p
            .pos
            .iter()
            .filter_map(|x| {
                let (mx, my) = sim.ground.to_map(x[0], x[1]);
                dem.nearest_node(mx, my)
                    .map(|(col, row)| row as u64 * dem.cols() as u64 + col as u64)
            })
            .collect();
        cells.sort_unstable();
        cells.dedup();
        let sites: Vec<[f64; 2]> = match &emitter.shape {
            VentShape::Points(v) => v.clone(),
            VentShape::Fissure(a, b) => vec![*a, *b],
        };
        let runout = p
            .pos
            .iter()
            .map(|x| {
                sites
                    .iter()
                    .map(|s| ((x[0] - s[0]).powi(2) + (x[1] - s[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        EruptionReport {
            steps: c.steps,
            model_time: sim.time,
            particles_emitted: emitter.emitted,
            particles_solid: p.solid_count() as u64,
            particles_final: p.len() as u64,
            particles_lost: c.lost,
            particles_below_ground: c.below_ground,
            nonfinite_events: c.nonfinite_events,
            particles_woken: c.woken,
            speed_clamps: c.speed_clamps,
            max_speed: c.max_speed,
            dt_min: if c.dt_min.is_finite() { c.dt_min } else { 0.0 },
            dt_max: c.dt_max,
            footprint_cells: cells.len() as u64,
            runout_m: runout * sim.ground.length_m(),
            wall_s,
            particles_deposited: 0,
            erupted_volume_m3: emitter.emitted as f64 * units.particle_volume_m3,
            deposited_volume_m3: 0.0,
            volume_error: 0.0,
            footprint_area_m2: 0.0,
            area_on_earlier_lava_m2: 0.0,
            max_thickness_m: 0.0,
            flow_length_m: 0.0,
            edges_reached: Vec::new(),
            fit_s: 0.0,
            timeline: Vec::new(),
        }
    }
}
