//! The harness library: scenario schema, the Python bridge, scene configs, seeded
//! trials, the offline phase, run directories, worker pools, shards and Ray. The
//! `harness` binary (main.rs, cli.rs, commands/) is a thin CLI over it; integration tests
//! drive it directly.

pub mod log;
pub mod offline;
pub mod pool;
pub mod python;
pub mod ray;
pub mod rundir;
pub mod runner;
pub mod scenario;
pub mod scene;
pub mod shard;
pub mod sweep;
pub mod trial;

/// The harness version, recorded in run.json and in every trial log.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
