//! A scene at another particle spacing: the same eruption in cubic metres and seconds, with
//! fewer or more particles (`lavascape run --coarsen F`, and every level of
//! `lavascape tradeoff`).
//!
//! Reads: a [`Scene`] whose run lengths are in steps ([`Scene::with_run_lengths_in_steps`])
//! and its own spacing L0 (metres). Writes: the scene at spacing L, nothing else changed:
//! - `[model] spacing_m` = L and `similar_to_spacing_m` as asked (the parameters and the
//!   solidification rule rescaled to keep the physical values of particles of that many
//!   metres, [`physically_similar`] and [`similar_solid`]);
//! - bursts: `particles_per_burst` x (L0 / L)^3 particles, rounded, every
//!   `burst_interval_steps` x sqrt(L0 / L) units (the model time unit is sqrt(g L / 9.81) s,
//!   [`crate::campaign::units::Units`]), the interval stretched by the rounding's ratio where
//!   the count is not whole, so that the volume rate stays; a rate in m^3/s is already
//!   physical;
//! - `steps` and `emission_steps` x sqrt(L0 / L);
//! - point vents keep their radius in metres (`vent_radius_m`, by default that of the
//!   scene's own spacing): a finer run fills the same vent in more layers.
//!
//! [`physically_similar`]: crate::campaign::units::physically_similar
//! [`similar_solid`]: crate::campaign::units::similar_solid

use crate::campaign::scene::Scene;

/// `scene` (spacing `base_spacing` m) at `spacing_m`, its parameters physically similar to
/// particles of `similar_to_m` metres where given, every eruption capped at `cap` model time
/// units of the scene's own spacing first.
///
/// ```
/// use lavascape::campaign::{Scene, rescale::at_spacing};
/// let text = "[terrain]\ndem = \"cone.tif\"\n[[eruption]]\nvent_cell = [1.0, 1.0]\n\
///             steps = 1000\nparticles_per_burst = 25\nburst_interval_steps = 250\n";
/// let scene = Scene::from_toml(text, std::path::Path::new(".")).unwrap();
/// // Twice the spacing: an eighth of the particles per burst, the time unit sqrt(2) longer.
/// let coarse = at_spacing(&scene, 1.0, 2.0, Some(1.0), None);
/// let e = &coarse.eruption[0];
/// assert_eq!(e.particles_per_burst, Some(3));
/// // 25 / 8 = 3.125 rounds to 3: the interval shrinks by 3 / 3.125 to keep the volume rate.
/// let k = e.burst_interval_steps.unwrap();
/// assert!((k - 250.0 / 2f64.sqrt() * 3.0 / 3.125).abs() < 1e-9);
/// assert_eq!(coarse.model.similar_to_spacing_m, Some(1.0));
/// ```
pub fn at_spacing(
    scene: &Scene,
    base_spacing: f64,
    spacing_m: f64,
    similar_to_m: Option<f64>,
    cap: Option<f64>,
) -> Scene {
    let mut s = scene.clone();
    let ratio = base_spacing / spacing_m;
    let time = ratio.sqrt();
    s.model.spacing_m = Some(spacing_m);
    s.model.similar_to_spacing_m = similar_to_m;
    for e in &mut s.eruption {
        // A length in seconds (`run_s`) is the same at every spacing; the callers turn it
        // into steps first, so that `cap` applies.
        let steps = e.steps.map(|t| cap.map_or(t, |c| t.min(c)));
        e.emission_steps = e
            .emission_steps
            .map(|m| steps.map_or(m, |t| m.min(t)) * time);
        e.steps = steps.map(|t| t * time);
        if let (Some(n), Some(k)) = (e.particles_per_burst, e.burst_interval_steps) {
            let exact = n as f64 * ratio.powi(3);
            let whole = exact.round().max(1.0);
            // Where the count is whole (every tradeoff level of a scene whose bursts are),
            // the interval is left as it was computed before this correction existed.
            let stretch = if (whole - exact).abs() > 1e-9 * exact {
                whole / exact
            } else {
                1.0
            };
            e.particles_per_burst = Some(whole as u32);
            e.burst_interval_steps = Some(k * time * stretch);
        }
        // The vents keep their size in metres (by default a number of spacings).
        if e.fissure.is_none() {
            e.vent_radius_m = Some(
                e.vent_radius_m
                    .unwrap_or(crate::particles::vents::DEFAULT_VENT_RADIUS * base_spacing),
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::units::Units;

    /// Cubic metres per second a burst schedule emits at spacing `l`.
    fn rate(n: u32, k: f64, l: f64) -> f64 {
        let u = Units::new(l, 0.005, 0.77);
        n as f64 * u.particle_volume_m3 / (k * u.time_s)
    }

    #[test]
    fn a_coarser_scene_emits_the_same_cubic_metres_per_second() {
        let text = "[terrain]\nsynthetic = \"plane\"\nsize = 40\n[[eruption]]\nvent_cell = [20, 20]\nparticles_per_burst = 25\nburst_interval_steps = 250\nsteps = 8000\n";
        let s = Scene::from_toml(text, std::path::Path::new(".")).expect("scene");
        let r0 = rate(25, 250.0, 1.0);
        // Whole counts (25 / 2.5 = 10) and counts that round (25 / 2.83 = 8.84 -> 9, 25 / 3
        // = 8.33 -> 8, 25 / 100 -> 1): the volume rate stays either way.
        for f in [2.5, 2f64.powf(1.5), 3.0, 100.0] {
            let l = f64::cbrt(f);
            let c = at_spacing(&s, 1.0, l, Some(1.0), None);
            let e = &c.eruption[0];
            let (n, k) = (
                e.particles_per_burst.expect("n"),
                e.burst_interval_steps.expect("k"),
            );
            assert_eq!(n, (25.0 / f).round().max(1.0) as u32, "F {f}");
            let r = rate(n, k, l);
            assert!((r - r0).abs() < 1e-12 * r0, "F {f}: {r} vs {r0} m^3/s");
            // The same seconds: steps x the time unit.
            let u = |l: f64| Units::new(l, 0.005, 0.77).time_s;
            let secs = e.steps.expect("steps") * u(l);
            assert!((secs - 8000.0 * u(1.0)).abs() < 1e-9 * secs, "F {f}");
            assert_eq!(e.vent_radius_m, Some(2.0 * 2f64.sqrt()));
        }
        // A whole count keeps the interval exactly as sqrt(L0 / L) makes it.
        let c = at_spacing(&s, 1.0, 0.5, None, None);
        let k = c.eruption[0].burst_interval_steps.expect("k");
        assert_eq!(k, 250.0 * 2f64.sqrt());
        assert_eq!(c.eruption[0].particles_per_burst, Some(200));
    }
}
