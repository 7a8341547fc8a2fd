//! Ensembles: a scene run several times, member k with its vents k x `kelvin_step` hotter
//! (member 0 is the scene itself), and what the members' deposits have in common: per node
//! the fraction of members whose lava covers it (the inundation probability of a lava-flow
//! hazard map), their mean thickness, and how well any two members' footprints agree.
//!
//! Why: over a long eruption the flow is chaotic. Four runs of the paper's whole eruption
//! 1e-6 K apart agree pairwise at a footprint Jaccard of only 0.25-0.77 (docs/tradeoff.md,
//! "Nine whole runs"), so one run's outline is one sample; an ensemble shows the
//! distribution it is drawn from, and two ensembles (a fine and a coarse setting) can be
//! compared where two single runs cannot.
//!
//! Reads: a [`Scene`] (with any `run` flags applied). Writes: `DIR/members/K/`, each a run
//! folder as `lavascape run` writes it. Returns: an [`Ensemble`] (the rasters on the DEM's
//! grid, fractions and metres, and the members' summaries); the caller writes it.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

mod members;
mod vent_spread;

pub use vent_spread::{moved, vent_offset};

use serde::{Deserialize, Serialize};

use crate::campaign::Scene;
use crate::campaign::lava_lost::LavaLost;
use crate::campaign::run::{BYTES_PER_PARTICLE, max_particles, units};
use crate::dem;
use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// The most members an ensemble may have.
pub const MAX_MEMBERS: usize = 256;

/// What to run.
#[derive(Clone, Debug)]
pub struct EnsemblePlan {
    /// Members, 2 to [`MAX_MEMBERS`].
    pub members: usize,
    /// Kelvin between consecutive members' vent temperatures.
    pub kelvin_step: f64,
    /// Lava thicker than this (m) covers a node; None: 1 % of the particle spacing, the
    /// footprint threshold of a run's report.
    pub threshold_m: Option<f64>,
    /// Cap every eruption at this much model time (`--quick`).
    pub max_model_time: Option<f64>,
    /// Continue each member from its checkpoint where it has one (a finished member is
    /// read back, not rerun).
    pub resume: bool,
    /// Set to stop: the running member saves a checkpoint and [`Error::Interrupted`] returns.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Another ensemble's folder to compare with ([`Comparison`]); read before the first
    /// member runs, so that one that cannot be compared is refused before any work.
    pub against: Option<PathBuf>,
    /// Members run at once, each on the pool's threads / this many of them; None: one
    /// member per thread ([`EnsemblePlan::side_by_side_on`]). The members' outcomes are the
    /// same bits either way (a run does not depend on its thread count); their wall times
    /// are not.
    pub side_by_side: Option<usize>,
    /// Metres: members 1.. erupt from the scene's vents moved by [`vent_offset`] over a disc
    /// of this radius (the vent's place uncertain); 0: every member at the scene's vents.
    pub vent_spread_m: f64,
}

impl EnsemblePlan {
    /// Refuses fewer than 2 members, a temperature step that is not a positive number of
    /// kelvin and a negative or non-finite threshold.
    pub fn check(&self) -> Result<()> {
        if !(2..=MAX_MEMBERS).contains(&self.members) {
            return Err(Error::invalid(format!(
                "an ensemble needs 2 to {MAX_MEMBERS} members, got {}",
                self.members
            )));
        }
        if !(self.kelvin_step.is_finite() && self.kelvin_step > 0.0) {
            return Err(Error::invalid(format!(
                "the members' temperature step must be a positive number of kelvin, got {}",
                self.kelvin_step
            )));
        }
        if let Some(t) = self.threshold_m
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(Error::invalid(format!(
                "the footprint threshold must be a thickness of 0 m or more, got {t}"
            )));
        }
        if !(self.vent_spread_m.is_finite() && self.vent_spread_m >= 0.0) {
            return Err(Error::invalid(format!(
                "the vents' spread must be a distance of 0 m or more, got {}",
                self.vent_spread_m
            )));
        }
        if self.side_by_side == Some(0) {
            return Err(Error::invalid(
                "at least one member must run at a time, got 0 side by side",
            ));
        }
        Ok(())
    }

    /// How many members run at once on `threads` threads, each on `threads / n` of them:
    /// by default one member per thread (a member's step on one thread has no team to wait
    /// for: on two threads 1.10-1.44x sooner, docs/tradeoff.md, "Members side by side"),
    /// never more than the members. More side by side than threads is refused (a member
    /// would get less than a thread).
    ///
    /// ```
    /// use lavascape::campaign::ensemble::EnsemblePlan;
    /// let plan = EnsemblePlan {
    ///     members: 8,
    ///     kelvin_step: 1e-6,
    ///     threshold_m: None,
    ///     max_model_time: None,
    ///     resume: false,
    ///     interrupt: None,
    ///     against: None,
    ///     side_by_side: None,
    ///     vent_spread_m: 0.0,
    /// };
    /// assert_eq!(plan.side_by_side_on(2).unwrap(), 2);
    /// assert_eq!(plan.side_by_side_on(16).unwrap(), 8);
    /// let one = EnsemblePlan { side_by_side: Some(1), ..plan.clone() };
    /// assert_eq!(one.side_by_side_on(16).unwrap(), 1);
    /// let three = EnsemblePlan { side_by_side: Some(3), ..plan };
    /// assert!(three.side_by_side_on(2).is_err());
    /// ```
    pub fn side_by_side_on(&self, threads: usize) -> Result<usize> {
        let threads = threads.max(1);
        match self.side_by_side {
            Some(n) if n > threads => Err(Error::invalid(format!(
                "{n} members side by side need {n} threads or more, and this run has \
                 {threads}; give at most {threads} or more threads"
            ))),
            Some(n) => Ok(n.clamp(1, self.members.max(1))),
            None => Ok(threads.min(self.members.max(1))),
        }
    }
}

/// Where an ensemble stands, for a progress bar.
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleProgress {
    /// The fraction of the whole ensemble done (0-1): the members' fractions summed over
    /// the members.
    pub done: f64,
    /// The members running now, in order.
    pub running: Vec<usize>,
}

/// One member's outcome (over all of the scene's eruptions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Member {
    /// Kelvin added to every vent's temperature.
    pub perturbed_k: f64,
    /// Metres (east, north) every vent was moved ([`vent_offset`]).
    #[serde(default)]
    pub vent_offset_m: [f64; 2],
    pub deposited_volume_m3: f64,
    /// Nodes its summed thickness covers (above the ensemble's threshold) x the cell area.
    pub footprint_area_m2: f64,
    /// The longest of its eruptions' flow lengths.
    pub flow_length_m: f64,
    pub particles_lost: u64,
    /// The lava its eruptions lost off the DEM, with the DEM's ends its deposits reach
    /// (empty in summaries written before it was recorded).
    #[serde(default)]
    pub lava_lost: LavaLost,
    pub wall_s: f64,
}

/// The ensemble's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnsembleSummary {
    pub members: Vec<Member>,
    pub threshold_m: f64,
    /// Footprint Jaccard of members a and b: `jaccard[a][b]` (1 on the diagonal; 0 for two
    /// empty footprints, as `score` has it).
    pub jaccard: Vec<Vec<f64>>,
    pub jaccard_min: f64,
    pub jaccard_mean: f64,
    pub jaccard_max: f64,
    /// Area covered by at least one member, by half of them or more, and by all, m^2.
    pub area_any_m2: f64,
    pub area_half_m2: f64,
    pub area_all_m2: f64,
    /// How its footprints compare with another ensemble's on the same terrain (`ensemble
    /// --against DIR`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub against: Option<Comparison>,
    /// How the members ran, which their `wall_s` depend on (and nothing else does): this
    /// many at a time, each on `threads_per_member` threads (0 in summaries written before
    /// members ran side by side).
    #[serde(default)]
    pub side_by_side: usize,
    #[serde(default)]
    pub threads_per_member: usize,
    /// The radius of the disc the members' vents were spread over, m (0: the scene's).
    #[serde(default)]
    pub vent_spread_m: f64,
}

/// Two ensembles on one terrain compared by their footprints: how far a member of one is
/// from a member of the other, against how far the other's members are from each other
/// (its noise floor). A setting whose members agree with a reference's as well as the
/// reference's agree among themselves is, for the outline, as good as the reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// The other ensemble's folder, as given.
    pub dir: String,
    /// Footprint Jaccard of every member of this ensemble with every member of the other
    /// (each footprint by its own ensemble's threshold).
    pub cross_jaccard_min: f64,
    pub cross_jaccard_mean: f64,
    pub cross_jaccard_max: f64,
    /// The other's members among themselves (its summary's).
    pub their_jaccard_min: f64,
    pub their_jaccard_mean: f64,
    pub their_jaccard_max: f64,
    /// Jaccard of the two ensembles' footprints covered by half of their members or more.
    pub half_jaccard: f64,
}

/// The rasters and the summary.
#[derive(Clone, Debug)]
pub struct Ensemble {
    /// Per node, the fraction of members whose lava covers it (0-1); nodata stays nodata.
    pub inundation: Heightfield,
    /// Per node, the members' mean summed thickness, m.
    pub mean_thickness: Heightfield,
    pub summary: EnsembleSummary,
}

/// `scene` with every vent `kelvin` hotter than its own temperature (the preset's eruption
/// temperature where a vent gives none); the scene itself for 0. The perturbation is
/// written into the scene's source, so a checkpoint of one member does not resume another.
pub fn hotter(scene: &Scene, kelvin: f64) -> Result<Scene> {
    if kelvin == 0.0 {
        return Ok(scene.clone());
    }
    let t_max = scene.model_params()?.t_max;
    let mut s = scene.clone();
    for e in &mut s.eruption {
        e.temperature = Some(e.temperature.unwrap_or(t_max) + kelvin);
    }
    s.source
        .push_str(&format!("\n# vents {kelvin:e} K hotter (ensemble member)"));
    s.check_vent_temperatures()
        .map_err(|e| Error::invalid(format!("a member {kelvin:e} K hotter than the scene: {e}")))?;
    Ok(s)
}

/// Runs the members into `DIR/members/K/`, [`EnsemblePlan::side_by_side_on`] of them at a
/// time, each on its share of the current pool's threads (one at a time: each on all of
/// them, as `lavascape run` runs its scene), on `dem`, the scene's terrain as the caller
/// loaded it; `progress` gets where the ensemble stands whenever a member moves. A member
/// that fails stops the others as Ctrl-C does (each saves its checkpoint), and its error
/// returns. The members' footprints are summed in member order once all have run, so the
/// rasters and the summary are the same bits however many ran at once.
pub fn run_ensemble(
    scene: &Scene,
    dem: &Heightfield,
    dir: &Path,
    plan: &EnsemblePlan,
    progress: &mut (dyn FnMut(&EnsembleProgress) + Send),
) -> Result<Ensemble> {
    plan.check()?;
    let threads = rayon::current_num_threads();
    let side_by_side = plan.side_by_side_on(threads)?;
    let units = units(scene, dem)?;
    let particles = scene
        .eruption
        .iter()
        .map(|e| max_particles(e, &units))
        .fold(0.0, f64::max);
    check_memory(
        dem.rows() * dem.cols(),
        plan.members,
        side_by_side,
        particles,
    )?;
    let theirs = match &plan.against {
        Some(other) => {
            let summary = read_summary(other)?;
            let cover = Cover::read(other, summary.members.len(), summary.threshold_m, dem)?;
            Some((other, summary, cover))
        }
        None => None,
    };
    let threshold = plan.threshold_m.unwrap_or(0.01 * units.length_m);
    let scenes = member_scenes(scene, dem, plan)?;
    let reports = members::run_all(&scenes, dir, plan, side_by_side, threads, progress)?;
    let mut members = Vec::with_capacity(plan.members);
    let mut cover = Cover::new(dem.rows() * dem.cols(), plan.members);
    for (k, report) in reports.iter().enumerate() {
        let thickness = read_member(dir, k, dem)?;
        let area = cover.add(k, thickness.values(), threshold) as f64 * cell_area(dem);
        let lava_lost = LavaLost::of_run(&report.eruptions);
        members.push(Member {
            perturbed_k: k as f64 * plan.kelvin_step,
            vent_offset_m: vent_offset(k, plan.members, plan.vent_spread_m),
            deposited_volume_m3: report.eruptions.iter().map(|e| e.deposited_volume_m3).sum(),
            footprint_area_m2: area,
            flow_length_m: report
                .eruptions
                .iter()
                .map(|e| e.flow_length_m)
                .fold(0.0, f64::max),
            particles_lost: lava_lost.particles,
            lava_lost,
            wall_s: report.eruptions.iter().map(|e| e.wall_s + e.fit_s).sum(),
        });
    }
    let against = theirs.map(|(other, summary, b)| compare(&cover, other, &summary, &b));
    let mut ensemble = cover.into_ensemble(dem, members, threshold)?;
    ensemble.summary.against = against;
    ensemble.summary.side_by_side = side_by_side;
    ensemble.summary.vent_spread_m = plan.vent_spread_m;
    ensemble.summary.threads_per_member = members::threads_per_member(threads, side_by_side);
    Ok(ensemble)
}

/// Every member's scene: k x `kelvin_step` hotter ([`hotter`]) and, with a vent spread,
/// moved ([`moved`]); a moved member whose vents or run the terrain cannot take is refused
/// here, before any member runs, with run's own check.
fn member_scenes(scene: &Scene, dem: &Heightfield, plan: &EnsemblePlan) -> Result<Vec<Scene>> {
    (0..plan.members)
        .map(|k| {
            let offset = vent_offset(k, plan.members, plan.vent_spread_m);
            let member = moved(
                &hotter(scene, k as f64 * plan.kelvin_step)?,
                &dem.transform,
                offset,
            );
            if offset != [0.0, 0.0] {
                crate::campaign::run::preflight(&member, dem, plan.max_model_time).map_err(
                    |e| {
                        Error::invalid(format!(
                            "member {k}, its vents moved {:.1} m east and {:.1} m north: {e}; \
                             give a smaller --vent-spread",
                            offset[0], offset[1]
                        ))
                    },
                )?;
            }
            Ok(member)
        })
        .collect()
}

/// Member k's thickness.tif in `DIR/members/K/`, refused unless on `terrain`'s grid.
fn read_member(dir: &Path, k: usize, terrain: &Heightfield) -> Result<Heightfield> {
    let path = dir
        .join("members")
        .join(k.to_string())
        .join("thickness.tif");
    let t = dem::read_dem(&path, &Default::default())?.dem;
    if t.rows() != terrain.rows() || t.cols() != terrain.cols() || t.transform != terrain.transform
    {
        return Err(Error::format(
            &path,
            format!(
                "its grid ({} x {} cells) is not this ensemble's terrain's ({} x {}, \
                 the same corner and cells); compare ensembles of one terrain",
                t.cols(),
                t.rows(),
                terrain.cols(),
                terrain.rows()
            ),
        ));
    }
    Ok(t)
}

/// Jaccard of two bit sets (0 where both are empty, as `score` has it).
fn set_jaccard(a: &[u64], b: &[u64]) -> f64 {
    let (mut both, mut either) = (0u64, 0u64);
    for (x, y) in a.iter().zip(b) {
        both += (x & y).count_ones() as u64;
        either += (x | y).count_ones() as u64;
    }
    if either == 0 {
        0.0
    } else {
        both as f64 / either as f64
    }
}

/// The lowest, the mean and the highest of `v` (NaN for none).
fn min_mean_max(v: &[f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    (
        v.iter().copied().fold(f64::INFINITY, f64::min),
        v.iter().sum::<f64>() / v.len() as f64,
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    )
}

/// The summary of the ensemble in `dir` (its ensemble.json).
pub fn read_summary(dir: &Path) -> Result<EnsembleSummary> {
    let json = dir.join("ensemble.json");
    let text = std::fs::read_to_string(&json).map_err(|e| Error::io(&json, e))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::format(
            &json,
            format!("not an ensemble's summary ({e}); give a folder `lavascape ensemble` wrote"),
        )
    })
}

/// This ensemble's footprints `a` against those `b` of the ensemble in `other` (its
/// summary `theirs`).
fn compare(a: &Cover, other: &Path, theirs: &EnsembleSummary, b: &Cover) -> Comparison {
    let (m, n) = (a.bits.len(), b.bits.len());
    let cross: Vec<f64> = (0..m)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| set_jaccard(&a.bits[i], &b.bits[j]))
        .collect();
    let (lo, mean, hi) = min_mean_max(&cross);
    Comparison {
        dir: other.display().to_string(),
        cross_jaccard_min: lo,
        cross_jaccard_mean: mean,
        cross_jaccard_max: hi,
        their_jaccard_min: theirs.jaccard_min,
        their_jaccard_mean: theirs.jaccard_mean,
        their_jaccard_max: theirs.jaccard_max,
        half_jaccard: set_jaccard(&a.at_least(m.div_ceil(2)), &b.at_least(n.div_ceil(2))),
    }
}

/// Bytes an ensemble of `members` runs on a grid of `nodes` needs: its own sums (a bit per
/// member and node, the summed thickness (8 bytes), the counts (2) and one member's
/// thickness read back (4) per node), and for each of the `side_by_side` members running at
/// a time what `run`'s preflight counts for one run: its terrain as it reads it
/// ([`dem::dem_bytes`]) and its largest eruption's `particles` at
/// [`BYTES_PER_PARTICLE`].
fn ensemble_bytes(nodes: usize, members: usize, side_by_side: usize, particles: f64) -> f64 {
    nodes as f64 * (members as f64 / 8.0 + 14.0)
        + side_by_side as f64
            * (dem::dem_bytes(nodes as u64) as f64 + particles * BYTES_PER_PARTICLE as f64)
}

/// Refuses, before any run, an ensemble whose sums and running members the machine's
/// memory cannot hold.
fn check_memory(nodes: usize, members: usize, side_by_side: usize, particles: f64) -> Result<()> {
    match dem::memory_short(ensemble_bytes(nodes, members, side_by_side, particles)) {
        Some((need, avail)) => Err(Error::invalid(format!(
            "{members} members on {nodes} DEM nodes, {side_by_side} running at a time with up \
             to {particles:.0} particles each, need about {need:.1} GiB and the machine has \
             {avail:.1} GiB available; give fewer --members or --side-by-side, or crop the DEM"
        ))),
        None => Ok(()),
    }
}

fn cell_area(dem: &Heightfield) -> f64 {
    dem.transform.cell_width * dem.transform.cell_height
}

/// The members' footprints as bit sets and their summed thickness (nodata nodes, NaN in
/// a member's thickness, add nothing; the rasters leave them nodata).
struct Cover {
    nodes: usize,
    /// Member k's footprint: bit n of `bits[k][n / 64]`.
    bits: Vec<Vec<u64>>,
    thickness_sum: Vec<f64>,
}

impl Cover {
    fn new(nodes: usize, members: usize) -> Cover {
        Cover {
            nodes,
            bits: vec![vec![0u64; nodes.div_ceil(64)]; members],
            thickness_sum: vec![0.0; nodes],
        }
    }

    /// Member k's thickness; returns how many nodes it covers.
    fn add(&mut self, k: usize, thickness: &[f32], threshold: f64) -> u64 {
        let mut covered = 0;
        for (n, &t) in thickness.iter().enumerate() {
            if t.is_nan() {
                continue;
            }
            self.thickness_sum[n] += t as f64;
            if t as f64 > threshold {
                self.bits[k][n / 64] |= 1 << (n % 64);
                covered += 1;
            }
        }
        covered
    }

    /// The footprints of the `members` runs in `DIR/members/K/` (their thickness.tif), on
    /// `terrain`'s grid.
    fn read(dir: &Path, members: usize, threshold: f64, terrain: &Heightfield) -> Result<Cover> {
        let mut cover = Cover::new(terrain.rows() * terrain.cols(), members);
        for k in 0..members {
            cover.add(k, read_member(dir, k, terrain)?.values(), threshold);
        }
        Ok(cover)
    }

    /// How many members cover each node.
    fn counts(&self) -> Vec<u16> {
        (0..self.nodes)
            .map(|n| (0..self.bits.len()).filter(|&k| self.covered(k, n)).count() as u16)
            .collect()
    }

    /// The nodes covered by at least `at_least` members, as a bit set.
    fn at_least(&self, at_least: usize) -> Vec<u64> {
        let mut out = vec![0u64; self.nodes.div_ceil(64)];
        for (n, &c) in self.counts().iter().enumerate() {
            if c as usize >= at_least.max(1) {
                out[n / 64] |= 1 << (n % 64);
            }
        }
        out
    }

    fn covered(&self, k: usize, n: usize) -> bool {
        self.bits[k][n / 64] >> (n % 64) & 1 == 1
    }

    fn jaccard(&self, a: usize, b: usize) -> f64 {
        set_jaccard(&self.bits[a], &self.bits[b])
    }

    fn into_ensemble(
        self,
        dem: &Heightfield,
        members: Vec<Member>,
        threshold_m: f64,
    ) -> Result<Ensemble> {
        let m = members.len();
        let jaccard: Vec<Vec<f64>> = (0..m)
            .map(|a| {
                (0..m)
                    .map(|b| if a == b { 1.0 } else { self.jaccard(a, b) })
                    .collect()
            })
            .collect();
        let pairs: Vec<f64> = (0..m)
            .flat_map(|a| (a + 1..m).map(move |b| (a, b)))
            .map(|(a, b)| jaccard[a][b])
            .collect();
        let count = self.counts();
        let area = |at_least: usize| {
            count
                .iter()
                .filter(|&&c| c as usize >= at_least.max(1))
                .count() as f64
                * cell_area(dem)
        };
        let (jaccard_min, jaccard_mean, jaccard_max) = min_mean_max(&pairs);
        let summary = EnsembleSummary {
            threshold_m,
            jaccard_min,
            jaccard_mean,
            jaccard_max,
            jaccard,
            area_any_m2: area(1),
            area_half_m2: area(m.div_ceil(2)),
            area_all_m2: area(m),
            members,
            // The caller's to fill in.
            against: None,
            side_by_side: 0,
            threads_per_member: 0,
            vent_spread_m: 0.0,
        };
        let cols = dem.cols();
        let inundation = dem.raster_like(|c, r| (count[r * cols + c] as f64 / m as f64) as f32)?;
        let mean_thickness =
            dem.raster_like(|c, r| (self.thickness_sum[r * cols + c] / m as f64) as f32)?;
        Ok(Ensemble {
            inundation,
            mean_thickness,
            summary,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn footprints_count_and_agree_as_sets() {
        // Three members on five nodes, the last nodata.
        let mut c = Cover::new(5, 3);
        assert_eq!(c.add(0, &[1.0, 1.0, 0.0, 0.0, f32::NAN], 0.5), 2);
        assert_eq!(c.add(1, &[1.0, 0.0, 1.0, 0.0, f32::NAN], 0.5), 2);
        assert_eq!(c.add(2, &[0.0, 0.0, 0.0, 0.5, f32::NAN], 0.5), 0);
        // {0, 1} and {0, 2}: one node of three.
        assert_eq!(c.jaccard(0, 1), 1.0 / 3.0);
        assert_eq!(c.jaccard(0, 2), 0.0);
        assert!(c.covered(1, 2) && !c.covered(2, 3));
        assert_eq!(c.thickness_sum[3], 0.5);
        assert_eq!(c.thickness_sum[4], 0.0);
    }

    #[test]
    fn an_ensemble_the_memory_cannot_hold_is_refused() {
        assert!(
            check_memory(40_000, 8, 2, 100_600.0).is_ok(),
            "the paper cone's 200 x 200, its whole run two at a time"
        );
        if dem::available_memory().is_some() {
            let e = check_memory(1 << 40, 256, 1, 0.0).expect_err("a trillion nodes");
            assert!(
                e.to_string()
                    .contains("give fewer --members or --side-by-side, or crop the DEM"),
                "{e}"
            );
            let e = check_memory(40_000, 8, 8, 1e9).expect_err("8 x 1e9 particles");
            assert!(e.to_string().contains("8 running at a time"), "{e}");
        }
        // A bit per member and 14 bytes a node; 16 bytes a node and 256 a particle per
        // running member.
        assert_eq!(ensemble_bytes(1000, 8, 1, 0.0), 31_000.0);
        assert_eq!(ensemble_bytes(1000, 8, 2, 10.0), 47_000.0 + 2.0 * 2560.0);
    }

    #[test]
    fn a_member_is_the_scene_with_hotter_vents() {
        let scene = Scene::from_toml(
            "[terrain]\nsynthetic = \"plane\"\nsize = 20\n[[eruption]]\nvent_cell = [5, 5]\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n[[eruption]]\nvent_cell = [9, 9]\ntemperature = 1100.0\nparticles_per_burst = 1\nburst_interval_steps = 10\nsteps = 100\n",
            Path::new("."),
        )
        .expect("scene");
        let same = hotter(&scene, 0.0).expect("member 0");
        assert_eq!(same.source, scene.source);
        assert_eq!(same.eruption[0].temperature, None);
        let warm = hotter(&scene, 2e-6).expect("member 2");
        let t_max = scene.model_params().expect("params").t_max;
        assert_eq!(warm.eruption[0].temperature, Some(t_max + 2e-6));
        assert_eq!(warm.eruption[1].temperature, Some(1100.0 + 2e-6));
        assert_ne!(warm.source, scene.source);
    }
}
