//! Scenario section `strategies`: named pipelines, and the names `policies` runs.
//!
//! A name in `policies` is a built-in strategy (`policies::pipeline::BUILTIN_NAMES`) or a
//! key of `strategies`. Under a built-in's name, `strategies` changes only the stages it
//! gives (`manifold: {projection: exact, solver: point_to_plane}`); a new name gives at
//! least its search, estimate and insertion, and its projection and solver default to the
//! paper's (the MLP, the mean).

use policies::pipeline::{self, EstimateKind, InsertKind, Pipeline};
use policies::projection::ProjectionKind;
use policies::registration::Solver;
use policies::search::SearchKind;
use serde::{Deserialize, Serialize};

/// One strategy's stages; every one left out is the built-in's of the same name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategySpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<EstimateKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub insert: Option<InsertKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projection: Option<ProjectionKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<Solver>,
}

/// Why a strategy's name does not resolve (the message names what to write).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StrategyError {
    #[error(
        "`{name}` is neither a built-in strategy ({builtins}) nor defined under \
         `strategies:`; did you mean `{nearest}`? (names come from `policies` or \
         --policies; a new one is defined under `strategies:` with its search, estimate \
         and insert)"
    )]
    Unknown {
        name: String,
        builtins: String,
        nearest: String,
    },
    #[error("`{name}` is not a built-in strategy, so it needs `{stage}` (one of: {choices})")]
    Missing {
        name: String,
        stage: &'static str,
        choices: &'static str,
    },
}

impl StrategySpec {
    /// The pipeline called `name`, given this spec (`None`: no entry under `strategies`).
    pub fn resolve(name: &str, spec: Option<&StrategySpec>) -> Result<Pipeline, StrategyError> {
        let base = pipeline::builtin(name);
        let Some(spec) = spec else {
            return base.ok_or_else(|| StrategyError::Unknown {
                name: name.to_owned(),
                builtins: pipeline::BUILTIN_NAMES.join(", "),
                nearest: pipeline::BUILTIN_NAMES
                    .iter()
                    .min_by_key(|b| super::yaml_error::edit_distance(name, b))
                    .map_or_else(String::new, |b| (*b).to_owned()),
            });
        };
        let missing = |stage, choices| StrategyError::Missing {
            name: name.to_owned(),
            stage,
            choices,
        };
        Ok(Pipeline {
            search: spec
                .search
                .or(base.map(|b| b.search))
                .ok_or_else(|| missing("search", "spiral, probe"))?,
            estimate: spec.estimate.or(base.map(|b| b.estimate)).ok_or_else(|| {
                missing("estimate", "none, manifold, measured, oracle, probe_fit")
            })?,
            insert: spec
                .insert
                .or(base.map(|b| b.insert))
                .ok_or_else(|| missing("insert", "wiggle_push, align_push"))?,
            projection: spec
                .projection
                .or(base.map(|b| b.projection))
                .unwrap_or(pipeline::PAPER_PROJECTION),
            solver: spec
                .solver
                .or(base.map(|b| b.solver))
                .unwrap_or(pipeline::PAPER_SOLVER),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_built_in_name_takes_only_the_stages_its_entry_changes() {
        let exact = StrategySpec {
            projection: Some(ProjectionKind::Exact),
            solver: Some(Solver::PointToPlane),
            ..StrategySpec::default()
        };
        let p = StrategySpec::resolve("manifold", Some(&exact)).unwrap();
        assert_eq!(p.search, SearchKind::Spiral);
        assert_eq!(p.estimate, EstimateKind::Manifold);
        assert_eq!(
            (p.projection, p.solver),
            (ProjectionKind::Exact, Solver::PointToPlane)
        );
        assert_eq!(
            StrategySpec::resolve("direct", None).unwrap(),
            pipeline::builtin("direct").unwrap()
        );
    }

    #[test]
    fn a_new_name_needs_its_stages_and_an_unknown_one_is_refused() {
        let partial = StrategySpec {
            search: Some(SearchKind::Probe),
            estimate: Some(EstimateKind::Manifold),
            ..StrategySpec::default()
        };
        let err = StrategySpec::resolve("mine", Some(&partial)).unwrap_err();
        assert!(err.to_string().contains("needs `insert`"), "{err}");
        let full = StrategySpec {
            insert: Some(InsertKind::AlignPush),
            ..partial
        };
        let p = StrategySpec::resolve("mine", Some(&full)).unwrap();
        assert_eq!(
            (p.projection, p.solver),
            (ProjectionKind::Mlp, Solver::Mean)
        );
        let err = StrategySpec::resolve("direkt", None)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("neither a built-in") && err.contains("did you mean `direct`"),
            "{err}"
        );
    }
}
