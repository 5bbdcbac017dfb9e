//! Exact projection: nearest neighbour in M with a kiddo `ImmutableKdTree`.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::{MetricScale, Projection, ProjectionError};
use crate::manifold::Pose6;

pub struct KdProjection {
    tree: ImmutableKdTree<f64, 6>,
    poses: Vec<Pose6>,
    scale: MetricScale,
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
        Ok(Self { tree, poses, scale })
    }

    pub fn nearest(&self, query: &Pose6) -> Pose6 {
        let hit = self
            .tree
            .query(&self.scale.apply(query))
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        self.poses[hit.item as usize]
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
}

impl Projection for KdProjection {
    fn project(&self, queries: &[Pose6]) -> Result<Vec<Pose6>, ProjectionError> {
        Ok(queries.iter().map(|q| self.nearest(q)).collect())
    }

    fn name(&self) -> &'static str {
        "kdtree"
    }
}
