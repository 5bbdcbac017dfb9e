//! Strategies as pipelines: a search, an estimate, an insertion.
//!
//! What: a [`Pipeline`] names one choice at each of the three stages every insertion
//! strategy goes through: the search for a partial insertion ([`SearchKind`]), how the
//! hole is estimated from there ([`EstimateKind`], with its projection and solver when it
//! registers to the manifold), and how the peg is inserted ([`InsertKind`]).
//! [`PipelinePolicy`] runs any pipeline: the skeleton search → (collect) → estimate →
//! insert is written once, here.
//!
//! Why: a table row is only as readable as the strategy behind it. A row that says
//! "direct" must be the paper's baseline (blind search, no estimate, wiggle and push),
//! not a push from a model-based fit that already knows the hole. Every record and table
//! row carries its pipeline's one-line description ([`Pipeline::describe`]).
//!
//! When: the built-in names ([`builtin`]) are the paper's two (`direct`, `manifold`), this
//! project's probe search with its fit (`probe`), and the two controls (`measured`,
//! `oracle`); a scenario names any other combination under its own name. The numeric
//! settings of each stage stay in their own sections: `search` (the spiral and the probe),
//! `manifold_policy` (the collection, Algorithm 1, the align-and-push insertion), `direct`
//! (the wiggle-and-push insertion).

mod estimate;
mod insert;
mod params;

use std::fmt::Write as _;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

pub use insert::InsertKind;
pub use params::{CollectingParams, WigglePushParams};

use crate::collect::Stage2Centre;
use crate::part::Part;
use crate::policy::{Belief, Finish, Policy};
use crate::projection::{Projection, ProjectionKind};
use crate::registration::Solver;
use crate::search::{self, Search, SearchKind, SearchOutcome, SearchParams};
use crate::session::{Session, Stop};

/// What a strategy estimates the hole from, after its search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimateKind {
    /// No estimate: the insertion works from the initial one (the paper's baseline).
    None,
    /// Collect contact observations and register them to the contact manifold
    /// (Algorithm 1): the paper's method.
    Manifold,
    /// Collect, then take the axis the walls held the peg at (no manifold): a control
    /// that measures what registration adds.
    Measured,
    /// Collect, then take the true hole pose: the ceiling any estimate can reach with the
    /// insertion. The only estimate given the truth.
    Oracle,
    /// The probe search's own fit of the hole to its wall contacts (no collection); none
    /// when the probe did not trust its fit or did not run.
    ProbeFit,
}

impl EstimateKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Manifold => "manifold",
            Self::Measured => "measured",
            Self::Oracle => "oracle",
            Self::ProbeFit => "probe_fit",
        }
    }

    /// Whether it needs the observation collection after the search.
    pub fn collects(self) -> bool {
        matches!(self, Self::Manifold | Self::Measured | Self::Oracle)
    }
}

/// One strategy: a choice at each stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pipeline {
    pub search: SearchKind,
    pub estimate: EstimateKind,
    pub insert: InsertKind,
    /// The projection onto the manifold, for `estimate: manifold` and for a collection
    /// whose stage 2 centres on a registration.
    pub projection: ProjectionKind,
    /// Algorithm 1's update, wherever this pipeline registers.
    pub solver: Solver,
}

/// The paper's manifold registration: the candle MLP and Algorithm 1's mean (also what a
/// strategy that names no projection or solver registers with).
pub const PAPER_PROJECTION: ProjectionKind = ProjectionKind::Mlp;
pub const PAPER_SOLVER: Solver = Solver::Mean;

/// The built-in strategies, in the order tables list them.
pub const BUILTIN_NAMES: [&str; 5] = ["direct", "manifold", "probe", "measured", "oracle"];

/// The built-in strategy called `name`.
pub fn builtin(name: &str) -> Option<Pipeline> {
    let paper = |search, estimate, insert| Pipeline {
        search,
        estimate,
        insert,
        projection: PAPER_PROJECTION,
        solver: PAPER_SOLVER,
    };
    Some(match name {
        // The paper's baseline: blind search, a 10 s motion primitive, a push along the
        // peg's own z.
        "direct" => paper(
            SearchKind::Spiral,
            EstimateKind::None,
            InsertKind::WigglePush,
        ),
        // The paper's method: the same blind search, two-stage collection, the MLP, the
        // mean, align and insert.
        "manifold" => paper(
            SearchKind::Spiral,
            EstimateKind::Manifold,
            InsertKind::AlignPush,
        ),
        // Beyond the paper: the probe search fits the hole from the part's geometry.
        "probe" => paper(
            SearchKind::Probe,
            EstimateKind::ProbeFit,
            InsertKind::AlignPush,
        ),
        "measured" => paper(
            SearchKind::Spiral,
            EstimateKind::Measured,
            InsertKind::AlignPush,
        ),
        "oracle" => paper(
            SearchKind::Spiral,
            EstimateKind::Oracle,
            InsertKind::AlignPush,
        ),
        _ => return None,
    })
}

impl Pipeline {
    /// Whether it registers to the manifold, so needs the projection, given where the
    /// collection's stage 2 centres.
    pub fn needs_projection(&self, stage2_centre: Stage2Centre) -> bool {
        match self.estimate {
            EstimateKind::Manifold => true,
            EstimateKind::Measured | EstimateKind::Oracle => {
                stage2_centre == Stage2Centre::Registered
            }
            EstimateKind::None | EstimateKind::ProbeFit => false,
        }
    }

    /// One line naming every choice that shapes its result, e.g. `search spiral ·
    /// estimate manifold (mlp, mean) · insert align_push`.
    pub fn describe(&self, stage2_centre: Stage2Centre) -> String {
        let mut line = format!(
            "search {} · estimate {}",
            self.search.name(),
            self.estimate.name()
        );
        if self.needs_projection(stage2_centre) {
            let _ = write!(
                line,
                " ({}, {})",
                self.projection.name(),
                self.solver.name()
            );
        }
        let _ = write!(line, " · insert {}", self.insert.name());
        line
    }
}

/// Any [`Pipeline`] as a [`Policy`].
#[derive(Clone, Copy)]
pub struct PipelinePolicy<'a> {
    pub pipeline: Pipeline,
    pub search: &'a SearchParams,
    pub part: &'a Part,
    /// The wiggle-and-push insertion's settings (scenario section `direct`).
    pub wiggle_push: &'a WigglePushParams,
    /// The collection, registration and align-and-push settings (section
    /// `manifold_policy`).
    pub collecting: &'a CollectingParams,
    /// Needed when [`Pipeline::needs_projection`].
    pub projection: Option<&'a dyn Projection>,
    /// The true hole pose, given only to `estimate: oracle`.
    pub true_hole: Option<Isometry3<f64>>,
}

impl std::fmt::Debug for PipelinePolicy<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PipelinePolicy")
            .field("pipeline", &self.pipeline)
            .finish_non_exhaustive()
    }
}

impl PipelinePolicy<'_> {
    /// Algorithm 1's settings with this pipeline's solver.
    pub fn registration(&self) -> crate::registration::RegistrationParams {
        crate::registration::RegistrationParams {
            solver: self.pipeline.solver,
            ..self.collecting.registration.clone()
        }
    }
}

impl PipelinePolicy<'_> {
    /// The search stage and how it went ([`SearchOutcome::reached`]). Every strategy with
    /// the same search kind does exactly this, so a trial runs it once and each of them
    /// goes on from where it ended ([`Self::after_search`]).
    pub fn search_stage(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
    ) -> Result<SearchOutcome, Stop> {
        let search = Search {
            kind: self.pipeline.search,
            params: self.search,
            part: self.part,
        };
        search::reach_partial_insertion(session, hole_estimate, &search)
    }

    /// Everything after a search that reached a partial insertion: the collection where
    /// the estimate needs one, the estimate, the insertion.
    pub fn after_search(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        search: &SearchOutcome,
        belief: &mut Belief,
    ) -> Result<Finish, Stop> {
        let registration = self.registration();
        let estimate = if self.pipeline.estimate.collects() {
            let collection = crate::collect::collect_after_search(
                session,
                search,
                hole_estimate,
                &self.collecting.collect,
                self.projection,
                &registration,
                &mut belief.registration_time_s,
            )?;
            belief.collection_ended_at_s = Some(collection.ended_at_s);
            match estimate::from_collection(self, &registration, &collection, session, belief)? {
                Some(estimate) => Some(estimate),
                None => return Ok(Finish::NoObservations),
            }
        } else {
            estimate::without_collection(self.pipeline.estimate, search)
        };
        belief.estimate = estimate;
        let advanced_m = insert::insert(self, session, hole_estimate, estimate.as_ref())?;
        Ok(Finish::Pushed { advanced_m })
    }
}

impl Policy for PipelinePolicy<'_> {
    fn run(
        &self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        belief: &mut Belief,
    ) -> Result<Finish, Stop> {
        let search = self.search_stage(session, hole_estimate)?;
        if !search.reached() {
            return Ok(Finish::SearchFailed);
        }
        self.after_search(session, hole_estimate, &search, belief)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_names_resolve_and_the_paper_pair_runs_the_blind_search() {
        for name in BUILTIN_NAMES {
            assert!(builtin(name).is_some(), "{name}");
        }
        assert_eq!(builtin("spiral"), None);
        let direct = builtin("direct").unwrap_or_else(|| unreachable!());
        let manifold = builtin("manifold").unwrap_or_else(|| unreachable!());
        assert_eq!(direct.search, SearchKind::Spiral);
        assert_eq!(manifold.search, SearchKind::Spiral);
        assert_eq!(direct.estimate, EstimateKind::None);
        assert_eq!(
            (manifold.projection, manifold.solver),
            (ProjectionKind::Mlp, Solver::Mean)
        );
    }

    #[test]
    fn the_description_names_the_projection_only_where_it_is_used() {
        let manifold = builtin("manifold").unwrap_or_else(|| unreachable!());
        assert_eq!(
            manifold.describe(Stage2Centre::Measured),
            "search spiral · estimate manifold (mlp, mean) · insert align_push"
        );
        let measured = builtin("measured").unwrap_or_else(|| unreachable!());
        assert_eq!(
            measured.describe(Stage2Centre::Measured),
            "search spiral · estimate measured · insert align_push"
        );
        // Centred on a registration, the control registers too, and says with what.
        assert_eq!(
            measured.describe(Stage2Centre::Registered),
            "search spiral · estimate measured (mlp, mean) · insert align_push"
        );
        let direct = builtin("direct").unwrap_or_else(|| unreachable!());
        assert_eq!(
            direct.describe(Stage2Centre::Registered),
            "search spiral · estimate none · insert wiggle_push"
        );
    }
}
