//! Simulator-agnostic insertion logic: part geometry, the robot interface, motion
//! primitives and policies. Nothing here knows Python or any simulator.

pub mod direct;
pub mod manifold;
pub mod part;
pub mod pose;
pub mod primitives;
pub mod projection;
pub mod registered;
pub mod registration;
pub mod robot;
pub mod se3;
pub mod session;
pub mod store;
