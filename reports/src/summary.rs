//! The table a run prints: one row per part, backend and policy.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::record::{Outcome, TrialRecord};

/// Counts of one group of trials.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GroupSummary {
    pub trials: usize,
    pub outcomes: BTreeMap<Outcome, usize>,
    pub max_penetration_mm: f64,
    pub mean_depth_mm: f64,
}

impl GroupSummary {
    pub fn success_rate(&self) -> f64 {
        if self.trials == 0 {
            return 0.0;
        }
        *self.outcomes.get(&Outcome::Inserted).unwrap_or(&0) as f64 / self.trials as f64
    }
}

/// Groups by (part, backend, policy), in that order.
pub fn summarize(records: &[TrialRecord]) -> BTreeMap<(String, String, String), GroupSummary> {
    let mut groups: BTreeMap<(String, String, String), GroupSummary> = BTreeMap::new();
    for r in records {
        let g = groups
            .entry((r.part.clone(), r.backend.clone(), r.policy.clone()))
            .or_default();
        g.trials += 1;
        *g.outcomes.entry(r.outcome).or_default() += 1;
        g.max_penetration_mm = g.max_penetration_mm.max(r.max_penetration_mm);
        g.mean_depth_mm += r.depth_mm;
    }
    for g in groups.values_mut() {
        g.mean_depth_mm /= g.trials.max(1) as f64;
    }
    groups
}

/// A plain-text table, aligned for a terminal.
pub fn table(records: &[TrialRecord]) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "{:<10} {:<9} {:<8} {:>6} {:>8}",
        "part", "backend", "policy", "trials", "success"
    );
    for o in Outcome::ALL {
        let _ = write!(out, " {:>9}", o.name());
    }
    let _ = writeln!(out, " {:>10} {:>12}", "depth_mm", "max_pen_mm");
    for ((part, backend, policy), g) in summarize(records) {
        let _ = write!(
            out,
            "{part:<10} {backend:<9} {policy:<8} {:>6} {:>7.1}%",
            g.trials,
            100.0 * g.success_rate()
        );
        for o in Outcome::ALL {
            let _ = write!(out, " {:>9}", g.outcomes.get(&o).unwrap_or(&0));
        }
        let _ = writeln!(
            out,
            " {:>10.2} {:>12.4}",
            g.mean_depth_mm, g.max_penetration_mm
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(policy: &str, outcome: Outcome, pen: f64) -> TrialRecord {
        TrialRecord {
            depth_mm: 10.0,
            max_penetration_mm: pen,
            ..TrialRecord::for_test(0, policy, outcome)
        }
    }

    #[test]
    fn success_rate_counts_only_insertions() {
        let records = vec![
            record("direct", Outcome::Inserted, 0.01),
            record("direct", Outcome::Jammed, 0.03),
            record("direct", Outcome::SimFault, 0.02),
            record("direct", Outcome::Inserted, 0.0),
        ];
        let groups = summarize(&records);
        let g = &groups[&("gear".into(), "mujoco".into(), "direct".into())];
        assert_eq!(g.trials, 4);
        assert!((g.success_rate() - 0.5).abs() < 1e-12);
        assert!((g.max_penetration_mm - 0.03).abs() < 1e-12);
        assert!(table(&records).contains("50.0%"));
    }
}
