//! Reports from trial results: the record every trial writes, the tables a run prints,
//! and the multi-run report (`harness report`) with its statistics and SVG charts.

pub mod paper;
pub mod record;
pub mod render;
pub mod report;
pub mod stats;
pub mod summary;
pub mod svg;
pub mod sweep;
pub mod table_one;

pub use record::{Outcome, TrialIdentity, TrialRecord};
