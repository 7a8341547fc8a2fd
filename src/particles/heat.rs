//! Heat exchange (eqs. 8-10) and the eight-octant air-exposure rule. Rates per model time
//! unit; the stepper multiplies by dt.

/// Conduction from neighbour j to i: k_h (T_j - T_i) w_ij (eq. 8).
#[inline]
pub fn conduction(k_h: f64, t_i: f64, t_j: f64, w_ij: f64) -> f64 {
    k_h * (t_j - t_i) * w_ij
}

/// Cooling to air at temperature 0: -s k_ha T, s = exposed octants / 8 (eq. 9).
#[inline]
pub fn air_cooling(k_ha: f64, exposed_octants: u32, t: f64) -> f64 {
    -(exposed_octants as f64 / 8.0) * k_ha * t
}

/// Cooling to the ground at temperature 0: -k_hg T, once per contact (eq. 10).
#[inline]
pub fn ground_cooling(k_hg: f64, t: f64) -> f64 {
    -k_hg * t
}

/// The octant (0..8) of an offset: bit 0 x >= 0, bit 1 y >= 0, bit 2 z >= 0.
#[inline]
pub fn octant(dx: f64, dy: f64, dz: f64) -> u8 {
    (dx >= 0.0) as u8 | ((dy >= 0.0) as u8) << 1 | ((dz >= 0.0) as u8) << 2
}

/// Number of octants that hold neither another particle nor ground, from an occupancy mask.
#[inline]
pub fn exposed_octants(occupied: u8) -> u32 {
    8 - occupied.count_ones()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_terms_by_hand() {
        assert!((conduction(1e-6, 900.0, 1000.0, 1.0) - 1e-4).abs() < 1e-18);
        assert!(
            conduction(1e-6, 1000.0, 900.0, 1.0) < 0.0,
            "heat flows from hot to cold"
        );
        // Fully exposed particle: -8e-5 T; half exposed: half of that.
        assert!((air_cooling(8e-5, 8, 1000.0) + 0.08).abs() < 1e-15);
        assert!((air_cooling(8e-5, 4, 1000.0) + 0.04).abs() < 1e-15);
        assert_eq!(air_cooling(8e-5, 0, 1000.0), 0.0);
        assert!((ground_cooling(5e-6, 800.0) + 4e-3).abs() < 1e-15);
    }

    #[test]
    fn octants_cover_the_eight_sign_combinations() {
        let mut mask = 0u8;
        for &x in &[-1.0, 1.0] {
            for &y in &[-1.0, 1.0] {
                for &z in &[-1.0, 1.0] {
                    mask |= 1 << octant(x, y, z);
                }
            }
        }
        assert_eq!(mask, 0xff);
        assert_eq!(exposed_octants(mask), 0);
        assert_eq!(
            exposed_octants(1 << octant(0.0, 0.0, -1.0)),
            7,
            "resting on ground below"
        );
        assert_eq!(exposed_octants(0), 8, "alone in the air");
    }
}
