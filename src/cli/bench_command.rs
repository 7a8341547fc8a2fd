//! `lavascape bench`: the step kernel's figures on the benchmark block
//! ([`lavascape::particles::block`]), or on a real eruption saved in a checkpoint, as text
//! or JSON.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use lavascape::campaign::Overrides;
use lavascape::campaign::checkpoint::Checkpoint;
use lavascape::campaign::run::restore_eruption;
use lavascape::campaign::scene::{DtSpec, Scene};
use lavascape::particles::block::{BlockSpec, hot_block};
use lavascape::particles::{Emitter, PairKernel, Simulation};

use crate::cli::run_command::quick_model_time;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Fluid particles in the block.
    #[arg(long, default_value_t = 100_000)]
    particles: usize,
    /// Timed steps (after three warm-up steps).
    #[arg(long, default_value_t = 20)]
    steps: u64,
    /// Solid particles in a bed beside the block (out of the fluid's reach).
    #[arg(long, default_value_t = 0)]
    solid: usize,
    /// DEM side in cells (1 m cells); default: what the particles need.
    #[arg(long)]
    dem_size: Option<usize>,
    /// Lava pair kernel: exact (f64, libm exp) or fast (f32 lanes, polynomial exp);
    /// default exact, or the scene's with --checkpoint. With --checkpoint, a checkpoint of
    /// `run --kernel K --dt D` is found with the same flags.
    #[arg(long)]
    kernel: Option<PairKernel>,
    /// With --checkpoint: the time step to time the state at, default the scene's (a
    /// checkpoint of `run --kernel K --dt D` is found with the same flags).
    #[arg(long, requires = "checkpoint", value_name = "auto|DT", value_parser = Overrides::parse_dt)]
    dt: Option<DtSpec>,
    /// With --checkpoint: the checkpoint is of `run --coarsen F` (the state's spacing and
    /// parameters are those of the coarsened scene).
    #[arg(long, requires = "checkpoint", value_name = "F", value_parser = Overrides::parse_coarsen)]
    coarsen: Option<f64>,
    /// Time the steps of a real eruption instead of the block: a checkpoint saved during
    /// one (`[output] checkpoint_every`, or an interrupted run), with --scene.
    #[arg(long, requires = "scene", conflicts_with_all = ["particles", "solid", "dem_size"])]
    checkpoint: Option<PathBuf>,
    /// The scene the checkpoint belongs to.
    #[arg(long, requires = "checkpoint")]
    scene: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
}

/// Peak resident memory of this process, bytes (Linux; None elsewhere).
fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The CPU's model name (Linux: /proc/cpuinfo), so that a benchmark's figures carry the
/// machine they were measured on; "unknown" elsewhere.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .filter(|m| !m.is_empty())
        .unwrap_or_else(|| "unknown".to_string())
}

/// One step, after the emitter's burst when one falls due (as `run` steps).
fn step_with_bursts(sim: &mut Simulation, emitter: Option<&mut Emitter>) {
    if let Some(e) = emitter {
        let dt = sim.next_dt();
        e.emit(sim, dt);
    }
    sim.step();
}

pub fn bench(a: &BenchArgs) -> Result<()> {
    if a.steps == 0 {
        anyhow::bail!("--steps must be at least 1");
    }
    // The block, or the saved eruption with its emitter (bursts fall due as in the run).
    let (mut sim, mut emitter) = match (&a.checkpoint, &a.scene) {
        (Some(ckpt), Some(scene)) => {
            // The scene with the run's flags, as `run` saved it; else the scene as written
            // (--kernel and --dt then only pick what to time its state with).
            let written = Scene::load(scene)?;
            let checkpoint = Checkpoint::load(ckpt)?;
            let overrides = Overrides {
                kernel: a.kernel,
                dt: a.dt.clone(),
                coarsen: a.coarsen,
            };
            let flagged = overrides.apply(&written)?;
            let dt_mode = flagged.time_step()?;
            // A checkpoint of `run --quick` is tied to its cap too: the cap it had, if any.
            let cap_of = |scene: &Scene, o: &Overrides| {
                [None, Some(quick_model_time(o))]
                    .into_iter()
                    .find(|&cap| checkpoint.belongs_to(&scene.source, cap))
            };
            let (scene, cap) = if let Some(cap) = cap_of(&flagged, &overrides) {
                (flagged, cap)
            } else if let Some(f) = a.coarsen {
                // The written scene's spacing is not the state's: nothing to fall back to.
                anyhow::bail!(
                    "{}: not a checkpoint of `run {} --coarsen {f}` with these --kernel and --dt flags; give the flags the run had",
                    ckpt.display(),
                    scene.display()
                );
            } else {
                let cap = cap_of(&written, &Overrides::default()).flatten();
                (written, cap)
            };
            let (mut sim, mut emitter) = restore_eruption(&scene, cap, checkpoint, ckpt)?;
            if let Some(k) = a.kernel {
                sim.kernel = k;
            }
            if a.dt.is_some() {
                sim.dt_mode = dt_mode;
            }
            // Three warm-up steps, as the block takes.
            for _ in 0..3 {
                step_with_bursts(&mut sim, Some(&mut emitter));
            }
            (sim, Some(emitter))
        }
        _ => {
            let particles = (a.particles + a.solid) as f64;
            let need = particles * lavascape::campaign::run::BYTES_PER_PARTICLE as f64;
            if let Some((need, avail)) = lavascape::dem::memory_short(need) {
                anyhow::bail!(
                    "{particles:.0} particles need about {need:.1} GiB and the machine has {avail:.1} GiB available; give fewer --particles or --solid"
                );
            }
            let sim = hot_block(BlockSpec {
                fluid: a.particles,
                solid: a.solid,
                dem_size: a.dem_size,
                kernel: a.kernel.unwrap_or_default(),
            })?;
            let cols = sim.ground.dem().cols();
            if let Some(asked) = a.dem_size.filter(|&d| d < cols) {
                tracing::warn!(
                    "--dem-size {asked} is smaller than the block needs: it runs on a {cols} x \
                     {cols} DEM"
                );
            }
            (sim, None)
        }
    };
    let pairs = sim.directed_pairs();
    let builds0 = sim.counters.list_builds;
    let time0 = sim.time;
    let start = Instant::now();
    for _ in 0..a.steps {
        step_with_bursts(&mut sim, emitter.as_mut());
    }
    let secs = start.elapsed().as_secs_f64();
    let rebuilds = sim.counters.list_builds - builds0;
    let pairs_after = sim.directed_pairs();
    let pairs_per_step = (pairs + pairs_after) as f64 / 2.0;
    let threads = rayon::current_num_threads();
    let step_s = secs / a.steps as f64;
    let ns_pair_core = step_s * 1e9 * threads as f64 / pairs_per_step.max(1.0);
    let all = sim.all_particles();
    let total = all.len();
    let fluid = total - all.solid_count();
    let psteps = fluid as f64 * a.steps as f64 / secs;
    let dem = sim.ground.dem();
    let rss = peak_rss();
    if a.json {
        let v = serde_json::json!({
            "ns_per_pair_per_core": ns_pair_core,
            "particle_steps_per_s": psteps,
            "threads": threads,
            "kernel": sim.kernel.name(),
            "particles": total,
            "fluid_particles": fluid,
            "solid_particles": total - fluid,
            "pairs_per_step": pairs_per_step,
            "steps": a.steps,
            "ms_per_step": step_s * 1e3,
            "dt_mean": (sim.time - time0) / a.steps as f64,
            "list_rebuilds": rebuilds,
            "dormant_particles": sim.dormant_count(),
            "dem_cols": dem.cols(),
            "dem_rows": dem.rows(),
            "peak_rss_bytes": rss,
            "cpu": cpu_model(),
            "simd": lavascape::particles::simd_paths(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{total} particles ({fluid} fluid), DEM {} x {}, {threads} threads, {} steps, {} kernel",
            dem.cols(),
            dem.rows(),
            a.steps,
            sim.kernel.name()
        );
        println!(
            "  CPU {} ({} SIMD paths)",
            cpu_model(),
            lavascape::particles::simd_paths()
        );
        println!("  {:.3} ms per step", step_s * 1e3);
        println!(
            "  {:.0} directed pairs per step ({:.1} per fluid particle)",
            pairs_per_step,
            pairs_per_step / fluid.max(1) as f64
        );
        println!("  {ns_pair_core:.1} ns per directed pair per core");
        println!(
            "  neighbour lists rebuilt {rebuilds} times in {} steps",
            a.steps
        );
        println!("  {psteps:.3e} particle-steps per second");
        if let Some(b) = rss {
            println!("  peak memory {:.1} MiB", b as f64 / 1048576.0);
        }
    }
    Ok(())
}
