//! Exact projection: nearest neighbour in M with a kiddo `ImmutableKdTree`, and, where a
//! search knows a bound (a registration's later evaluations) or its first shells of
//! cells settle it, with a grid over the samples' widest coordinates (`super::grid`).

use std::sync::OnceLock;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use nalgebra::Vector6;

use super::grid::SampleGrid;
use super::{
    MetricScale, Projected, Projection, ProjectionError, SEARCH_CANDIDATES, SampleSearch,
    SurfacePoint, extreme_eigenvector, map_on_cores,
};
use crate::manifold::Pose6;

/// Samples a local plane is fitted to when the projection is asked for the surface.
pub const SURFACE_NEIGHBOURS: usize = 24;

/// A search with a bound scans the grid's box when it holds at most this many samples,
/// and asks the tree otherwise: a scan costs about 2 ns a sample here, the tree's
/// nearest 8-17 us.
const GRID_SCAN_MAX: usize = 3_000;
/// A search without a bound (a registration's first) scans the grid's shells around the
/// query until the nearest is sure, and gives up for the tree after this many samples
/// (tuned on synthetic registrations of the three parts: 5,000 and 1,000 were slower).
const GRID_NEAREST_MAX: usize = 10_000;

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
    /// The samples bucketed by their three widest coordinates, for a registration's
    /// searches and the planes' neighbours (`super::grid`).
    grid: Option<SampleGrid>,
    /// Nearest-sample searches (grid or tree) since construction, the planes' fits not
    /// counted: a registration's cost independent of the machine's speed.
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
        let scaled: Vec<Vector6<f64>> = scaled.into_iter().map(Vector6::from).collect();
        let grid = SampleGrid::new(&scaled, spacing(&tree, &scaled));
        let planes = std::iter::repeat_with(OnceLock::new)
            .take(poses.len())
            .collect();
        Ok(Self {
            tree,
            poses,
            scaled,
            scale,
            planes,
            grid,
            searches: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    /// The plane through the [`SURFACE_NEIGHBOURS`] samples nearest to sample `index`
    /// (itself included), fitted in the scaled metric.
    fn plane_at(&self, index: usize) -> &LocalPlane {
        self.planes[index].get_or_init(|| {
            let at = &self.scaled[index];
            let from_grid = self
                .grid
                .as_ref()
                .and_then(|grid| grid.nearest_n(at, SURFACE_NEIGHBOURS, GRID_NEAREST_MAX));
            let neighbours: Vec<u32> = match from_grid {
                Some(found) => found.iter().map(|hit| hit.0).collect(),
                None => self
                    .tree
                    .query(&(*at).into())
                    .nearest_n::<SquaredEuclidean<f64>>(
                        std::num::NonZeroUsize::new(SURFACE_NEIGHBOURS)
                            .unwrap_or(std::num::NonZeroUsize::MIN),
                    )
                    .execute()
                    .iter()
                    .map(|hit| hit.item)
                    .collect(),
            };
            let points: Vec<Vector6<f64>> = neighbours
                .iter()
                .map(|&i| self.scaled[i as usize])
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
    /// search near it (a registration's next evaluation): looked for among `previous`'s
    /// candidates first, then within the distance of the nearest of them; with nothing
    /// before it (a registration's first evaluation), on its own.
    fn nearest_kept(
        &self,
        query: &Vector6<f64>,
        previous: Option<&SampleSearch>,
    ) -> (usize, SampleSearch) {
        let Some(previous) = previous else {
            return self.nearest_alone(query);
        };
        let (nearest, distance) = self.nearest_candidate(query, previous);
        // The factor covers the distances' rounding.
        if distance < previous.margin(&(*query).into()) * (1.0 - 1e-9) {
            return (nearest, *previous);
        }
        // The nearest sample is at most `distance` away; kept samples as far as the last
        // search's keep the next search's bound as wide.
        self.search_within(query, distance.max(previous.radius))
    }

    /// The projection of `query` onto the local plane of its nearest sample
    /// ([`Self::nearest_kept`]), with the plane's unit normal in pose coordinates.
    fn on_local_plane(&self, query: &Pose6, previous: Option<&SampleSearch>) -> SurfacePoint {
        let q = Vector6::from(self.scale.apply(query));
        let (nearest, search) = self.nearest_kept(&q, previous);
        let LocalPlane { centre, normal } = *self.plane_at(nearest);
        let on_plane = q - normal * normal.dot(&(q - centre));
        SurfacePoint {
            search: Some(search),
            ..SurfacePoint::new(
                std::array::from_fn(|i| on_plane[i] / self.scale.0[i]),
                self.scale.pose_normal(normal.into()),
            )
        }
    }

    /// The nearest of `search`'s candidates to the scaled `query`, and its distance (the
    /// nearest of all if nearer than the search's margin there, see [`SampleSearch`]).
    fn nearest_candidate(&self, query: &Vector6<f64>, search: &SampleSearch) -> (usize, f64) {
        search
            .candidates
            .iter()
            .map(|&c| (c as usize, (self.scaled[c as usize] - query).norm()))
            .fold(
                (0, f64::INFINITY),
                |best, c| if c.1 < best.1 { c } else { best },
            )
    }

    /// The nearest sample to the scaled `query`, known to be within `bound`, with the
    /// [`SEARCH_CANDIDATES`] nearest within `bound` kept: from the grid's box when it is
    /// small, else from the tree.
    fn search_within(&self, query: &Vector6<f64>, bound: f64) -> (usize, SampleSearch) {
        // The scan is a little wider than the bound, so rounding cannot drop a sample
        // `bound` away.
        let scan = bound * (1.0 + 1e-9);
        let Some(grid) = self
            .grid
            .as_ref()
            .filter(|grid| grid.scan_size(query, scan) <= GRID_SCAN_MAX)
        else {
            return self.nearest_alone(query);
        };
        self.count_search();
        let mut found = Vec::new();
        grid.within(query, scan, &mut found);
        let kept = found.len().min(SEARCH_CANDIDATES);
        if kept == 0 {
            return self.nearest_alone(query); // only if rounding lost the bound's sample
        }
        found.select_nth_unstable_by(kept - 1, |a, b| a.1.total_cmp(&b.1));
        found.truncate(kept);
        found.sort_by(|a, b| a.1.total_cmp(&b.1));
        let nearest = found[0].0;
        // Every sample not kept is past the farthest kept one, or past `bound` where
        // fewer than the candidates were that near.
        let radius = if kept == SEARCH_CANDIDATES {
            found[kept - 1].1
        } else {
            bound
        };
        let search = SampleSearch {
            from: (*query).into(),
            candidates: std::array::from_fn(|i| found.get(i).map_or(nearest, |hit| hit.0)),
            radius,
        };
        (nearest as usize, search)
    }

    /// The nearest sample to the scaled `query`, kept alone: every other sample is at
    /// least as far.
    fn nearest_alone(&self, query: &Vector6<f64>) -> (usize, SampleSearch) {
        let from_grid = self
            .grid
            .as_ref()
            .and_then(|grid| grid.nearest(query, GRID_NEAREST_MAX));
        let nearest = match from_grid {
            Some((nearest, _)) => {
                self.count_search();
                nearest as usize
            }
            None => self.nearest_scaled(query),
        };
        let search = SampleSearch {
            from: (*query).into(),
            candidates: [nearest as u32; SEARCH_CANDIDATES],
            radius: (self.scaled[nearest] - query).norm(),
        };
        (nearest, search)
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

    /// Nearest-sample searches (grid or tree) since construction: every query not
    /// answered from kept samples, the planes' fits not counted.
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

/// The median distance from a sample to its [`SEARCH_CANDIDATES`]-th nearest other
/// sample, over up to 256 samples spread through the set: the grid's cell width.
fn spacing(tree: &ImmutableKdTree<f64, 6>, scaled: &[Vector6<f64>]) -> f64 {
    let step = (scaled.len() / 256).max(1);
    let mut distances: Vec<f64> = scaled
        .iter()
        .step_by(step)
        .filter_map(|p| {
            let found = tree
                .query(&(*p).into())
                .nearest_n::<SquaredEuclidean<f64>>(
                    std::num::NonZeroUsize::new(SEARCH_CANDIDATES + 1)
                        .unwrap_or(std::num::NonZeroUsize::MIN),
                )
                .execute();
            found.last().map(|hit| hit.distance.sqrt())
        })
        .collect();
    distances.sort_by(f64::total_cmp);
    distances.get(distances.len() / 2).copied().unwrap_or(0.0)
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
            .map(|(q, before)| {
                let (index, search) =
                    self.nearest_kept(&Vector6::from(self.scale.apply(q)), before);
                Projected {
                    point: self.poses[index],
                    search: Some(search),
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
            .map(|q| self.on_local_plane(q, None))
            .collect())
    }

    /// Each nearest sample looked for among the previous evaluation's candidates first.
    fn project_onto_surface_near(
        &self,
        queries: &[Pose6],
        previous: &[SurfacePoint],
    ) -> Result<Vec<SurfacePoint>, ProjectionError> {
        Ok(kept_before(queries, previous, |p| p.search.as_ref())
            .map(|(q, before)| self.on_local_plane(q, before))
            .collect())
    }

    fn name(&self) -> &'static str {
        "kdtree"
    }

    fn metric(&self) -> MetricScale {
        self.scale
    }
}

/// Each query with the samples the previous evaluation kept for it (none for a first
/// evaluation, which has no previous one).
fn kept_before<'a, T>(
    queries: &'a [Pose6],
    previous: &'a [T],
    search: impl Fn(&T) -> Option<&SampleSearch> + 'a,
) -> impl Iterator<Item = (&'a Pose6, Option<&'a SampleSearch>)> + 'a {
    let near = previous.len() == queries.len();
    queries.iter().enumerate().map(move |(i, q)| {
        let before = previous.get(i).filter(|_| near).and_then(&search);
        (q, before)
    })
}
