//! Lava that left the DEM: how much of a run's eruption was carried past the DEM's edges or
//! into its nodata ([`LavaLost`]), and whether that is worth a warning.
//!
//! Reads: the eruptions' reports (`particles_lost`, `particles_emitted`,
//! `erupted_volume_m3`, `edges_reached`). Writes nothing; the commands (`run`, `ensemble`,
//! `tradeoff`, `calibrate`) say it.

use serde::{Deserialize, Serialize};

use crate::campaign::report::EruptionReport;
use crate::deposit::DemEnd;

/// The share of a run's particles that may leave the DEM before a command warns of it: a
/// deposit cut by the DEM's end is not the eruption's deposit, and its outline, volume and
/// scores are not what they would be on a larger DEM (the calibrated Marcath scene's
/// `--quick` run loses 18 % past the DEM's south edge, as the mapped field leaves the DEM; a
/// few particles shot off count for nothing).
pub const LOST_WARNING_SHARE: f64 = 0.01;

/// Lava of one eruption, or of a run's eruptions together, that left the DEM.
///
/// ```
/// use lavascape::campaign::lava_lost::LavaLost;
/// use lavascape::deposit::DemEnd;
/// let lost = LavaLost {
///     particles: 50,
///     emitted: 1000,
///     volume_m3: 5.0,
///     erupted_m3: 100.0,
///     edges: vec![DemEnd::East],
/// };
/// assert!(lost.worth_a_warning());
/// assert_eq!(
///     lost.to_string(),
///     "50 of its 1000 particles (5.0 %, 5 of the 100 m^3 erupted) left the DEM \
///      (its deposit reaches the DEM's east edge)"
/// );
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LavaLost {
    /// Particles carried off the DEM (`particles_lost`).
    pub particles: u64,
    /// Particles erupted.
    pub emitted: u64,
    /// Their volume, m^3 (the erupted volume x their share of the particles).
    pub volume_m3: f64,
    /// The volume erupted, m^3.
    pub erupted_m3: f64,
    /// The ends of the DEM the deposits reach, each once, in the order north, south, east,
    /// west, nodata.
    pub edges: Vec<DemEnd>,
}

impl LavaLost {
    /// What one eruption lost.
    pub fn of_eruption(e: &EruptionReport) -> LavaLost {
        Self::of_run(std::slice::from_ref(e))
    }

    /// What a run's eruptions lost together (their particles and volumes summed, the edges
    /// any of them reached).
    pub fn of_run(eruptions: &[EruptionReport]) -> LavaLost {
        let mut lost = LavaLost::default();
        for e in eruptions {
            lost.particles += e.particles_lost;
            lost.emitted += e.particles_emitted;
            lost.erupted_m3 += e.erupted_volume_m3;
            if e.particles_emitted > 0 {
                lost.volume_m3 +=
                    e.erupted_volume_m3 * e.particles_lost as f64 / e.particles_emitted as f64;
            }
        }
        let all = [
            DemEnd::North,
            DemEnd::South,
            DemEnd::East,
            DemEnd::West,
            DemEnd::Nodata,
        ];
        lost.edges = all
            .into_iter()
            .filter(|end| eruptions.iter().any(|e| e.edges_reached.contains(end)))
            .collect();
        lost
    }

    /// The share of the erupted particles lost (0 where none erupted).
    pub fn share(&self) -> f64 {
        if self.emitted == 0 {
            0.0
        } else {
            self.particles as f64 / self.emitted as f64
        }
    }

    /// [`LOST_WARNING_SHARE`] of the particles or more left the DEM.
    pub fn worth_a_warning(&self) -> bool {
        self.emitted > 0 && self.share() >= LOST_WARNING_SHARE
    }

    /// " (its deposit reaches the DEM's east edge and its nodata cells)", or "" where the
    /// deposit reaches no end of the DEM.
    fn where_reached(&self) -> String {
        let sides: Vec<&str> = self
            .edges
            .iter()
            .filter(|&&end| end != DemEnd::Nodata)
            .map(|end| end.name())
            .collect();
        let mut reached = match sides.as_slice() {
            [] => Vec::new(),
            [one] => vec![format!("the DEM's {one} edge")],
            [rest @ .., last] => vec![format!("the DEM's {} and {last} edges", rest.join(", "))],
        };
        if self.edges.contains(&DemEnd::Nodata) {
            reached.push("its nodata cells".to_string());
        }
        match reached.as_slice() {
            [] => String::new(),
            r => format!(" (its deposit reaches {})", r.join(" and ")),
        }
    }
}

/// "N of its M particles (S %, V of the E m^3 erupted) left the DEM (its deposit reaches
/// ...)": the subject is the caller's ("eruption 2: ...", "member 3: ...").
impl std::fmt::Display for LavaLost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} of its {} particles ({:.1} %, {:.0} of the {:.0} m^3 erupted) left the DEM{}",
            self.particles,
            self.emitted,
            100.0 * self.share(),
            self.volume_m3,
            self.erupted_m3,
            self.where_reached()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eruption(lost: u64, emitted: u64, m3: f64, edges: Vec<DemEnd>) -> EruptionReport {
        let json = serde_json::json!({
            "steps": 1, "model_time": 1.0, "particles_emitted": emitted,
            "particles_solid": 0, "particles_final": emitted - lost, "particles_lost": lost,
            "particles_below_ground": 0, "nonfinite_events": 0, "particles_woken": 0,
            "speed_clamps": 0, "max_speed": 0.0, "dt_min": 0.5, "dt_max": 0.5,
            "footprint_cells": 0, "runout_m": 0.0, "wall_s": 0.0, "particles_deposited": 0,
            "erupted_volume_m3": m3, "deposited_volume_m3": 0.0, "volume_error": 0.0,
            "footprint_area_m2": 0.0, "area_on_earlier_lava_m2": 0.0, "max_thickness_m": 0.0,
            "edges_reached": edges, "fit_s": 0.0
        });
        serde_json::from_value(json).expect("a report")
    }

    #[test]
    fn a_run_sums_its_eruptions_and_names_each_edge_once() {
        let run = [
            eruption(10, 100, 50.0, vec![DemEnd::West, DemEnd::Nodata]),
            eruption(0, 300, 150.0, vec![]),
            eruption(30, 100, 50.0, vec![DemEnd::North, DemEnd::West]),
        ];
        let lost = LavaLost::of_run(&run);
        assert_eq!((lost.particles, lost.emitted), (40, 500));
        assert!((lost.volume_m3 - 20.0).abs() < 1e-12);
        assert!((lost.erupted_m3 - 250.0).abs() < 1e-12);
        assert!((lost.share() - 0.08).abs() < 1e-15);
        assert_eq!(
            lost.edges,
            vec![DemEnd::North, DemEnd::West, DemEnd::Nodata]
        );
        assert_eq!(
            lost.to_string(),
            "40 of its 500 particles (8.0 %, 20 of the 250 m^3 erupted) left the DEM (its \
             deposit reaches the DEM's north and west edges and its nodata cells)"
        );
    }

    #[test]
    fn a_warning_takes_one_percent_and_nothing_erupted_takes_none() {
        let under = LavaLost::of_eruption(&eruption(9, 1000, 10.0, vec![DemEnd::South]));
        assert!(!under.worth_a_warning());
        let at = LavaLost::of_eruption(&eruption(10, 1000, 10.0, vec![]));
        assert!(at.worth_a_warning());
        assert_eq!(
            at.to_string(),
            "10 of its 1000 particles (1.0 %, 0 of the 10 m^3 erupted) left the DEM"
        );
        let none = LavaLost::of_run(&[]);
        assert_eq!(none.share(), 0.0);
        assert!(!none.worth_a_warning());
    }
}
