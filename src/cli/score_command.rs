//! `score`: a simulated footprint or thickness against a mapped lava flow
//! ([`lavascape::validation::score`]).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use lavascape::validation::{ScoreOptions, agreement_map, flow_lengths, score_cells};

use crate::cli::dem_commands::{ReadArgs, load, load_as_written, parse_xy};

#[derive(Args, Debug)]
pub struct ScoreArgs {
    /// The simulated raster (e.g. a run's thickness.tif or eruption_K/footprint.tif).
    sim: PathBuf,
    /// The mapped flow: a 0/1 mask (e.g. lavaflow_mask.asc) or a thickness raster. The
    /// reader's flags below (--cell-size, --origin, --epsg, ...) apply to it, for a mask
    /// without georeferencing.
    real: PathBuf,
    #[command(flatten)]
    real_read: ReadArgs,
    /// A simulated cell is lava where its value exceeds this (metres for a thickness).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    sim_threshold: f64,
    /// A mapped cell is lava where its value exceeds this.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    real_threshold: f64,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
    /// Also draw the agreement (green both, orange simulated only, blue mapped only) to
    /// this PNG, cropped to the lava.
    #[arg(long)]
    map: Option<PathBuf>,
    /// A vent "X,Y" in map coordinates (repeat for several): also compare how far the
    /// simulated and the mapped lava reach from it (the farthest lava cell connected to a
    /// vent, on each raster's own grid).
    #[arg(long, value_parser = parse_xy, allow_hyphen_values = true)]
    vent: Vec<(f64, f64)>,
}

pub fn run(a: &ScoreArgs) -> Result<()> {
    let opts = ScoreOptions {
        sim_threshold: a.sim_threshold,
        real_threshold: a.real_threshold,
    };
    // Before any file is read.
    opts.check()?;
    if let Some(map) = &a.map {
        crate::cli::render_command::check_png_output(map, &[&a.sim, &a.real])?;
    }
    let sim = load_as_written(&a.sim)?.dem;
    if let Some(kind) = lavascape::dem::format::vector_kind(&a.real) {
        // The grid it goes with is the simulated raster's: the command, filled in.
        anyhow::bail!(
            "{}: {}",
            a.real.display(),
            lavascape::dem::format::vector_refusal(
                &a.real,
                kind,
                Some(&sim),
                "and score against OUT.tif"
            )
        );
    }
    let loaded = load(&a.real, &a.real_read)?;
    let unplaced = loaded
        .warnings
        .iter()
        .any(|w| w.remedy.is_some_and(lavascape::dem::Remedy::places));
    let real = loaded.dem;
    let vents: Vec<[f64; 2]> = a.vent.iter().map(|&(x, y)| [x, y]).collect();
    // A flow length is measured from a vent on the flow's raster: one off a raster (a typo,
    // another CRS) would be measured from the lava nearest to it, however far.
    for v in &vents {
        for (raster, path) in [(&sim, &a.sim), (&real, &a.real)] {
            let (x0, y0, x1, y1) = raster.bounds();
            if !(x0..=x1).contains(&v[0]) || !(y0..=y1).contains(&v[1]) {
                anyhow::bail!(
                    "--vent {},{} is outside {} (x {x0:.1}..{x1:.1}, y {y0:.1}..{y1:.1}); give the \
                     vent in the rasters' map coordinates",
                    v[0],
                    v[1],
                    path.display()
                );
            }
        }
    }
    let (s, cells) = score_cells(&sim, &real, &opts).map_err(|e| {
        let hint = if unplaced {
            "; the mapped raster has no georeferencing: place it with --cell-size and --origin"
        } else {
            ""
        };
        anyhow::anyhow!("{} vs {}: {e}{hint}", a.sim.display(), a.real.display())
    })?;
    if s.cells_compared > 0 {
        let every = |lava: u64, flag: &str, value: f64, raster: &str| {
            // A negative threshold under every value: no lava thickness or 0/1 mask means
            // that (a positive one that every cell exceeds can be a flow that fills the grid).
            if value < 0.0 && lava == s.cells_compared {
                eprintln!(
                    "warning: every one of the {} cells compared counts as {raster} lava: {flag} {value} is below every value of that raster, so its footprint is the whole grid; a thickness or a 0/1 mask takes 0 (the default)",
                    s.cells_compared
                );
            }
        };
        every(
            s.true_positive + s.false_positive,
            "--sim-threshold",
            a.sim_threshold,
            "simulated",
        );
        every(
            s.true_positive + s.false_negative,
            "--real-threshold",
            a.real_threshold,
            "mapped",
        );
    }
    if let Some(path) = &a.map {
        let img = agreement_map(&cells, real.cols(), 900);
        lavascape::campaign::outputs::write_png(path, &img)?;
    }
    let lengths = (!vents.is_empty()).then(|| flow_lengths(&sim, &real, &opts, &vents));
    if a.json {
        let mut v = serde_json::to_value(&s)?;
        if let (Some(l), Some(obj)) = (lengths, v.as_object_mut()) {
            obj.insert("sim_flow_length_m".into(), l.sim_m.into());
            obj.insert("real_flow_length_m".into(), l.real_m.into());
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "Jaccard {:.4} (Q-LavHA fitting index), Dice {:.4}, sensitivity {:.4}, precision {:.4}",
        s.jaccard, s.dice, s.sensitivity, s.precision
    );
    println!(
        "cells: {} lava in both, {} simulated only, {} mapped only, {} neither ({} compared{})",
        s.true_positive,
        s.false_positive,
        s.false_negative,
        s.true_negative,
        s.cells_compared,
        if s.resampled {
            ", simulation resampled onto the mapped grid"
        } else {
            ""
        }
    );
    println!(
        "areas: simulated {:.0} m^2, mapped {:.0} m^2, overlap {:.0} m^2; underestimation {:.4}, overestimation {:.4}",
        s.sim_area_m2, s.real_area_m2, s.overlap_area_m2, s.underestimation, s.overestimation
    );
    if s.real_lava_outside_sim > 0 {
        eprintln!(
            "warning: {} of the {} mapped lava cells ({:.0} m^2) lie off the simulated raster and count as missed; run the simulation on a DEM that covers the mapped flow",
            s.real_lava_outside_sim,
            s.true_positive + s.false_negative,
            s.real_lava_outside_sim as f64 * s.cell_area_m2
        );
    }
    if let Some(l) = lengths {
        println!(
            "flow length from the vent: simulated {:.0} m, mapped {:.0} m (simulated / mapped {:.3})",
            l.sim_m,
            l.real_m,
            if l.real_m > 0.0 {
                l.sim_m / l.real_m
            } else {
                f64::NAN
            }
        );
    }
    Ok(())
}
