//! The search for a partial insertion (the paper's "partial insertion state", from which
//! its Table I compares policies): which one a strategy runs ([`SearchKind`]), their
//! settings, and the dispatch. One module per search: [`spiral`] (the paper's blind
//! oscillatory search) and [`probe`] (this project's probe of the face and mouth, with its
//! own helpers [`dips`] and [`mouth`]).
//!
//! The policy knows only its measured pose and wrench, so "partial insertion" is judged in
//! the estimate's frame; whether it was a real one is for the trial to classify against
//! the true hole.

pub mod dips;
pub mod mouth;
pub mod probe;
pub mod spiral;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::part::Part;
use crate::pose::local_translation;
use crate::primitives::Oscillation;
use crate::ranges::{
    DURATION_S, FORCE_N, Fields, PART_MM, POSITIVE, Ranged, SPEED_MM_S, between, positive,
};
use crate::session::{Session, Stop};

/// Scenario section `search`: the approach, the spiral and the probe, one set for every
/// strategy (each strategy picks its [`SearchKind`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchParams {
    /// Height of the tip above the estimated mouth at the start of a trial.
    pub approach_height_mm: f64,
    pub approach_speed_mm_s: f64,
    /// Impedance while approaching and searching: `[kx, ky, kz]` N/m, `[ka, kb, kg]`
    /// N m/rad (tool frame).
    pub stiffness: [f64; 6],
    /// Radial growth of the Archimedean spiral per turn.
    pub pitch_mm: f64,
    /// Speed along the spiral.
    pub speed_mm_s: f64,
    /// The spiral turns back inward here (and outward again at the centre) until
    /// `max_time_s`.
    pub max_radius_mm: f64,
    /// Force pressing the peg onto the surface while searching.
    pub press_force_n: f64,
    /// The tilt and yaw oscillation while searching; gamma's amplitude should exceed the
    /// yaw uncertainty, so the sweep passes through the true yaw.
    pub oscillation: Oscillation,
    /// The search succeeds once the tip is this far below the mouth (task frame).
    pub engage_depth_mm: f64,
    pub max_time_s: f64,
    /// Where the mouth holds the tip back (its x-y speed under a quarter of the
    /// spiral's), the spiral waits this long, s, so the oscillating yaw can pass the
    /// hole's; 0: never (the paper's search).
    pub dwell_s: f64,
    /// The probe search's settings (`kind: probe`).
    pub probe: probe::ProbeParams,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchKind {
    /// Measure the face, trace the mouth with a corner of the tilted peg, fit the hole
    /// pose to the traces, insert there ([`probe`]).
    Probe,
    /// Descend and spiral with oscillating tilt and yaw until the peg drops in.
    Spiral,
    /// No search: the strategy begins at the start pose above the estimate. Only for a
    /// user's policy (`crate::user`), which searches itself; a pipeline's estimate and
    /// insertion need a partial insertion to start from.
    None,
}

impl SearchKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Probe => "probe",
            Self::Spiral => "spiral",
            Self::None => "none",
        }
    }
}

/// A search as a policy runs it: which one (the strategy's choice), its settings and the
/// part it looks for.
#[derive(Debug, Clone, Copy)]
pub struct Search<'a> {
    pub kind: SearchKind,
    pub params: &'a SearchParams,
    pub part: &'a Part,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            approach_height_mm: 5.0,
            approach_speed_mm_s: 10.0,
            stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            pitch_mm: 1.0,
            speed_mm_s: 15.0,
            max_radius_mm: 8.0,
            press_force_n: 5.0,
            oscillation: Oscillation {
                amplitude_deg: [2.0, 2.0, 6.5],
                frequency_hz: [0.9, 1.3, 0.7],
            },
            engage_depth_mm: 1.0,
            max_time_s: 60.0,
            dwell_s: 0.0,
            probe: probe::ProbeParams::default(),
        }
    }
}

impl Ranged for SearchParams {
    fn ranges(&self, f: &mut Fields) {
        f.one(
            "approach_height_mm",
            self.approach_height_mm,
            positive(100.0),
        );
        f.one("approach_speed_mm_s", self.approach_speed_mm_s, SPEED_MM_S);
        f.many("stiffness", &self.stiffness, POSITIVE);
        f.one("pitch_mm", self.pitch_mm, positive(50.0));
        f.one("speed_mm_s", self.speed_mm_s, SPEED_MM_S);
        f.one("max_radius_mm", self.max_radius_mm, between(0.0, 100.0));
        f.one("press_force_n", self.press_force_n, FORCE_N);
        f.section("oscillation", &self.oscillation);
        f.one("engage_depth_mm", self.engage_depth_mm, PART_MM);
        f.one("max_time_s", self.max_time_s, DURATION_S);
        f.one("dwell_s", self.dwell_s, between(0.0, 60.0));
        f.section("probe", &self.probe);
    }
}

impl SearchParams {
    /// Where a trial starts the peg tip: above the estimated mouth, aligned with it.
    pub fn start_pose(&self, hole_estimate: &Isometry3<f64>) -> Isometry3<f64> {
        hole_estimate * local_translation(0.0, 0.0, self.approach_height_mm * 1e-3)
    }
}

/// How the search went, for the trial's record.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchOutcome {
    /// Sim time the search took: to the partial insertion, or until it gave up, s.
    pub duration_s: f64,
    /// The peg tip (base frame) when the search declared a partial insertion: the trial
    /// checks it against the true hole (a false detection is one the truth does not bear
    /// out).
    pub engaged_at: Option<Isometry3<f64>>,
    /// What the probe search measured, when it ran.
    pub probe: Option<probe::ProbeReport>,
    /// Deepest peg/hole interpenetration from the trial's start to the search's end, m
    /// (the search is a trial's first phase).
    pub max_penetration_m: f64,
    /// Sim time at the search's end: when it reached the partial insertion, if it did.
    pub ended_at_s: f64,
}

impl SearchOutcome {
    /// Whether the search reached a partial insertion (the state the paper's comparison
    /// starts from).
    pub fn reached(&self) -> bool {
        self.engaged_at.is_some()
    }
}

/// Approach and search for a partial insertion; returns how it went (whether it reached
/// one: [`SearchOutcome::reached`]). Every policy starts with this and continues from the
/// state it leaves.
pub fn reach_partial_insertion(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    search: &Search<'_>,
) -> Result<SearchOutcome, Stop> {
    let started = session.time_s();
    let params = search.params;
    let mut probe_report = None;
    let reached = match search.kind {
        SearchKind::Spiral => spiral::spiral_from_above(session, hole_estimate, params)?,
        SearchKind::None => false,
        SearchKind::Probe => {
            let mut report = probe::ProbeReport::default();
            let reached =
                probe::probe_search(session, hole_estimate, params, search.part, &mut report);
            probe_report = Some(report);
            reached?
        }
    };
    Ok(SearchOutcome {
        duration_s: session.time_s() - started,
        engaged_at: reached.then_some(session.state.peg),
        probe: probe_report,
        max_penetration_m: session.peak_penetration_m,
        ended_at_s: session.time_s(),
    })
}
