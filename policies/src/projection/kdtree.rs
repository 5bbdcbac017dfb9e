//! Exact projection: nearest neighbour in M with a kiddo `ImmutableKdTree`.

use std::sync::OnceLock;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use nalgebra::Vector6;

use super::{
    MetricScale, Projection, ProjectionError, SurfacePoint, extreme_eigenvector, map_on_cores,
};
use crate::manifold::Pose6;

/// Samples a local plane is fitted to when the projection is asked for the surface.
pub const SURFACE_NEIGHBOURS: usize = 24;

pub struct KdProjection {
    tree: ImmutableKdTree<f64, 6>,
    poses: Vec<Pose6>,
    scale: MetricScale,
    /// Each sample's local plane, fitted the first time a query lands nearest to it: a
    /// registration asks for the same few hundred samples' planes in every iteration,
    /// and a fit (24 neighbours, a 6x6 eigen-decomposition) costs ten nearest-neighbour
    /// queries.
    planes: Vec<OnceLock<LocalPlane>>,
}

/// A plane in the scaled metric: `normal . (S x - centre) = 0`.
#[derive(Debug, Clone, Copy)]
struct LocalPlane {
    centre: Vector6<f64>,
    normal: Vector6<f64>,
}

impl std::fmt::Debug for KdProjection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdProjection")
            .field("points", &self.poses.len())
            .finish_non_exhaustive()
    }
}

impl KdProjection {
    pub fn new(poses: Vec<Pose6>, scale: MetricScale) -> Result<Self, ProjectionError> {
        if poses.is_empty() {
            return Err(ProjectionError::KdTree("the manifold is empty".into()));
        }
        let scaled: Vec<Pose6> = poses.iter().map(|p| scale.apply(p)).collect();
        let tree = ImmutableKdTree::new_from_slice(&scaled)
            .map_err(|e| ProjectionError::KdTree(format!("{e:?}")))?;
        let planes = std::iter::repeat_with(OnceLock::new)
            .take(poses.len())
            .collect();
        Ok(Self {
            tree,
            poses,
            scale,
            planes,
        })
    }

    /// The plane through the [`SURFACE_NEIGHBOURS`] samples nearest to sample `index`
    /// (itself included), fitted in the scaled metric.
    fn plane_at(&self, index: usize) -> &LocalPlane {
        self.planes[index].get_or_init(|| {
            let found = self
                .tree
                .query(&self.scale.apply(&self.poses[index]))
                .nearest_n::<SquaredEuclidean<f64>>(
                    std::num::NonZeroUsize::new(SURFACE_NEIGHBOURS)
                        .unwrap_or(std::num::NonZeroUsize::MIN),
                )
                .execute();
            let points: Vec<Vector6<f64>> = found
                .iter()
                .map(|hit| Vector6::from(self.scale.apply(&self.poses[hit.item as usize])))
                .collect();
            let n = points.len().max(1) as f64;
            let centre = points.iter().fold(Vector6::zeros(), |a, p| a + p) / n;
            let covariance = points.iter().fold(nalgebra::Matrix6::zeros(), |a, p| {
                let d = p - centre;
                a + d * d.transpose()
            });
            LocalPlane {
                centre,
                normal: Vector6::from(extreme_eigenvector(covariance, false)),
            }
        })
    }

    /// The projection of `query` onto the local plane of its nearest sample, with the
    /// plane's unit normal in pose coordinates.
    fn on_local_plane(&self, query: &Pose6) -> SurfacePoint {
        let scaled = self.scale.apply(query);
        let LocalPlane { centre, normal } = *self.plane_at(self.nearest_index(query));
        let q = Vector6::from(scaled);
        let on_plane = q - normal * normal.dot(&(q - centre));
        SurfacePoint::new(
            std::array::from_fn(|i| on_plane[i] / self.scale.0[i]),
            self.scale.pose_normal(normal.into()),
        )
    }

    pub fn nearest(&self, query: &Pose6) -> Pose6 {
        self.poses[self.nearest_index(query)]
    }

    fn nearest_index(&self, query: &Pose6) -> usize {
        let hit = self
            .tree
            .query(&self.scale.apply(query))
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        hit.item as usize
    }

    /// [`Self::nearest`] when a manifold pose `known` is already near `query` (the pose a
    /// training input was offset from; the previous iteration's neighbour): the search
    /// only visits the ball through `known`, which prunes most of the tree.
    pub fn nearest_near(&self, query: &Pose6, known: &Pose6) -> Pose6 {
        let scaled = self.scale.apply(query);
        let radius = squared(&scaled, &self.scale.apply(known));
        // Inclusive radius; the margin covers rounding, so `known` itself is inside.
        let found = self
            .tree
            .query(&scaled)
            .nearest_n::<SquaredEuclidean<f64>>(std::num::NonZeroUsize::MIN)
            .within(radius * (1.0 + 1e-9) + 1e-18)
            .execute();
        match found.first() {
            Some(hit) => self.poses[hit.item as usize],
            None => self.nearest(query),
        }
    }

    /// [`Self::nearest_near`] of every query and its known manifold pose, on every core
    /// for large batches (the MLP's training targets); in the queries' order.
    pub fn nearest_all(&self, queries: &[(Pose6, Pose6)]) -> Vec<Pose6> {
        map_on_cores(queries, 4096, |(q, k)| self.nearest_near(q, k))
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    pub fn poses(&self) -> &[Pose6] {
        &self.poses
    }

    pub fn scale(&self) -> MetricScale {
        self.scale
    }
}

fn squared(a: &Pose6, b: &Pose6) -> f64 {
    (0..6).map(|k| (a[k] - b[k]).powi(2)).sum()
}

impl Projection for KdProjection {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        Ok(queries.iter().map(|q| self.nearest(q)).collect())
    }

    fn project_near(
        &self,
        queries: &[Pose6],
        previous: &[Pose6],
    ) -> Result<Vec<Pose6>, ProjectionError> {
        if previous.len() != queries.len() {
            return self.project(queries);
        }
        Ok(queries
            .iter()
            .zip(previous)
            .map(|(q, known)| self.nearest_near(q, known))
            .collect())
    }

    /// The plane through the [`SURFACE_NEIGHBOURS`] samples nearest to the query's
    /// nearest sample: a nearest sample alone has no normal, and between samples it lies
    /// off the surface by about their spacing.
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        Ok(queries.iter().map(|q| self.on_local_plane(q)).collect())
    }

    fn name(&self) -> &'static str {
        "kdtree"
    }
}
