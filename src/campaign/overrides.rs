//! Command-line overrides of a scene's numerics (`lavascape run --kernel K --dt D
//! --coarsen F`): the speed/accuracy settings of docs/tradeoff.md without a copy of the
//! scene file.
//!
//! Reads: a [`Scene`] (and, for `--coarsen` where the scene sets no `[model] spacing_m`,
//! its DEM's cell width: the spacing it runs at). Writes: the same scene with `[model]
//! kernel`, `[time] dt` or the particle spacing replaced, and a line naming the overrides
//! appended to its source text, so that a checkpoint saved with one set of flags is refused
//! by a run with another.

use crate::campaign::scene::{DtSpec, Scene};
use crate::error::{Error, Result};
use crate::particles::PairKernel;

/// Settings that replace the scene's own; `None` keeps the scene's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Replaces `[model] kernel`.
    pub kernel: Option<PairKernel>,
    /// Replaces `[time] dt` ("auto" or a step in model time units).
    pub dt: Option<DtSpec>,
    /// Runs the scene with this many times fewer particles: the spacing x F^(1/3), the same
    /// eruption in cubic metres and seconds ([`crate::campaign::rescale::at_spacing`]), the
    /// parameters physically similar to the scene's own particles (or to its
    /// `similar_to_spacing_m` where it has one): docs/tradeoff.md, "Physically similar
    /// coarse runs".
    pub coarsen: Option<f64>,
}

impl Overrides {
    /// Parses a `--dt` value: `auto` or a positive number.
    pub fn parse_dt(s: &str) -> std::result::Result<DtSpec, String> {
        if s == "auto" {
            return Ok(DtSpec::Word(s.to_string()));
        }
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(DtSpec::Fixed(v)),
            _ => Err(format!(
                "{s:?} is not a time step: give \"auto\" or a positive number of model time \
                 units (0.5 is the largest stable one at the paper's parameters)"
            )),
        }
    }

    /// Parses a `--coarsen` value: a finite number of at least 1.
    pub fn parse_coarsen(s: &str) -> std::result::Result<f64, String> {
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 1.0 => Ok(v),
            _ => Err(format!(
                "{s:?} is not a coarsening: give how many times fewer particles to run with, \
                 a number of at least 1 (docs/tradeoff.md: 2.83 costs a tenth and keeps a \
                 footprint Jaccard of 0.9 on 5,000 units of a finely resolved paper cone); \
                 for more particles set [model] spacing_m and similar_to_spacing_m in the \
                 scene"
            )),
        }
    }

    /// `scene` with these settings in place of its own; the scene as it was when nothing
    /// is overridden.
    ///
    /// ```
    /// use lavascape::campaign::{Overrides, Scene};
    /// use lavascape::particles::PairKernel;
    /// let text = "[terrain]\ndem = \"cone.tif\"\n[[eruption]]\nvent_cell = [1.0, 1.0]\n\
    ///             steps = 100\nparticles_per_burst = 1\nburst_interval_steps = 10\n";
    /// let scene = Scene::from_toml(text, std::path::Path::new(".")).unwrap();
    /// let o = Overrides {
    ///     kernel: Some(PairKernel::Fast),
    ///     dt: Some(Overrides::parse_dt("0.5").unwrap()),
    ///     coarsen: None,
    /// };
    /// let fast = o.apply(&scene).unwrap();
    /// assert_eq!(fast.pair_kernel().unwrap(), PairKernel::Fast);
    /// assert!(fast.source.ends_with("# lavascape run --kernel fast --dt 0.5\n"));
    /// ```
    pub fn apply(&self, scene: &Scene) -> Result<Scene> {
        if *self == Overrides::default() {
            return Ok(scene.clone());
        }
        let mut s = scene.clone();
        let mut flags = String::new();
        if let Some(k) = self.kernel {
            s.model.kernel = Some(k.name().to_string());
            flags.push_str(&format!(" --kernel {}", k.name()));
        }
        if let Some(dt) = &self.dt {
            s.time.dt = dt.clone();
            flags.push_str(&format!(" --dt {dt}"));
        }
        if let Some(f) = self.coarsen {
            s = coarsened(&s, f)?;
            flags.push_str(&format!(" --coarsen {f}"));
        }
        s.time_step()
            .map_err(|e| Error::invalid(format!("--dt: {e}")))?;
        if !s.source.ends_with('\n') {
            s.source.push('\n');
        }
        s.source.push_str(&format!("# lavascape run{flags}\n"));
        Ok(s)
    }
}

/// `scene` with `f` times fewer particles, physically similar to its own.
fn coarsened(scene: &Scene, f: f64) -> Result<Scene> {
    let base = match scene.model.spacing_m {
        Some(l) => l,
        None => {
            crate::campaign::run::load_terrain(scene)?
                .transform
                .cell_width
        }
    };
    let units = crate::campaign::run::units_at(scene, base)?;
    let similar_to = scene.model.similar_to_spacing_m.unwrap_or(base);
    let spacing = base * f.cbrt();
    let coarse = crate::campaign::rescale::at_spacing(
        &scene.with_run_lengths_in_steps(&units),
        base,
        spacing,
        Some(similar_to),
        None,
    );
    // A coarsening past the eruption's own size (a particle larger than the whole flow)
    // would run and deposit nonsense: refused.
    let coarse_units = crate::campaign::run::units_at(&coarse, spacing)?;
    for (k, e) in coarse.eruption.iter().enumerate() {
        let n = crate::campaign::run::max_particles(e, &coarse_units);
        if n < MIN_COARSE_PARTICLES {
            return Err(Error::invalid(format!(
                "--coarsen {f}: eruption {} would be {n:.0} particle(s) of {spacing:.3} m, and a \
                 flow needs at least {MIN_COARSE_PARTICLES:.0}; give a smaller F",
                k + 1
            )));
        }
    }
    Ok(coarse)
}

/// The fewest particles `--coarsen` leaves an eruption.
const MIN_COARSE_PARTICLES: f64 = 10.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::checkpoint::digest;

    fn scene(extra: &str) -> Scene {
        let text = format!(
            "[terrain]\ndem = \"cone.tif\"\n{extra}[[eruption]]\nvent_cell = [1.0, 1.0]\nsteps = 100\nparticles_per_burst = 1\nburst_interval_steps = 10\n"
        );
        Scene::from_toml(&text, std::path::Path::new(".")).expect("scene")
    }

    #[test]
    fn overrides_replace_the_scenes_settings_and_change_its_digest() {
        let plain = scene("");
        let o = Overrides {
            kernel: Some(PairKernel::Fast),
            dt: Some(DtSpec::Fixed(0.5)),
            coarsen: None,
        };
        let over = o.apply(&plain).expect("apply");
        assert_eq!(over.pair_kernel().expect("kernel"), PairKernel::Fast);
        assert_eq!(
            over.time_step().expect("dt"),
            crate::particles::TimeStep::Fixed(0.5)
        );
        // A checkpoint of the plain scene is not one of the overridden run, and back.
        assert_ne!(digest(&plain.source), digest(&over.source));
        // The same flags give the same digest: --resume with them continues.
        assert_eq!(
            digest(&over.source),
            digest(&o.apply(&plain).expect("again").source)
        );
        // Other flags, another digest.
        let exact = Overrides {
            kernel: Some(PairKernel::Exact),
            dt: Some(DtSpec::Fixed(0.5)),
            coarsen: None,
        };
        assert_ne!(
            digest(&over.source),
            digest(&exact.apply(&plain).expect("exact").source)
        );
        // No flags: the scene itself, digest and all.
        let none = Overrides::default().apply(&plain).expect("none");
        assert_eq!(none.source, plain.source);
    }

    #[test]
    fn a_flag_that_repeats_the_scene_still_overrides_it() {
        // The scene says fast; --kernel fast changes nothing of the run, but it is written
        // down (the digest changes), so --resume must repeat it.
        let fast = scene("[model]\nkernel = \"fast\"\n");
        let o = Overrides {
            kernel: Some(PairKernel::Fast),
            dt: None,
            coarsen: None,
        };
        let over = o.apply(&fast).expect("apply");
        assert_eq!(over.pair_kernel().expect("kernel"), PairKernel::Fast);
        assert!(over.source.ends_with("# lavascape run --kernel fast\n"));
    }

    #[test]
    fn coarsen_runs_fewer_physically_similar_particles_of_the_same_eruption() {
        let own = scene("[model]\nspacing_m = 0.5\n");
        let own = Scene {
            eruption: vec![crate::campaign::scene::EruptionSpec {
                steps: Some(1000.0),
                ..own.eruption[0].clone()
            }],
            ..own
        };
        let o = Overrides {
            coarsen: Some(8.0),
            ..Default::default()
        };
        let c = o.apply(&own).expect("coarsen");
        assert_eq!(c.model.spacing_m, Some(1.0), "0.5 m x 8^(1/3)");
        assert_eq!(
            c.model.similar_to_spacing_m,
            Some(0.5),
            "the scene's own particles"
        );
        let e = &c.eruption[0];
        // 1 particle per burst stays 1 (an eighth rounds up to the one particle a burst
        // has), the interval 8 x longer to keep the volume rate, times the time unit's
        // sqrt(1/2); 1,000 steps x sqrt(1/2).
        assert_eq!(e.particles_per_burst, Some(1));
        let k = e.burst_interval_steps.expect("interval");
        assert!((k - 10.0 * 8.0 / 2f64.sqrt()).abs() < 1e-9, "interval {k}");
        assert!((e.steps.expect("steps") - 1000.0 / 2f64.sqrt()).abs() < 1e-9);
        assert!(c.source.ends_with("# lavascape run --coarsen 8\n"));
        assert_ne!(digest(&c.source), digest(&own.source));
        // Past the eruption's own size: 100 particles at 0.5 m are 12.5 at 1 m, 1.6 at 2 m.
        let e = Overrides {
            coarsen: Some(64.0),
            ..Default::default()
        }
        .apply(&own)
        .expect_err("two particles");
        assert!(
            e.to_string().contains("at least 10") && e.to_string().contains("smaller F"),
            "{e}"
        );
        // A scene already similar to finer particles stays similar to those.
        let similar = Scene {
            eruption: own.eruption.clone(),
            ..scene("[model]\nspacing_m = 2.0\nsimilar_to_spacing_m = 0.5\n")
        };
        let c = o.apply(&similar).expect("coarsen");
        assert_eq!(c.model.spacing_m, Some(4.0));
        assert_eq!(c.model.similar_to_spacing_m, Some(0.5));
        // Without a spacing the DEM's cell width is the scene's: the DEM must be there.
        let e = o.apply(&scene("")).expect_err("no cone.tif");
        assert!(e.to_string().contains("cone.tif"), "{e}");
    }

    #[test]
    fn bad_coarsenings_are_refused_with_what_to_give() {
        for bad in ["0.5", "0", "-2", "nan", "inf", "x", ""] {
            let e = Overrides::parse_coarsen(bad).expect_err(bad);
            assert!(
                e.contains("at least 1") && e.contains("spacing_m"),
                "{bad}: {e}"
            );
        }
        assert_eq!(Overrides::parse_coarsen("2.83"), Ok(2.83));
        assert_eq!(Overrides::parse_coarsen("1"), Ok(1.0));
    }

    #[test]
    fn bad_dt_values_are_refused_with_what_to_give() {
        for bad in ["0", "-1", "nan", "inf", "fast", ""] {
            let e = Overrides::parse_dt(bad).expect_err(bad);
            assert!(e.contains("auto") && e.contains("positive"), "{bad}: {e}");
        }
        assert_eq!(Overrides::parse_dt("0.25"), Ok(DtSpec::Fixed(0.25)));
        assert_eq!(
            Overrides::parse_dt("auto"),
            Ok(DtSpec::Word("auto".to_string()))
        );
    }
}
