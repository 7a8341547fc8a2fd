//! Command-line overrides of a scene's numerics (`lavascape run --kernel K --dt D`): the
//! speed/accuracy settings of docs/tradeoff.md without a copy of the scene file.
//!
//! Reads: a [`Scene`]. Writes: the same scene with `[model] kernel` and `[time] dt`
//! replaced, and a line naming the overrides appended to its source text, so that a
//! checkpoint saved with one set of flags is refused by a run with another.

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
        s.time_step()
            .map_err(|e| Error::invalid(format!("--dt: {e}")))?;
        if !s.source.ends_with('\n') {
            s.source.push('\n');
        }
        s.source.push_str(&format!("# lavascape run{flags}\n"));
        Ok(s)
    }
}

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
        };
        let over = o.apply(&fast).expect("apply");
        assert_eq!(over.pair_kernel().expect("kernel"), PairKernel::Fast);
        assert!(over.source.ends_with("# lavascape run --kernel fast\n"));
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
