//! Command-line interface: one clap parser for every command, one file per command group.

mod bench_command;
mod calibrate_command;
mod dem_commands;
mod ensemble_command;
mod new_scene_command;
mod progress;
mod render_command;
mod run_command;
mod score_command;
mod tradeoff_command;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// lavascape: volcanic terrain evolution with the particle lava model of Oda et al.
#[derive(Parser, Debug)]
#[command(name = "lavascape", version, about, long_about = None)]
pub struct Cli {
    /// Worker threads (default: RAYON_NUM_THREADS, else all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    /// Print only errors.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Describe a DEM: size, cell size and its unit, origin, CRS, nodata, elevation range, its
    /// main summits by prominence, and why `run` would refuse it as a scene's terrain (not in
    /// metres).
    Info {
        /// The DEM file (.tif, .asc or .png).
        dem: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        read: dem_commands::ReadArgs,
    },
    /// Convert a DEM between GeoTIFF (.tif), ESRI ASCII grid (.asc) and 16-bit PNG (.png).
    Convert {
        /// The DEM to read (.tif, .asc or .png).
        input: PathBuf,
        /// The file to write; its extension picks the format. Never the input.
        output: PathBuf,
        #[command(flatten)]
        read: dem_commands::ReadArgs,
    },
    /// Draft a scene for a DEM: one eruption from the crater by its summit, or the summit,
    /// or --vent, sized to the DEM, every key commented, the DEM's other summits and their
    /// craters listed for a vent elsewhere; checked as `run` checks a scene.
    NewScene(new_scene_command::NewSceneArgs),
    /// Run a scene's eruptions and write DIR/report.json.
    Run {
        /// The scene file (TOML; its keys: README.md, "Scenes"; `new-scene` drafts one,
        /// examples/*.toml are others).
        scene: PathBuf,
        /// Output folder (default: the scene's [output] dir, else out/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Cap each eruption at 5000 model time units (of the scene's own spacing with
        /// --coarsen): the same scene in seconds.
        #[arg(long)]
        quick: bool,
        /// Continue from DIR/checkpoint.bin.
        #[arg(long)]
        resume: bool,
        #[command(flatten)]
        flags: run_command::SceneFlags,
    },
    /// Render a saved state (a run folder or a checkpoint) as a PNG.
    Render(render_command::RenderArgs),
    /// Time the step kernel on a block of hot lava: ns per pair, particle-steps per second.
    Bench(bench_command::BenchArgs),
    /// Run a scene at several particle spacings and time steps: wall time against error
    /// (DIR/tradeoff.csv, DIR/tradeoff.png).
    Tradeoff(tradeoff_command::TradeoffArgs),
    /// Run a scene several times, each member's vents a millionth of a kelvin hotter than the
    /// last: the fraction of members whose lava covers each node (DIR/inundation.tif), their
    /// mean thickness and how well the members' footprints agree (DIR/ensemble.json).
    Ensemble(ensemble_command::EnsembleArgs),
    /// Score a simulated footprint against a mapped lava flow: Jaccard, Dice, areas.
    Score(score_command::ScoreArgs),
    /// Search model parameters to match a mapped flow (Nelder-Mead on log-parameters).
    Calibrate(calibrate_command::CalibrateArgs),
    /// Reconstruct the surface under a mapped lava flow (Laplace interpolation from the
    /// terrain around it): a pre-eruption DEM from a post-eruption one.
    RemoveFlow {
        /// The post-eruption DEM (the flow is in it).
        post: PathBuf,
        /// The flow's outline on the same grid (cells > 0.5 are lava).
        #[arg(long)]
        mask: PathBuf,
        /// Where to write the pre-eruption DEM (.tif, .asc or .png).
        #[arg(long)]
        out: PathBuf,
        /// Also write the flow's thickness (post - pre) here.
        #[arg(long)]
        thickness: Option<PathBuf>,
        #[command(flatten)]
        read: dem_commands::ReadArgs,
    },
    /// Generate a synthetic terrain (paper-cone, plane, incline).
    Terrain {
        #[arg(value_enum)]
        kind: dem_commands::TerrainKind,
        /// The file to write (.tif, .asc or .png).
        output: PathBuf,
        #[command(flatten)]
        opts: dem_commands::TerrainArgs,
    },
}

/// Refuses an output folder that is a file, or one where a command that writes many files
/// (`tradeoff`, `ensemble`) would write over one of its inputs, the scene or its DEM:
/// `written(input, out)` says whether it would, both paths canonical.
fn refuse_writing_over_inputs(
    scene_path: &std::path::Path,
    scene: &lavascape::campaign::Scene,
    out: &std::path::Path,
    command: &str,
    written: impl Fn(&std::path::Path, &std::path::Path) -> bool,
) -> anyhow::Result<()> {
    if out.is_file() {
        anyhow::bail!(
            "{}: the output folder is a file; choose another --out",
            out.display()
        );
    }
    let mut inputs = vec![scene_path.to_path_buf()];
    inputs.extend(scene.terrain.dem.iter().map(|d| scene.base_dir.join(d)));
    for input in &inputs {
        let (Ok(i), Ok(o)) = (std::fs::canonicalize(input), std::fs::canonicalize(out)) else {
            continue;
        };
        if written(&i, &o) {
            anyhow::bail!(
                "{}: {command} writes there over its input {}; choose another --out",
                out.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// A closed pipe ends the program quietly, as it ends other command-line tools
/// (`lavascape bench | head -3`): Rust starts programs with SIGPIPE ignored, so the next
/// print to the closed pipe would panic. Files are never pipes: outputs, written through
/// `dem::atomic`, are whole or absent either way.
fn quiet_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: sets one signal's disposition to the default before any thread is started;
    // no handler runs Rust code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Runs the CLI and maps errors to a one-line message and exit code 1.
pub fn main() -> ExitCode {
    quiet_on_a_closed_pipe();
    let cli = Cli::parse();
    let level = if cli.quiet { "error" } else { "warn" };
    let filter = tracing_subscriber::EnvFilter::try_from_env("LAVASCAPE_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .without_time()
        .with_target(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    // The whole command runs on a worker of its own pool: the per-step parallel loops then
    // start from a worker instead of handing each loop from the main thread to the pool and
    // blocking until it returns (two thread switches per loop; 9 % of a one-thread step of
    // the paper scene in the kernel's scheduler, perf). Its workers get the main thread's
    // usual 8 MiB of stack, since the command now runs on one of them. A simulation's step
    // runs its loops on its own team (`particles::team`) of as many threads as this pool.
    let mut pool = rayon::ThreadPoolBuilder::new().stack_size(8 << 20);
    if let Some(n) = cli.threads {
        pool = pool.num_threads(n);
    }
    let pool = match pool.build() {
        Ok(pool) => pool,
        Err(e) => {
            let n = cli
                .threads
                .map_or_else(|| "the".to_string(), |n| n.to_string());
            eprintln!("error: could not start {n} threads: {e}");
            return ExitCode::FAILURE;
        }
    };
    let quiet = cli.quiet;
    let result = pool.install(|| dispatch(cli.command, quiet));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e)
            if matches!(
                e.downcast_ref::<lavascape::Error>(),
                Some(lavascape::Error::Interrupted { .. })
            ) =>
        {
            eprintln!("{e:#}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Runs one subcommand.
fn dispatch(command: Command, quiet: bool) -> anyhow::Result<()> {
    match command {
        Command::Info { dem, json, read } => dem_commands::info(&dem, json, &read),
        Command::Convert {
            input,
            output,
            read,
        } => dem_commands::convert(&input, &output, &read, quiet),
        Command::NewScene(args) => new_scene_command::new_scene(&args, quiet),
        Command::Run {
            scene,
            out,
            quick,
            resume,
            flags,
        } => run_command::run(
            &scene,
            out.as_ref(),
            quick,
            resume,
            &flags.overrides(),
            quiet,
        ),
        Command::Render(args) => render_command::render(&args, quiet),
        Command::Bench(args) => bench_command::bench(&args),
        Command::Score(args) => score_command::run(&args),
        Command::Calibrate(args) => calibrate_command::run(&args, quiet),
        Command::Tradeoff(args) => tradeoff_command::tradeoff(&args, quiet),
        Command::Ensemble(args) => ensemble_command::ensemble(&args, quiet),
        Command::RemoveFlow {
            post,
            mask,
            out,
            thickness,
            read,
        } => dem_commands::remove_flow(&post, &mask, &out, thickness.as_deref(), &read, quiet),
        Command::Terrain { kind, output, opts } => {
            dem_commands::terrain(kind, &output, &opts, quiet)
        }
    }
}
