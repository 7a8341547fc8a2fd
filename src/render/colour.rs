//! Lava colour by temperature (eq. 12): each particle emits
//! `r = T / Tmax`, `g = (T / Tmax)^7`, `b = (T / Tmax)^100`, so hot lava is bright yellow-white,
//! cooling lava red, and cold crust dark.

/// RGB in [0, 1] for a temperature on a scale topping at `t_max` (eq. 12).
#[inline]
pub fn lava_colour(t: f64, t_max: f64) -> [f32; 3] {
    let s = (t / t_max).clamp(0.0, 1.0);
    [s as f32, s.powi(7) as f32, s.powi(100) as f32]
}

/// 8-bit sRGB-ish bytes of a colour in [0, 1].
#[inline]
pub fn to_bytes(c: [f32; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equation_twelve_by_hand() {
        assert_eq!(lava_colour(1000.0, 1000.0), [1.0, 1.0, 1.0]);
        assert_eq!(lava_colour(0.0, 1000.0), [0.0, 0.0, 0.0]);
        let c = lava_colour(900.0, 1000.0);
        assert!((c[0] - 0.9).abs() < 1e-6);
        assert!((c[1] - 0.9f32.powi(7)).abs() < 1e-6); // 0.478
        assert!(c[2] < 3e-5); // 0.9^100 = 2.7e-5
        assert_eq!(
            lava_colour(5000.0, 1000.0),
            [1.0, 1.0, 1.0],
            "clamped above Tmax"
        );
    }
}
