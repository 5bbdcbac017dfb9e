//! Exact projection: nearest neighbour in M with a kiddo `ImmutableKdTree`.

use std::sync::OnceLock;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use nalgebra::Vector6;

use super::{
    MetricScale, Projected, Projection, ProjectionError, SEARCH_CANDIDATES, SampleSearch,
    SurfacePoint, extreme_eigenvector, map_on_cores,
};
use crate::manifold::Pose6;

/// Samples a local plane is fitted to when the projection is asked for the surface.
pub const SURFACE_NEIGHBOURS: usize = 24;

pub struct KdProjection {
    tree: ImmutableKdTree<f64, 6>,
    poses: Vec<Pose6>,
    /// `poses` in the scaled metric, where distances are taken.
    scaled: Vec<Vector6<f64>>,
    scale: MetricScale,
    /// Each sample's local plane, fitted the first time a query lands nearest to it: a
    /// registration asks for the same few hundred samples' planes in every iteration,
    /// and a fit (24 neighbours, a 6x6 eigen-decomposition) costs ten nearest-neighbour
    /// queries.
    planes: Vec<OnceLock<LocalPlane>>,
    /// Nearest-sample searches of the tree since construction (the planes' fits not
    /// counted): a registration's cost independent of the machine's speed.
    searches: std::sync::atomic::AtomicUsize,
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
        let scaled = scaled.into_iter().map(Vector6::from).collect();
        let planes = std::iter::repeat_with(OnceLock::new)
            .take(poses.len())
            .collect();
        Ok(Self {
            tree,
            poses,
            scaled,
            scale,
            planes,
            searches: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    /// The plane through the [`SURFACE_NEIGHBOURS`] samples nearest to sample `index`
    /// (itself included), fitted in the scaled metric.
    fn plane_at(&self, index: usize) -> &LocalPlane {
        self.planes[index].get_or_init(|| {
            let found = self
                .tree
                .query(&self.scaled[index].into())
                .nearest_n::<SquaredEuclidean<f64>>(
                    std::num::NonZeroUsize::new(SURFACE_NEIGHBOURS)
                        .unwrap_or(std::num::NonZeroUsize::MIN),
                )
                .execute();
            let points: Vec<Vector6<f64>> = found
                .iter()
                .map(|hit| self.scaled[hit.item as usize])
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

    /// The sample nearest to the scaled `query`, with the samples kept for the next
    /// search. `near`: the call expects queries near this one next (a registration's
    /// evaluation), so the nearest is looked for among `previous`'s candidates first, and
    /// the samples a search finds are kept.
    fn nearest_kept(
        &self,
        query: &Vector6<f64>,
        near: bool,
        previous: Option<&SampleSearch>,
    ) -> (usize, Option<SampleSearch>) {
        match previous.and_then(|p| Some((self.nearest_candidate(query, p)?, p))) {
            Some((nearest, kept)) => (nearest, Some(*kept)),
            None if near => self.search(query),
            None => (self.nearest_scaled(query), None),
        }
    }

    /// The projection of `query` onto the local plane of its nearest sample
    /// ([`Self::nearest_kept`]), with the plane's unit normal in pose coordinates.
    fn on_local_plane(
        &self,
        query: &Pose6,
        near: bool,
        previous: Option<&SampleSearch>,
    ) -> SurfacePoint {
        let q = Vector6::from(self.scale.apply(query));
        let (nearest, search) = self.nearest_kept(&q, near, previous);
        let LocalPlane { centre, normal } = *self.plane_at(nearest);
        let on_plane = q - normal * normal.dot(&(q - centre));
        SurfacePoint {
            search,
            ..SurfacePoint::new(
                std::array::from_fn(|i| on_plane[i] / self.scale.0[i]),
                self.scale.pose_normal(normal.into()),
            )
        }
    }

    /// The nearest of `search`'s candidates to the scaled `query`, if it is sure to be the
    /// nearest sample of all (see [`SampleSearch`]).
    fn nearest_candidate(&self, query: &Vector6<f64>, search: &SampleSearch) -> Option<usize> {
        let (nearest, distance) = search
            .candidates
            .iter()
            .map(|&c| (c as usize, (self.scaled[c as usize] - query).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        // The factor covers the distances' rounding.
        (distance < search.margin(&(*query).into()) * (1.0 - 1e-9)).then_some(nearest)
    }

    /// The nearest sample to the scaled `query`, with the [`SEARCH_CANDIDATES`] nearest
    /// kept for the next search near it (none on a manifold smaller than that).
    fn search(&self, query: &Vector6<f64>) -> (usize, Option<SampleSearch>) {
        self.count_search();
        let found = self
            .tree
            .query(&(*query).into())
            .nearest_n::<SquaredEuclidean<f64>>(
                std::num::NonZeroUsize::new(SEARCH_CANDIDATES)
                    .unwrap_or(std::num::NonZeroUsize::MIN),
            )
            .execute();
        let Some(first) = found.first() else {
            return (self.nearest_scaled(query), None);
        };
        let search = (found.len() == SEARCH_CANDIDATES).then(|| SampleSearch {
            from: (*query).into(),
            candidates: std::array::from_fn(|i| found[i].item),
            radius: found
                .iter()
                .map(|hit| (self.scaled[hit.item as usize] - query).norm())
                .fold(0.0, f64::max),
        });
        (first.item as usize, search)
    }

    pub fn nearest(&self, query: &Pose6) -> Pose6 {
        self.poses[self.nearest_scaled(&Vector6::from(self.scale.apply(query)))]
    }

    /// The sample nearest to the scaled `query`.
    fn nearest_scaled(&self, query: &Vector6<f64>) -> usize {
        self.count_search();
        let hit = self
            .tree
            .query(&(*query).into())
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        hit.item as usize
    }

    /// [`Self::nearest`] when a manifold pose `known` is already near `query` (the pose a
    /// training input was offset from, for the MLP's targets): the search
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

    /// Nearest-sample searches of the tree since construction (every query not answered
    /// from kept samples; the planes' fits not counted).
    pub fn searches(&self) -> usize {
        self.searches.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn count_search(&self) {
        self.searches
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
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

    /// Each nearest sample looked for among the previous iteration's candidates first.
    fn project_near(
        &self,
        queries: &[Pose6],
        previous: &[Projected],
    ) -> Result<Vec<Projected>, ProjectionError> {
        Ok(kept_before(queries, previous, |p| p.search.as_ref())
            .map(|(q, near, before)| {
                let (index, search) =
                    self.nearest_kept(&Vector6::from(self.scale.apply(q)), near, before);
                Projected {
                    point: self.poses[index],
                    search,
                }
            })
            .collect())
    }

    /// The plane through the [`SURFACE_NEIGHBOURS`] samples nearest to the query's
    /// nearest sample: a nearest sample alone has no normal, and between samples it lies
    /// off the surface by about their spacing.
    fn project_onto_surface(
        &self,
        queries: &[Pose6],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        Ok(queries
            .iter()
            .map(|q| self.on_local_plane(q, false, None))
            .collect())
    }

    /// Each nearest sample looked for among the previous evaluation's candidates first.
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        Ok(kept_before(queries, previous, |p| p.search.as_ref())
            .map(|(q, near, before)| self.on_local_plane(q, near, before))
            .collect())
    }

    fn name(&self) -> &'static str {
        "kdtree"
    }

    fn metric(&self) -> MetricScale {
        self.scale
    }
}

/// Each query with whether it has a previous evaluation (the first has none: it keeps
/// nothing, since the next moves far) and the samples that evaluation kept for it.
fn kept_before<'a, T>(
    queries: &'a [Pose6],
    previous: &'a [T],
    search: impl Fn(&T) -> Option<&SampleSearch> + 'a,
) -> impl Iterator<Item = (&'a Pose6, bool, Option<&'a SampleSearch>)> + 'a {
    let near = previous.len() == queries.len();
    queries.iter().enumerate().map(move |(i, q)| {
        let before = previous.get(i).filter(|_| near).and_then(&search);
        (q, near, before)
    })
}
