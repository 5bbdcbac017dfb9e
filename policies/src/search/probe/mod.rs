//! The probe search: measure the block's top face, trace the mouth with one corner of the
//! tilted peg, fit the hole pose to the traced walls, then insert there.
//!
//! 1. **Face.** With the peg tilted by `tilt_deg`, its lowest point is one corner of its
//!    end face; that corner touches the top face at points around the hole (beyond the
//!    outline by `touch_margin_mm`, so never over the mouth). The same body point touches
//!    each time, so the touches give the face's plane: the hole's tilt and the mouth's
//!    height, to the touches' precision (about 0.02 mm over 40 mm), whatever the error.
//! 2. **Traces.** Tilted against that plane towards the trace's direction, the leading
//!    corner (the stylus) dips `dip_depth_mm` below the face at a point deep inside the
//!    estimated outline (`dip_points`; the next one when the face holds it up); every
//!    other point of the peg stays above the face. Held at that depth, the stylus moves
//!    out along each direction ([`trace_directions`] picks four round the part where its
//!    corners are sharp) until the sensed force in the face marks a wall, backs off, and
//!    moves sideways both ways to the next walls. The measured peg pose at each wall is an
//!    observation; poses sampled on the way are free ones.
//! 3. **Fit.** [`MouthModel::fit`]: the hole's x, y and yaw in the face for which every
//!    traced pose touches (and no free one overlaps) the walls; four more directions are
//!    traced when another pose explains the contacts as well.
//! 4. **Insert.** The peg, upright on the fitted axis, settles above the mouth and
//!    descends; if it does not drop in, a fine spiral around the fit continues for the
//!    rest of the budget. Any step that fails hands the rest of the budget to the spiral
//!    about the original estimate.
//!
//! Only the measured pose and wrench are used; the part's geometry is the policy's prior,
//! as the manifold is the paper's.
//!
//! The files follow the steps: [`params`] (the settings), `stylus` (moving the tilted
//! peg's leading corner: glides, holds, lifts, turns, dips), `face` (step 1), `trace`
//! (steps 2 and 3), `insert` (step 4 and the fallback); this file runs them in order.

mod face;
mod insert;
mod params;
mod stylus;
#[cfg(test)]
mod tests;
mod trace;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::part::Part;
use crate::search::SearchParams;
use crate::search::dips::DipPlanner;
use crate::search::mouth::{MouthFit, MouthModel, trace_directions};
use crate::session::{Session, Stop};
use face::face_frame;
use stylus::Prober;

pub use params::ProbeParams;

/// What the probe search learnt, for the trial's record and log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProbeReport {
    /// The face's plane: its measured normal (base frame) and the touches used.
    pub face_touches: usize,
    pub wall_contacts: usize,
    /// The wall contacts' peg poses (base frame), in the order traced.
    pub contacts: Vec<Isometry3<f64>>,
    pub fit: Option<MouthFit>,
    /// The hole estimate the fit gave (base frame), trusted or not.
    pub hole_estimate: Option<Isometry3<f64>>,
    /// Whether the fit's residual was small enough to insert on it.
    pub trusted: bool,
    /// Peak penetration in each stage, m.
    pub penetration: StagePenetration,
}

/// The peak penetration of each stage of the probe search, m: where a search pushed
/// hardest into the part (touches and wall impacts are the peaks).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StagePenetration {
    /// Touching the face (and the moves from the start).
    pub face_m: f64,
    /// Dipping into the mouth and tracing to the walls.
    pub mouth_m: f64,
    /// Inserting on the fit, or the fallback spiral.
    pub insert_m: f64,
}

/// Runs the probe search from the session's state; returns whether a partial insertion
/// was reached, and what it learnt.
pub fn probe_search(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    search: &SearchParams,
    part: &Part,
    report: &mut ProbeReport,
) -> Result<bool, Stop> {
    session.end_stage();
    let reached = probe_stages(session, hole_estimate, search, part, report);
    report.penetration.insert_m = session.end_stage();
    reached
}

fn probe_stages(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    search: &SearchParams,
    part: &Part,
    report: &mut ProbeReport,
) -> Result<bool, Stop> {
    let p = &search.probe;
    let tilt = p.tilt_deg.to_radians();
    let cap_mm = p.dip_depth_mm / tilt.tan().max(1e-6) + 0.5;
    let profile = part.profile.vertices().to_vec();
    let mut prober = Prober {
        params: p,
        search,
        corner: Vector3::zeros(),
        rotation: UnitQuaternion::identity(),
        tilt_rad: tilt,
        cap_mm,
        profile,
        deadline_s: session.time_s() + search.max_time_s,
        free: Vec::new(),
    };
    let (auto_first, auto_extra) = trace_directions(&prober.profile, cap_mm);
    let or_auto = |given: &Vec<f64>, auto: Vec<f64>| {
        if given.is_empty() {
            auto
        } else {
            given.clone()
        }
    };
    let directions = or_auto(&p.directions_deg, auto_first);
    let extra_directions = or_auto(&p.extra_directions_deg, auto_extra);
    prober.aim(directions.first().copied().unwrap_or(0.0));
    let reach = part
        .hole_outline
        .vertices()
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .fold(0.0, f64::max);
    let face = match prober.measure_face(session, hole_estimate, reach + p.touch_margin_mm)? {
        Some((normal, offset, touches)) => {
            report.face_touches = touches;
            face_frame(hole_estimate, &normal, offset)
        }
        None => return prober.fall_back(session, hole_estimate, None),
    };
    report.penetration.face_m = session.end_stage();
    let model = MouthModel::new(part);
    // Dip and trace; a dip point against a wall (every trace stops where it starts)
    // gives one contact many times: then the next point.
    let mut contacts = Vec::new();
    let mut fit = None;
    let mut centre = None;
    let mut planner = DipPlanner::new(
        &model,
        part.hole_outline.vertices(),
        &|point| {
            let mut pose = prober.stylus_rel(&Vector3::new(point[0], point[1], -p.dip_depth_mm));
            pose.translation.vector *= 1e3;
            pose
        },
        p.fit_range,
    );
    for _ in 0..DIP_POINT_COUNT {
        if session.time_s() > prober.deadline_s {
            break;
        }
        let Some(point) = planner.next_dip() else {
            break;
        };
        let Some(at) = prober.dip_at(session, &face, point)? else {
            planner.landed_on_face(point);
            continue;
        };
        centre = Some(at);
        contacts.extend(prober.trace(session, &face, at, &directions)?);
        fit = prober.fit(&model, &face, &contacts);
        if fit.is_some() {
            break;
        }
    }
    let Some(centre) = centre else {
        return prober.fall_back(session, hole_estimate, Some(&face));
    };
    if fit.is_none_or(|f| {
        f.rms_mm > p.max_fit_rms_mm || f.ambiguous(p.max_fit_rms_mm) || f.kept < FEW_CONTACTS
    }) {
        contacts.extend(prober.trace(session, &face, centre, &extra_directions)?);
        fit = prober.fit(&model, &face, &contacts);
    }
    report.penetration.mouth_m = session.end_stage();
    report.wall_contacts = contacts.len();
    report.contacts.clone_from(&contacts);
    let Some(fit) = fit else {
        return prober.fall_back(session, hole_estimate, Some(&face));
    };
    report.fit = Some(fit);
    let [x, y, yaw] = fit.hole_in_face;
    let estimate = face
        * Isometry3::from_parts(
            Translation3::new(x * 1e-3, y * 1e-3, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw.to_radians()),
        );
    report.hole_estimate = Some(estimate);
    if fit.rms_mm > p.max_fit_rms_mm {
        return prober.fall_back(session, hole_estimate, Some(&face));
    }
    report.trusted = true;
    prober.insert(session, &face, &estimate)
}

/// Dips tried at most before the search falls back to the spiral.
const DIP_POINT_COUNT: usize = 16;

/// Fewer contacts than this (after outliers) get the extra directions traced too: five
/// contacts fitted the gear exactly at 9.9 deg off in yaw (MuJoCo, seed 1, trial 41).
const FEW_CONTACTS: usize = 6;
