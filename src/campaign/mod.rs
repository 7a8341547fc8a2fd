//! The campaign stage: scenes, their eruptions in order on the DEM the earlier ones built,
//! checkpoints and reports.

pub mod checkpoint;
pub mod driver;
pub mod ensemble;
pub mod lava_lost;
pub mod outputs;
pub mod overrides;
pub mod report;
pub mod rescale;
pub mod run;
pub mod scene;
pub mod tradeoff;
pub mod units;

pub use driver::{CampaignOptions, run_campaign};
pub use overrides::Overrides;
pub use run::{EruptionReport, RunOptions, RunReport, run_eruption};
pub use scene::Scene;
pub use units::Units;
