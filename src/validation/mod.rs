//! The validation stage: simulated lava against mapped lava flows.
//!
//! Reads: rasters (a simulated thickness or footprint, a mapped outline as a 0/1 mask).
//! Returns: scores. Files: `score` (Jaccard and friends, resampling onto the mapped grid),
//! `calibrate` (Nelder-Mead over log-parameters against a mapped flow; writes its trials).

pub mod calibrate;
pub mod score;

pub use score::{
    Agreement, FlowLengths, Score, ScoreOptions, agreement_map, flow_lengths, score, score_cells,
};
