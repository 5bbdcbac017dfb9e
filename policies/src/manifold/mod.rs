//! The contact manifold M: hole-frame peg poses `[x, y, z, alpha, beta, gamma]` (mm,
//! deg) at which peg and hole touch.
//!
//! Two samplers build it, behind [`Sampler`]:
//! - [`geometric::GeometricSampler`] (parry3d on the part's exact convex pieces): poses on
//!   the boundary between free and colliding, found by bisection. Fast and exact; the
//!   default.
//! - [`contact::ContactSampler`] (the paper's): drives a robot with a spiral in x, y and
//!   oscillation in alpha, beta, gamma under low-stiffness impedance and keeps the
//!   poses whose sensed force exceeds a threshold. Slow (it is a simulation), and it
//!   carries the engine's compliance and sensing into M, as the paper's real-robot
//!   manifold does.
//!
//! [`store`] saves a manifold as safetensors with its metadata, cached under a hash of
//! everything that made it.

pub mod contact;
pub mod geometric;
pub mod store;

use serde::{Deserialize, Serialize};

use crate::ranges::{Fields, PART_MM, Ranged, between, positive};

/// A pose vector in mm and degrees.
pub type Pose6 = [f64; 6];

/// The region of pose space the online phase visits, in the hole frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Region {
    /// |x|, |y| bound, mm.
    pub xy_mm: f64,
    /// |alpha|, |beta|, |gamma| bound, deg.
    pub rotation_deg: f64,
    /// Tip depths from `-max_depth_mm` (inside) up to `min_depth_mm` (mm, negative is
    /// below the mouth: the default spans mouth to the observation depth).
    pub max_depth_mm: f64,
    pub min_depth_mm: f64,
}

impl Default for Region {
    fn default() -> Self {
        Self {
            xy_mm: 5.0,
            // Wider than the +-5 deg hole error: observation collection oscillates the
            // peg beyond the estimate, so contacts reach further.
            rotation_deg: 8.0,
            // The observation collection works the tip down to about 10 mm.
            max_depth_mm: 12.0,
            min_depth_mm: 0.0,
        }
    }
}

impl Ranged for Region {
    fn ranges(&self, f: &mut Fields) {
        f.one("xy_mm", self.xy_mm, positive(100.0));
        f.one("rotation_deg", self.rotation_deg, positive(45.0));
        f.one("max_depth_mm", self.max_depth_mm, PART_MM);
        f.one("min_depth_mm", self.min_depth_mm, between(-500.0, 500.0));
    }
}

/// Which sampler, how many poses, where, and the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ManifoldSpec {
    pub sampler: SamplerKind,
    pub count: usize,
    pub region: Region,
    pub seed: u64,
    /// How the geometric sampler draws its rays (`sampler: geometric` only).
    pub rays: RayDirections,
    /// Settings of the paper's (simulated) sampler, used when `sampler: contact`.
    pub contact: contact::ContactSamplerParams,
}

/// How the geometric sampler draws the direction of each ray from the aligned pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RayDirections {
    /// Uniform in the region's box (5 mm against 8 deg): nearly every ray meets the
    /// translation wall first, at a fraction of a degree of tilt.
    Region,
    /// Uniform in the box of how far the peg is free along each offset alone at the ray's
    /// depth: the tilted corners of the boundary get their share of samples.
    FreeSpace,
}

impl Default for ManifoldSpec {
    fn default() -> Self {
        Self {
            sampler: SamplerKind::Geometric,
            count: 80_000,
            region: Region::default(),
            seed: 0,
            // The collection swings the peg wall to wall in tilt: its contacts sit in the
            // tilted corners, which box rays leave nearly empty (docs/manifold.md).
            rays: RayDirections::FreeSpace,
            contact: contact::ContactSamplerParams::default(),
        }
    }
}

impl Ranged for ManifoldSpec {
    fn ranges(&self, f: &mut Fields) {
        f.count("count", self.count, 1, 10_000_000);
        f.section("region", &self.region);
        f.section("contact", &self.contact);
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    Geometric,
    Contact,
}

impl SamplerKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Geometric => "geometric",
            Self::Contact => "contact",
        }
    }
}

/// A sampled manifold with what made it.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifold {
    pub poses: Vec<Pose6>,
    pub meta: ManifoldMeta,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifoldMeta {
    pub part: String,
    /// Hash of the part spec (see [`store::fingerprint`]).
    pub part_hash: String,
    pub clearance_mm: f64,
    pub sampler: String,
    pub seed: u64,
    pub count: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum ManifoldError {
    #[error("manifold storage: {0}")]
    Store(String),
    #[error("manifold sampling: {0}")]
    Sampling(String),
    #[error(transparent)]
    Part(#[from] crate::part::PartError),
    #[error(transparent)]
    Robot(#[from] crate::session::Stop),
}

/// Something that produces contact poses. `progress` is told how many poses are done.
pub trait Sampler {
    fn sample(
        &mut self,
        spec: &ManifoldSpec,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Pose6>, ManifoldError>;
}
