//! Metric projection F(pose) -> nearest pose on the contact manifold M.
//!
//! Two implementations behind [`Projection`]:
//! - [`kdtree::KdProjection`]: exact nearest neighbour (kiddo `ImmutableKdTree`) in the
//!   scaled metric. The reference; cost grows with M.
//! - [`mlp::MlpProjection`]: the paper's learned projection, an MLP (candle) trained on
//!   kd-tree targets. Constant cost per query, batchable; approximate.
//!
//! The metric is Euclidean on `[x, y, z, alpha, beta, gamma]` with a per-dimension scale
//! (default 1 mm = 1 deg, as in the paper), valid within the small-angle offsets the
//! online phase sees.

pub mod kdtree;
pub mod mlp;

use serde::{Deserialize, Serialize};

use crate::manifold::Pose6;

#[derive(Debug, thiserror::Error)]
pub enum ProjectionError {
    #[error("kd-tree: {0}")]
    KdTree(String),
    #[error("MLP: {0}")]
    Mlp(String),
    #[error("projection config: {field}: {message}")]
    Config { field: String, message: String },
}

impl From<candle_core::Error> for ProjectionError {
    fn from(e: candle_core::Error) -> Self {
        Self::Mlp(e.to_string())
    }
}

/// Per-dimension weights of the pose metric: a distance is `|scale * (a - b)|`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricScale(pub [f64; 6]);

impl Default for MetricScale {
    fn default() -> Self {
        Self([1.0; 6])
    }
}

impl MetricScale {
    pub fn apply(&self, p: &Pose6) -> Pose6 {
        std::array::from_fn(|k| p[k] * self.0[k])
    }

    pub fn distance(&self, a: &Pose6, b: &Pose6) -> f64 {
        (0..6)
            .map(|k| (self.0[k] * (a[k] - b[k])).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

/// A projection shows as its name (the policies that hold one derive `Debug`).
impl std::fmt::Debug for dyn Projection + '_ {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

pub trait Projection {
    /// The nearest manifold pose (mm, deg) for each query.
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError>;
    /// [`Self::project`], given each query's projection from the call before (the
    /// registration's previous iteration; the queries move little between them). The
    /// result is the same; an exact search may use `previous` to bound itself.
    fn project_near(
        &self,
        queries: &[Pose6],
        previous: &[Pose6],
    ) -> Result<Vec<Pose6>, ProjectionError> {
        let _ = previous;
        self.project(queries)
    }
    fn name(&self) -> &'static str;
}
