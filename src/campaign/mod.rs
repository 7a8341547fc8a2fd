//! The campaign stage: scenes, their eruptions in order, and reports.

pub mod run;
pub mod scene;
pub mod units;

pub use run::{EruptionReport, RunOptions, RunReport, run_eruption, run_scene};
pub use scene::Scene;
pub use units::Units;
