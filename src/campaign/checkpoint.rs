//! Checkpoints: the whole state of a campaign, saved after each eruption and every
//! `[output] checkpoint_every` steps, so `lavascape run SCENE --resume` continues where a
//! killed run stopped and ends with the same DEM as a run that was never stopped.
//!
//! Format: the 8 bytes `LAVACKPT`, a little-endian u32 format version, then the
//! [`Checkpoint`] encoded with postcard. The model has no random numbers: the state below
//! (particles in their stored order, emitter, dt controller, DEM so far) is all there is.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::campaign::run::{EruptionReport, TimelineSample};
use crate::campaign::scene::Scene;
use crate::dem::atomic;
use crate::error::{Error, Result};
use crate::particles::{Emitter, ModelParams, SimState, Simulation, SolidParams};
use crate::terrain::Heightfield;

const MAGIC: &[u8; 8] = b"LAVACKPT";
/// Bumped whenever the layout below changes.
pub const VERSION: u32 = 11;

/// An eruption interrupted mid-way.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct InProgress {
    pub sim: SimState,
    pub emitter: Emitter,
    /// Wall time already spent on this eruption.
    pub wall_s: f64,
    /// The eruption's timeline so far.
    pub timeline: Vec<TimelineSample>,
    /// The parameters the eruption ran with, as this lavascape derived them from the scene:
    /// a resume whose lavascape derives others (a rescaling that changed between versions)
    /// is refused instead of going on under other laws.
    pub model: ModelParams,
    /// The solidification rule it ran with (the same).
    pub solid: SolidParams,
}

impl InProgress {
    /// The state of `sim` and `emitter` after `wall_s` seconds, with the timeline so far.
    pub fn of(
        sim: &Simulation,
        emitter: &Emitter,
        wall_s: f64,
        timeline: &[TimelineSample],
    ) -> Self {
        InProgress {
            sim: sim.snapshot(),
            emitter: emitter.clone(),
            wall_s,
            timeline: timeline.to_vec(),
            model: sim.params.clone(),
            solid: sim.solid.clone(),
        }
    }
}

/// The campaign's state.
#[derive(Clone, Debug, Serialize)]
pub struct Checkpoint {
    /// [`run_digest`] of the scene file's text and the run's cap: a checkpoint resumes only
    /// its own scene, run as it was.
    pub scene_digest: u64,
    /// The eruption in progress, or the next one to start.
    pub eruption: usize,
    /// The DEM so far (every finished eruption's deposit added).
    pub dem: Heightfield,
    /// Total thickness so far, row-major over the DEM (stored as its runs of lava,
    /// [`lava_runs`]).
    #[serde(serialize_with = "lava_runs::serialize")]
    pub total_thickness: Vec<f32>,
    pub reports: Vec<EruptionReport>,
    pub in_progress: Option<InProgress>,
    /// Metres per model length (the particle spacing), to draw and export particles.
    pub spacing_m: f64,
    /// The model's temperature scale (eq. 12).
    pub t_max: f64,
}

/// [`Checkpoint`] as it is stored, its total thickness as runs of lava: expanded only once
/// their length is checked against the DEM's ([`lava_runs::expand`]).
#[derive(Deserialize)]
struct Stored {
    scene_digest: u64,
    eruption: usize,
    dem: Heightfield,
    total_thickness: lava_runs::Runs,
    reports: Vec<EruptionReport>,
    in_progress: Option<InProgress>,
    spacing_m: f64,
    t_max: f64,
}

/// FNV-1a 64 of a text.
pub fn digest(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The digest a run's checkpoints carry: of the scene's text (with the `run` flags appended
/// to it, [`crate::campaign::Overrides`]) and of the model time every eruption is capped at
/// (`--quick`), so that a resume with another cap is refused instead of ending a campaign of
/// capped eruptions with full ones (or the reverse). Without a cap, the digest of the text.
///
/// ```
/// use lavascape::campaign::checkpoint::{digest, run_digest};
/// assert_eq!(run_digest("[dem]", None), digest("[dem]"));
/// assert_ne!(run_digest("[dem]", Some(5000.0)), digest("[dem]"));
/// assert_ne!(run_digest("[dem]", Some(5000.0)), run_digest("[dem]", Some(2500.0)));
/// ```
pub fn run_digest(scene_source: &str, max_model_time: Option<f64>) -> u64 {
    match max_model_time {
        None => digest(scene_source),
        Some(cap) => digest(&format!(
            "{scene_source}\n# every eruption capped at {cap:?} model time units"
        )),
    }
}

/// A checkpoint to save, borrowing the campaign's state: encoded field for field as
/// [`Checkpoint`] is (and read back as one), without copying the DEM and the thickness (on a
/// 10,000 x 10,000 DEM 800 MB, which a copy and an encoded buffer doubled twice).
#[derive(Debug, Serialize)]
pub struct CheckpointOf<'a> {
    pub scene_digest: u64,
    pub eruption: usize,
    pub dem: &'a Heightfield,
    #[serde(serialize_with = "lava_runs::serialize")]
    pub total_thickness: &'a [f32],
    pub reports: &'a [EruptionReport],
    pub in_progress: Option<InProgress>,
    pub spacing_m: f64,
    pub t_max: f64,
}

impl CheckpointOf<'_> {
    /// Writes the checkpoint atomically, encoded straight into the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        atomic::write_atomic(path, |w| {
            use std::io::Write;
            w.write_all(MAGIC)
                .and_then(|()| w.write_all(&VERSION.to_le_bytes()))
                .map_err(|e| Error::io(path, e))?;
            postcard::to_io(self, &mut *w)
                .map_err(|e| Error::format(path, format!("could not write the checkpoint: {e}")))?;
            Ok(())
        })
    }
}

impl Checkpoint {
    /// Writes the checkpoint atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        CheckpointOf {
            scene_digest: self.scene_digest,
            eruption: self.eruption,
            dem: &self.dem,
            total_thickness: &self.total_thickness,
            reports: &self.reports,
            in_progress: self.in_progress.clone(),
            spacing_m: self.spacing_m,
            t_max: self.t_max,
        }
        .save(path)
    }

    /// Whether this checkpoint was saved by the scene of this source text (with the
    /// `run` flags appended to it, [`crate::campaign::Overrides`]) run with this cap on
    /// every eruption's model time ([`run_digest`]).
    pub fn belongs_to(&self, scene_source: &str, max_model_time: Option<f64>) -> bool {
        self.scene_digest == run_digest(scene_source, max_model_time)
    }

    /// Refuses a checkpoint saved by another scene (or by this scene's file before it
    /// changed), and one whose eruption ran with other parameters or another solidification
    /// rule than this lavascape derives from the scene; `what_to_do` ends the message.
    pub fn check_scene(
        &self,
        scene: &Scene,
        max_model_time: Option<f64>,
        path: &Path,
        what_to_do: &str,
    ) -> Result<()> {
        if !self.belongs_to(&scene.source, max_model_time) {
            return Err(Error::format(
                path,
                format!(
                    "this checkpoint belongs to another scene (the scene file, or the --kernel / --dt / \
                     --coarsen / --quick flags of the run, changed); {what_to_do}"
                ),
            ));
        }
        let Some(state) = &self.in_progress else {
            return Ok(());
        };
        let mut changed = Vec::new();
        if state.model != scene.model_params()? {
            changed.push("the model parameters".to_string());
        }
        let solid = scene.solid_params()?;
        if state.solid != solid {
            changed.push(format!(
                "the solidification rule (saved {}, now {})",
                describe(&state.solid),
                describe(&solid)
            ));
        }
        if changed.is_empty() {
            return Ok(());
        }
        Err(Error::format(
            path,
            format!(
                "this checkpoint's eruption ran under other laws than this lavascape derives from the \
                 scene: {} (the checkpoint was written by another version of lavascape); {what_to_do}",
                changed.join(" and ")
            ),
        ))
    }

    /// Reads a checkpoint, refusing other files, other versions and corrupt data.
    pub fn load(path: &Path) -> Result<Checkpoint> {
        if !path.exists() {
            return Err(Error::format(
                path,
                "the checkpoint does not exist (a run writes DIR/checkpoint.bin after each eruption, every [output] checkpoint_every steps and on Ctrl-C)",
            ));
        }
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(path, &bytes)
    }

    /// Decodes a checkpoint from bytes; `path` names it in messages.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Checkpoint> {
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(Error::format(path, "not a lavascape checkpoint"));
        }
        let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if version != VERSION {
            return Err(Error::format(
                path,
                format!(
                    "checkpoint format {version}, this lavascape reads {VERSION} (written by another \
                     version); run the scene again (without --resume) to write a new one"
                ),
            ));
        }
        let corrupt = |e: String| {
            Error::format(
                path,
                format!(
                    "the checkpoint is corrupt ({e}); run the scene again (without --resume) to \
                     write a new one"
                ),
            )
        };
        let s: Stored = postcard::from_bytes(&bytes[12..]).map_err(|e| corrupt(e.to_string()))?;
        let nodes = s.dem.values().len();
        Ok(Checkpoint {
            total_thickness: lava_runs::expand(s.total_thickness, nodes).map_err(corrupt)?,
            scene_digest: s.scene_digest,
            eruption: s.eruption,
            dem: s.dem,
            reports: s.reports,
            in_progress: s.in_progress,
            spacing_m: s.spacing_m,
            t_max: s.t_max,
        })
    }
}

/// A thickness raster as the runs of nodes with lava (the bits of every value but +0.0,
/// runs fewer than [`lava_runs::GAP`] zeros apart joined): a campaign's lava covers a small
/// part of a large DEM, whose checkpoint held 400 MB of zeros on 10^8 nodes. Read back bit
/// for bit.
pub mod lava_runs {
    use serde::{Serialize, Serializer};

    /// Zeros between two runs below which they are stored as one.
    pub const GAP: usize = 8;

    /// The runs of `values`: (first index, the values from it).
    pub fn runs(values: &[f32]) -> Vec<(u64, &[f32])> {
        let mut runs: Vec<(usize, usize)> = Vec::new();
        let mut k = 0;
        while k < values.len() {
            if values[k].to_bits() == 0 {
                k += 1;
                continue;
            }
            let start = k;
            while k < values.len() && values[k].to_bits() != 0 {
                k += 1;
            }
            match runs.last_mut() {
                Some(last) if start - last.1 < GAP => last.1 = k,
                _ => runs.push((start, k)),
            }
        }
        runs.into_iter()
            .map(|(a, b)| (a as u64, &values[a..b]))
            .collect()
    }

    pub fn serialize<S: Serializer>(values: &[f32], s: S) -> Result<S::Ok, S::Error> {
        (values.len() as u64, runs(values)).serialize(s)
    }

    /// The runs as read: the raster's length and (first index, the values from it).
    pub type Runs = (u64, Vec<(u64, Vec<f32>)>);

    /// The raster of `runs`, refused unless it has `nodes` values (its DEM's) and every run
    /// lies within it.
    pub fn expand((len, runs): Runs, nodes: usize) -> Result<Vec<f32>, String> {
        if len != nodes as u64 {
            return Err(format!("a thickness of {len} nodes for a DEM of {nodes}"));
        }
        let mut values = vec![0.0f32; nodes];
        for (start, run) in runs {
            let at = usize::try_from(start)
                .ok()
                .and_then(|a| values.get_mut(a..a.checked_add(run.len())?))
                .ok_or("a run of lava past the end of the DEM")?;
            at.copy_from_slice(&run);
        }
        Ok(values)
    }
}

/// A solidification rule in a line.
fn describe(s: &SolidParams) -> String {
    let window = match s.time {
        Some(t) => format!("{t} model time"),
        None => format!("{} steps", s.steps),
    };
    format!(
        "colder than {} and slower than {} for {window}, woken by a push above {}",
        s.temperature, s.speed, s.wake_force
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{Crs, GeoTransform};

    #[test]
    fn lava_runs_keep_every_nonzero_value_and_join_near_runs() {
        let mut v = vec![0.0f32; 100];
        v[3] = 1.0;
        v[5] = -0.0;
        v[6] = 2.0;
        v[40] = 0.5;
        v[99] = f32::MIN_POSITIVE;
        let runs = lava_runs::runs(&v);
        let starts: Vec<u64> = runs.iter().map(|r| r.0).collect();
        // 3..7 (the zero at 4 kept, -0.0 is lava's bits), 40, 99.
        assert_eq!(starts, [3, 40, 99]);
        assert_eq!(runs[0].1, &v[3..7]);
        let bytes = postcard::to_stdvec(&(v.len() as u64, runs)).expect("encode");
        let read: lava_runs::Runs = postcard::from_bytes(&bytes).expect("decode");
        let back = lava_runs::expand(read.clone(), 100).expect("expand");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&v));
        // Another length than the DEM's, and a run past the end, are refused.
        assert!(lava_runs::expand(read, 99).is_err());
        let bad = (4u64, vec![(2u64, vec![1.0f32, 2.0, 3.0])]);
        assert!(lava_runs::expand(bad, 4).is_err());
    }

    #[test]
    fn a_borrowed_checkpoint_is_written_as_the_owned_one_encodes_and_reads_back() {
        let mut z: Vec<f32> = (0..12).map(|k| k as f32 * 0.5).collect();
        z[3] = f32::NAN;
        let t = GeoTransform::new(10.0, 20.0, 1.0, 2.0).expect("t");
        let dem = Heightfield::new(3, 4, z, t, Crs::local_metres("t"), Some(-9999.0)).expect("d");
        let owned = Checkpoint {
            scene_digest: 7,
            eruption: 2,
            dem,
            total_thickness: [
                0.0,
                0.5,
                -0.0,
                0.0,
                0.0,
                1.25,
                f32::NAN,
                0.0,
                0.0,
                0.0,
                0.0,
                3.0,
            ]
            .to_vec(),
            reports: Vec::new(),
            in_progress: None,
            spacing_m: 1.5,
            t_max: 1000.0,
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("checkpoint.bin");
        CheckpointOf {
            scene_digest: owned.scene_digest,
            eruption: owned.eruption,
            dem: &owned.dem,
            total_thickness: &owned.total_thickness,
            reports: &owned.reports,
            in_progress: None,
            spacing_m: owned.spacing_m,
            t_max: owned.t_max,
        }
        .save(&path)
        .expect("save");
        let mut want = MAGIC.to_vec();
        want.extend_from_slice(&VERSION.to_le_bytes());
        want.extend(postcard::to_stdvec(&owned).expect("encode"));
        assert_eq!(std::fs::read(&path).expect("read"), want);
        let back = Checkpoint::load(&path).expect("load");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.total_thickness), bits(&owned.total_thickness));
        assert_eq!((back.eruption, back.spacing_m), (2, 1.5));
        assert_eq!(back.dem.transform, owned.dem.transform);
        assert!(back.dem.get(3, 0).is_none() && back.dem.get(2, 1) == owned.dem.get(2, 1));
    }
}
