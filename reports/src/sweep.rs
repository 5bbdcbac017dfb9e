//! The report over a parameter sweep (`harness report SWEEP_DIR`): per point and policy,
//! success over all draws and from a partial insertion, with 95 % Wilson intervals and
//! McNemar's p against the direct baseline; a line plot per swept key.

use std::fmt::Write as _;

use serde::Serialize;

use crate::record::{Outcome, TrialRecord};
use crate::stats::{mcnemar_exact, wilson_95};
use crate::svg::{escape, line_chart};

/// One point of a sweep as the report sees it.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    /// `key=value, ...` or `as given`.
    pub label: String,
    /// The keys this point sets and their values as written.
    pub settings: Vec<(String, String)>,
    pub records: Vec<TrialRecord>,
}

/// A swept key and its values as written, in order.
#[derive(Debug, Clone)]
pub struct SweepAxis {
    pub key: String,
    pub values: Vec<String>,
}

/// A success count with its 95 % Wilson interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    pub successes: usize,
    pub trials: usize,
    pub rate: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Rate {
    fn of(successes: usize, trials: usize) -> Self {
        let (lo, hi) = wilson_95(successes, trials);
        Self {
            successes,
            trials,
            rate: if trials == 0 {
                f64::NAN
            } else {
                successes as f64 / trials as f64
            },
            lo,
            hi,
        }
    }

    fn cell(&self) -> String {
        if self.trials == 0 {
            return "—".into();
        }
        format!(
            "{:.1} % ({}/{}) [{:.1}, {:.1}]",
            self.rate * 100.0,
            self.successes,
            self.trials,
            self.lo * 100.0,
            self.hi * 100.0
        )
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepRow {
    pub point: String,
    pub policy: String,
    pub all_draws: Rate,
    /// Over the draws whose search reached a partial insertion.
    pub from_partial: Rate,
    /// Exact McNemar p of this policy against `direct` on the same draws from a partial
    /// insertion (none for `direct` itself, or without it).
    pub mcnemar_vs_direct: Option<f64>,
    /// The strategy's pipeline in one line (its records').
    pub pipeline: String,
}

/// The rows: points in order, policies in their order of first appearance.
pub fn rows(points: &[SweepPoint]) -> Vec<SweepRow> {
    let mut out = Vec::new();
    for point in points {
        let mut policies: Vec<&str> = Vec::new();
        for r in &point.records {
            if !policies.contains(&r.policy.as_str()) {
                policies.push(&r.policy);
            }
        }
        let inserted = |r: &TrialRecord| r.outcome == Outcome::Inserted;
        let of = |policy: &str| -> Vec<&TrialRecord> {
            point
                .records
                .iter()
                .filter(|r| r.policy == policy)
                .collect()
        };
        let direct = of("direct");
        for policy in &policies {
            let mine = of(policy);
            let partial: Vec<&&TrialRecord> = mine.iter().filter(|r| r.partial_insertion).collect();
            let mcnemar = (*policy != "direct" && !direct.is_empty()).then(|| {
                let (mut only_mine, mut only_direct) = (0, 0);
                for r in &partial {
                    if let Some(d) = direct.iter().find(|d| d.trial == r.trial) {
                        match (inserted(r), inserted(d)) {
                            (true, false) => only_mine += 1,
                            (false, true) => only_direct += 1,
                            _ => {}
                        }
                    }
                }
                mcnemar_exact(only_mine, only_direct)
            });
            out.push(SweepRow {
                point: point.label.clone(),
                policy: (*policy).to_owned(),
                all_draws: Rate::of(mine.iter().filter(|r| inserted(r)).count(), mine.len()),
                from_partial: Rate::of(
                    partial.iter().filter(|r| inserted(r)).count(),
                    partial.len(),
                ),
                mcnemar_vs_direct: mcnemar,
                pipeline: mine
                    .first()
                    .map_or_else(String::new, |r| r.pipeline.clone()),
            });
        }
    }
    out
}

/// The table as Markdown (also what `harness sweep` prints at the end).
pub fn markdown(rows: &[SweepRow]) -> String {
    let mut out = String::from(
        "| point | policy | success, all draws [95 % CI] | from a partial insertion [95 % CI] | McNemar p vs direct | pipeline |\n\
         | --- | --- | --- | --- | --- | --- |\n",
    );
    for row in rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} |",
            row.point,
            row.policy,
            row.all_draws.cell(),
            row.from_partial.cell(),
            row.mcnemar_vs_direct
                .map_or("—".into(), |p| format!("{p:.3}")),
            row.pipeline
        );
    }
    out
}

/// Per swept key, success from a partial insertion against its values, a line per
/// policy; the points used are those that set this key and leave every other swept
/// key unset or at its first value. Returns `(file name, svg)`.
pub fn charts(axes: &[SweepAxis], points: &[SweepPoint]) -> Vec<(String, String)> {
    let table = rows(points);
    let mut charts = Vec::new();
    for (k, axis) in axes.iter().enumerate() {
        let on_axis = |point: &SweepPoint, value: &str| {
            point
                .settings
                .iter()
                .any(|(key, v)| *key == axis.key && v == value)
                && point.settings.iter().all(|(key, v)| {
                    *key == axis.key
                        || axes
                            .iter()
                            .find(|a| a.key == *key)
                            .is_none_or(|a| a.values.first() == Some(v))
                })
        };
        let mut policies: Vec<String> = Vec::new();
        for row in &table {
            if !policies.contains(&row.policy) {
                policies.push(row.policy.clone());
            }
        }
        let series: Vec<(String, Vec<Option<(f64, f64, f64)>>)> = policies
            .iter()
            .map(|policy| {
                let values = axis
                    .values
                    .iter()
                    .map(|value| {
                        let point = points.iter().find(|p| on_axis(p, value))?;
                        let row = table
                            .iter()
                            .find(|r| r.point == point.label && r.policy == *policy)?;
                        let r = row.from_partial;
                        (r.trials > 0).then_some((r.rate, r.lo, r.hi))
                    })
                    .collect();
                (policy.clone(), values)
            })
            .collect();
        let svg = line_chart(
            &format!("success from a partial insertion against {}", axis.key),
            &axis.key,
            &axis.values,
            &series,
        );
        charts.push((format!("sweep_{k}.svg"), svg));
    }
    charts
}

/// A self-contained HTML page: the table and the plots.
pub fn html(title: &str, rows: &[SweepRow], charts: &[(String, String)]) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\"><head><meta charset=\"utf-8\"/>\
         <title>{t}</title><style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 7px;text-align:right}}\
         th{{background:#f3f3f3}}td:nth-child(-n+2){{text-align:left}}</style></head><body><h1>{t}</h1>\
         <table><tr><th>point</th><th>policy</th><th>success, all draws [95 % CI]</th>\
         <th>from a partial insertion [95 % CI]</th><th>McNemar p vs direct</th><th>pipeline</th></tr>",
        t = escape(title)
    );
    for row in rows {
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&row.point),
            escape(&row.policy),
            escape(&row.all_draws.cell()),
            escape(&row.from_partial.cell()),
            row.mcnemar_vs_direct
                .map_or("—".into(), |p| format!("{p:.3}")),
            escape(&row.pipeline)
        );
    }
    out.push_str("</table><h2>Plots</h2>");
    for (_, svg) in charts {
        let _ = write!(out, "<figure>{svg}</figure>");
    }
    out.push_str("</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn record(trial: u32, policy: &str, partial: bool, inserted: bool) -> TrialRecord {
        let mut r = TrialRecord::for_test(
            trial,
            policy,
            if inserted {
                Outcome::Inserted
            } else {
                Outcome::Jammed
            },
        );
        r.partial_insertion = partial;
        r
    }

    fn point(
        label: &str,
        settings: &[(&str, &str)],
        direct: &[bool],
        manifold: &[bool],
    ) -> SweepPoint {
        let mut records = Vec::new();
        for (i, (&d, &m)) in direct.iter().zip(manifold).enumerate() {
            // Trial 0 never reaches a partial insertion.
            let partial = i > 0;
            records.push(record(i as u32, "direct", partial, d && partial));
            records.push(record(i as u32, "manifold", partial, m && partial));
        }
        SweepPoint {
            label: label.into(),
            settings: settings
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect(),
            records,
        }
    }

    #[test]
    fn rows_count_all_draws_and_partial_insertions_with_intervals() {
        let points = [point(
            "physics.friction.0=0.6",
            &[("physics.friction.0", "0.6")],
            &[true, true, false, false, true],
            &[true, true, true, true, false],
        )];
        let rows = rows(&points);
        assert_eq!(rows.len(), 2);
        let direct = &rows[0];
        assert_eq!(direct.policy, "direct");
        assert_eq!(
            (direct.all_draws.successes, direct.all_draws.trials),
            (2, 5)
        );
        assert_eq!(
            (direct.from_partial.successes, direct.from_partial.trials),
            (2, 4)
        );
        assert_eq!(direct.mcnemar_vs_direct, None);
        let manifold = &rows[1];
        assert_eq!(
            (
                manifold.from_partial.successes,
                manifold.from_partial.trials
            ),
            (3, 4)
        );
        // Discordant: manifold alone on trials 2 and 3, direct alone on trial 4.
        assert_eq!(manifold.mcnemar_vs_direct, Some(mcnemar_exact(2, 1)));
        let (lo, hi) = wilson_95(3, 4);
        assert_eq!(
            (manifold.from_partial.lo, manifold.from_partial.hi),
            (lo, hi)
        );
        let md = markdown(&rows);
        assert!(
            md.contains("| physics.friction.0=0.6 | manifold | 60.0 % (3/5)"),
            "{md}"
        );
        // Each row ends with its strategy's pipeline.
        assert_eq!(manifold.pipeline, "manifold's pipeline");
        let manifold_line = md
            .lines()
            .find(|l| l.contains("| manifold |"))
            .unwrap_or_default();
        assert!(
            manifold_line.ends_with("| manifold's pipeline |"),
            "{manifold_line}"
        );
    }

    #[test]
    fn each_axis_plots_its_own_points_with_the_others_as_given() {
        let axes = [
            SweepAxis {
                key: "a".into(),
                values: vec!["1".into(), "2".into()],
            },
            SweepAxis {
                key: "b".into(),
                values: vec!["x".into(), "z".into()],
            },
        ];
        let all = [true, true, true];
        let none = [false, false, false];
        let points = [
            point("as given", &[], &all, &all),
            point("a=1", &[("a", "1")], &all, &all),
            point("a=2", &[("a", "2")], &none, &all),
            point("b=x", &[("b", "x")], &all, &none),
            point("b=z", &[("b", "z")], &none, &none),
        ];
        let charts = charts(&axes, &points);
        assert_eq!(charts.len(), 2);
        let (name, svg) = &charts[0];
        assert_eq!(name, "sweep_0.svg");
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"), "{svg}");
        // Two policies, two values each: a marker per (policy, value) with its rate.
        assert_eq!(svg.matches("<circle").count(), 4, "{svg}");
        assert!(svg.contains("direct, a = 2: 0.0 %"), "{svg}");
        assert!(svg.contains("manifold, a = 2: 100.0 %"), "{svg}");
        assert!(charts[1].1.contains("manifold, b = x: 0.0 %"));
        let page = html("sweep", &rows(&points), &charts);
        assert_eq!(page.matches("<svg").count(), 2);
    }
}
