//! Model units <-> physical units.
//!
//! One model length is the particle spacing `c` = `length_m` metres. The model's gravity g
//! (0.005 per step^2 in the paper) and 9.81 m/s^2 fix the time unit: one model time unit is
//! `sqrt(g * length_m / 9.81)` seconds. One particle stands for `length_m^3 x packing`
//! cubic metres, `PACKING` = 0.77 measured on settled deposits.
//!
//! Time compression (`[time] compression = K`): a real eruption lasts days and a model time
//! unit is a fraction of a second, so a scene may emit its schedule K times faster than the
//! real one. The scene's physical times (`duration_s`, `rate_interval_s`) are real; the run
//! emits the same volume in 1/K of the time, at K times the rate, and cools K times faster
//! (the heat exchange constants k_h, k_ha, k_hg times K, see `Scene::model_params`), so that
//! each parcel of lava has lost the same share of its heat when the same share of the volume
//! is out. What this keeps and what it does not is measured in docs/validation.md.

use crate::particles::params::{ModelParams, SolidParams};

/// Volume per particle in units of c^3: the bulk packing the paper's lava settles at,
/// measured by `tests/packing.rs` (0.77-0.78 on a settled pile: layers about 0.75 c apart, about
/// one particle per c^2 in each layer).
pub const PACKING: f64 = 0.77;

/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = 9.81;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Units {
    /// Metres per model length.
    pub length_m: f64,
    /// Seconds per model time unit.
    pub time_s: f64,
    /// Cubic metres per particle.
    pub particle_volume_m3: f64,
    /// Real seconds per second of model time (1: no compression).
    #[serde(default = "one")]
    pub compression: f64,
}

fn one() -> f64 {
    1.0
}

impl Units {
    pub fn new(length_m: f64, g_model: f64, packing: f64) -> Self {
        Units {
            length_m,
            time_s: (g_model * length_m / GRAVITY).sqrt(),
            particle_volume_m3: length_m.powi(3) * packing,
            compression: 1.0,
        }
    }

    /// The same units with real time compressed `k` times.
    pub fn compressed(self, k: f64) -> Self {
        Units {
            compression: k,
            ..self
        }
    }

    /// Particles per model time unit for a real volume rate in m^3/s.
    pub fn particle_rate(&self, rate_m3_s: f64) -> f64 {
        rate_m3_s * self.compression * self.time_s / self.particle_volume_m3
    }

    /// Model time units for a real duration in seconds.
    pub fn model_time(&self, seconds: f64) -> f64 {
        seconds / (self.compression * self.time_s)
    }
}

/// The parameters at spacing `to_m` that give the lava the physical properties `p` gives it
/// at spacing `from_m` (`[model] similar_to_spacing_m`). Without it every spacing keeps the
/// per-particle parameters, and with them per-particle strengths: a coarse flow stops as a
/// thicker layer, the same number of particles deep, and covers less ground
/// (docs/tradeoff.md).
///
/// Model accelerations are physical ones times 9.81 / g at any spacing L (the time unit is
/// sqrt(g L / 9.81) s, [`Units::new`]); with s = from_m / to_m:
/// - cohesion (eq. 4) and the ground's attraction (eq. 11): a layer one particle thick
///   holds a stress of about rho L a, so the same yield stress needs b_d x s;
/// - viscosity between particles (eq. 6): a = k_v dv in model units is nu dv / L^2 with
///   nu ~ b_v L^2 / t ~ b_v L^1.5, so the same nu needs b_v x s^1.5;
/// - the ground's drag (once per contact): a basal stress rho L a ~ b_v L v / t, so the same
///   basal stress for the same speed needs b_v x s^0.5;
/// - conduction (eq. 8): diffusivity k_h L^2 / t, so k_h x s^1.5;
/// - cooling to air (eq. 9) and ground (eq. 10): the heat a surface particle loses per area
///   and second, rho c_p L k T / t, so k_ha and k_hg x s^0.5.
///
/// The repulsion k1 (eq. 3) stays: it keeps the packing ([`PACKING`]) the volumes rest on.
///
/// ```
/// use lavascape::campaign::units::physically_similar;
/// use lavascape::particles::params::ModelParams;
/// let p = ModelParams::paper();
/// let q = physically_similar(&p, 1.0, 4.0);
/// assert!((q.b_d - p.b_d / 4.0).abs() < 1e-15 * p.b_d);
/// assert!((q.b_v - p.b_v / 8.0).abs() < 1e-15 * p.b_v);
/// assert_eq!(q.k1, p.k1);
/// ```
pub fn physically_similar(p: &ModelParams, from_m: f64, to_m: f64) -> ModelParams {
    let f = SimilarityFactors::new(from_m, to_m);
    let mut q = p.clone();
    q.b_d *= f.cohesion;
    q.b_v *= f.bulk;
    q.k_h *= f.bulk;
    q.k_ha *= f.surface;
    q.ground.b_d *= f.cohesion;
    q.ground.b_v *= f.surface;
    q.ground.k_hg *= f.surface;
    q
}

/// The solidification rule at spacing `to_m` with the physical values `p` has at spacing
/// `from_m` (applied with [`physically_similar`] wherever `[model] similar_to_spacing_m`
/// is set). The rule is per particle in model units, so without it a coarse run's crust
/// holds longer than a fine run's: on the paper's whole run at 1.414 m spacing its lava
/// broke its crust 3-5 times per particle against 19-22 at 1 m, and half as much of it
/// stayed fluid (docs/tradeoff.md, "The solidification rule at another spacing"). With
/// s = from_m / to_m:
/// - `speed`, in spacings per model time unit: the same metres per second needs x s^0.5
///   (a model speed is v L / t m/s, and t ~ sqrt(L));
/// - the window, `time` (model time) or `steps` (at a given dt): the same seconds needs x
///   s^0.5, a count of steps rounded up (as [`SolidParams::window_steps`] rounds `time`);
/// - `wake_force`, a pair force: the push a stress of so many pascals gives a particle's
///   face, rho L a, as the cohesion's b_d, so x s;
/// - `temperature` stays (the same temperature scale at every spacing).
///
/// ```
/// use lavascape::campaign::units::similar_solid;
/// use lavascape::particles::SolidParams;
/// let p = SolidParams::default();
/// let q = similar_solid(&p, 1.0, 4.0);
/// assert!((q.wake_force - p.wake_force / 4.0).abs() < 1e-15);
/// assert!((q.speed - p.speed / 2.0).abs() < 1e-15);
/// assert_eq!(q.steps, 100);
/// ```
pub fn similar_solid(p: &SolidParams, from_m: f64, to_m: f64) -> SolidParams {
    let f = SimilarityFactors::new(from_m, to_m);
    SolidParams {
        temperature: p.temperature,
        speed: p.speed * f.surface,
        steps: (p.steps as f64 * f.surface)
            .ceil()
            .clamp(1.0, u32::MAX as f64) as u32,
        time: p.time.map(|t| t * f.surface),
        wake_force: p.wake_force * f.cohesion,
    }
}

/// The factors [`physically_similar`] applies, with s = from_m / to_m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimilarityFactors {
    /// s: the cohesion b_d of the lava and of the ground.
    pub cohesion: f64,
    /// s^1.5: the viscosity b_v and the conduction k_h between particles.
    pub bulk: f64,
    /// s^0.5: the ground's drag b_v and the cooling k_ha and k_hg.
    pub surface: f64,
}

impl SimilarityFactors {
    pub fn new(from_m: f64, to_m: f64) -> Self {
        let s = from_m / to_m;
        SimilarityFactors {
            cohesion: s,
            bulk: s * s.sqrt(),
            surface: s.sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The physical properties the scaling keeps, from the parameters and the units of a
    /// spacing: yield stress (per unit density), viscosity, basal stress per speed,
    /// diffusivity, heat flux per area (per unit density, heat capacity and temperature).
    fn physical(p: &ModelParams, length_m: f64) -> [f64; 7] {
        let u = Units::new(length_m, p.g, PACKING);
        let (l, t) = (u.length_m, u.time_s);
        // A model acceleration a is a l / t^2 in m/s^2; a speed v is v l / t in m/s.
        let accel = l / (t * t);
        [
            l * p.b_d * accel,
            p.b_v * l * l / t,
            l * p.ground.b_v / t,
            p.k_h * l * l / t,
            l * p.k_ha / t,
            l * p.ground.b_d * accel,
            l * p.ground.k_hg / t,
        ]
    }

    #[test]
    fn similar_parameters_keep_the_physical_properties() {
        let p = ModelParams::paper();
        for (from, to) in [(0.315, 1.0), (1.0, 0.5), (3.15, 10.0), (2.0, 2.0)] {
            let q = physically_similar(&p, from, to);
            let (a, b) = (physical(&p, from), physical(&q, to));
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                assert!((x - y).abs() <= 1e-12 * x.abs(), "property {k}: {x} vs {y}");
            }
            assert_eq!(
                (q.k1, q.ground.k1, q.c, q.r_cut),
                (p.k1, p.ground.k1, p.c, p.r_cut)
            );
            assert_eq!((q.a_d, q.a_v, q.a_w, q.b_w), (p.a_d, p.a_v, p.a_w, p.b_w));
        }
        // Without it a coarser spacing has a stronger yield stress: the property changes.
        let (a, b) = (physical(&p, 0.315), physical(&p, 1.0));
        assert!(b[0] > 3.0 * a[0]);
    }

    #[test]
    fn a_similar_solidification_rule_keeps_its_physical_values() {
        // The speed (m/s), the window (s) and the wake force as a stress (per unit density).
        let physical = |p: &SolidParams, l: f64, dt: f64| {
            let u = Units::new(l, ModelParams::paper().g, PACKING);
            let accel = u.length_m / (u.time_s * u.time_s);
            [
                p.speed * u.length_m / u.time_s,
                p.window_steps(dt) as f64 * dt * u.time_s,
                u.length_m * p.wake_force * accel,
            ]
        };
        let by_time = SolidParams {
            time: Some(100.0),
            ..SolidParams::default()
        };
        for p in [SolidParams::default(), by_time] {
            for (from, to) in [(1.0, 2.0f64.powf(0.5)), (1.0, 4.0), (2.0, 1.0)] {
                let q = similar_solid(&p, from, to);
                let (a, b) = (physical(&p, from, 0.5), physical(&q, to, 0.5));
                assert!((a[0] - b[0]).abs() <= 1e-12 * a[0], "speed {a:?} {b:?}");
                assert!((a[2] - b[2]).abs() <= 1e-12 * a[2], "wake {a:?} {b:?}");
                // The window is whole steps: rounded up, by less than one step.
                let step_s = 0.5 * Units::new(to, ModelParams::paper().g, PACKING).time_s;
                assert!(
                    b[1] >= a[1] - 1e-9 && b[1] < a[1] + step_s,
                    "window {a:?} {b:?}"
                );
                assert_eq!(q.temperature, p.temperature);
            }
            assert_eq!(similar_solid(&p, 1.5, 1.5), p);
        }
    }

    #[test]
    fn time_unit_from_gravity() {
        let u = Units::new(1.0, 0.005, 1.0);
        // 0.005 model lengths per unit^2 = 9.81 m/s^2 at 1 m: unit = sqrt(0.005 / 9.81) s.
        assert!((u.time_s - (0.005f64 / 9.81).sqrt()).abs() < 1e-15);
        // 1 m^3/s for 1 s is one particle per 1/time_s units.
        assert!((u.particle_rate(1.0) * (1.0 / u.time_s) - 1.0).abs() < 1e-12);
        let u2 = Units::new(10.0, 0.005, 1.0);
        assert!((u2.time_s / u.time_s - 10f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn compression_keeps_the_volume_of_a_schedule() {
        let u = Units::new(15.0, 0.005, 0.77);
        for k in [1.0, 4.0, 200.0] {
            let c = u.compressed(k);
            // 10 m^3/s for a real hour: the same particles, in 1/k of the model time.
            let particles = c.particle_rate(10.0) * c.model_time(3600.0);
            assert!((particles - 36000.0 / u.particle_volume_m3).abs() < 1e-9 * particles);
            assert!((c.model_time(3600.0) * k - u.model_time(3600.0)).abs() < 1e-9);
        }
    }
}
