//! A success-rate report over one or more run directories (say, one per backend): per
//! part, backend and policy the success rate with its 95 % Wilson interval, outcome
//! counts, pose errors and times; per part, backend and strategy the outcomes paired
//! with `direct`'s on the same draws, with McNemar's exact test.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::record::{Outcome, TrialRecord};
use crate::stats::{mcnemar_exact, mean_std, quantile, wilson_95};
use crate::table_one::both_sides_in_tilt;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{0}: no trials (is it a run directory? it needs results.jsonl)")]
    Empty(PathBuf),
}

/// One line of `timing.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialTiming {
    pub trial: u32,
    pub policy: String,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    pub registration_time_s: Option<f64>,
}

/// What a run directory holds that a report reads.
#[derive(Debug, Clone)]
pub struct Run {
    pub dir: PathBuf,
    pub records: Vec<TrialRecord>,
    pub timings: Vec<TrialTiming>,
}

/// Every line of a JSON-lines file; a bad line is an error naming file and line.
pub fn read_jsonl<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(|source| ReportError::Read {
        path: path.to_owned(),
        source,
    })?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| ReportError::Parse {
                path: path.to_owned(),
                line: i + 1,
                message: e.to_string(),
            })
        })
        .collect()
}

impl Run {
    pub fn load(dir: &Path) -> Result<Self, ReportError> {
        let records: Vec<TrialRecord> = read_jsonl(&dir.join("results.jsonl"))?;
        if records.is_empty() {
            return Err(ReportError::Empty(dir.to_owned()));
        }
        let timing = dir.join("timing.jsonl");
        let timings = if timing.is_file() {
            read_jsonl(&timing)?
        } else {
            Vec::new()
        };
        Ok(Self {
            dir: dir.to_owned(),
            records,
            timings,
        })
    }
}

/// The rows' key: what a reader compares.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct GroupKey {
    pub part: String,
    pub backend: String,
    pub policy: String,
}

impl GroupKey {
    pub fn label(&self) -> String {
        format!("{} · {} · {}", self.part, self.backend, self.policy)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupRow {
    #[serde(flatten)]
    pub key: GroupKey,
    /// The strategy's pipeline in one line (its records').
    pub pipeline: String,
    pub clearance_mm: f64,
    pub trials: usize,
    pub inserted: usize,
    pub success_rate: f64,
    pub wilson_low: f64,
    pub wilson_high: f64,
    /// Counts by outcome name.
    pub outcomes: BTreeMap<String, usize>,
    /// |x|, |y| of the final hole estimate's error, per trial (mean of the two), mm;
    /// for the baseline this is the error of the nominal pose it keeps.
    pub translation_errors_mm: Vec<f64>,
    /// Mean |alpha|, |beta|, |gamma| of the estimate's error, per trial, deg.
    pub rotation_errors_deg: Vec<f64>,
    pub translation_mae_mm: f64,
    pub rotation_mae_deg: f64,
    pub max_penetration_mm: f64,
    pub wall_time_per_trial_s: f64,
    pub sim_time_per_trial_s: f64,
    pub registration_times_ms: Vec<f64>,
    pub registration_mean_ms: f64,
    pub registration_p95_ms: f64,
    /// Share of the trials with registered observations whose observations lie on both
    /// sides of the true axis in alpha and beta (`table_one::both_sides_in_tilt`); `None` without
    /// any.
    pub observed_both_sides_tilt: Option<f64>,
}

/// A strategy's outcomes against `direct`'s on the same trials (the paper's baseline is
/// what every strategy is compared with).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedRow {
    pub part: String,
    pub backend: String,
    /// The strategy compared with `direct`.
    pub strategy: String,
    pub pairs: usize,
    pub both: usize,
    pub direct_only: usize,
    /// Inserted by the strategy only.
    pub strategy_only: usize,
    pub neither: usize,
    pub mcnemar_p: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub runs: Vec<String>,
    pub groups: Vec<GroupRow>,
    pub paired: Vec<PairedRow>,
}

fn mean(values: &[f64]) -> f64 {
    mean_std(values).0
}

fn abs_mean(values: &[f64]) -> f64 {
    values.iter().map(|v| v.abs()).sum::<f64>() / values.len() as f64
}

impl Report {
    pub fn build(runs: &[Run]) -> Self {
        let mut groups: BTreeMap<GroupKey, Vec<(&TrialRecord, Option<&TrialTiming>)>> =
            BTreeMap::new();
        for run in runs {
            let timing: BTreeMap<(u32, &str), &TrialTiming> = run
                .timings
                .iter()
                .map(|t| ((t.trial, t.policy.as_str()), t))
                .collect();
            for r in &run.records {
                let key = GroupKey {
                    part: r.part.clone(),
                    backend: r.backend.clone(),
                    policy: r.policy.clone(),
                };
                let t = timing.get(&(r.trial, r.policy.as_str())).copied();
                groups.entry(key).or_default().push((r, t));
            }
        }
        let groups = groups
            .into_iter()
            .map(|(key, trials)| group_row(key, &trials))
            .collect();
        Self {
            runs: runs.iter().map(|r| r.dir.display().to_string()).collect(),
            groups,
            paired: paired_rows(runs),
        }
    }
}

fn group_row(key: GroupKey, trials: &[(&TrialRecord, Option<&TrialTiming>)]) -> GroupRow {
    let n = trials.len();
    let inserted = trials
        .iter()
        .filter(|(r, _)| r.outcome == Outcome::Inserted)
        .count();
    let (wilson_low, wilson_high) = wilson_95(inserted, n);
    let mut outcomes: BTreeMap<String, usize> = Outcome::ALL
        .iter()
        .map(|o| (o.name().to_owned(), 0))
        .collect();
    for (r, _) in trials {
        *outcomes.entry(r.outcome.name().to_owned()).or_default() += 1;
    }
    let translation: Vec<f64> = trials
        .iter()
        .map(|(r, _)| abs_mean(&r.estimate_error[..2]))
        .collect();
    let rotation: Vec<f64> = trials
        .iter()
        .map(|(r, _)| abs_mean(&r.estimate_error[3..]))
        .collect();
    let walls: Vec<f64> = trials
        .iter()
        .filter_map(|(_, t)| t.map(|t| t.wall_time_s))
        .collect();
    let registration: Vec<f64> = trials
        .iter()
        .filter_map(|(_, t)| t.and_then(|t| t.registration_time_s))
        .map(|s| s * 1e3)
        .collect();
    let sides: Vec<[f64; 5]> = trials
        .iter()
        .filter_map(|(r, _)| r.observation_sides)
        .collect();
    let observed_both_sides_tilt = (!sides.is_empty()).then(|| {
        sides.iter().filter(|s| both_sides_in_tilt(s)).count() as f64 / sides.len() as f64
    });
    GroupRow {
        observed_both_sides_tilt,
        pipeline: trials
            .first()
            .map_or_else(String::new, |(r, _)| r.pipeline.clone()),
        clearance_mm: trials.first().map_or(f64::NAN, |(r, _)| r.clearance_mm),
        trials: n,
        inserted,
        success_rate: inserted as f64 / n.max(1) as f64,
        wilson_low,
        wilson_high,
        outcomes,
        translation_mae_mm: mean(&translation),
        rotation_mae_deg: mean(&rotation),
        translation_errors_mm: translation,
        rotation_errors_deg: rotation,
        max_penetration_mm: trials
            .iter()
            .map(|(r, _)| r.max_penetration_mm)
            .fold(0.0, f64::max),
        wall_time_per_trial_s: mean(&walls),
        sim_time_per_trial_s: mean(&trials.iter().map(|(r, _)| r.sim_time_s).collect::<Vec<_>>()),
        registration_mean_ms: mean(&registration),
        registration_p95_ms: quantile(&registration, 0.95),
        registration_times_ms: registration,
        key,
    }
}

fn paired_rows(runs: &[Run]) -> Vec<PairedRow> {
    // Pairs only within a run: the same trial index in another run is another draw. Rows
    // by part, backend and strategy, in the order strategies first appear.
    let mut rows: BTreeMap<(String, String, usize), PairedRow> = BTreeMap::new();
    let mut strategies: Vec<String> = Vec::new();
    for run in runs {
        let inserted: BTreeMap<(&str, &str, u32, &str), bool> = run
            .records
            .iter()
            .map(|r| {
                (
                    (
                        r.part.as_str(),
                        r.backend.as_str(),
                        r.trial,
                        r.policy.as_str(),
                    ),
                    r.outcome == Outcome::Inserted,
                )
            })
            .collect();
        for r in run.records.iter().filter(|r| r.policy != "direct") {
            let Some(&direct) =
                inserted.get(&(r.part.as_str(), r.backend.as_str(), r.trial, "direct"))
            else {
                continue;
            };
            let rank = match strategies.iter().position(|s| *s == r.policy) {
                Some(rank) => rank,
                None => {
                    strategies.push(r.policy.clone());
                    strategies.len() - 1
                }
            };
            let row = rows
                .entry((r.part.clone(), r.backend.clone(), rank))
                .or_insert_with(|| PairedRow {
                    part: r.part.clone(),
                    backend: r.backend.clone(),
                    strategy: r.policy.clone(),
                    pairs: 0,
                    both: 0,
                    direct_only: 0,
                    strategy_only: 0,
                    neither: 0,
                    mcnemar_p: 1.0,
                });
            row.pairs += 1;
            match (direct, r.outcome == Outcome::Inserted) {
                (true, true) => row.both += 1,
                (true, false) => row.direct_only += 1,
                (false, true) => row.strategy_only += 1,
                (false, false) => row.neither += 1,
            }
        }
    }
    rows.into_values()
        .map(|mut row| {
            row.mcnemar_p = mcnemar_exact(row.direct_only, row.strategy_only);
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(records: Vec<TrialRecord>) -> Run {
        Run {
            dir: PathBuf::from("r"),
            records,
            timings: Vec::new(),
        }
    }

    #[test]
    fn groups_by_part_backend_policy_with_wilson_intervals() {
        let mut records = Vec::new();
        for trial in 0..10 {
            let inserted = trial < 3;
            let outcome = if inserted {
                Outcome::Inserted
            } else {
                Outcome::Jammed
            };
            records.push(TrialRecord::for_test(trial, "direct", outcome));
            let mut other = TrialRecord::for_test(trial, "direct", Outcome::Inserted);
            other.backend = "pybullet".into();
            records.push(other);
        }
        let report = Report::build(&[run(records)]);
        assert_eq!(report.groups.len(), 2);
        let mujoco = &report.groups[0];
        assert_eq!(
            (mujoco.key.backend.as_str(), mujoco.trials, mujoco.inserted),
            ("mujoco", 10, 3)
        );
        assert_eq!(mujoco.outcomes["jammed"], 7);
        let (lo, hi) = wilson_95(3, 10);
        assert_eq!((mujoco.wilson_low, mujoco.wilson_high), (lo, hi));
        assert_eq!(report.groups[1].inserted, 10);
        assert!(
            report.paired.is_empty(),
            "no manifold trials, nothing paired"
        );
        // No trial registered anything: no share of observations on both sides.
        assert_eq!(mujoco.observed_both_sides_tilt, None);
    }

    #[test]
    fn the_share_observed_on_both_sides_counts_only_trials_with_observations() {
        let sided = |trial: u32, sides: Option<[f64; 5]>| TrialRecord {
            observation_sides: sides,
            ..TrialRecord::for_test(trial, "manifold", Outcome::Inserted)
        };
        let records = vec![
            sided(0, Some([0.5, 0.5, 0.3, 0.6, 0.5])),
            sided(1, Some([0.5, 0.5, 0.0, 0.6, 0.5])),
            sided(2, None),
            sided(3, Some([0.5, 0.5, 0.5, 0.5, 0.5])),
            sided(4, Some([0.5, 0.5, 0.5, 1.0, 0.5])),
        ];
        let report = Report::build(&[run(records)]);
        assert_eq!(report.groups[0].observed_both_sides_tilt, Some(0.5));
    }

    #[test]
    fn pairs_within_a_run_and_counts_discordant_outcomes() {
        let outcome = |ok: bool| {
            if ok {
                Outcome::Inserted
            } else {
                Outcome::Timeout
            }
        };
        let mut records = Vec::new();
        // (direct, manifold): 2 both, 1 direct only, 5 manifold only, 2 neither.
        let cases = [(true, true), (true, true), (true, false)]
            .into_iter()
            .chain([(false, true); 5])
            .chain([(false, false); 2]);
        for (trial, (d, m)) in cases.enumerate() {
            records.push(TrialRecord::for_test(trial as u32, "direct", outcome(d)));
            records.push(TrialRecord::for_test(trial as u32, "manifold", outcome(m)));
        }
        // A second run's trial 0 is another draw: it does not pair with the first's.
        let other = run(vec![TrialRecord::for_test(0, "direct", Outcome::Inserted)]);
        let report = Report::build(&[run(records), other]);
        let p = &report.paired[0];
        assert_eq!(p.strategy, "manifold");
        assert_eq!(
            (p.pairs, p.both, p.direct_only, p.strategy_only, p.neither),
            (10, 2, 1, 5, 2)
        );
        assert!((p.mcnemar_p - mcnemar_exact(1, 5)).abs() < 1e-15);
    }
}
