//! Policies: what the robot does in a trial, from the start pose above the believed hole
//! to the end of its insertion.
//!
//! Every policy implements [`Policy`]: it drives a [`Session`] (which enforces the jam
//! force and the time limit) from the initial hole estimate, fills in a [`Belief`] with
//! what it observed and estimated, and says how it ended ([`Finish`]) when no limit
//! stopped it. A policy never sees the true hole; the trial judges the outcome.
//!
//! Policies share their building blocks, never each other: the search for a partial
//! insertion ([`crate::search`]), observation collection ([`crate::collect`]) and the
//! motion primitives ([`crate::primitives`]). One file per policy:
//! - [`direct::DirectPolicy`]: the paper's baseline, no state estimation.
//! - [`manifold::ManifoldPolicy`]: the paper's method, observations registered to the
//!   contact manifold.
//! - [`measured::MeasuredPolicy`]: a control, the same search and collection, then the
//!   axis the walls have held the peg at (no manifold): what registration adds over it.
//! - [`oracle::OraclePolicy`]: a control, the same search and collection, then the true
//!   hole pose: the ceiling any estimator can reach with this insertion. The only policy
//!   given the truth, by construction.
//!
//! Adding a policy: a new file here implementing [`Policy`], a variant of the harness's
//! `scenario::PolicyKind` (which names it in scenario files and on the command line), and
//! its arm in `harness::trial::policy_for`.

pub mod direct;
pub mod manifold;
pub mod measured;
pub mod oracle;

use nalgebra::Isometry3;

use crate::registration::Registration;
use crate::session::{Session, Stop};

/// How a policy ended when no limit stopped it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Finish {
    /// The final push ran until the peg stopped advancing.
    Pushed { advanced_m: f64 },
    /// The search found no partial insertion within its budget.
    SearchFailed,
    /// A partial insertion, but the observation collection sensed no contact to register.
    NoObservations,
}

/// What the policy came to believe, filled in as it goes (kept even if a limit stops it).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Belief {
    pub observations: usize,
    /// The downsampled contact poses that were registered (base frame).
    pub observed: Vec<Isometry3<f64>>,
    pub registration: Option<Registration>,
    /// The hole estimate the policy inserted along (base frame), if it made one.
    pub estimate: Option<Isometry3<f64>>,
    /// Wall time of the registrations (the stage-1 one included), s.
    pub registration_time_s: f64,
    /// Sim time at which the registration ran.
    pub registered_at_s: f64,
}

pub trait Policy {
    /// Runs the policy from the session's current state (the start pose) against the
    /// initial `hole_estimate` (base frame).
    fn run(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        belief: &mut Belief,
    ) -> Result<Finish, Stop>;
}
