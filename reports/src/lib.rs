//! Reports from trial results: the record every trial writes, and the tables built
//! from them.

pub mod record;
pub mod summary;
pub mod table_one;

pub use record::{Outcome, TrialRecord};
