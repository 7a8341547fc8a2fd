//! The model's parameters, named by the paper's own symbols (section 3.2; MODEL.md section 3).
//!
//! All values are in model units: length in particle spacings (`c` = 1), time in the paper's
//! steps (g = 0.005 per step squared), temperature in the paper's scale (`t_max` = 1000, see
//! MODEL.md section 4 for why the printed 10^-3 must be 10^3).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Lava particle parameters (equations 1-10).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// Gravity, model length per step^2 (eq. 1).
    pub g: f64,
    /// Particle mass (eq. 1).
    pub m: f64,
    /// Rest spacing: pressure changes sign at r = c (eq. 3).
    pub c: f64,
    /// Interaction radius: every pair term is zero beyond R (eq. 3).
    #[serde(rename = "R")]
    pub r_cut: f64,
    /// Repulsion stiffness (eq. 3).
    pub k1: f64,
    /// Cohesion temperature factor and scale: k2 = b_d exp(-a_d T_ij) (eq. 4).
    pub a_d: f64,
    pub b_d: f64,
    /// Viscosity temperature factor and scale: k_v = b_v exp(-a_v T_ij) (eq. 6).
    pub a_v: f64,
    pub b_v: f64,
    /// Distance weight: w = b_w exp(-a_w r) (eq. 7).
    pub a_w: f64,
    pub b_w: f64,
    /// Conduction between particles (eq. 8).
    pub k_h: f64,
    /// Cooling to air (eq. 9).
    pub k_ha: f64,
    /// The top of the temperature scale (colour, eq. 12; default vent temperature).
    pub t_max: f64,
    /// Ground particle parameters (section 2.4).
    pub ground: GroundParams,
}

/// Virtual ground particle parameters (section 2.4, eq. 11).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundParams {
    /// Range of the ground attraction (eq. 11), R0 <= R.
    #[serde(rename = "R0")]
    pub r0: f64,
    /// Ground repulsion stiffness.
    pub k1: f64,
    /// Ground attraction: k20 = b_d exp(-a_d T_ij) (eq. 11 with eq. 4's form).
    pub a_d: f64,
    pub b_d: f64,
    /// Ground viscosity: k_vg = b_v exp(-a_v T_ij), applied once per contact.
    pub a_v: f64,
    pub b_v: f64,
    /// Cooling to the ground (eq. 10), applied once per contact.
    pub k_hg: f64,
    /// Contact radius: a lava particle with a ground particle closer than R_g is in contact.
    #[serde(rename = "R_g")]
    pub r_g: f64,
    /// Spacing of the virtual ground particles, in model lengths (not in the paper; 0.5 keeps
    /// pushed lava from squeezing between them, MODEL.md section 5).
    pub spacing: f64,
}

/// The `basalt` preset's gravity (model lengths per unit squared).
const BASALT_G: f64 = 0.078;

impl Default for ModelParams {
    fn default() -> Self {
        Self::paper()
    }
}

impl Default for GroundParams {
    fn default() -> Self {
        ModelParams::paper().ground
    }
}

impl ModelParams {
    /// The paper's parameters (section 3.2), with Tmax = 1000. The paper does not give the
    /// ground's k_hg or R_g: lavascape uses the table's ground k_h = 1e-6 for k_hg and
    /// R_g = R0 = 1.15.
    pub fn paper() -> Self {
        ModelParams {
            g: 0.005,
            m: 1.0,
            c: 1.0,
            r_cut: 1.5,
            k1: 1.0,
            a_d: 0.0055,
            b_d: 4.0,
            a_v: 0.0055,
            b_v: 0.5,
            a_w: 0.25,
            b_w: 0.25f64.exp(),
            k_h: 1.0e-6,
            k_ha: 8.0e-5,
            t_max: 1000.0,
            ground: GroundParams {
                r0: 1.15,
                k1: 1.0,
                a_d: 0.00275,
                b_d: 12.0,
                a_v: 0.0045,
                b_v: 10.0,
                k_hg: 1.0e-6,
                r_g: 1.15,
                spacing: 0.5,
            },
        }
    }

    /// The paper's figure-6 variant: weaker ground attraction at the same temperature
    /// (a_dg = 0.0055) and faster ground cooling (k_hg = 5e-6).
    pub fn paper_fig6() -> Self {
        let mut p = Self::paper();
        p.ground.a_d = 0.0055;
        p.ground.k_hg = 5.0e-6;
        p
    }

    /// Real basaltic flows on real DEMs: the paper's parameters with the gravity found by
    /// calibrating against mapped flows (docs/validation.md, "A preset for basalt").
    /// `g` = 0.078 instead of 0.005: since g also fixes the time unit (one unit is
    /// sqrt(g c / 9.81) s), this makes the lava's viscous drag, the ground's drag and the
    /// cooling per real second about four times weaker against gravity. Chosen for the best
    /// Jaccard on the worse of the two calibration cases (Piton de la Fournaise 0.329,
    /// Marcath 0.287); only g and the ground's b_v were searched, on two flows, with
    /// compressed emission.
    pub fn basalt() -> Self {
        ModelParams {
            g: BASALT_G,
            ..Self::paper()
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "paper" => Ok(Self::paper()),
            "paper-fig6" | "fig6" => Ok(Self::paper_fig6()),
            "basalt" => Ok(Self::basalt()),
            other => Err(Error::invalid(format!(
                "unknown model preset '{other}'; choose 'paper', 'paper-fig6' or 'basalt'"
            ))),
        }
    }

    /// Checks every value; the message names the key.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("g", self.g),
            ("m", self.m),
            ("c", self.c),
            ("R", self.r_cut),
            ("k1", self.k1),
            ("b_d", self.b_d),
            ("b_v", self.b_v),
            ("b_w", self.b_w),
            ("t_max", self.t_max),
            ("ground.R0", self.ground.r0),
            ("ground.k1", self.ground.k1),
            ("ground.b_d", self.ground.b_d),
            ("ground.b_v", self.ground.b_v),
            ("ground.R_g", self.ground.r_g),
            ("ground.spacing", self.ground.spacing),
        ];
        let non_negative = [
            ("a_d", self.a_d),
            ("a_v", self.a_v),
            ("a_w", self.a_w),
            ("k_h", self.k_h),
            ("k_ha", self.k_ha),
            ("ground.a_d", self.ground.a_d),
            ("ground.a_v", self.ground.a_v),
            ("ground.k_hg", self.ground.k_hg),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(format!(
                    "model.{key} must be a positive number, got {v}"
                )));
            }
        }
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(format!(
                    "model.{key} must be zero or positive, got {v}"
                )));
            }
        }
        if self.r_cut <= self.c {
            return Err(Error::invalid(format!(
                "model.R ({}) must be larger than model.c ({})",
                self.r_cut, self.c
            )));
        }
        if self.ground.r0 > self.r_cut {
            return Err(Error::invalid(format!(
                "model.ground.R0 ({}) must not exceed model.R ({})",
                self.ground.r0, self.r_cut
            )));
        }
        if self.ground.r0 <= self.c {
            return Err(Error::invalid(format!(
                "model.ground.R0 ({}) must be larger than model.c ({})",
                self.ground.r0, self.c
            )));
        }
        if self.ground.r_g > self.r_cut {
            return Err(Error::invalid(format!(
                "model.ground.R_g ({}) must not exceed model.R ({})",
                self.ground.r_g, self.r_cut
            )));
        }
        if self.ground.spacing > self.c {
            return Err(Error::invalid(format!(
                "model.ground.spacing ({}) must not exceed model.c ({}): lava would leak between ground particles",
                self.ground.spacing, self.c
            )));
        }
        Ok(())
    }
}

/// When a particle becomes solid, and when it is woken again (not in the paper, which has no
/// explicit solid state; MODEL.md section 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolidParams {
    /// A particle colder than this ...
    pub temperature: f64,
    /// ... and slower than this (model lengths per unit time) ...
    pub speed: f64,
    /// ... for this many consecutive integrator steps becomes solid: a window of `steps` x
    /// dt in model time, so it grows with dt (the default, as every calibrated scene was
    /// made) ...
    pub steps: u32,
    /// ... or, where set, for this much model time: `ceil(time / dt)` steps at the step's
    /// dt, the same window at any dt (`time = 100` is `steps = 200` at dt = 0.5, bit for
    /// bit; docs/tradeoff.md measures what the step-count window costs). Replaces `steps`.
    pub time: Option<f64>,
    /// A solid particle pushed by a fluid neighbour with a pair force above this is woken
    /// (crust breaking, the paper's phenomenon 6).
    pub wake_force: f64,
}

impl Default for SolidParams {
    fn default() -> Self {
        SolidParams {
            temperature: 850.0,
            speed: 2.0e-3,
            steps: 200,
            time: None,
            wake_force: 0.08,
        }
    }
}

impl SolidParams {
    /// The consecutive cold and slow steps that make a particle solid at step size `dt`.
    ///
    /// ```
    /// use lavascape::particles::SolidParams;
    /// let by_steps = SolidParams::default();
    /// assert_eq!(by_steps.window_steps(0.25), 200);
    /// let by_time = SolidParams { time: Some(100.0), ..SolidParams::default() };
    /// assert_eq!(by_time.window_steps(0.5), 200);
    /// assert_eq!(by_time.window_steps(0.25), 400);
    /// assert_eq!(by_time.window_steps(0.6), 167);
    /// ```
    pub fn window_steps(&self, dt: f64) -> u32 {
        match self.time {
            Some(t) => (t / dt).ceil().clamp(1.0, u32::MAX as f64) as u32,
            None => self.steps,
        }
    }

    pub fn validate(&self) -> Result<()> {
        if let Some(t) = self.time
            && !(t.is_finite() && t > 0.0)
        {
            return Err(Error::invalid(format!(
                "solid.time must be a positive model time, got {t}; or leave it out to count solid.steps"
            )));
        }
        for (key, v) in [
            ("solid.temperature", self.temperature),
            ("solid.speed", self.speed),
            ("solid.wake_force", self.wake_force),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(format!(
                    "{key} must be zero or positive, got {v}"
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_differ_where_the_paper_says() {
        let p = ModelParams::paper();
        p.validate().expect("paper preset is valid");
        let f = ModelParams::paper_fig6();
        f.validate().expect("fig6 preset is valid");
        assert_eq!(f.ground.a_d, 0.0055);
        assert_eq!(f.ground.k_hg, 5e-6);
        assert_eq!(p.ground.a_d, 0.00275);
        assert_eq!((p.t_max, p.r_cut, p.b_w), (1000.0, 1.5, 0.25f64.exp()));
    }

    #[test]
    fn a_solidification_time_must_be_positive() {
        for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let s = SolidParams {
                time: Some(t),
                ..SolidParams::default()
            };
            let e = s.validate().expect_err("not a model time").to_string();
            assert!(e.contains("solid.time"), "{e}");
        }
        let s = SolidParams {
            time: Some(100.0),
            ..SolidParams::default()
        };
        s.validate().expect("100 units is a window");
    }

    #[test]
    fn invalid_values_name_their_key() {
        let mut p = ModelParams::paper();
        p.r_cut = 1.0;
        assert!(
            p.validate()
                .expect_err("R <= c")
                .to_string()
                .contains("model.R")
        );
        let mut p = ModelParams::paper();
        p.ground.r0 = 2.0;
        assert!(
            p.validate()
                .expect_err("R0 > R")
                .to_string()
                .contains("ground.R0")
        );
        let mut p = ModelParams::paper();
        p.k_ha = f64::NAN;
        assert!(
            p.validate()
                .expect_err("NaN")
                .to_string()
                .contains("model.k_ha")
        );
        let mut p = ModelParams::paper();
        p.b_v = -1.0;
        assert!(
            p.validate()
                .expect_err("negative")
                .to_string()
                .contains("model.b_v")
        );
        assert!(ModelParams::preset("andesite").is_err());
        let b = ModelParams::preset("basalt").expect("basalt preset");
        b.validate().expect("basalt preset is valid");
        assert_eq!(
            ModelParams {
                g: ModelParams::paper().g,
                ..b.clone()
            },
            ModelParams::paper(),
            "basalt differs from the paper in g only"
        );
        assert!(b.g > ModelParams::paper().g);
    }

    #[test]
    fn scene_overrides_use_the_papers_symbols() {
        let p: ModelParams =
            toml::from_str("R = 1.6\nk_ha = 1e-4\n[ground]\nR0 = 1.2\nk_hg = 2e-6\n")
                .expect("parses");
        assert_eq!(
            (p.r_cut, p.k_ha, p.ground.r0, p.ground.k_hg),
            (1.6, 1e-4, 1.2, 2e-6)
        );
        assert_eq!(p.b_d, 4.0, "untouched values keep the preset");
        let e = toml::from_str::<ModelParams>("r = 1.6\n").expect_err("unknown key");
        assert!(e.to_string().contains("unknown field"), "{e}");
    }
}
