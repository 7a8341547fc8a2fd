//! The paper's pair laws (section 2), each coded once. Scalars along the unit vector from
//! j to i: positive pushes i away from j. All in model units.

use crate::particles::params::{GroundParams, ModelParams};

/// Pair temperature: the root mean square sqrt((T_i^2 + T_j^2) / 2), so the hotter (weaker)
/// particle dominates (used in eqs. 4, 6 and 11).
#[inline]
pub fn pair_temperature(t_i: f64, t_j: f64) -> f64 {
    ((t_i * t_i + t_j * t_j) * 0.5).sqrt()
}

/// Cohesion strength k2 = b_d exp(-a_d T_ij) (eq. 4).
#[inline]
pub fn cohesion_k2(p: &ModelParams, t_ij: f64) -> f64 {
    p.b_d * (-p.a_d * t_ij).exp()
}

/// Pressure / volume force f_d(r) (eq. 3): repulsion k1 (c^2 - r^2) inside c, cohesion
/// -k2 (r - c)(R - r)((R - r)/(R - c))^4 between c and R, zero at and beyond R.
#[inline]
pub fn pressure(p: &ModelParams, r: f64, k2: f64) -> f64 {
    if r < p.c {
        p.k1 * (p.c * p.c - r * r)
    } else if r < p.r_cut {
        let q = (p.r_cut - r) / (p.r_cut - p.c);
        -k2 * (r - p.c) * (p.r_cut - r) * q.powi(4)
    } else {
        0.0
    }
}

/// d f_d / d r (eq. 3), signed: negative where the pair stiffens against compression.
#[inline]
pub fn pressure_slope(p: &ModelParams, r: f64, k2: f64) -> f64 {
    if r < p.c {
        -2.0 * p.k1 * r.max(0.0)
    } else if r < p.r_cut {
        // d/dr of -k2 (r - c)(R - r)^5 / (R - c)^4
        let (a, b) = (r - p.c, p.r_cut - r);
        -(k2 * (b.powi(5) - 5.0 * a * b.powi(4)) / (p.r_cut - p.c).powi(4))
    } else {
        0.0
    }
}

/// |d f_d / d r| (eq. 3), the pair stiffness used by the time-step controller.
#[inline]
pub fn pressure_stiffness(p: &ModelParams, r: f64, k2: f64) -> f64 {
    pressure_slope(p, r, k2).abs()
}

/// The pair's block of the stiffness matrix (minus the Jacobian of eq. 3's force on i with
/// respect to x_i), for the offset `d = x_i - x_j` at distance `r < R`:
/// `-f' n n^T - (f / r)(I - n n^T)`, n = d / r. The time-step controller bounds its
/// radial part (`stepper`); `examples/checkpoint_stats.rs` and a test of the controller
/// build the whole matrix from it.
pub fn pressure_jacobian(p: &ModelParams, d: [f64; 3], r: f64, k2: f64) -> [[f64; 3]; 3] {
    let (f, slope) = (pressure(p, r, k2), pressure_slope(p, r, k2));
    let n = [d[0] / r, d[1] / r, d[2] / r];
    let mut a = [[0.0; 3]; 3];
    for (i, row) in a.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            let nn = n[i] * n[j];
            let id = if i == j { 1.0 } else { 0.0 };
            *v = -slope * nn - f / r * (id - nn);
        }
    }
    a
}

/// Viscosity coefficient k_v = b_v exp(-a_v T_ij) (eq. 6).
#[inline]
pub fn viscosity_kv(p: &ModelParams, t_ij: f64) -> f64 {
    p.b_v * (-p.a_v * t_ij).exp()
}

/// k2 (eq. 4) and k_v (eq. 6) of one pair: a single exp when a_d = a_v (the paper's values),
/// with the same result as [`cohesion_k2`] and [`viscosity_kv`] bit for bit.
#[inline]
pub fn cohesion_and_viscosity(p: &ModelParams, t_ij: f64) -> (f64, f64) {
    if p.a_d == p.a_v {
        let e = (-p.a_d * t_ij).exp();
        (p.b_d * e, p.b_v * e)
    } else {
        (cohesion_k2(p, t_ij), viscosity_kv(p, t_ij))
    }
}

/// Distance weight w_ij = b_w exp(-a_w r) (eq. 7); zero at and beyond R.
#[inline]
pub fn weight(p: &ModelParams, r: f64) -> f64 {
    if r < p.r_cut {
        p.b_w * (-p.a_w * r).exp()
    } else {
        0.0
    }
}

/// The ground attraction strength k20 = b_dg exp(-a_dg T_ij) of eq. 11, with T_ij the RMS of
/// the lava and ground (0) temperatures: one value per lava particle and step.
#[inline]
pub fn ground_k20(g: &GroundParams, t_lava: f64) -> f64 {
    g.b_d * (-g.a_d * pair_temperature(t_lava, 0.0)).exp()
}

/// Ground pressure (section 2.4): repulsion k1g (c^2 - r^2) inside c and the short-range
/// attraction f_d0 = -k20 (r - c)(R0 - r) between c and R0 (eq. 11), k20 from
/// [`ground_k20`].
#[inline]
pub fn ground_pressure(c: f64, g: &GroundParams, r: f64, k20: f64) -> f64 {
    if r < c {
        g.k1 * (c * c - r * r)
    } else if r < g.r0 {
        -k20 * (r - c) * (g.r0 - r)
    } else {
        0.0
    }
}

/// |d f / d r| of [`ground_pressure`], for the time-step controller.
#[inline]
pub fn ground_stiffness(c: f64, g: &GroundParams, r: f64, k20: f64) -> f64 {
    if r < c {
        2.0 * g.k1 * r.max(0.0)
    } else if r < g.r0 {
        (k20 * (g.r0 + c - 2.0 * r)).abs()
    } else {
        0.0
    }
}

/// Ground viscosity coefficient k_vg = b_vg exp(-a_vg T_ij), applied once per contact with
/// the ground at temperature 0 (section 2.4; the viscous force is -k_vg v_i).
#[inline]
pub fn ground_viscosity_kv(g: &GroundParams, t_lava: f64) -> f64 {
    g.b_v * (-g.a_v * pair_temperature(t_lava, 0.0)).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> ModelParams {
        ModelParams::paper()
    }

    #[test]
    fn rms_temperature() {
        assert_eq!(pair_temperature(3.0, 4.0), (12.5f64).sqrt());
        assert!((pair_temperature(1000.0, 0.0) - 1000.0 / 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(pair_temperature(500.0, 500.0), 500.0);
    }

    #[test]
    fn pressure_by_hand() {
        let p = p();
        // Repulsion at r = 0.5: 1 * (1 - 0.25) = 0.75, pushing apart.
        assert!((pressure(&p, 0.5, 4.0) - 0.75).abs() < 1e-15);
        // Zero at r = c, continuous from both sides.
        assert_eq!(pressure(&p, 1.0, 4.0), 0.0);
        assert!(pressure(&p, 1.0 - 1e-9, 4.0).abs() < 1e-8);
        assert!(pressure(&p, 1.0 + 1e-9, 4.0).abs() < 1e-8);
        // Cohesion at r = 1.25 with k2 = 4: -4 * 0.25 * 0.25 * 0.5^4 = -0.015625 (attracts).
        assert!((pressure(&p, 1.25, 4.0) + 0.015625).abs() < 1e-15);
        // Cut-off at R and beyond.
        assert_eq!(pressure(&p, 1.5, 4.0), 0.0);
        assert_eq!(pressure(&p, 2.0, 4.0), 0.0);
    }

    /// The pair's stiffness block (and with it the signed slope) against central
    /// differences of eq. 3's force `f(r) d / r` on i, on both sides of c (the slope's
    /// magnitude: `stiffness_matches_a_finite_difference`).
    #[test]
    fn jacobian_matches_differences_of_the_force() {
        let p = p();
        let force = |x: [f64; 3]| {
            let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            let f = pressure(&p, r, 0.7);
            x.map(|v| f * v / r)
        };
        for d in [[0.5f64, 0.3, -0.2], [0.9, -0.4, 0.3], [1.1, 0.2, 0.6]] {
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let h = 1e-6;
            let a = pressure_jacobian(&p, d, r, 0.7);
            for k in 0..3 {
                let (mut up, mut down) = (d, d);
                up[k] += h;
                down[k] -= h;
                let (fu, fd) = (force(up), force(down));
                for i in 0..3 {
                    let minus_dfdx = -(fu[i] - fd[i]) / (2.0 * h);
                    assert!(
                        (a[i][k] - minus_dfdx).abs() < 1e-7,
                        "block ({i}, {k}) at {r}"
                    );
                }
            }
        }
        assert!(pressure_slope(&p, 0.5, 0.7) < 0.0, "compression stiffens");
    }

    #[test]
    fn temperature_weakens_cohesion_and_viscosity() {
        let p = p();
        // k2 at T = 0 is b_d = 4; at T = 1000 it is 4 e^-5.5 = 0.01635 (factor 245).
        assert_eq!(cohesion_k2(&p, 0.0), 4.0);
        assert!((cohesion_k2(&p, 1000.0) - 4.0 * (-5.5f64).exp()).abs() < 1e-15);
        assert!((cohesion_k2(&p, 0.0) / cohesion_k2(&p, 1000.0) - 244.69).abs() < 0.01);
        assert_eq!(viscosity_kv(&p, 0.0), 0.5);
        assert!(viscosity_kv(&p, 1000.0) < viscosity_kv(&p, 500.0));
    }

    #[test]
    fn one_exp_gives_both_coefficients_exactly() {
        let mut p = p();
        for t in [0.0, 123.4, 707.1, 1000.0] {
            assert_eq!(
                cohesion_and_viscosity(&p, t),
                (cohesion_k2(&p, t), viscosity_kv(&p, t))
            );
        }
        p.a_v = 0.004;
        assert_eq!(
            cohesion_and_viscosity(&p, 500.0),
            (cohesion_k2(&p, 500.0), viscosity_kv(&p, 500.0))
        );
    }

    #[test]
    fn weight_by_hand_and_cutoff() {
        let p = p();
        // b_w = e^0.25 makes w(1) = 1 exactly: w = e^(0.25 (1 - r)).
        assert!((weight(&p, 1.0) - 1.0).abs() < 1e-15);
        assert!((weight(&p, 0.0) - 0.25f64.exp()).abs() < 1e-15);
        assert_eq!(weight(&p, 1.5), 0.0);
    }

    #[test]
    fn ground_law_is_short_range_and_continuous() {
        let p = p();
        let g = &p.ground;
        let k20 = ground_k20(g, 0.0);
        assert_eq!(k20, g.b_d, "k20 at T = 0 is b_dg");
        assert!((ground_pressure(1.0, g, 0.5, k20) - 0.75).abs() < 1e-15);
        assert!(ground_pressure(1.0, g, 1.0 + 1e-9, k20).abs() < 1e-7);
        // At r = 1.075 and T = 0: -12 * 0.075 * 0.075 = -0.0675.
        assert!((ground_pressure(1.0, g, 1.075, k20) + 0.0675).abs() < 1e-12);
        assert_eq!(ground_pressure(1.0, g, 1.15, k20), 0.0);
        assert_eq!(ground_pressure(1.0, g, 1.3, k20), 0.0);
        // Hot lava holds less: k20 = b_dg exp(-a_dg T / sqrt 2).
        let t: f64 = 800.0;
        assert!((ground_k20(g, t) - g.b_d * (-g.a_d * t / 2f64.sqrt()).exp()).abs() < 1e-12);
        // Ground viscosity is 10 exp(-0.0045 T / sqrt 2) (MODEL.md section 5).
        let t: f64 = 505.0;
        assert!(
            (ground_viscosity_kv(g, t) - 10.0 * (-0.0045 * t / 2f64.sqrt()).exp()).abs() < 1e-12
        );
    }

    #[test]
    fn stiffness_matches_a_finite_difference() {
        let p = p();
        for &r in &[0.3, 0.9, 1.1, 1.3, 1.45] {
            let h = 1e-6;
            let fd = (pressure(&p, r + h, 2.0) - pressure(&p, r - h, 2.0)) / (2.0 * h);
            assert!(
                (fd.abs() - pressure_stiffness(&p, r, 2.0)).abs() < 1e-6,
                "r = {r}"
            );
            let k20 = ground_k20(&p.ground, 100.0);
            let gd = (ground_pressure(1.0, &p.ground, r + h, k20)
                - ground_pressure(1.0, &p.ground, r - h, k20))
                / (2.0 * h);
            if r < 1.15 {
                assert!(
                    (gd.abs() - ground_stiffness(1.0, &p.ground, r, k20)).abs() < 1e-6,
                    "ground r = {r}"
                );
            }
        }
    }
}
