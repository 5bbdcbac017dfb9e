//! Seeded trials: the per-trial seed and hole-pose draw, one policy run, and its outcome.

use nalgebra::{Isometry3, Translation3};
use policies::part::Part;
use policies::pipeline::{EstimateKind, PipelinePolicy};
use policies::policy::{Belief, Finish};
use policies::pose::{PoseVec, uniform_symmetric};
use policies::projection::Projection;
use policies::registration;
use policies::robot::{Robot, RobotError};
use policies::search::SearchOutcome;
use policies::session::{Checkpoint, Limits, Session, Stop};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use reports::{Outcome, TrialIdentity, TrialRecord};

use crate::scenario::Scenario;

/// One trial's identity: everything random about it follows from `seed`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSpec {
    pub index: u32,
    pub seed: u64,
    /// True hole pose relative to the nominal (believed) one.
    pub hole_error: PoseVec,
}

/// A 64-bit mix (SplitMix64's finaliser): derives independent seeds from indices.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Trial `index` of the run seeded `scenario.seed`: independent of how many trials run.
pub fn trial_spec(scenario: &Scenario, index: u32) -> TrialSpec {
    let seed = splitmix64(scenario.seed ^ splitmix64(u64::from(index)));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (xy, rot) = (scenario.hole.error_xy_mm, scenario.hole.error_rotation_deg);
    let mut uniform = |half: f64| uniform_symmetric(&mut rng, half);
    let hole_error = PoseVec([
        uniform(xy),
        uniform(xy),
        0.0,
        uniform(rot),
        uniform(rot),
        uniform(rot),
    ]);
    TrialSpec {
        index,
        seed,
        hole_error,
    }
}

pub fn nominal_hole(scenario: &Scenario) -> Isometry3<f64> {
    let [x, y, z] = scenario.hole.position_m;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::identity(),
    )
}

/// What a trial needs from its simulator beyond the `Robot` trait.
pub trait TrialCell: Robot {
    fn reset(
        &mut self,
        seed: u64,
        hole: &Isometry3<f64>,
        peg_start: &Isometry3<f64>,
    ) -> Result<policies::robot::RobotState, RobotError>;

    /// Saves the cell's whole state (engine, controller, sensor noise) and returns its
    /// id, so several strategies go on from one search's end, each as if it alone had
    /// run. A trial's saved states end with the next `reset`.
    fn save(&mut self) -> Result<u64, RobotError>;

    /// Back to the state saved as `id` (it stays saved).
    fn restore(&mut self, id: u64) -> Result<(), RobotError>;
}

/// A trial's record and the wall time its registration took (not reproducible, so
/// reported apart from the record).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    pub record: TrialRecord,
    pub registration_time_s: Option<f64>,
    /// What the policy observed and estimated, for the trial's log.
    pub belief: Belief,
}

/// A trial's record before it runs (see [`TrialRecord::unfinished`]): the nominal
/// estimate's error, nothing measured.
pub fn unfinished_record(scenario: &Scenario, spec: &TrialSpec, policy: &str) -> TrialRecord {
    let true_hole = nominal_hole(scenario) * spec.hole_error.to_isometry();
    let identity = TrialIdentity {
        scenario: scenario.name.clone(),
        part: scenario.part.kind.name().into(),
        clearance_mm: scenario.part.clearance_mm,
        backend: scenario.backend.name().into(),
        policy: policy.into(),
        pipeline: scenario.describe(policy),
        trial: spec.index,
        seed: spec.seed,
        hole_error: spec.hole_error.0,
    };
    let prior_error = PoseVec::from_isometry(&(true_hole.inverse() * nominal_hole(scenario))).0;
    TrialRecord::unfinished(identity, prior_error)
}

/// The strategy `name` with the scenario's settings: the one place a strategy's name
/// becomes code. `Err` with the reason when its name does not resolve or it registers and
/// has no projection.
pub fn policy_for<'a>(
    name: &str,
    scenario: &'a Scenario,
    projection: Option<&'a dyn Projection>,
    part: &'a Part,
    true_hole: Isometry3<f64>,
) -> Result<PipelinePolicy<'a>, String> {
    let pipeline = scenario.pipeline(name).map_err(|e| e.to_string())?;
    if pipeline.needs_projection(scenario.manifold_policy.collect.stage2_centre)
        && projection.is_none()
    {
        return Err(format!(
            "the {name} strategy needs the manifold's projection (internal error)"
        ));
    }
    Ok(PipelinePolicy {
        pipeline,
        search: &scenario.search,
        part,
        wiggle_push: &scenario.direct,
        collecting: &scenario.manifold_policy,
        projection,
        // The one estimate given the truth, by construction.
        true_hole: (pipeline.estimate == EstimateKind::Oracle).then_some(true_hole),
    })
}

/// One strategy of a trial, ready to run: its record so far and its policy, or (`Err`)
/// the finished record of a strategy that cannot run (its name does not resolve, or it
/// registers and has no projection).
pub struct Prepared<'a> {
    pub record: TrialRecord,
    pub runner: PipelinePolicy<'a>,
    pub projection: Option<&'a dyn Projection>,
    true_hole: Isometry3<f64>,
    estimate: Isometry3<f64>,
}

impl std::fmt::Debug for Prepared<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prepared")
            .field("policy", &self.record.policy)
            .finish_non_exhaustive()
    }
}

/// Strategy `policy` on trial `spec`.
pub fn prepare<'a>(
    scenario: &'a Scenario,
    part: &'a Part,
    spec: &TrialSpec,
    policy: &str,
    projection: Option<&'a dyn Projection>,
) -> Result<Prepared<'a>, Box<TrialResult>> {
    let nominal = nominal_hole(scenario);
    let true_hole = nominal * spec.hole_error.to_isometry();
    let mut record = unfinished_record(scenario, spec, policy);
    match policy_for(policy, scenario, projection, part, true_hole) {
        Ok(runner) => Ok(Prepared {
            record,
            runner,
            projection,
            true_hole,
            estimate: nominal,
        }),
        Err(reason) => {
            record.reason = reason;
            Err(Box::new(TrialResult {
                record,
                registration_time_s: None,
                belief: Belief::default(),
            }))
        }
    }
}

/// Where a trial's search ended: what every strategy with that search goes on from.
#[derive(Debug, Clone)]
pub struct SearchEnd {
    /// How the search went (reached a partial insertion or not), or why it stopped (a
    /// limit, the robot); `Err` of the reset when the trial could not start.
    result: Result<Result<SearchOutcome, Stop>, RobotError>,
    session: Option<Checkpoint>,
    depths_mm: Vec<(f64, f64)>,
    /// The cell's own saved state at the search's end, when another strategy follows
    /// from there ([`TrialCell::save`]).
    pub snapshot: Option<u64>,
}

impl SearchEnd {
    /// Whether a strategy goes on from here (the search reached a partial insertion), so
    /// the cell must be at this point for it.
    pub fn goes_on(&self) -> bool {
        matches!(&self.result, Ok(Ok(outcome)) if outcome.reached())
    }
}

/// Resets the cell for the trial and runs `first`'s search; when it reached a partial
/// insertion, the cell's state there is saved: every strategy goes on from that saved
/// state ([`branch_phase`]), the only one or one of several alike, so a strategy's
/// result does not depend on which others share its search.
pub fn search_phase(
    cell: &mut dyn TrialCell,
    scenario: &Scenario,
    spec: &TrialSpec,
    first: &Prepared<'_>,
) -> SearchEnd {
    let start = scenario.search.start_pose(&first.estimate);
    let initial = match cell.reset(spec.seed, &first.true_hole, &start) {
        Ok(state) => state,
        Err(e) => {
            return SearchEnd {
                result: Err(e),
                session: None,
                depths_mm: Vec::new(),
                snapshot: None,
            };
        }
    };
    let limits = Limits {
        jam_force_n: scenario.success.jam_force_n,
        time_limit_s: scenario.success.time_limit_s,
        jam_filter_s: scenario.success.jam_filter_s,
    };
    let mut tracked = DepthTrack {
        inner: cell,
        true_hole: first.true_hole,
        depths_mm: Vec::new(),
    };
    let mut session = Session::new(
        &mut tracked,
        limits,
        scenario.control.period_s,
        scenario.control.damping_ratio,
        initial,
    );
    let result = first.runner.search_stage(&mut session, &first.estimate);
    let checkpoint = session.checkpoint();
    let mut end = SearchEnd {
        result: Ok(result),
        session: Some(checkpoint),
        depths_mm: tracked.depths_mm,
        snapshot: None,
    };
    if end.goes_on() {
        match cell.save() {
            Ok(id) => end.snapshot = Some(id),
            Err(e) => end.result = Err(e),
        }
    }
    end
}

/// Runs one strategy on one trial. `projection` is the one its pipeline registers with,
/// if it does.
pub fn run_trial(
    cell: &mut dyn TrialCell,
    scenario: &Scenario,
    part: &Part,
    spec: &TrialSpec,
    policy: &str,
    projection: Option<&dyn Projection>,
) -> TrialResult {
    let prepared = match prepare(scenario, part, spec, policy, projection) {
        Ok(prepared) => prepared,
        Err(finished) => return *finished,
    };
    let end = search_phase(cell, scenario, spec, &prepared);
    branch_phase(cell, scenario, part, prepared, &end)
}

/// Goes on from `end` with one strategy (the cell restored to the search's saved end
/// state first) and makes its record.
pub fn branch_phase(
    cell: &mut dyn TrialCell,
    scenario: &Scenario,
    part: &Part,
    prepared: Prepared<'_>,
    end: &SearchEnd,
) -> TrialResult {
    let Prepared {
        mut record,
        runner,
        projection,
        true_hole,
        estimate,
    } = prepared;
    let (search, checkpoint) = match (&end.result, &end.session) {
        (Ok(search), Some(checkpoint)) => (search.clone(), checkpoint),
        (Err(_), _) | (Ok(_), None) => {
            let e = match &end.result {
                Err(e) => e.clone(),
                Ok(_) => RobotError::Backend("the search left no session (internal error)".into()),
            };
            (record.outcome, record.reason) = robot_failure(&e);
            return TrialResult {
                record,
                registration_time_s: None,
                belief: Belief::default(),
            };
        }
    };
    if let Some(id) = end.snapshot
        && let Err(e) = cell.restore(id)
    {
        record.outcome = Outcome::Error;
        record.reason = format!("going on from the search's end failed: {e}");
        return TrialResult {
            record,
            registration_time_s: None,
            belief: Belief::default(),
        };
    }
    let mut tracked = DepthTrack {
        inner: cell,
        true_hole,
        depths_mm: end.depths_mm.clone(),
    };
    let mut session = Session::resume(&mut tracked, checkpoint);
    let mut belief = Belief::default();
    let result = match &search {
        Ok(outcome) if outcome.reached() => {
            runner.after_search(&mut session, &estimate, outcome, &mut belief)
        }
        Ok(_) => Ok(Finish::SearchFailed),
        Err(stop) => Err(stop.clone()),
    };
    let search = search.ok();
    if let Some(estimate) = &belief.estimate {
        record.estimate_error = PoseVec::from_isometry(&(true_hole.inverse() * estimate)).0;
        record.estimated = true;
    }
    if let Some(registered) = &belief.registration {
        record.registration_iterations = registered.iterations;
    }
    record.observations = belief.observations;
    let observed: Vec<[f64; 6]> = belief
        .observed
        .iter()
        .map(|pose| PoseVec::from_isometry(&(true_hole.inverse() * pose)).0)
        .collect();
    record.observation_sides = reports::record::observation_sides(&observed);
    if let (Some(_), Some(projection)) = (&belief.registration, projection) {
        // A diagnostic for the record only: the policy never sees the truth.
        record.registration_from_truth_error = registration::register(
            &belief.observed,
            &true_hole,
            projection,
            &runner.registration(),
        )
        .ok()
        .map(|from_truth| PoseVec::from_isometry(&(true_hole.inverse() * from_truth.estimate)).0);
    }
    let partial_insertion_at_s = search
        .as_ref()
        .filter(|outcome| outcome.reached())
        .map(|outcome| outcome.ended_at_s);
    record.partial_insertion = partial_insertion_at_s.is_some();
    if let Some(outcome) = &search {
        record.search_time_s = Some(outcome.duration_s);
        record.search_max_penetration_mm = Some(outcome.max_penetration_m * 1e3);
        if let Some(tip) = &outcome.engaged_at {
            let depth_mm = depth_below_mouth_mm(&true_hole, tip);
            record.engaged_depth_mm = Some(depth_mm);
            record.false_detection = depth_mm < scenario.search.engage_depth_mm / 2.0;
        }
        record.probe = outcome
            .probe
            .as_ref()
            .map(|p| reports::record::ProbeRecord {
                face_touches: p.face_touches,
                wall_contacts: p.wall_contacts,
                fit_rms_mm: p.fit.map(|f| f.rms_mm),
                fit_error: p
                    .hole_estimate
                    .map(|e| PoseVec::from_isometry(&(true_hole.inverse() * e)).0),
                fit_trusted: p.trusted,
                stage_penetration_mm: Some(reports::record::StagePenetrationRecord {
                    face: p.penetration.face_m * 1e3,
                    mouth: p.penetration.mouth_m * 1e3,
                    insert: p.penetration.insert_m * 1e3,
                }),
            });
    }
    let depth_mm = depth_below_mouth_mm(&true_hole, &session.state.peg);
    let full_mm = part.spec.depth_mm - scenario.success.depth_tolerance_mm;
    record.depth_mm = depth_mm;
    record.peak_force_n = session.peak_force_n;
    record.max_penetration_mm = session.peak_penetration_m * 1e3;
    record.sim_time_s = session.time_s();
    let collection_window = partial_insertion_at_s.zip(belief.collection_ended_at_s);
    record.collection_min_depth_mm =
        collection_window.and_then(|(from, to)| tracked.shallowest_mm(from, to));
    (record.outcome, record.reason) = match result {
        Ok(Finish::Pushed { .. }) if depth_mm >= full_mm => (
            Outcome::Inserted,
            format!("reached {depth_mm:.2} mm of {:.2} mm", part.spec.depth_mm),
        ),
        Ok(Finish::Pushed { .. }) => (
            Outcome::Jammed,
            format!(
                "peg stopped advancing at {depth_mm:.2} mm of {:.2} mm",
                part.spec.depth_mm
            ),
        ),
        Ok(Finish::SearchFailed) => (
            Outcome::Timeout,
            "search found no partial insertion within its budget".into(),
        ),
        Ok(Finish::NoObservations) => (
            Outcome::Timeout,
            "the observation collection sensed no contact above the threshold: nothing to \
             register"
                .into(),
        ),
        Err(stop @ Stop::ForceLimit { .. }) => (Outcome::Jammed, stop.to_string()),
        Err(stop @ Stop::TimeLimit { .. }) => (Outcome::Timeout, stop.to_string()),
        Err(Stop::Robot(e)) => robot_failure(&e),
    };
    TrialResult {
        registration_time_s: belief
            .registration
            .as_ref()
            .map(|_| belief.registration_time_s),
        record,
        belief,
    }
}

/// How far the peg tip `tip` (base frame) is below the mouth of `hole`, mm (negative
/// above it).
fn depth_below_mouth_mm(hole: &Isometry3<f64>, tip: &Isometry3<f64>) -> f64 {
    -hole
        .inverse_transform_point(&nalgebra::Point3::from(tip.translation.vector))
        .z
        * 1e3
}

/// The true tip depth below the mouth after every command, for the record only (the
/// policy never sees it): whether a collection kept the partial insertion.
struct DepthTrack<'a> {
    inner: &'a mut dyn TrialCell,
    true_hole: Isometry3<f64>,
    /// (sim time s, depth mm) after each command.
    depths_mm: Vec<(f64, f64)>,
}

impl Robot for DepthTrack<'_> {
    fn command(
        &mut self,
        command: &policies::robot::Command,
    ) -> Result<policies::robot::RobotState, RobotError> {
        let state = self.inner.command(command)?;
        let depth_mm = depth_below_mouth_mm(&self.true_hole, &state.peg);
        self.depths_mm.push((state.time_s, depth_mm));
        Ok(state)
    }
}

impl DepthTrack<'_> {
    /// The shallowest depth between `from_s` and `to_s` (inclusive), if any command ended
    /// in that window.
    fn shallowest_mm(&self, from_s: f64, to_s: f64) -> Option<f64> {
        self.depths_mm
            .iter()
            .filter(|(t, _)| *t >= from_s - 1e-9 && *t <= to_s + 1e-9)
            .map(|(_, d)| *d)
            .reduce(f64::min)
    }
}

fn robot_failure(error: &RobotError) -> (Outcome, String) {
    match error {
        RobotError::Unstable(msg) => (Outcome::SimFault, msg.clone()),
        RobotError::Backend(msg) => (Outcome::Error, msg.clone()),
    }
}

/// A trial cell around the stand-in robot (no simulator), for the harness's own tests.
#[cfg(test)]
pub(crate) mod standin_cell {
    use nalgebra::Isometry3;
    use policies::robot::{Command, Robot, RobotError, RobotState};
    use policies::standin::{StandInHole, StandInRobot};

    use super::TrialCell;

    #[derive(Debug)]
    pub struct StandInCell {
        pub robot: StandInRobot,
        /// The hole's depth, mm (may differ from the scenario's, to make a peg stall).
        pub depth_mm: f64,
        /// `reset` fails with this backend error.
        pub fail_reset: Option<String>,
        saved: Vec<StandInRobot>,
    }

    impl StandInCell {
        pub fn new(depth_mm: f64) -> Self {
            let hole = StandInHole {
                pose: Isometry3::identity(),
                depth_mm,
                capture_mm: 0.3,
                clearance_mm: 0.3,
            };
            Self {
                robot: StandInRobot::new(hole, Isometry3::identity()),
                depth_mm,
                fail_reset: None,
                saved: Vec::new(),
            }
        }
    }

    impl Robot for StandInCell {
        fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
            self.robot.command(command)
        }
    }

    impl TrialCell for StandInCell {
        fn reset(
            &mut self,
            _seed: u64,
            hole: &Isometry3<f64>,
            peg_start: &Isometry3<f64>,
        ) -> Result<RobotState, RobotError> {
            if let Some(message) = &self.fail_reset {
                return Err(RobotError::Backend(message.clone()));
            }
            self.robot.hole.pose = *hole;
            self.robot.hole.depth_mm = self.depth_mm;
            self.saved.clear();
            Ok(self.robot.reset(*peg_start))
        }

        fn save(&mut self) -> Result<u64, RobotError> {
            self.saved.push(self.robot.clone());
            Ok(self.saved.len() as u64 - 1)
        }

        fn restore(&mut self, id: u64) -> Result<(), RobotError> {
            let saved = usize::try_from(id).ok().and_then(|i| self.saved.get(i));
            self.robot = saved
                .ok_or_else(|| RobotError::Backend(format!("no saved state {id}")))?
                .clone();
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::standin_cell::StandInCell;
    use super::*;
    use std::path::Path;

    /// Runs the direct policy on the stand-in with the true hole at `hole_error` from the
    /// nominal one.
    fn outcome(cell: &mut StandInCell, extra: &str, hole_error: [f64; 6]) -> TrialRecord {
        outcome_of("direct", cell, extra, hole_error)
    }

    fn outcome_of(
        policy: &str,
        cell: &mut StandInCell,
        extra: &str,
        hole_error: [f64; 6],
    ) -> TrialRecord {
        outcome_with(policy, cell, extra, hole_error, None)
    }

    fn outcome_with(
        policy: &str,
        cell: &mut StandInCell,
        extra: &str,
        hole_error: [f64; 6],
        projection: Option<&dyn Projection>,
    ) -> TrialRecord {
        let text = format!("name: t\npart: {{kind: gear, clearance_mm: 0.3}}\n{extra}");
        let scenario = Scenario::parse(&text, Path::new("t.yaml")).unwrap();
        let part = Part::build(&scenario.part).unwrap();
        let spec = TrialSpec {
            index: 0,
            seed: 1,
            hole_error: PoseVec(hole_error),
        };
        run_trial(cell, &scenario, &part, &spec, policy, projection).record
    }

    /// Projects every pose onto itself: Algorithm 1 then stays where it starts.
    #[derive(Debug)]
    struct Identity;

    impl Projection for Identity {
        fn project(
            &self,
            queries: &[policies::manifold::Pose6],
        ) -> Result<Vec<policies::manifold::Pose6>, policies::projection::ProjectionError> {
            Ok(queries.to_vec())
        }
        fn name(&self) -> &'static str {
            "identity"
        }
    }

    #[test]
    fn registration_from_the_truth_is_recorded_beside_the_estimate() {
        // With a projection that leaves every pose where it is, Algorithm 1 keeps its
        // start: the policy's estimate is the measured centre (off the truth), the
        // diagnostic's is the truth itself.
        let hole_error = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut cell = StandInCell::new(15.0);
        // The stand-in's walls push back with the commanded lateral stiffness only.
        cell.robot.contact_threshold_n = 0.1;
        let r = outcome_with("manifold", &mut cell, "", hole_error, Some(&Identity));
        assert!(r.estimated && r.registration_iterations > 0, "{r:?}");
        let from_truth = r.registration_from_truth_error.unwrap_or([f64::NAN; 6]);
        assert!(from_truth.iter().all(|e| e.abs() < 1e-9), "{from_truth:?}");
        assert!(
            r.estimate_error.iter().any(|e| e.abs() > 1e-3),
            "{:?}",
            r.estimate_error
        );
        // A policy that registers nothing has nothing to diagnose.
        let r = outcome_of("measured", &mut StandInCell::new(15.0), "", hole_error);
        assert!(
            r.estimated && r.registration_from_truth_error.is_none(),
            "{r:?}"
        );
    }

    #[test]
    fn the_controls_insert_along_the_measured_axis_and_the_true_one() {
        let hole_error = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        // The oracle inserts along the truth: its estimate has no error at all.
        let r = outcome_of("oracle", &mut StandInCell::new(15.0), "", hole_error);
        assert_eq!(r.outcome, Outcome::Inserted, "{}", r.reason);
        assert!(r.estimated && r.registration_iterations == 0);
        assert!(
            r.estimate_error.iter().all(|e| e.abs() < 1e-9),
            "{:?}",
            r.estimate_error
        );
        // The measured axis: the stand-in's walls hold the tip within the 0.3 mm clearance
        // of the true axis (it leaves orientation free, so the mean tilt, a degree or two,
        // moves the estimate's mouth point by about depth x tilt more), against the
        // nominal's 2 mm; the push along it goes in.
        let r = outcome_of("measured", &mut StandInCell::new(15.0), "", hole_error);
        assert_eq!(r.outcome, Outcome::Inserted, "{}", r.reason);
        assert!(r.estimated && r.partial_insertion);
        let across = r.estimate_error[0].hypot(r.estimate_error[1]);
        assert!(across < 0.5, "{:?}", r.estimate_error);
        // Without a partial insertion neither makes an estimate.
        let far = [9.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome_of("measured", &mut StandInCell::new(15.0), "", far);
        assert!(!r.estimated && r.outcome == Outcome::Timeout, "{r:?}");
    }

    #[test]
    fn a_control_that_centres_on_a_registration_needs_the_projection() {
        let extra = "manifold_policy: {collect: {stage2_centre: registered}}\n";
        let on_spiral = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome_of("oracle", &mut StandInCell::new(15.0), extra, on_spiral);
        assert_eq!(r.outcome, Outcome::Error);
        assert!(
            r.reason
                .contains("oracle strategy needs the manifold's projection"),
            "{}",
            r.reason
        );
    }

    #[test]
    fn the_collection_records_how_shallow_the_tip_got_after_the_partial_insertion() {
        let hole_error = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome_of("measured", &mut StandInCell::new(15.0), "", hole_error);
        assert!(r.partial_insertion, "{r:?}");
        let shallowest = r.collection_min_depth_mm.unwrap_or(f64::NAN);
        let engaged = r.engaged_depth_mm.unwrap_or(f64::NAN);
        // The window opens at the partial insertion: never deeper than the tip was then.
        assert!(
            shallowest > 0.0 && shallowest <= engaged + 1e-9,
            "{shallowest} mm against {engaged} mm engaged"
        );
        assert!(!r.lost_partial_insertion());
        // No collection, no window: the direct policy, and a search that found nothing.
        let r = outcome(&mut StandInCell::new(15.0), "", hole_error);
        assert!(
            r.partial_insertion && r.collection_min_depth_mm.is_none(),
            "{r:?}"
        );
        let far = [9.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome_of("measured", &mut StandInCell::new(15.0), "", far);
        assert!(r.collection_min_depth_mm.is_none(), "{r:?}");
    }

    #[test]
    fn the_depth_track_takes_the_shallowest_depth_inside_its_window_only() {
        let mut cell = StandInCell::new(15.0);
        let track = DepthTrack {
            inner: &mut cell,
            true_hole: Isometry3::identity(),
            depths_mm: vec![(1.0, -3.0), (2.0, 1.5), (3.0, 0.7), (4.0, 2.0), (5.0, -1.0)],
        };
        assert_eq!(track.shallowest_mm(2.0, 4.0), Some(0.7));
        assert_eq!(track.shallowest_mm(4.0, 4.0), Some(2.0));
        assert_eq!(track.shallowest_mm(6.0, 7.0), None);
    }

    #[test]
    fn the_search_time_and_the_true_engage_depth_are_recorded() {
        let on_spiral = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome(&mut StandInCell::new(15.0), "", on_spiral);
        assert!(r.partial_insertion && !r.false_detection, "{r:?}");
        // The stand-in drops the tip to the press target once over the hole: 5 N at
        // 1000 N/m is 5 mm below the face.
        let depth = r.engaged_depth_mm.unwrap_or(f64::NAN);
        assert!((depth - 5.0).abs() < 1e-6, "{r:?}");
        let time = r.search_time_s.unwrap_or(f64::NAN);
        assert!(time > 0.0 && time < r.sim_time_s, "{r:?}");

        // Beyond the spiral's reach: the whole budget, and no engage depth.
        let far = [9.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome(&mut StandInCell::new(15.0), "", far);
        assert!(!r.partial_insertion && !r.false_detection);
        assert!(r.search_time_s.is_some_and(|t| t >= 20.0), "{r:?}");
        assert_eq!(r.engaged_depth_mm, None);

        // The block 3 mm lower than believed, the tip off the hole: the descent ends 3 mm
        // below the believed mouth, which the policy takes for a partial insertion, but the
        // tip is on the block's face.
        let low_block = [2.0, 0.0, -3.0, 0.0, 0.0, 0.0];
        let r = outcome(&mut StandInCell::new(15.0), "", low_block);
        assert!(r.partial_insertion, "{r:?}");
        assert!(r.engaged_depth_mm.is_some_and(|d| d.abs() < 1e-6), "{r:?}");
        assert!(r.false_detection);
    }

    #[test]
    fn each_way_a_trial_ends_is_classified_with_its_reason() {
        let on_spiral = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome(&mut StandInCell::new(15.0), "", on_spiral);
        assert_eq!(r.outcome, Outcome::Inserted, "{}", r.reason);
        assert_eq!(r.reason, "reached 15.00 mm of 15.00 mm");
        assert!(r.partial_insertion);
        assert!((r.hole_error[0] - 2.0).abs() < 1e-12);

        // A floor at 10 mm in a 15 mm part: the push stalls short of it.
        let r = outcome(&mut StandInCell::new(10.0), "", on_spiral);
        assert_eq!(r.outcome, Outcome::Jammed, "{}", r.reason);
        assert_eq!(r.reason, "peg stopped advancing at 10.00 mm of 15.00 mm");

        // The 10 N wiggle push against an 8 N limit.
        let r = outcome(
            &mut StandInCell::new(15.0),
            "success: {jam_force_n: 8}\n",
            on_spiral,
        );
        assert_eq!(r.outcome, Outcome::Jammed, "{}", r.reason);
        assert!(r.reason.contains("exceeded the jam limit"), "{}", r.reason);
        assert!(r.peak_force_n > 8.0);

        // Beyond the spiral's 8 mm.
        let far = [9.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = outcome(&mut StandInCell::new(15.0), "", far);
        assert_eq!(r.outcome, Outcome::Timeout, "{}", r.reason);
        assert_eq!(
            r.reason,
            "search found no partial insertion within its budget"
        );
        assert!(!r.partial_insertion);

        // The trial's own time limit, in the middle of the wiggle.
        let r = outcome(
            &mut StandInCell::new(15.0),
            "success: {time_limit_s: 5}\n",
            on_spiral,
        );
        assert_eq!(r.outcome, Outcome::Timeout, "{}", r.reason);
        assert!(r.reason.starts_with("time limit reached"), "{}", r.reason);

        let mut unstable = StandInCell::new(15.0);
        unstable.robot.unstable_from_s = Some(1.0);
        let r = outcome(&mut unstable, "", on_spiral);
        assert_eq!(r.outcome, Outcome::SimFault, "{}", r.reason);
        assert!(r.reason.contains("unstable at t=1.000"), "{}", r.reason);

        let mut broken = StandInCell::new(15.0);
        broken.fail_reset = Some("Traceback: no scene".into());
        let r = outcome(&mut broken, "", on_spiral);
        assert_eq!(r.outcome, Outcome::Error);
        assert_eq!(r.reason, "Traceback: no scene");
        assert_eq!(r.sim_time_s, 0.0);
    }

    fn scenario(seed: u64) -> Scenario {
        let text = format!("name: t\nseed: {seed}\npart: {{kind: gear, clearance_mm: 0.3}}\n");
        Scenario::parse(&text, Path::new("t.yaml")).unwrap()
    }

    #[test]
    fn draws_are_seeded_bounded_and_independent_of_trial_count() {
        let s = scenario(7);
        let a: Vec<_> = (0..50).map(|i| trial_spec(&s, i)).collect();
        let b: Vec<_> = (0..50).map(|i| trial_spec(&s, i)).collect();
        assert_eq!(a, b);
        let other = trial_spec(&scenario(8), 0);
        assert_ne!(a[0].hole_error, other.hole_error);
        for t in &a {
            let e = t.hole_error.0;
            assert!(e[0].abs() <= 5.0 && e[1].abs() <= 5.0 && e[2] == 0.0);
            assert!(e[3..].iter().all(|v| v.abs() <= 5.0));
        }
        // Spread: the draws cover the range rather than clustering.
        let max_x = a.iter().map(|t| t.hole_error.0[0]).fold(f64::MIN, f64::max);
        let min_x = a.iter().map(|t| t.hole_error.0[0]).fold(f64::MAX, f64::min);
        assert!(max_x > 3.0 && min_x < -3.0, "{min_x} .. {max_x}");
    }
}
