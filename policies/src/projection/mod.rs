//! Metric projection F(pose) -> nearest pose on the contact manifold M.
//!
//! Three implementations behind [`Projection`]:
//! - [`kdtree::KdProjection`]: exact nearest neighbour (kiddo `ImmutableKdTree`) in the
//!   scaled metric over the sampled M. The reference for the MLP; cost grows with M.
//! - [`mlp::MlpProjection`]: the paper's learned projection, an MLP (candle) trained on
//!   kd-tree targets. Constant cost per query, batchable; approximate.
//! - [`exact::ExactProjection`]: onto the contact boundary itself, from the part's
//!   geometry, no samples: what the sampled projections approximate, for measuring how
//!   much of an estimate's error is the sampling's. Slowest (bisections per query).
//!
//! The metric is Euclidean on `[x, y, z, alpha, beta, gamma]` with a per-dimension scale
//! (default 1 mm = 1 deg, as in the paper), valid within the small-angle offsets the
//! online phase sees.

pub mod exact;
mod grid;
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

/// Which projection a strategy registers with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProjectionKind {
    /// Nearest sample of the manifold (kiddo kd-tree).
    Kdtree,
    /// The paper's learned projection, trained on kd-tree targets.
    Mlp,
    /// A network trained on the exact boundary, by default with the ray-radius head
    /// ([`mlp::MlpConfig::boundary`]): a smooth target where the paper's is a step
    /// function, so the paper's mean solver ends nearer the truth.
    MlpBoundary,
    /// Onto the contact boundary itself, from the part's geometry (no manifold samples);
    /// use with the point-to-plane solver.
    Exact,
}

impl ProjectionKind {
    pub const ALL: [ProjectionKind; 4] = [Self::Kdtree, Self::Mlp, Self::MlpBoundary, Self::Exact];

    pub fn name(self) -> &'static str {
        match self {
            Self::Kdtree => "kdtree",
            Self::Mlp => "mlp",
            Self::MlpBoundary => "mlp_boundary",
            Self::Exact => "exact",
        }
    }

    /// Whether it projects onto sampled poses (and so has the sampled region's edge).
    pub fn sampled(self) -> bool {
        self != Self::Exact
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

    /// A unit normal `n_s` of the scaled metric as the unit normal of the same plane in
    /// pose coordinates: `n_s . S (x - p) = 0` has the normal `S n_s`.
    pub fn pose_normal(&self, scaled: [f64; 6]) -> [f64; 6] {
        let v = nalgebra::Vector6::from_fn(|i, _| scaled[i] * self.0[i]);
        let v = v / v.norm().max(f64::MIN_POSITIVE);
        v.into()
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
    /// points are the same; a sampled projection may look among what its last search
    /// found first, and keeps what this one finds.
    fn project_near(
        &self,
        queries: &[Pose6],
        previous: &[Projected],
    ) -> Result<Vec<Projected>, ProjectionError> {
        let _ = previous;
        Ok(self
            .project(queries)?
            .into_iter()
            .map(|point| Projected {
                point,
                search: None,
            })
            .collect())
    }
    /// Each query's projection and the manifold's unit normal there (in pose
    /// coordinates, mm and deg), for registration by least squares on the distance along the
    /// normal ([`crate::registration::Solver::PointToPlane`]). The default differentiates
    /// [`Self::project`]: for a nearest-point map onto a surface its Jacobian is the
    /// projector onto the tangent space, so the normal is the eigenvector of
    /// `I - sym(J)` with the largest eigenvalue. A piecewise-constant projection (a nearest
    /// sample) has no useful Jacobian and must override this.
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        surface_by_differences(|batch| self.project(batch), queries, &self.metric())
    }
    /// [`Self::project_onto_surface`], given each query's surface point from the call
    /// before (the registration's previous evaluation; the queries move little between
    /// them). The point is the same up to the search's tolerance; a search may start
    /// from `previous`, and a projection whose normal is costly may keep `previous`'s for
    /// a point that has moved little from where that normal was taken (`normal_at`).
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        let _ = previous;
        self.project_onto_surface(queries)
    }
    /// `surface`'s normals brought up to date at its points, once the registration has
    /// accepted the step that led there: a projection whose normal is costly may keep the
    /// previous evaluation's normals in [`Self::project_onto_surface_near`] while a step is
    /// only tried, so that a tried and a current cost are taken on the same planes. The
    /// default keeps nothing, so has nothing to do.
    fn refresh_normals(
        &self,
        queries: &[Pose6],
        surface: Vec<SurfacePoint>,
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        let _ = queries;
        Ok(surface)
    }
    fn name(&self) -> &'static str;
    /// The metric the projection is nearest in, whose coordinates its differentiated
    /// normals are taken in (the default 1 mm = 1 deg unless the projection knows its own).
    fn metric(&self) -> MetricScale {
        MetricScale::default()
    }
}

/// Forward-difference step of a projection's Jacobian, in the scaled metric (mm = deg by
/// default): above the MLP's float32 noise, below the manifold's curvature.
pub const DIFFERENCE_STEP: f64 = 0.05;

/// The unit normal at each projection `points[i]` of `queries[i]` by forward differences
/// of `project` along the six scaled axes (six rows per query): for a nearest-point map in
/// the metric `scale` the Jacobian is the projector onto the tangent space, so the normal
/// is the eigenvector of `I - sym(J)` with the largest eigenvalue; returned in pose
/// coordinates.
pub fn normals_by_differences(
    project: impl Fn(&[Pose6]) -> Result<Vec<Pose6>, ProjectionError>,
    queries: &[Pose6],
    points: &[Pose6],
    scale: &MetricScale,
) -> Result<Vec<[f64; 6]>, ProjectionError> {
    let s = scale.0;
    let moved: Vec<Pose6> = queries
        .iter()
        .flat_map(|q| {
            (0..6).map(move |k| {
                let mut m = *q;
                m[k] += DIFFERENCE_STEP / s[k];
                m
            })
        })
        .collect();
    let projected = project(&moved)?;
    Ok(projected
        .chunks(6)
        .zip(points)
        .map(|(rows, p)| {
            let jacobian = nalgebra::Matrix6::<f64>::from_fn(|i, k| {
                s[i] * (rows[k][i] - p[i]) / DIFFERENCE_STEP
            });
            let off_surface =
                nalgebra::Matrix6::identity() - 0.5 * (jacobian + jacobian.transpose());
            scale.pose_normal(largest_eigenvector(off_surface))
        })
        .collect())
}

/// Each query's projection by `project` with its normal by [`normals_by_differences`]:
/// [`Projection::project_onto_surface`]'s default.
pub fn surface_by_differences(
    project: impl Fn(&[Pose6]) -> Result<Vec<Pose6>, ProjectionError>,
    queries: &[Pose6],
    scale: &MetricScale,
) -> Result<Vec<SurfacePoint>, ProjectionError> {
    let points = project(queries)?;
    let normals = normals_by_differences(&project, queries, &points, scale)?;
    Ok(points
        .into_iter()
        .zip(normals)
        .map(|(point, normal)| SurfacePoint::new(point, normal))
        .collect())
}

/// `f` of every item, split over the cores when there are at least `per_thread_min`
/// items per thread; in the items' order. A panic in `f` is re-raised here.
pub fn map_on_cores<I: Sync, T: Send>(
    items: &[I],
    per_thread_min: usize,
    f: impl Fn(&I) -> T + Sync,
) -> Vec<T> {
    let threads = std::thread::available_parallelism()
        .map_or(1, usize::from)
        .min(items.len() / per_thread_min.max(1))
        .max(1);
    if threads == 1 {
        return items.iter().map(&f).collect();
    }
    let per = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let parts: Vec<_> = items
            .chunks(per)
            .map(|chunk| scope.spawn(move || chunk.iter().map(f).collect::<Vec<T>>()))
            .collect();
        parts
            .into_iter()
            .flat_map(|part| match part.join() {
                Ok(done) => done,
                Err(panic) => std::panic::resume_unwind(panic),
            })
            .collect()
    })
}

/// A projection onto the manifold with the manifold's unit normal there (pose
/// coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    pub point: Pose6,
    pub normal: [f64; 6],
    /// Where `normal` was taken: `point`, unless the projection kept an earlier
    /// evaluation's normal for a point that moved little
    /// ([`Projection::project_onto_surface_near`]).
    pub normal_at: Pose6,
    /// The samples a sampled projection found nearest to the query, kept for the next
    /// search near it ([`Projection::project_onto_surface_near`]).
    pub search: Option<SampleSearch>,
}

/// A query's projection, with the samples a sampled projection's search found for the
/// next search near it ([`Projection::project_near`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    pub point: Pose6,
    pub search: Option<SampleSearch>,
}

/// Samples kept with a surface point from its search ([`SampleSearch`]): enough that a
/// query a registration step away still finds its nearest among them.
pub const SEARCH_CANDIDATES: usize = 8;

/// The samples nearest to a query, kept so that the nearest sample of a query near it can
/// be found among them, exactly: a sample not kept is at least `radius` from `from`, so
/// at least `radius - |q - from|` from `q`, and a kept one nearer than that is the
/// nearest of all. Otherwise the nearest kept one's distance bounds the search for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleSearch {
    /// The query the candidates were found for, in the metric's coordinates.
    pub from: Pose6,
    /// Indices of the samples nearest to `from`, up to [`SEARCH_CANDIDATES`] (the nearest
    /// repeated where fewer were kept).
    pub candidates: [u32; SEARCH_CANDIDATES],
    /// How far from `from` every sample not kept is at least.
    pub radius: f64,
}

impl SampleSearch {
    /// How much nearer than every sample not kept a kept sample is to `query` (the
    /// metric's coordinates) when it is at most this far: `radius - |query - from|`.
    pub fn margin(&self, query: &Pose6) -> f64 {
        self.radius
            - (0..6)
                .map(|k| (query[k] - self.from[k]).powi(2))
                .sum::<f64>()
                .sqrt()
    }
}

impl SurfacePoint {
    /// A point with the normal taken there.
    pub fn new(point: Pose6, normal: [f64; 6]) -> Self {
        Self {
            point,
            normal,
            normal_at: point,
            search: None,
        }
    }
}

/// The unit eigenvector of the symmetric `m` with the largest eigenvalue.
pub fn largest_eigenvector(m: nalgebra::Matrix6<f64>) -> [f64; 6] {
    extreme_eigenvector(m, true)
}

/// The unit eigenvector of the symmetric `m` with the largest (`largest`) or the smallest
/// eigenvalue.
pub fn extreme_eigenvector(m: nalgebra::Matrix6<f64>, largest: bool) -> [f64; 6] {
    let eigen = nalgebra::SymmetricEigen::new(m);
    let mut best = 0;
    for i in 1..6 {
        let better = if largest {
            eigen.eigenvalues[i] > eigen.eigenvalues[best]
        } else {
            eigen.eigenvalues[i] < eigen.eigenvalues[best]
        };
        if better {
            best = i;
        }
    }
    let v = eigen.eigenvectors.column(best);
    std::array::from_fn(|i| v[i])
}
