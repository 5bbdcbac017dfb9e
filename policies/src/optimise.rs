//! Derivative-free minimisation: Nelder-Mead over a few coordinates, with costs that may
//! stop summing once they exceed the one they are compared with (the mouth fit's).

/// Minimises `f` from `start` with an initial simplex of `scale` per coordinate; returns
/// the cost, the point and the evaluations used. `f(p, limit)` is the cost at `p`, or
/// any value above `limit` when the cost is: each trial point is only compared with one
/// simplex cost unless it is below it, so its sum can stop there, and the steps are the
/// ones exact costs give.
pub fn nelder_mead<const N: usize>(
    f: impl Fn(&[f64; N], f64) -> f64,
    start: [f64; N],
    scale: [f64; N],
    tolerance: f64,
) -> (f64, [f64; N], usize) {
    const MAX_EVALUATIONS: usize = 600;
    let mut simplex: Vec<(f64, [f64; N])> = (0..=N)
        .map(|k| {
            let mut p = start;
            if k > 0 {
                p[k - 1] += scale[k - 1] * 0.5;
            }
            (f(&p, f64::INFINITY), p)
        })
        .collect();
    let mut used = N + 1;
    let towards = |a: &[f64; N], b: &[f64; N], t: f64| -> [f64; N] {
        std::array::from_fn(|i| a[i] + t * (b[i] - a[i]))
    };
    while used < MAX_EVALUATIONS {
        simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
        if simplex[N].0 - simplex[0].0 <= tolerance {
            break;
        }
        // Summed best first, as (s0 + s1) + s2 for three coordinates.
        let centroid: [f64; N] = std::array::from_fn(|i| {
            let sum = (1..N).fold(simplex[0].1[i], |sum, k| sum + simplex[k].1[i]);
            sum / N as f64
        });
        let worst = simplex[N];
        let reflected = towards(&centroid, &worst.1, -1.0);
        let fr = f(&reflected, simplex[N - 1].0);
        used += 1;
        if fr < simplex[0].0 {
            let expanded = towards(&centroid, &worst.1, -2.0);
            let fe = f(&expanded, fr);
            used += 1;
            simplex[N] = if fe < fr {
                (fe, expanded)
            } else {
                (fr, reflected)
            };
        } else if fr < simplex[N - 1].0 {
            simplex[N] = (fr, reflected);
        } else {
            let contracted = towards(&centroid, &worst.1, 0.5);
            let fc = f(&contracted, worst.0);
            used += 1;
            if fc < worst.0 {
                simplex[N] = (fc, contracted);
            } else {
                let best = simplex[0].1;
                for vertex in simplex.iter_mut().skip(1) {
                    let p = towards(&best, &vertex.1, 0.5);
                    *vertex = (f(&p, f64::INFINITY), p);
                    used += 1;
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
    (simplex[0].0, simplex[0].1, used)
}
