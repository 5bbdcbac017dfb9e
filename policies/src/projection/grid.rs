//! A bucket grid over the manifold samples' three widest coordinates, for the kd-tree
//! projection's searches during a registration ([`super::kdtree::KdProjection`]).
//!
//! Why: a contact manifold is thin in some coordinates (the cross's samples span 0.27 mm
//! in x against 15.7 deg in tilt), so a 6-D kd-tree cannot prune them and a search reads
//! about a twentieth of the samples. Two searches instead:
//! - with a bound (a kept sample's distance, a registration's later evaluations): every
//!   sample that close lies in the cells of a box of that half-width in the three wide
//!   coordinates, whose samples, stored contiguously, are scanned in full
//!   ([`SampleGrid::within`]);
//! - without one (the first evaluation, a sample's plane neighbours): shells of cells
//!   around the query's own until the n-th best is nearer than anything outside them,
//!   skipping a column's run whose box (its cells, and the range of its samples' thin
//!   coordinates) is farther than the n-th best ([`SampleGrid::nearest_n`]).
//!
//! Both are exact. Measured on the three parts' 80,000 samples (docs/results.md, 2026-12-21):
//! the bounded scan 6-9x faster than the tree's eight nearest, and the cross's
//! registrations twice as fast again once the shells skip runs.

use nalgebra::Vector6;

/// The most cells per sample the grid makes (an empty cell costs an offset).
const MAX_CELLS_PER_SAMPLE: f64 = 16.0;

/// Samples `start..end` in cell order: one column's (its index) cells `c0..=c1` along
/// the third axis.
type Run = (usize, usize, usize, (usize, usize));

pub(crate) struct SampleGrid {
    /// The three coordinates the cells split, widest first.
    axes: [usize; 3],
    /// The other three, with the samples' range in each.
    thin: [(usize, f64, f64); 3],
    /// For each column of cells (a pair of cells along the first two axes), the range
    /// of its samples' thin coordinates (empty: lower above upper).
    column_thin: Vec<[(f64, f64); 3]>,
    low: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// Cell `c`'s samples are `points[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    points: Vec<Vector6<f64>>,
    /// Each of `points`' index among the manifold's samples.
    index: Vec<u32>,
}

impl SampleGrid {
    /// The grid over `points` (the metric's coordinates) with cells about `spacing` wide
    /// (a typical distance from a sample to its near neighbours), or None for fewer than
    /// two points.
    pub(crate) fn new(points: &[Vector6<f64>], spacing: f64) -> Option<Self> {
        if points.len() < 2 {
            return None;
        }
        let range = |k: usize| {
            points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[k]), hi.max(p[k]))
                })
        };
        let mut widths: Vec<(f64, usize)> = (0..6)
            .map(|k| {
                let (lo, hi) = range(k);
                (hi - lo, k)
            })
            .collect();
        widths.sort_by(|a, b| b.0.total_cmp(&a.0));
        let axes = [widths[0].1, widths[1].1, widths[2].1];
        let thin = [3, 4, 5].map(|i| {
            let (lo, hi) = range(widths[i].1);
            (widths[i].1, lo, hi)
        });
        let volume: f64 = widths[..3]
            .iter()
            .map(|w| w.0.max(f64::MIN_POSITIVE))
            .product();
        // Cells about as wide as the samples' spacing, so that a search settles within a
        // shell or two, but no more of them than the cap per sample (wider cells where
        // the spacing is small against the wide coordinates).
        let most = MAX_CELLS_PER_SAMPLE * points.len() as f64;
        let count = |cell: f64| {
            widths[..3]
                .iter()
                .map(|w| (w.0 / cell).floor() + 1.0)
                .product::<f64>()
        };
        let mut cell = spacing.max((volume / most).cbrt());
        if !(cell.is_finite() && cell > 0.0) {
            return None; // the samples coincide
        }
        while count(cell) > most {
            cell *= 1.25;
        }
        let low = axes.map(|k| range(k).0);
        let dims: [usize; 3] = std::array::from_fn(|i| (widths[i].0 / cell).floor() as usize + 1);
        let cells = dims.iter().product::<usize>();
        let grid_cell = |p: &Vector6<f64>| {
            let c: [usize; 3] =
                std::array::from_fn(|i| (((p[axes[i]] - low[i]) / cell) as usize).min(dims[i] - 1));
            (c[0] * dims[1] + c[1]) * dims[2] + c[2]
        };
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        order.sort_by_key(|&i| grid_cell(&points[i as usize]));
        let mut starts = vec![0u32; cells + 1];
        for &i in &order {
            starts[grid_cell(&points[i as usize]) + 1] += 1;
        }
        for c in 0..cells {
            starts[c + 1] += starts[c];
        }
        let mut column_thin = vec![[(f64::INFINITY, f64::NEG_INFINITY); 3]; dims[0] * dims[1]];
        for p in points {
            let column = grid_cell(p) / dims[2];
            for (range, &(k, _, _)) in column_thin[column].iter_mut().zip(&thin) {
                *range = (range.0.min(p[k]), range.1.max(p[k]));
            }
        }
        Some(Self {
            axes,
            thin,
            column_thin,
            low,
            cell,
            dims,
            starts,
            points: order.iter().map(|&i| points[i as usize]).collect(),
            index: order,
        })
    }

    /// The cells' index ranges along each wide axis that a box of half-width `bound`
    /// around `query` meets.
    fn ranges(&self, query: &Vector6<f64>, bound: f64) -> [(usize, usize); 3] {
        std::array::from_fn(|i| {
            let at = |x: f64| {
                let c = ((x - self.low[i]) / self.cell).floor();
                (c.max(0.0) as usize).min(self.dims[i] - 1)
            };
            let k = self.axes[i];
            (at(query[k] - bound), at(query[k] + bound))
        })
    }

    /// How many samples [`Self::within`] would scan.
    pub(crate) fn scan_size(&self, query: &Vector6<f64>, bound: f64) -> usize {
        let mut size = 0;
        self.for_each_run(query, bound, |start, end| size += end - start);
        size
    }

    /// Whether a run's box lies farther than the squared distance `squared` from `query`
    /// (the factor covers rounding).
    fn run_beyond(
        &self,
        query: &Vector6<f64>,
        column: usize,
        cells: (usize, usize),
        squared: f64,
    ) -> bool {
        self.run_apart(query, column, cells) * (1.0 - 1e-9) > squared
    }

    /// Every sample within `bound` of `query` (index, distance), in no order.
    pub(crate) fn within(&self, query: &Vector6<f64>, bound: f64, found: &mut Vec<(u32, f64)>) {
        found.clear();
        let squared = bound * bound;
        self.for_each_run(query, bound, |start, end| {
            for (point, &index) in self.points[start..end].iter().zip(&self.index[start..end]) {
                let d = (point - query).norm_squared();
                if d <= squared {
                    found.push((index, d.sqrt()));
                }
            }
        });
    }

    /// The sample nearest to `query` (index, distance): [`Self::nearest_n`] of one.
    pub(crate) fn nearest(&self, query: &Vector6<f64>, max_scan: usize) -> Option<(u32, f64)> {
        self.nearest_n(query, 1, max_scan)?.first().copied()
    }

    /// The `n` samples nearest to `query` (index, distance), nearest first (all of them
    /// if fewer), from shells of cells around the query's: after the cells within `k` of
    /// its own, every sample left is at least `k` cells away in some wide coordinate.
    /// None once more than `max_scan` samples were scanned without a sure answer.
    pub(crate) fn nearest_n(
        &self,
        query: &Vector6<f64>,
        n: usize,
        max_scan: usize,
    ) -> Option<Vec<(u32, f64)>> {
        let home: [usize; 3] = self.ranges(query, 0.0).map(|(c, _)| c);
        // Every sample is at least this far (squared) from the query in the thin
        // coordinates: a query off the manifold is often off there.
        let thin_apart: f64 = self
            .thin
            .iter()
            .map(|&(k, lo, hi)| gap(query[k], lo, hi).powi(2))
            .sum();
        // The best so far, by squared distance (then index, so ties order as a rule).
        let mut best: Vec<(u32, f64)> = Vec::with_capacity(n + 1);
        let by_distance = |a: &(u32, f64), b: &(u32, f64)| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0));
        let mut scanned = 0;
        let finish = |best: Vec<(u32, f64)>| best.into_iter().map(|(i, d)| (i, d.sqrt())).collect();
        for k in 0.. {
            let Some(shell) = self.shell(home, k) else {
                return Some(finish(best)); // every cell scanned
            };
            for (start, end, column, cells) in shell {
                // A run whose box (its cells, its column's thin ranges) lies farther
                // than the n-th best has nothing better.
                if best.len() == n && self.run_beyond(query, column, cells, best[n - 1].1) {
                    continue;
                }
                scanned += end - start;
                for (point, &index) in self.points[start..end].iter().zip(&self.index[start..end]) {
                    let hit = (index, (point - query).norm_squared());
                    if best.len() < n || by_distance(&hit, &best[best.len() - 1]).is_lt() {
                        let at = best.partition_point(|b| by_distance(b, &hit).is_lt());
                        best.insert(at, hit);
                        best.truncate(n);
                    }
                }
            }
            // Shell k scanned: every sample not yet seen is beyond k whole cells in some
            // wide coordinate, and `thin_apart` in the thin ones.
            let reach = k as f64 * self.cell;
            if best.len() == n && best[n - 1].1 <= reach * reach + thin_apart {
                return Some(finish(best));
            }
            if scanned > max_scan {
                return None;
            }
        }
        None
    }

    /// The squared distance from `query` to the box of a run: the column's cells along
    /// the first two axes, the run's cells `c0..=c1` along the third, the column's thin
    /// ranges.
    fn run_apart(&self, query: &Vector6<f64>, column: usize, (c0, c1): (usize, usize)) -> f64 {
        let cells = [
            (column / self.dims[1], column / self.dims[1]),
            (column % self.dims[1], column % self.dims[1]),
            (c0, c1),
        ];
        let wide: f64 = (0..3)
            .map(|i| {
                let lo = self.low[i] + cells[i].0 as f64 * self.cell;
                let hi = self.low[i] + (cells[i].1 + 1) as f64 * self.cell;
                gap(query[self.axes[i]], lo, hi).powi(2)
            })
            .sum();
        let thin: f64 = self.column_thin[column]
            .iter()
            .zip(&self.thin)
            .map(|(&(lo, hi), &(k, _, _))| gap(query[k], lo, hi).powi(2))
            .sum();
        wide + thin
    }

    /// The index runs of the cells exactly `k` cells (Chebyshev) from `home`, or None
    /// when the shell lies wholly outside the grid (every cell is nearer).
    fn shell(&self, home: [usize; 3], k: usize) -> Option<Vec<Run>> {
        let span: [(usize, usize); 3] = std::array::from_fn(|i| {
            (
                home[i].saturating_sub(k),
                (home[i] + k).min(self.dims[i] - 1),
            )
        });
        let outside = (0..3).all(|i| span[i].0 + k > home[i] && home[i] + k > span[i].1);
        if k > 0 && outside {
            return None; // the grid is within k - 1 of home on every side
        }
        let on_edge = |i: usize, c: usize| c + k == home[i] || c == home[i] + k;
        let mut runs = Vec::new();
        for a in span[0].0..=span[0].1 {
            for b in span[1].0..=span[1].1 {
                let column = a * self.dims[1] + b;
                let row = column * self.dims[2];
                let run = |c0: usize, c1: usize| {
                    (
                        self.starts[row + c0] as usize,
                        self.starts[row + c1 + 1] as usize,
                        column,
                        (c0, c1),
                    )
                };
                if k == 0 || on_edge(0, a) || on_edge(1, b) {
                    runs.push(run(span[2].0, span[2].1));
                } else {
                    for c in [home[2].checked_sub(k), Some(home[2] + k)]
                        .into_iter()
                        .flatten()
                    {
                        if c < self.dims[2] {
                            runs.push(run(c, c));
                        }
                    }
                }
            }
        }
        Some(runs)
    }

    /// `f(start, end)` for each run of contiguous cells (one per column: a pair of the
    /// first two axes' cells) the box of half-width `bound` around `query` meets.
    fn for_each_run(&self, query: &Vector6<f64>, bound: f64, mut f: impl FnMut(usize, usize)) {
        let [a, b, c] = self.ranges(query, bound);
        for i in a.0..=a.1 {
            for j in b.0..=b.1 {
                let row = (i * self.dims[1] + j) * self.dims[2];
                f(
                    self.starts[row + c.0] as usize,
                    self.starts[row + c.1 + 1] as usize,
                );
            }
        }
    }
}

/// How far `x` lies outside `[lo, hi]` (0 inside).
fn gap(x: f64, lo: f64, hi: f64) -> f64 {
    (lo - x).max(x - hi).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Points thin in three coordinates and wide in the others, as a contact manifold
    /// is, and queries inside, near and well outside their extent.
    fn thin_points_and_queries() -> (Vec<Vector6<f64>>, Vec<Vector6<f64>>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let widths = [0.3, 0.4, 12.0, 15.0, 15.0, 1.4];
        let points = (0..5_000)
            .map(|_| Vector6::from_fn(|k, _| widths[k] * rng.random_range(-0.5..0.5)))
            .collect();
        let queries = (0..300)
            .map(|i| {
                let reach = [0.6, 1.0, 3.0][i % 3];
                Vector6::from_fn(|k, _| widths[k] * reach * rng.random_range(-0.5..0.5))
            })
            .collect();
        (points, queries)
    }

    #[test]
    fn a_box_scan_finds_exactly_the_samples_within_the_bound() {
        let (points, queries) = thin_points_and_queries();
        let grid = SampleGrid::new(&points, 0.1).expect("a grid");
        // The cells split the three widest coordinates, widest first.
        assert!(grid.axes[..2].iter().all(|&k| k == 3 || k == 4));
        assert_eq!(grid.axes[2], 2);
        let mut found = Vec::new();
        for q in &queries {
            for bound in [0.05, 0.5, 2.0] {
                grid.within(q, bound, &mut found);
                let mut got: Vec<u32> = found.iter().map(|f| f.0).collect();
                got.sort_unstable();
                let brute: Vec<u32> = (0..points.len() as u32)
                    .filter(|&i| (points[i as usize] - q).norm() <= bound)
                    .collect();
                assert_eq!(got, brute, "bound {bound}");
                for (i, d) in &found {
                    assert_eq!(*d, (points[*i as usize] - q).norm());
                }
                assert!(grid.scan_size(q, bound) >= found.len());
            }
        }
    }

    #[test]
    fn the_shells_find_the_nearest_sample_or_give_up() {
        let (points, queries) = thin_points_and_queries();
        let grid = SampleGrid::new(&points, 0.1).expect("a grid");
        let mut answered = 0;
        for q in &queries {
            let brute = (0..points.len())
                .map(|i| (i as u32, (points[i] - q).norm()))
                .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
            // None: more than 2,000 scanned without a sure answer.
            if let Some(found) = grid.nearest(q, 2_000) {
                assert_eq!(found, brute, "{q:?}");
                answered += 1;
            }
            // With no limit the shells always end with the nearest.
            assert_eq!(grid.nearest(q, usize::MAX), Some(brute), "{q:?}");
        }
        // Most queries near the samples are settled within the limit.
        assert!(answered > queries.len() / 3, "{answered} answered");
    }

    #[test]
    fn the_shells_find_the_n_nearest_samples_in_order() {
        let (points, queries) = thin_points_and_queries();
        let grid = SampleGrid::new(&points, 0.1).expect("a grid");
        for q in queries.iter().step_by(5) {
            let mut brute: Vec<(u32, f64)> = (0..points.len())
                .map(|i| (i as u32, (points[i] - q).norm()))
                .collect();
            brute.sort_by(|a, b| a.1.total_cmp(&b.1));
            for n in [1, 24, 6_000] {
                let found = grid.nearest_n(q, n, usize::MAX).expect("no limit");
                assert_eq!(found, brute[..n.min(points.len())], "{n} nearest of {q:?}");
            }
        }
    }

    #[test]
    fn a_grid_needs_two_distinct_samples_and_a_line_of_them_still_answers_exactly() {
        assert!(SampleGrid::new(&[Vector6::zeros()], 0.1).is_none());
        assert!(SampleGrid::new(&[Vector6::zeros(); 10], 0.0).is_none());
        // A line: the other two wide coordinates have no width, and the cells stay few.
        let line: Vec<Vector6<f64>> = (0..50)
            .map(|i| Vector6::new(0.0, 0.0, 0.0, f64::from(i) * 0.3, 0.0, 0.0))
            .collect();
        let grid = SampleGrid::new(&line, 1e-9).expect("a grid along the line");
        assert!(
            grid.starts.len() <= 16 * line.len() + 1,
            "{} cells",
            grid.starts.len() - 1
        );
        for q in [
            Vector6::new(0.1, 0.0, 0.0, 4.0, 0.2, 0.0),
            Vector6::new(0.0, 0.0, 0.0, -3.0, 0.0, 1.0),
        ] {
            let brute = (0..line.len())
                .map(|i| (i as u32, (line[i] - q).norm()))
                .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
            assert_eq!(grid.nearest(&q, usize::MAX), Some(brute));
        }
    }
}
