//! The scan search: find the hole's centre from where a tilted peg's lowest corner drops
//! over the mouth's edge, then sweep yaw there.
//!
//! Why: a peg pressed flat on the face carries no bearing (the face holds it all round, so
//! the sensed torque is indeterminate), and a blind pattern has to hit a window a few
//! tenths of a millimetre and about a degree wide in x, y and yaw at once (`harness part
//! capture`). A peg tilted towards one of its outermost corners rests on that corner
//! alone; dragged towards the hole, the corner drops when it passes the mouth's edge, and
//! the tip's height says so. The part and hole are centrally symmetric (cross, gear,
//! extrusion, hexagon), so the scan from the other side, tilted the other way, is the
//! mirror image: the mean of the two crossings is the hole's centre along the scan,
//! whatever the yaw error and whatever lag the drop's detection has. Two directions give
//! x and y; the yaw error is what remains, and a slow sweep at the centre passes through
//! its window. For a part that is not symmetric the mean is off by the difference of its
//! two sides' reach, small at small yaw errors.

use nalgebra::{Isometry3, Matrix2, Translation3, Unit, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::{SearchParams, engaged};
use crate::part::Part;
use crate::primitives::{self, measured_rel};
use crate::session::{Session, Stop};

/// Scenario section `search.scan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScanParams {
    /// Directions of the two pairs of scans, degrees from the estimate's x. Default
    /// (`null`): from the part, see [`scan_directions`].
    pub directions_deg: Option<[f64; 2]>,
    /// Each scan starts this far from the estimated centre, mm, so that the corner starts
    /// over the face whatever the error. Default (`null`): from the hole error, see
    /// [`scan_start`].
    pub start_mm: Option<f64>,
    /// Scans run in pairs (one direction, both ways); this many pairs, alternating the
    /// two directions, each on a line through the centre the pairs before it found.
    pub passes: u32,
    /// A repeated scan starts this far before where the last one crossed, mm.
    pub refine_mm: f64,
    /// Tilt of the peg towards the scanned corner.
    pub tilt_deg: f64,
    pub speed_mm_s: f64,
    /// The corner has dropped once the tip is this far below its highest over the last
    /// `window_mm` of the scan, mm.
    pub drop_mm: f64,
    pub window_mm: f64,
    /// Impedance while scanning and sweeping.
    pub stiffness: [f64; 6],
    /// The yaw sweep at the centre turns this far either side of the estimate's yaw.
    pub yaw_sweep_deg: f64,
    pub yaw_speed_deg_s: f64,
    /// Impedance and press while sweeping: stiff across, light on the face, so that the
    /// friction of the turning peg does not drag the tip off the centre.
    pub sweep_stiffness: [f64; 6],
    pub sweep_press_force_n: f64,
    /// Speed of the lifted moves between scans.
    pub move_speed_mm_s: f64,
}

impl Default for ScanParams {
    fn default() -> Self {
        Self {
            directions_deg: None,
            start_mm: None,
            passes: 4,
            refine_mm: 1.5,
            tilt_deg: 15.0,
            speed_mm_s: 4.0,
            drop_mm: 0.1,
            window_mm: 1.0,
            stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            yaw_sweep_deg: 6.0,
            yaw_speed_deg_s: 4.0,
            sweep_stiffness: [4000.0, 4000.0, 1000.0, 30.0, 30.0, 30.0],
            sweep_press_force_n: 3.0,
            move_speed_mm_s: 25.0,
        }
    }
}

/// The default scan directions (degrees): towards the peg's outermost vertex, and towards
/// the outermost of those whose direction is nearest a right angle to the first. Tilted
/// that way the peg rests on that vertex alone.
pub fn scan_directions(part: &Part) -> [f64; 2] {
    let vertices = part.profile.vertices();
    let radius = |p: &[f64; 2]| p[0].hypot(p[1]);
    let angle = |p: &[f64; 2]| p[1].atan2(p[0]);
    let outermost = vertices
        .iter()
        .map(radius)
        .fold(0.0_f64, f64::max);
    // Within 2 % of the outermost radius counts as outermost (symmetric profiles repeat it).
    let candidates: Vec<&[f64; 2]> = vertices
        .iter()
        .filter(|p| radius(p) >= 0.98 * outermost)
        .collect();
    let first = candidates
        .iter()
        .copied()
        .max_by(|a, b| radius(a).total_cmp(&radius(b)).then(angle(b).total_cmp(&angle(a))))
        .map_or(0.0, angle);
    let off_right_angle = |p: &[f64; 2]| {
        let turn = (angle(p) - first).rem_euclid(std::f64::consts::PI);
        (turn - std::f64::consts::FRAC_PI_2).abs()
    };
    let second = candidates
        .iter()
        .copied()
        .min_by(|a, b| off_right_angle(a).total_cmp(&off_right_angle(b)))
        .map_or(first + std::f64::consts::FRAC_PI_2, angle);
    [first.to_degrees(), second.to_degrees()]
}

/// The default scan start (mm from the estimated centre along the scan): the farthest the
/// hole's centre can lie along either direction under the `error_xy_mm` box, plus the
/// clearance and a millimetre, so the corner starts over the face.
pub fn scan_start(directions_deg: [f64; 2], error_xy_mm: f64, clearance_mm: f64) -> f64 {
    let reach = directions_deg
        .iter()
        .map(|d| {
            let (s, c) = d.to_radians().sin_cos();
            error_xy_mm * (s.abs() + c.abs())
        })
        .fold(0.0_f64, f64::max);
    reach + clearance_mm + 1.0
}

/// How far past the mirror of its start a scan runs: the corner drops only once every
/// part of the peg near as low as it is over the hole, which for a toothed or slotted
/// outline can be well inside the mouth's edge.
const OVERRUN_M: f64 = 4e-3;

/// What one scan found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossing {
    /// The tip sank to the engage depth (the search is over).
    Engaged,
    /// The corner dropped with the tip at this distance along the scan direction, m.
    At(f64),
    /// The scan ran its length without a drop, or found no face to press on.
    None,
}

/// The scan search in the probed surface `frame`. Returns whether a partial insertion was
/// reached.
pub fn scan_search(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    search: &SearchParams,
) -> Result<bool, Stop> {
    let params = &search.scan;
    let deadline = session.time_s() + search.max_time_s;
    let directions = params.directions_deg.unwrap_or([0.0, 90.0]).map(|deg| {
        let (s, c) = deg.to_radians().sin_cos();
        Vector2::new(c, s)
    });
    let start = params.start_mm.unwrap_or(8.0) * 1e-3;
    let refine = params.refine_mm * 1e-3;
    let mut centre = Vector2::zeros();
    // Per direction, the last pass's line origin and its two crossings (along each scan's
    // own direction, from that origin).
    let mut last: [Option<(Vector2<f64>, [f64; 2])>; 2] = [None; 2];
    for pass in 0..params.passes.max(1) {
        let k = pass as usize % 2;
        let d = directions[k];
        let mut crossings = [0.0; 2];
        for (side, sign) in [1.0, -1.0].into_iter().enumerate() {
            let along = d * sign;
            // A first scan covers the whole error box; a later one starts a little before
            // where the last crossing predicts, on a line through the newer centre.
            let range = match last[k] {
                None => (start, -start - OVERRUN_M),
                Some((origin, previous)) => {
                    let predicted = previous[side] + (origin - centre).dot(&along);
                    (predicted + refine, predicted - refine - OVERRUN_M)
                }
            };
            match scan(session, frame, centre, along, range, search)? {
                Crossing::Engaged => return Ok(true),
                Crossing::At(s) => crossings[side] = s,
                Crossing::None => return Ok(false),
            }
        }
        // The mirror scans cross at the centre plus and minus the same reach when the line
        // runs through the centre; each pass moves the line closer to it.
        last[k] = Some((centre, crossings));
        centre += d * ((crossings[0] - crossings[1]) / 2.0);
        if std::env::var_os("SEARCH_DEBUG").is_some() {
            eprintln!("scan: pass {pass} centre {:.3?} mm", (centre * 1e3).as_slice());
        }
    }
    let mut direction = 1.0;
    while session.time_s() < deadline {
        if sweep_yaw(session, frame, centre, direction, search)? {
            return Ok(true);
        }
        direction = -direction;
    }
    Ok(false)
}

/// The point whose projections on the unit vectors `d1` and `d2` are `along`; `None` when
/// the directions are (nearly) parallel.
pub fn centre_from_projections(
    d1: Vector2<f64>,
    d2: Vector2<f64>,
    along: [f64; 2],
) -> Option<Vector2<f64>> {
    let m = Matrix2::new(d1.x, d1.y, d2.x, d2.y);
    m.try_inverse().map(|inv| inv * Vector2::new(along[0], along[1]))
}

/// The peg tilted by `tilt` towards `d` (surface frame): that side goes down.
fn tilt_towards(d: Vector2<f64>, tilt: f64) -> UnitQuaternion<f64> {
    let axis = Unit::new_normalize(Vector3::new(-d.y, d.x, 0.0));
    UnitQuaternion::from_axis_angle(&axis, tilt)
}

fn pose(xy: Vector2<f64>, z: f64, rotation: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(xy.x, xy.y, z), rotation)
}

/// One scan on the line through `origin` along `d` (surface frame): the peg tilted
/// towards `d` starts with its tip at `range.0` along `d` from `origin` (the corner over the
/// face), is pressed down and dragged along `-d` until the corner drops or the tip passes
/// `range.1`. Crossings are measured along `d` from `origin`.
fn scan(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    origin: Vector2<f64>,
    d: Vector2<f64>,
    range: (f64, f64),
    search: &SearchParams,
) -> Result<Crossing, Stop> {
    let params = &search.scan;
    let height = search.approach_height_mm * 1e-3;
    let tilt = tilt_towards(d, params.tilt_deg.to_radians());
    let move_speed = params.move_speed_mm_s * 1e-3;
    let (start, end) = range;
    let above = pose(origin + d * start, height, tilt);
    primitives::move_to(session, frame, &above, move_speed, 0.0, params.stiffness)?;
    let travel = height + 3e-3;
    let touched = primitives::descend_until_contact(
        session,
        frame,
        &above,
        search.approach_speed_mm_s * 1e-3,
        travel,
        params.stiffness,
    )?;
    if !touched {
        return Ok(Crossing::None);
    }
    let press_z = measured_rel(session, frame).translation.z
        - search.press_force_n / params.stiffness[2].max(1e-9);
    let step = params.speed_mm_s * 1e-3 * session.control_period_s;
    let (drop, window) = (params.drop_mm * 1e-3, params.window_mm * 1e-3);
    // Settle on the corner before judging heights.
    let settle = (0.1 / session.control_period_s).ceil() as usize;
    let mut history: std::collections::VecDeque<(f64, f64)> = Default::default();
    let mut s = start;
    let mut k = 0_usize;
    let result = loop {
        if s < end {
            break Crossing::None;
        }
        if k >= settle {
            s -= step;
        }
        k += 1;
        session.impedance(frame * pose(origin + d * s, press_z, tilt), params.stiffness)?;
        if engaged(session, frame, search) {
            return Ok(Crossing::Engaged);
        }
        if k <= settle {
            continue;
        }
        let tip = measured_rel(session, frame).translation.vector;
        let (along, height_now) = ((tip.xy() - origin).dot(&d), tip.z);
        if std::env::var_os("SEARCH_DEBUG").is_some() && k % 25 == 0 {
            eprintln!("  scan d {:.2?} target {:.3} along {:.3} h {:.3} mm", d.as_slice(), s * 1e3, along * 1e3, height_now * 1e3);
        }
        while history.front().is_some_and(|&(a, _)| a > along + window) {
            history.pop_front();
        }
        let highest = history
            .iter()
            .map(|&(_, h)| h)
            .fold(f64::MIN, f64::max);
        if history.len() > 2 && height_now < highest - drop {
            break Crossing::At(along);
        }
        history.push_back((along, height_now));
    };
    if std::env::var_os("SEARCH_DEBUG").is_some() {
        eprintln!(" scan d {:.2?}: {result:?}", d.as_slice());
    }
    let here = measured_rel(session, frame).translation.vector.xy();
    primitives::move_to(
        session,
        frame,
        &pose(here, height, tilt),
        move_speed,
        0.0,
        params.stiffness,
    )?;
    Ok(result)
}

/// Presses the peg flat at `xy` (surface frame, m) and turns its yaw out to `direction *
/// yaw_sweep_deg`, across to the other side and back. Returns whether the tip sank to the
/// engage depth.
fn sweep_yaw(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    xy: Vector2<f64>,
    direction: f64,
    search: &SearchParams,
) -> Result<bool, Stop> {
    let params = &search.scan;
    let height = search.approach_height_mm * 1e-3;
    let move_speed = params.move_speed_mm_s * 1e-3;
    let flat = UnitQuaternion::identity();
    let above = pose(xy, height, flat);
    primitives::move_to(session, frame, &above, move_speed, 0.0, params.stiffness)?;
    let touched = primitives::descend_until_contact(
        session,
        frame,
        &above,
        search.approach_speed_mm_s * 1e-3,
        height + 3e-3,
        params.stiffness,
    )?;
    if engaged(session, frame, search) {
        return Ok(true);
    }
    if !touched {
        return Ok(false);
    }
    let stiffness = params.sweep_stiffness;
    let press_z = measured_rel(session, frame).translation.z
        - params.sweep_press_force_n / stiffness[2].max(1e-9);
    let amplitude = params.yaw_sweep_deg.to_radians();
    let rate = params.yaw_speed_deg_s.to_radians() * session.control_period_s;
    let mut yaw: f64 = 0.0;
    for goal in [direction * amplitude, -direction * amplitude, 0.0] {
        while (goal - yaw).abs() > 1e-12 {
            yaw += (goal - yaw).clamp(-rate, rate);
            let target = frame * primitives::setpoint([xy.x, xy.y, press_z], [0.0, 0.0, yaw]);
            session.impedance(target, stiffness)?;
            if engaged(session, frame, search) {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::part::{PartKind, PartSpec};

    #[test]
    fn the_centre_is_where_both_projections_meet() {
        let d1 = Vector2::new(1.0, 0.0);
        let d2 = Vector2::new(0.6, 0.8);
        let centre = Vector2::new(2.0e-3, -3.0e-3);
        let along = [centre.dot(&d1), centre.dot(&d2)];
        let found = centre_from_projections(d1, d2, along).unwrap();
        assert!((found - centre).norm() < 1e-15);
        assert!(centre_from_projections(d1, d1, along).is_none());
    }

    #[test]
    fn scans_point_at_an_outermost_vertex_and_roughly_square_to_it() {
        // The cross's outermost vertices are its arms' corners, (13, 4) and its images:
        // 17.1 deg from an axis.
        let part = Part::build(&PartSpec::builtin(PartKind::Cross, 0.1)).unwrap();
        let [a, b] = scan_directions(&part);
        let corner = 4f64.atan2(13.0).to_degrees();
        let near_corner = |deg: f64| {
            (0..8).any(|k| {
                let image = f64::from(k / 2) * 90.0 + if k % 2 == 0 { corner } else { 90.0 - corner };
                ((deg - image).rem_euclid(360.0)).min((image - deg).rem_euclid(360.0)) < 1e-6
            })
        };
        assert!(near_corner(a) && near_corner(b), "{a} {b}");
        let turn = (b - a).rem_euclid(180.0);
        assert!((turn - 90.0).abs() < 40.0, "{a} {b}");
        // The start clears the error box along the scan, plus clearance and 1 mm.
        let start = scan_start([a, b], 5.0, 0.1);
        let worst = [a, b]
            .iter()
            .map(|d| 5.0 * (d.to_radians().cos().abs() + d.to_radians().sin().abs()))
            .fold(0.0, f64::max);
        assert!((start - worst - 1.1).abs() < 1e-12);
        assert!(worst > 5.0 && worst <= 5.0 * 2f64.sqrt() + 1e-12);
    }

    #[test]
    fn tilting_towards_a_direction_lowers_that_side() {
        let d = Vector2::new(0.6, -0.8);
        let tilt = tilt_towards(d, 0.1);
        let side = tilt * Vector3::new(d.x, d.y, 0.0);
        assert!(side.z < -0.09, "{side}");
        let other = tilt * Vector3::new(-d.x, -d.y, 0.0);
        assert!(other.z > 0.09, "{other}");
    }
}
