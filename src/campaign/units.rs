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

#[cfg(test)]
mod tests {
    use super::*;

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
