//! Model units <-> physical units.
//!
//! One model length is the particle spacing `c` = `length_m` metres. The model's gravity g
//! (0.005 per step^2 in the paper) and 9.81 m/s^2 fix the time unit: one model time unit is
//! `sqrt(g * length_m / 9.81)` seconds. One particle stands for `length_m^3 x packing`
//! cubic metres, `PACKING` = 0.77 measured on settled deposits.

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
}

impl Units {
    pub fn new(length_m: f64, g_model: f64, packing: f64) -> Self {
        Units {
            length_m,
            time_s: (g_model * length_m / GRAVITY).sqrt(),
            particle_volume_m3: length_m.powi(3) * packing,
        }
    }

    /// Particles per model time unit for a volume rate in m^3/s.
    pub fn particle_rate(&self, rate_m3_s: f64) -> f64 {
        rate_m3_s * self.time_s / self.particle_volume_m3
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
}
