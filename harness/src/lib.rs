//! The harness library: scenario schema, the Python bridge, scene configs, seeded
//! trials and run directories. The `harness` binary (main.rs, cli.rs, commands/) is a
//! thin CLI over it; integration tests drive it directly.

pub mod log;
pub mod offline;
pub mod pool;
pub mod python;
pub mod rundir;
pub mod runner;
pub mod scenario;
pub mod scene;
pub mod trial;
