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

use std::f64::consts::FRAC_PI_2;

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};
use serde::{Deserialize, Serialize};

use super::SearchParams;
use super::dips::DipPlanner;
use super::mouth::{MouthFit, MouthModel, MouthObservation, stylus, trace_directions};
use super::spiral::spiral_search;
use crate::part::Part;
use crate::part::profile::Point2;
use crate::pose::local_translation;
use crate::primitives::{self, measured_rel};
use crate::session::{Session, Stop};

/// Scenario section `search.probe`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProbeParams {
    /// Tilt of the peg against the face while touching and tracing, deg: larger than the
    /// hole's tilt error, so the same corner stays lowest.
    pub tilt_deg: f64,
    /// Touches on the top face that measure its plane: 3 or 4, on the estimate's
    /// diagonals.
    pub face_touches: usize,
    /// How far beyond the hole outline's farthest vertex the touches land, mm: more than
    /// the position error plus the corner's shift under the tilt error.
    pub touch_margin_mm: f64,
    /// Depth of the stylus corner below the face while tracing, mm.
    pub dip_depth_mm: f64,
    /// Directions of the traces from the estimated centre, deg in the estimate's frame;
    /// empty (the default): four at right angles, turned so the corners that lead are
    /// the part's sharpest ([`super::mouth::trace_directions`]).
    pub directions_deg: Vec<f64>,
    /// More directions, traced only when the first ones leave the fit ambiguous
    /// (another pose explains them within `max_fit_rms_mm`) or short of contacts;
    /// empty: the next best four.
    pub extra_directions_deg: Vec<f64>,
    /// Longest trace outwards, mm, and sideways, mm.
    pub max_trace_mm: f64,
    pub max_sideways_mm: f64,
    pub trace_speed_mm_s: f64,
    /// Speed of the moves between touches and traces.
    pub move_speed_mm_s: f64,
    /// Sensed force in the face's plane that marks a wall, N.
    pub wall_force_n: f64,
    /// How far the stylus backs off from each wall, mm.
    pub back_off_mm: f64,
    /// Impedance while touching and tracing, tool frame.
    pub stiffness: [f64; 6],
    /// The fit's search box around the estimate (x mm, y mm, yaw deg) and its grid step.
    pub fit_range: [f64; 3],
    pub fit_step: [f64; 3],
    /// The fit is trusted when its residual is below this, mm; otherwise the search falls
    /// back to the spiral about the original estimate.
    pub max_fit_rms_mm: f64,
    /// The spiral about the fit when the upright peg does not drop in: pitch and radius
    /// (mm), yaw oscillation (deg).
    pub fine_pitch_mm: f64,
    pub fine_radius_mm: f64,
    pub fine_yaw_deg: f64,
    /// Hold above the mouth, upright on the fit, before descending, s. The compliant arm
    /// is still settling from the turn out of the tilt: at 0.2 s the hexagon's tip landed
    /// 0.45 mm off a fit that was right to 0.004 mm and friction held it there
    /// (docs/results.md).
    pub upright_settle_s: f64,
}

impl Default for ProbeParams {
    fn default() -> Self {
        Self {
            tilt_deg: 20.0,
            face_touches: 3,
            touch_margin_mm: 12.0,
            dip_depth_mm: 1.0,
            directions_deg: Vec::new(),
            extra_directions_deg: Vec::new(),
            max_trace_mm: 25.0,
            max_sideways_mm: 12.0,
            trace_speed_mm_s: 6.0,
            move_speed_mm_s: 40.0,
            wall_force_n: 1.2,
            back_off_mm: 0.3,
            stiffness: [1000.0, 1000.0, 4000.0, 100.0, 100.0, 100.0],
            fit_range: [7.0, 7.0, 7.0],
            fit_step: [0.5, 0.5, 1.0],
            max_fit_rms_mm: 0.05,
            fine_pitch_mm: 0.1,
            fine_radius_mm: 0.6,
            fine_yaw_deg: 0.5,
            upright_settle_s: 1.0,
        }
    }
}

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

/// Rotation tilting the peg by `tilt` so that its points along `direction` go down.
fn tilt_towards(direction: &Vector3<f64>, tilt: f64) -> UnitQuaternion<f64> {
    let axis = Vector3::z().cross(direction);
    match Unit::try_new(axis, 1e-12) {
        Some(axis) => UnitQuaternion::from_axis_angle(&axis, tilt),
        None => UnitQuaternion::identity(),
    }
}

/// The plane through `points` (least squares), normal towards `up`: `(normal, offset)`
/// with `normal . p = offset` on the plane.
fn fit_plane(points: &[Vector3<f64>], up: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let centroid = points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p - centroid) * (p - centroid).transpose())
        .sum();
    let eigen = scatter.symmetric_eigen();
    let smallest = eigen.eigenvalues.imin();
    let mut normal: Vector3<f64> = eigen.eigenvectors.column(smallest).into_owned();
    if normal.dot(up) < 0.0 {
        normal = -normal;
    }
    (normal, normal.dot(&centroid))
}

/// The frame on the plane `normal . p = offset` under the estimate's origin, with z the
/// normal and x the estimate's x projected onto the plane.
fn face_frame(estimate: &Isometry3<f64>, normal: &Vector3<f64>, offset: f64) -> Isometry3<f64> {
    let o = estimate.translation.vector;
    let origin = o - normal * (normal.dot(&o) - offset);
    let ex = estimate.rotation * Vector3::x();
    let x = (ex - normal * ex.dot(normal)).normalize();
    let y = normal.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, *normal]));
    Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

struct Prober<'p> {
    params: &'p ProbeParams,
    search: &'p SearchParams,
    /// The stylus corner, peg frame (mm), and the peg's orientation in the frame that
    /// makes it lowest (see [`Self::aim`]).
    corner: Vector3<f64>,
    rotation: UnitQuaternion<f64>,
    tilt_rad: f64,
    cap_mm: f64,
    /// The peg's end-face outline, peg frame (mm).
    profile: Vec<Point2>,
    deadline_s: f64,
    free: Vec<Isometry3<f64>>,
}

/// How a glide ended.
enum Glide {
    Arrived,
    /// Stopped by contact; the measured peg pose (base frame) and the sensed force in the
    /// glide's frame.
    Stopped(Isometry3<f64>, Vector3<f64>),
    OutOfTime,
}

/// How a glide's target moves along its line.
#[derive(Clone, Copy)]
enum Pace {
    /// At the glide's speed throughout: traces and touches, which meet the part at a
    /// known speed.
    Steady,
    /// Minimum-jerk, starting and ending at rest, [`SMOOTH_STRETCH`] times as long: the
    /// moves in free space. A constant-speed move starts and stops with a jolt that the
    /// compliant arm answers with millimetres of swing.
    Smooth,
}

impl Pace {
    /// The fraction of the way at `fraction` of the glide's time.
    fn progress(self, fraction: f64) -> f64 {
        match self {
            Self::Steady => fraction,
            Self::Smooth => {
                let t = fraction;
                t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
            }
        }
    }
}

/// How much longer a [`Pace::Smooth`] glide takes than a steady one: its peak speed is
/// 1.875 / this times the nominal.
const SMOOTH_STRETCH: f64 = 1.5;

#[derive(Clone, Copy)]
enum Halt {
    Never,
    /// The contact flag (any direction).
    Contact,
    /// Sensed force in the frame's xy plane above this, N.
    Wall(f64),
}

impl Prober<'_> {
    /// Chooses the stylus for tracing along `direction_deg` (frame): the corner that
    /// leads with the peg tilted that way. (Tracing away from the tilt, the rising end
    /// face would meet the mouth's edge first and ride up onto the face.) The peg keeps
    /// its yaw: turning it about its axis as well, which would let a sharper corner lead,
    /// left the arm tens of millimetres off its target in MuJoCo.
    fn aim(&mut self, direction_deg: f64) {
        let (d, corner) = stylus(&self.profile, self.cap_mm, direction_deg, AIM_WINDOW_DEG);
        let turn = direction_deg.to_radians() - d.y.atan2(d.x);
        self.rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn)
            * tilt_towards(&d, self.tilt_rad);
        self.corner = Vector3::new(corner[0], corner[1], 0.0);
    }

    /// The peg tip's pose (frame-relative, m) that puts the stylus corner at `point` (mm).
    fn stylus_rel(&self, point: &Vector3<f64>) -> Isometry3<f64> {
        let tip = (point - self.rotation * self.corner) * 1e-3;
        Isometry3::from_parts(Translation3::from(tip), self.rotation)
    }

    /// The stylus corner's measured position in `frame` (mm).
    fn stylus_at(&self, session: &Session<'_>, frame: &Isometry3<f64>) -> Vector3<f64> {
        let peg = measured_rel(session, frame);
        (peg * Point3::from(self.corner * 1e-3)).coords * 1e3
    }

    /// Moves the stylus target in a straight line to `to` (mm, `frame`) at `speed_mm_s`
    /// and `pace`, stopping early on `halt`; a trace ([`Halt::Wall`]) samples the free
    /// poses on the way.
    fn glide(
        &mut self,
        session: &mut Session<'_>,
        frame: &Isometry3<f64>,
        to: Vector3<f64>,
        speed_mm_s: f64,
        halt: Halt,
        pace: Pace,
    ) -> Result<Glide, Stop> {
        let goal = self.stylus_rel(&to);
        self.glide_tip(session, frame, goal, speed_mm_s, halt, pace)
    }

    /// Moves the tip target in a straight line (and the shortest turn) to `goal`
    /// (frame-relative, m), as [`Self::glide`].
    fn glide_tip(
        &mut self,
        session: &mut Session<'_>,
        frame: &Isometry3<f64>,
        goal: Isometry3<f64>,
        speed_mm_s: f64,
        halt: Halt,
        pace: Pace,
    ) -> Result<Glide, Stop> {
        let start = frame.inverse() * session.target;
        // A trace samples the free poses it passes: where the walls are not.
        let record_free = matches!(halt, Halt::Wall(_));
        // A turn counts as the distance a point 25 mm out travels.
        let distance = ((goal.translation.vector - start.translation.vector).norm() * 1e3)
            .max(start.rotation.angle_to(&goal.rotation) * 25.0);
        let stretch = match pace {
            Pace::Steady => 1.0,
            Pace::Smooth => SMOOTH_STRETCH,
        };
        let steps = ((stretch * distance / speed_mm_s) / session.control_period_s)
            .ceil()
            .max(1.0) as usize;
        let sample_every = ((FREE_SAMPLE_S / session.control_period_s).round() as usize).max(1);
        for k in 1..=steps {
            if session.time_s() > self.deadline_s {
                return Ok(Glide::OutOfTime);
            }
            let rel = start.lerp_slerp(&goal, pace.progress(k as f64 / steps as f64));
            let state = session.impedance(frame * rel, self.params.stiffness)?;
            let force = frame.rotation.inverse()
                * Vector3::new(state.wrench[0], state.wrench[1], state.wrench[2]);
            let stopped = match halt {
                Halt::Never => false,
                Halt::Contact => state.contact,
                // A stylus riding up the mouth's edge shows as vertical force first.
                Halt::Wall(limit) => {
                    force.xy().norm() > limit || force.z.abs() > EDGE_FACTOR * limit
                }
            };
            if stopped {
                return Ok(Glide::Stopped(session.state.peg, force));
            }
            // Free means no sensed contact and the stylus at its commanded depth: a
            // stylus riding up the mouth's edge below the wall force is touching (PyBullet,
            // gear, seed 1, trial 66: two such samples overlapped the true walls by
            // 0.75-1.06 mm and pulled the fit 1.7 deg off).
            if record_free && k % sample_every == 0 && !session.state.contact {
                let corner = Point3::from(self.corner * 1e-3);
                let commanded_z = (rel * corner).z;
                let measured_z = ((frame.inverse() * session.state.peg) * corner).z;
                if (measured_z - commanded_z).abs() * 1e3 <= DEPTH_TOLERANCE_MM {
                    self.free.push(session.state.peg);
                }
            }
        }
        Ok(Glide::Arrived)
    }

    fn hold(&self, session: &mut Session<'_>, seconds: f64) -> Result<(), Stop> {
        let target = session.target;
        for _ in 0..(seconds / session.control_period_s).ceil() as usize {
            session.impedance(target, self.params.stiffness)?;
        }
        Ok(())
    }

    /// Touches the face with the stylus around the estimate; the contact points (base
    /// frame, m, the lowest corner under the plane found) and the plane.
    fn measure_face(
        &mut self,
        session: &mut Session<'_>,
        estimate: &Isometry3<f64>,
        touch_radius_mm: f64,
    ) -> Result<Option<(Vector3<f64>, f64, usize)>, Stop> {
        let p = self.params;
        let above = TOUCH_START_MM;
        let mut touches: Vec<Isometry3<f64>> = Vec::new();
        // On the diagonals, where a square block reaches farthest (three or four of them).
        for k in 0..p.face_touches.clamp(3, 4) {
            let a = (45.0 + 90.0 * k as f64).to_radians();
            let point = Vector3::new(touch_radius_mm * a.cos(), touch_radius_mm * a.sin(), above);
            let here = self.stylus_at(session, estimate);
            let lifted = here.z.max(above);
            if let Glide::OutOfTime = self.glide(
                session,
                estimate,
                Vector3::new(here.x, here.y, lifted),
                p.move_speed_mm_s,
                Halt::Never,
                Pace::Smooth,
            )? {
                return Ok(None);
            }
            if let Glide::OutOfTime = self.glide(
                session,
                estimate,
                point,
                p.move_speed_mm_s,
                Halt::Never,
                Pace::Smooth,
            )? {
                return Ok(None);
            }
            let bottom = point - Vector3::new(0.0, 0.0, above + TOUCH_BELOW_MM);
            match self.glide(
                session,
                estimate,
                bottom,
                TOUCH_SPEED_MM_S,
                Halt::Contact,
                Pace::Steady,
            )? {
                Glide::OutOfTime => return Ok(None),
                Glide::Arrived => continue, // nothing there (off the block): skip it
                Glide::Stopped(..) => {
                    self.hold(session, TOUCH_SETTLE_S)?;
                    touches.push(session.state.peg);
                }
            }
            self.glide(
                session,
                estimate,
                point,
                p.move_speed_mm_s,
                Halt::Never,
                Pace::Smooth,
            )?;
        }
        if touches.len() < 3 {
            return Ok(None);
        }
        // The same corner touched every time; which one is lowest depends on the plane,
        // so find both together.
        let profile: Vec<Vector3<f64>> = self
            .profile
            .iter()
            .map(|v| Vector3::new(v[0], v[1], 0.0) * 1e-3)
            .collect();
        let mut normal = estimate.rotation * Vector3::z();
        let mut offset = 0.0;
        for _ in 0..3 {
            let points: Vec<Vector3<f64>> = touches
                .iter()
                .map(|t| {
                    profile
                        .iter()
                        .map(|v| (t * Point3::from(*v)).coords)
                        .min_by(|a, b| a.dot(&normal).total_cmp(&b.dot(&normal)))
                        .unwrap_or(t.translation.vector)
                })
                .collect();
            (normal, offset) = fit_plane(&points, &(estimate.rotation * Vector3::z()));
        }
        Ok(Some((normal, offset, touches.len())))
    }
}

/// A trace also stops when the vertical force exceeds this many times the wall force.
const EDGE_FACTOR: f64 = 2.0;
/// Shortest hold above each dip point before lowering the stylus, s; the settle
/// ([`SETTLED`]) is what makes it dip where planned (the compliant arm lags a fast move
/// by millimetres). A fixed 0.3 s hold did that before the settle existed.
const DIP_SETTLE_S: f64 = 0.1;
/// When a peg held in free space counts as at its target: well inside the 3.5 mm
/// clearance above the face and the dip's 0.15 mm depth tolerance.
const SETTLED: primitives::Settled = primitives::Settled {
    position_m: 2e-4,
    angle_rad: 0.5 * std::f64::consts::PI / 180.0,
    for_s: 0.05,
};
/// The longest settle, s: then the search goes on from wherever the peg is.
const SETTLE_MAX_S: f64 = 1.5;
/// Sim time between the free poses sampled while tracing, s.
const FREE_SAMPLE_S: f64 = 0.25;
/// Height above the estimated face at which each touch starts, and how far below it
/// it may go, mm: the face under a touch point 25 mm out is up to 3 mm off the
/// estimate's for a 7 deg tilt error.
const TOUCH_START_MM: f64 = 6.0;
const TOUCH_BELOW_MM: f64 = 6.0;
/// Speed of every move that may meet the part, mm/s. MuJoCo's contact behaves as a
/// critically damped spring with the 2 ms time constant, so an impact at v sinks about
/// v x 2 ms / e: 7 mm/s keeps a touch near 5 um, within a tenth of the cross's clearance
/// (10 mm/s peaked at 10 um).
const TOUCH_SPEED_MM_S: f64 = 7.0;
/// Hold at each touch before reading the pose, s.
const TOUCH_SETTLE_S: f64 = 0.15;
/// How far (deg) the stylus direction may turn from a trace direction.
const AIM_WINDOW_DEG: f64 = 0.0;
/// How far from its planned depth a lowered stylus may be, mm.
const DEPTH_TOLERANCE_MM: f64 = 0.15;
/// Height of the stylus above the face when it moves over it, mm: at 40 mm/s the
/// compliant arm sags up to 2 mm below its target (cross, MuJoCo), and at 1.5 mm the
/// stylus scraped the face at speed (32 um penetration, a third of the cross's clearance).
const CLEAR_MM: f64 = 3.5;
/// How much higher than [`CLEAR_MM`] the peg turns between trace directions, mm, and
/// how fast (a point 25 mm out, mm/s): the turn swings the compliant arm, and the swing
/// outlasts it. At the move speed (40 mm/s) and [`CLEAR_MM`] the tip swung 9 mm aside and
/// 2.9 mm down 0.3 s after a 90 deg turn of the tilt's heading, the tilt 3.5 deg past its
/// target, and the end face struck the block (cross, PyBullet, seed 1, trial 76: 0.016
/// mm); half the speed halves the swing (measured without the search: 8.6 -> 4.2 mm).
const TURN_MARGIN_MM: f64 = 8.0;
const TURN_SPEED_MM_S: f64 = 20.0;
/// Where a dip slows to the touch speed, mm above the face.
const NEAR_FACE_MM: f64 = 1.5;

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

/// A wall pushes mostly sideways; a stop with more vertical force than that is the peg
/// riding on the mouth's edge, which the walls-only fit would misread: the trace stops
/// there, but the pose is not used.
fn is_wall(force_in_face: &Vector3<f64>) -> bool {
    force_in_face.xy().norm() > force_in_face.z.abs()
}

/// Dips tried at most before the search falls back to the spiral.
const DIP_POINT_COUNT: usize = 16;

/// Contacts whose tips are closer than this are one contact, m.
const SAME_CONTACT_M: f64 = 2e-5;

/// Contacts the fit needs at least: three unknowns.
const MIN_CONTACTS: usize = 4;

/// Fewer contacts than this (after outliers) get the extra directions traced too: five
/// contacts fitted the gear exactly at 9.9 deg off in yaw (MuJoCo, seed 1, trial 41).
const FEW_CONTACTS: usize = 6;

impl Prober<'_> {
    /// The mouth fit to `contacts` and the free poses seen so far; none with fewer than
    /// [`MIN_CONTACTS`].
    fn fit(
        &self,
        model: &MouthModel,
        face: &Isometry3<f64>,
        contacts: &[Isometry3<f64>],
    ) -> Option<MouthFit> {
        // The same contact twice (a stylus that could not move off a wall) says nothing
        // new and would outweigh the others.
        let mut distinct: Vec<Isometry3<f64>> = Vec::new();
        for c in contacts {
            if distinct
                .iter()
                .all(|d| (d.translation.vector - c.translation.vector).norm() > SAME_CONTACT_M)
            {
                distinct.push(*c);
            }
        }
        let contacts = distinct;
        if contacts.len() < MIN_CONTACTS {
            return None;
        }
        let in_face = |pose: &Isometry3<f64>| {
            let mut rel = face.inverse() * pose;
            rel.translation.vector *= 1e3;
            model.section(&rel)
        };
        let observations: Vec<MouthObservation> = contacts
            .iter()
            .map(|c| MouthObservation {
                section: in_face(c),
                touching: true,
            })
            .chain(self.free.iter().map(|f| MouthObservation {
                section: in_face(f),
                touching: false,
            }))
            .collect();
        let p = self.params;
        Some(model.fit(&observations, [0.0; 3], p.fit_range, p.fit_step))
    }

    /// From the dipped stylus at `centre`, traces the walls along `directions` (deg, face
    /// frame) and sideways from each; the contact poses (base frame). Ends in the mouth
    /// where the last trace stopped: every caller lifts next. Inside the mouth it moves
    /// only at the trace speed, since a fast move there lags the arm into a wall.
    fn trace(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        centre: Vector3<f64>,
        directions: &[f64],
    ) -> Result<Vec<Isometry3<f64>>, Stop> {
        let p = self.params;
        let dip = -p.dip_depth_mm;
        let mut contacts = Vec::new();
        for degrees in directions {
            // Lift, turn the stylus towards the trace, dip again at the centre.
            self.lift(session, face)?;
            self.turn_to(session, face, *degrees)?;
            let Some(centre) = self.lower(session, face, [centre.x, centre.y])? else {
                continue; // the cap would sit on the face here: skip this direction
            };
            let a = degrees.to_radians();
            let out = Vector3::new(a.cos(), a.sin(), 0.0);
            let side = Vector3::new((a + FRAC_PI_2).cos(), (a + FRAC_PI_2).sin(), 0.0);
            let far = centre + out * p.max_trace_mm;
            let wall = match self.glide(
                session,
                face,
                far,
                p.trace_speed_mm_s,
                Halt::Wall(p.wall_force_n),
                Pace::Steady,
            )? {
                Glide::OutOfTime => return Ok(contacts),
                Glide::Arrived => None,
                Glide::Stopped(pose, force) => Some((pose, force)),
            };
            let Some((pose, force)) = wall else {
                continue; // no wall within reach: the next direction lifts from here
            };
            if is_wall(&force) {
                contacts.push(pose);
            }
            let mut at_wall = self.stylus_at(session, face) - out * p.back_off_mm;
            at_wall.z = dip;
            for sign in [1.0, -1.0] {
                // Backed off the wall, then (second side) back from the first side's trace.
                self.glide(
                    session,
                    face,
                    at_wall,
                    p.trace_speed_mm_s,
                    Halt::Never,
                    Pace::Smooth,
                )?;
                let to = at_wall + side * (sign * p.max_sideways_mm);
                match self.glide(
                    session,
                    face,
                    to,
                    p.trace_speed_mm_s,
                    Halt::Wall(p.wall_force_n),
                    Pace::Steady,
                )? {
                    Glide::OutOfTime => return Ok(contacts),
                    Glide::Arrived => {}
                    Glide::Stopped(pose, force) => {
                        if is_wall(&force) {
                            contacts.push(pose);
                        }
                        let mut off = self.stylus_at(session, face) - side * (sign * p.back_off_mm);
                        off.z = dip;
                        self.glide(
                            session,
                            face,
                            off,
                            p.trace_speed_mm_s,
                            Halt::Never,
                            Pace::Smooth,
                        )?;
                    }
                }
            }
        }
        Ok(contacts)
    }

    /// Lowers the stylus below the face at `point` (mm, face frame); where it is (at the
    /// dip depth), or none if the face holds it up or the budget is spent.
    fn dip_at(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        point: [f64; 2],
    ) -> Result<Option<Vector3<f64>>, Stop> {
        self.lift(session, face)?;
        if session.time_s() > self.deadline_s {
            return Ok(None);
        }
        self.lower(session, face, point)
    }

    /// Raises the stylus straight up to [`CLEAR_MM`] above the face (or leaves it where
    /// it is, if higher). A lift runs to its end even past the deadline: whatever comes
    /// next moves the peg sideways, and with the budget spent during a dip the insertion's
    /// first move dragged the stylus out through the mouth's wall (PyBullet, cross, seed
    /// 1, trial 58: 16 % of the clearance).
    fn lift(&mut self, session: &mut Session<'_>, face: &Isometry3<f64>) -> Result<Glide, Stop> {
        let here = self.stylus_at(session, face);
        let up = Vector3::new(here.x, here.y, here.z.max(CLEAR_MM));
        let deadline_s = std::mem::replace(&mut self.deadline_s, f64::INFINITY);
        let glide = self.glide(
            session,
            face,
            up,
            self.params.move_speed_mm_s,
            Halt::Never,
            Pace::Smooth,
        );
        self.deadline_s = deadline_s;
        glide
    }

    /// Aims the stylus along `direction_deg` ([`Self::aim`]) by turning the peg about its
    /// tip, raised first so that no point of the end face comes lower than [`CLEAR_MM`] +
    /// [`TURN_MARGIN_MM`] above the face whatever the orientation on the way, turned
    /// slowly ([`TURN_SPEED_MM_S`]) and held until the arm is at rest again. (Turning while gliding, the far side of the cross dipped into the
    /// mouth and struck its wall: 0.029 mm on PyBullet, seed 1, trial 64. A 90 deg turn of
    /// the tilt's heading in 0.45 s swings the tip 5-9 mm off its target on either
    /// engine, the more the stiffer the rotation: glide on before it settles and the
    /// swing carries the peg into the face.)
    fn turn_to(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        direction_deg: f64,
    ) -> Result<(), Stop> {
        let before = self.rotation;
        self.aim(direction_deg);
        if before.angle_to(&self.rotation) < 1e-9 {
            return Ok(());
        }
        let mut tip = (face.inverse() * session.target).translation.vector;
        let reach_m = self
            .profile
            .iter()
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max)
            * 1e-3;
        let clear_m = (CLEAR_MM + TURN_MARGIN_MM) * 1e-3 + reach_m * self.tilt_rad.sin();
        if tip.z < clear_m {
            tip.z = clear_m;
            let raised = Isometry3::from_parts(Translation3::from(tip), before);
            let move_speed = self.params.move_speed_mm_s;
            self.glide_tip(session, face, raised, move_speed, Halt::Never, Pace::Smooth)?;
        }
        let turned = Isometry3::from_parts(Translation3::from(tip), self.rotation);
        self.glide_tip(
            session,
            face,
            turned,
            TURN_SPEED_MM_S,
            Halt::Never,
            Pace::Smooth,
        )?;
        self.settle(session, SETTLED, 0.0)?;
        Ok(())
    }

    /// Holds the target (free space) until the peg is `settled` there: at least `min_s`,
    /// at most [`SETTLE_MAX_S`].
    fn settle(
        &self,
        session: &mut Session<'_>,
        settled: primitives::Settled,
        min_s: f64,
    ) -> Result<bool, Stop> {
        primitives::settle(session, self.params.stiffness, settled, min_s, SETTLE_MAX_S)
    }

    /// Moves the stylus (lifted) over `xy` and lowers it to the dip depth; where it is
    /// then (mm, face frame, at the planned depth), or none if the face or the mouth's
    /// edge held it up.
    fn lower(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        [x, y]: [f64; 2],
    ) -> Result<Option<Vector3<f64>>, Stop> {
        let p = self.params;
        let above = Vector3::new(x, y, CLEAR_MM);
        if let Glide::OutOfTime = self.glide(
            session,
            face,
            above,
            p.move_speed_mm_s,
            Halt::Never,
            Pace::Smooth,
        )? {
            return Ok(None);
        }
        self.settle(session, SETTLED, DIP_SETTLE_S)?;
        // The face's height is measured by now: fast to just above it, slow through it.
        let near = Vector3::new(x, y, NEAR_FACE_MM);
        if !matches!(
            self.glide(
                session,
                face,
                near,
                p.move_speed_mm_s,
                Halt::Contact,
                Pace::Smooth
            )?,
            Glide::Arrived
        ) {
            return Ok(None);
        }
        let down = Vector3::new(x, y, -p.dip_depth_mm);
        if !matches!(
            self.glide(
                session,
                face,
                down,
                TOUCH_SPEED_MM_S,
                Halt::Contact,
                Pace::Steady
            )?,
            Glide::Arrived
        ) {
            return Ok(None);
        }
        self.hold(session, TOUCH_SETTLE_S)?;
        let at = self.stylus_at(session, face);
        // Resting on the mouth's edge reads as a stylus short of its depth, with or
        // without enough force to set the contact flag.
        if session.state.contact || (at.z + p.dip_depth_mm).abs() > DEPTH_TOLERANCE_MM {
            return Ok(None);
        }
        Ok(Some(Vector3::new(at.x, at.y, -p.dip_depth_mm)))
    }

    /// Lifts the stylus, stands the peg upright on the estimate's axis above the mouth,
    /// and lowers it in; a small spiral about the estimate if it does not drop.
    fn insert(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        estimate: &Isometry3<f64>,
    ) -> Result<bool, Stop> {
        let p = self.params;
        let s = self.search;
        self.lift(session, face)?;
        let above = local_translation(0.0, 0.0, (CLEAR_MM + 1.0) * 1e-3);
        primitives::move_to(
            session,
            estimate,
            &above,
            p.move_speed_mm_s * 1e-3,
            p.upright_settle_s,
            s.stiffness,
        )?;
        let travel = above.translation.z + (s.engage_depth_mm + 2.0) * 1e-3;
        primitives::descend_until_contact(
            session,
            estimate,
            &above,
            s.approach_speed_mm_s * 1e-3,
            travel,
            s.stiffness,
        )?;
        let engage = s.engage_depth_mm * 1e-3;
        if measured_rel(session, estimate).translation.z < -engage {
            return Ok(true);
        }
        let remaining = self.deadline_s - session.time_s();
        if remaining <= 0.0 {
            return Ok(false);
        }
        let fine = SearchParams {
            pitch_mm: p.fine_pitch_mm,
            max_radius_mm: p.fine_radius_mm,
            speed_mm_s: FINE_SPEED_MM_S,
            tilt_amplitude_deg: [0.0, 0.0, p.fine_yaw_deg],
            max_time_s: remaining,
            ..s.clone()
        };
        spiral_search(session, estimate, &fine)
    }

    /// The spiral about the original estimate for what is left of the budget; lifted
    /// off the `face` first, once it is measured (a trace ends in the mouth, a failed dip
    /// on the face).
    fn fall_back(
        &mut self,
        session: &mut Session<'_>,
        hole_estimate: &Isometry3<f64>,
        face: Option<&Isometry3<f64>>,
    ) -> Result<bool, Stop> {
        if let Some(face) = face {
            self.lift(session, face)?;
        }
        let remaining = self.deadline_s - session.time_s();
        if remaining <= 0.0 {
            return Ok(false);
        }
        let start = self.search.start_pose(hole_estimate);
        primitives::move_to(
            session,
            &Isometry3::identity(),
            &start,
            self.params.move_speed_mm_s * 1e-3,
            0.2,
            self.search.stiffness,
        )?;
        let rest = SearchParams {
            max_time_s: self.deadline_s - session.time_s(),
            ..self.search.clone()
        };
        super::spiral::spiral_from_above(session, hole_estimate, &rest)
    }
}

/// Speed along the fine spiral, mm/s: it crosses the gear's 0.6 mm capture in 0.2 s.
const FINE_SPEED_MM_S: f64 = 3.0;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::part::{PartKind, PartSpec};
    use crate::robot::{Command, ControlMode, Robot, RobotError, RobotState};
    use crate::session::Limits;

    fn ell() -> Part {
        let mut spec = PartSpec::builtin(PartKind::Polygon, 0.5);
        spec.polygon = Some(vec![
            [-10.0, -10.0],
            [10.0, -10.0],
            [10.0, -2.0],
            [-2.0, -2.0],
            [-2.0, 10.0],
            [-10.0, 10.0],
        ]);
        Part::build(&spec).unwrap()
    }

    /// The dip planner against the exact mouth as the oracle (a dip enters when the
    /// stylus section clears the true walls): on the L, from every offset of a grid over
    /// ±5 mm, ±5 deg and from seed 1's trials 10 and 21 (every deepest-first dip on the
    /// face), some dip enters within the 16 tried; at zero offset the first does.
    #[test]
    fn the_planned_dips_find_the_mouth_on_the_l_from_anywhere_in_the_box() {
        let part = ell();
        let model = MouthModel::new(&part);
        let params = ProbeParams::default();
        let search = SearchParams::default();
        let tilt = params.tilt_deg.to_radians();
        let mut prober = Prober {
            params: &params,
            search: &search,
            corner: Vector3::zeros(),
            rotation: UnitQuaternion::identity(),
            tilt_rad: tilt,
            cap_mm: params.dip_depth_mm / tilt.tan() + 0.5,
            profile: part.profile.vertices().to_vec(),
            deadline_s: 0.0,
            free: Vec::new(),
        };
        let (directions, _) = trace_directions(&prober.profile, prober.cap_mm);
        prober.aim(directions[0]);
        let stylus = |p: [f64; 2]| {
            let mut pose = prober.stylus_rel(&Vector3::new(p[0], p[1], -params.dip_depth_mm));
            pose.translation.vector *= 1e3;
            pose
        };
        let mut planner = DipPlanner::new(
            &model,
            part.hole_outline.vertices(),
            &stylus,
            params.fit_range,
        );
        // Dips until one enters the hole at `offset`: how many it took.
        let mut dips_to_enter = |offset: [f64; 3]| {
            planner.restart();
            for k in 1..=DIP_POINT_COUNT {
                let point = planner.next_dip()?;
                if model.clearance(&model.section(&stylus(point)), &offset) > 0.0 {
                    return Some(k);
                }
                planner.landed_on_face(point);
            }
            None
        };
        assert_eq!(dips_to_enter([0.0; 3]), Some(1));
        for offset in [[4.881, 2.478, -0.799], [4.120, 2.898, -2.006]] {
            assert!(dips_to_enter(offset).is_some(), "{offset:?}");
        }
        let mut missed = Vec::new();
        let mut most = 0;
        for i in -5..=5 {
            for j in -5..=5 {
                for yaw in [-5.0, -2.5, 0.0, 2.5, 5.0] {
                    let offset = [f64::from(i), f64::from(j), yaw];
                    match dips_to_enter(offset) {
                        Some(k) => most = most.max(k),
                        None => missed.push(offset),
                    }
                }
            }
        }
        assert!(missed.is_empty(), "{missed:?}");
        eprintln!("at most {most} dips");
    }

    /// The face's plane from three touches of one body point, tilted and offset.
    #[test]
    fn the_plane_through_the_touches_is_the_face() {
        let normal = Vector3::new(0.05, -0.08, 1.0).normalize();
        let offset = 0.1;
        let points: Vec<Vector3<f64>> = [[0.02, 0.02], [-0.02, 0.02], [-0.02, -0.02]]
            .iter()
            .map(|[x, y]| {
                // On the plane: solve normal . (x, y, z) = offset for z.
                let z = (offset - normal.x * x - normal.y * y) / normal.z;
                Vector3::new(*x, *y, z)
            })
            .collect();
        let (n, o) = fit_plane(&points, &Vector3::z());
        assert!(
            (n - normal).norm() < 1e-12 && (o - offset).abs() < 1e-12,
            "{n} {o}"
        );
        // The frame on it keeps the estimate's heading.
        let estimate = Isometry3::translation(0.0, 0.0, 0.2);
        let face = face_frame(&estimate, &n, o);
        assert!(((face.rotation * Vector3::z()) - normal).norm() < 1e-12);
        assert!((n.dot(&face.translation.vector) - o).abs() < 1e-12);
        // Its x is the estimate's x projected onto the face: in the plane of x and the
        // normal, forwards.
        let x = face.rotation * Vector3::x();
        assert!(
            x.dot(&normal.cross(&Vector3::x())).abs() < 1e-12 && x.x > 0.99,
            "{x}"
        );
    }

    /// Tilted towards a direction, the stylus corner is the peg's lowest point.
    #[test]
    fn the_stylus_corner_is_lowest_when_tilted() {
        let part = Part::build(&PartSpec::builtin(PartKind::Cross, 0.1)).unwrap();
        let profile = part.profile.vertices();
        let (first, extra) = trace_directions(profile, 3.25);
        assert_eq!((first.len(), extra.len()), (4, 4));
        for direction in first.iter().chain(&extra) {
            let (d, corner) = stylus(profile, 3.25, *direction, 0.0);
            let tilt = tilt_towards(&d, 20f64.to_radians());
            let height = |v: &[f64; 2]| (tilt * Vector3::new(v[0], v[1], 0.0)).z;
            let lowest = profile.iter().map(height).fold(f64::INFINITY, f64::min);
            assert!((height(&corner) - lowest).abs() < 1e-12, "{direction}");
        }
    }

    /// A prober holding the peg upright (its tip is the stylus), `profile` its outline.
    fn upright_prober<'p>(
        params: &'p ProbeParams,
        search: &'p SearchParams,
        profile: Vec<Point2>,
        deadline_s: f64,
    ) -> Prober<'p> {
        Prober {
            params,
            search,
            corner: Vector3::zeros(),
            rotation: UnitQuaternion::identity(),
            tilt_rad: 0.0,
            cap_mm: 1.0,
            profile,
            deadline_s,
            free: Vec::new(),
        }
    }

    /// A peg that goes where it is commanded, except that over one stretch of a trace
    /// along x it rides 0.3 mm high (up a mouth's edge) and over another the contact flag
    /// is up (touching a wall below the wall force).
    struct RidingArm {
        state: RobotState,
    }

    const RIDES_UP_MM: [f64; 2] = [2.5, 3.5];
    const TOUCHES_MM: [f64; 2] = [7.0, 8.0];

    fn within(x_mm: f64, [from, to]: [f64; 2]) -> bool {
        (from..=to).contains(&x_mm)
    }

    impl Robot for RidingArm {
        fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
            let ControlMode::CartesianImpedance { target, .. } = &command.mode else {
                return Err(RobotError::Backend("impedance only".into()));
            };
            let x_mm = target.translation.x * 1e3;
            self.state.time_s += command.duration_s;
            self.state.peg = *target;
            if within(x_mm, RIDES_UP_MM) {
                self.state.peg.translation.z += 3e-4;
            }
            self.state.contact = within(x_mm, TOUCHES_MM);
            Ok(self.state.clone())
        }
    }

    #[test]
    fn a_trace_keeps_as_free_only_poses_at_depth_and_out_of_contact() {
        let part = Part::build(&PartSpec::builtin(PartKind::Gear, 0.3)).unwrap();
        let params = ProbeParams::default();
        let search = SearchParams::default();
        let mut prober = upright_prober(&params, &search, part.profile.vertices().to_vec(), 100.0);
        let start = RobotState::at_rest(Isometry3::identity());
        let mut robot = RidingArm {
            state: start.clone(),
        };
        let mut session = Session::new(&mut robot, Limits::unlimited(), 0.004, 1.0, start);
        let frame = Isometry3::identity();
        let to = Vector3::new(10.0, 0.0, 0.0);
        let glide = prober.glide(
            &mut session,
            &frame,
            to,
            params.trace_speed_mm_s,
            Halt::Wall(params.wall_force_n),
            Pace::Steady,
        );
        assert!(matches!(glide, Ok(Glide::Arrived)));
        // A sample every 63 of the glide's 417 periods (0.25 s at 6 mm/s): samples 1 to 6,
        // less the second and fifth, where the peg was not free.
        let free_x: Vec<f64> = prober
            .free
            .iter()
            .map(|pose| pose.translation.x * 1e3)
            .collect();
        let expected = [1.0, 3.0, 4.0, 6.0].map(|k| k * 63.0 / 417.0 * 10.0);
        assert_eq!(free_x.len(), expected.len(), "{free_x:?}");
        for (x, e) in free_x.iter().zip(expected) {
            assert!((x - e).abs() < 1e-9, "{free_x:?} against {expected:?}");
        }
    }

    /// Records the targets it is sent; the peg goes exactly there.
    struct TargetLog {
        state: RobotState,
        targets: Vec<Vector3<f64>>,
    }

    impl Robot for TargetLog {
        fn command(&mut self, command: &Command) -> Result<RobotState, RobotError> {
            let ControlMode::CartesianImpedance { target, .. } = &command.mode else {
                return Err(RobotError::Backend("impedance only".into()));
            };
            self.state.time_s += command.duration_s;
            self.state.peg = *target;
            self.targets.push(target.translation.vector);
            Ok(self.state.clone())
        }
    }

    /// A free move starts and ends at rest, takes [`SMOOTH_STRETCH`] times as long as a
    /// steady one and peaks at 1.875 / that times its speed (the minimum-jerk profile).
    #[test]
    fn a_smooth_glide_starts_and_ends_at_rest() {
        let params = ProbeParams::default();
        let search = SearchParams::default();
        let steps_of = |pace: Pace| {
            let mut prober = upright_prober(&params, &search, Vec::new(), 100.0);
            let start = RobotState::at_rest(Isometry3::identity());
            let mut robot = TargetLog {
                state: start.clone(),
                targets: vec![Vector3::zeros()],
            };
            let mut session = Session::new(&mut robot, Limits::unlimited(), 0.004, 1.0, start);
            let to = Vector3::new(10.0, 0.0, 0.0);
            let frame = Isometry3::identity();
            prober
                .glide(&mut session, &frame, to, 40.0, Halt::Never, pace)
                .unwrap();
            let targets = robot.targets;
            targets
                .windows(2)
                .map(|w| (w[1] - w[0]).norm() * 1e3)
                .collect::<Vec<f64>>()
        };
        let steady = steps_of(Pace::Steady);
        let smooth = steps_of(Pace::Smooth);
        // 10 mm at 40 mm/s is 62.5 periods of 4 ms: 63 steady steps.
        assert_eq!(steady.len(), 63);
        assert_eq!(smooth.len(), (SMOOTH_STRETCH * 62.5f64).ceil() as usize);
        let nominal = 40.0 * 0.004;
        let (first, last) = (smooth[0], smooth[smooth.len() - 1]);
        assert!(
            first < 0.01 * nominal && last < 0.01 * nominal,
            "{first} {last}"
        );
        let peak = smooth.iter().copied().fold(0.0, f64::max);
        let expected_peak = 1.875 / SMOOTH_STRETCH * nominal;
        assert!(
            (peak - expected_peak).abs() < 0.01 * expected_peak,
            "{peak}"
        );
        assert!((smooth.iter().sum::<f64>() - 10.0).abs() < 1e-9);
    }

    /// With the budget spent while the stylus is dipped, a lift still takes it out of
    /// the mouth (and an ordinary glide does not move).
    #[test]
    fn a_lift_finishes_after_the_deadline() {
        let params = ProbeParams::default();
        let search = SearchParams::default();
        let mut prober = upright_prober(&params, &search, Vec::new(), 1.0);
        let dipped = Isometry3::translation(0.002, 0.0, -0.001);
        let start = RobotState {
            time_s: 5.0,
            ..RobotState::at_rest(dipped)
        };
        let mut robot = TargetLog {
            state: start.clone(),
            targets: Vec::new(),
        };
        let mut session = Session::new(&mut robot, Limits::unlimited(), 0.004, 1.0, start);
        session.target = dipped;
        let face = Isometry3::identity();
        let sideways = prober
            .glide(
                &mut session,
                &face,
                Vector3::new(10.0, 0.0, -1.0),
                40.0,
                Halt::Never,
                Pace::Smooth,
            )
            .unwrap();
        assert!(matches!(sideways, Glide::OutOfTime));
        assert_eq!(session.state.peg, dipped);
        let lift = prober.lift(&mut session, &face).unwrap();
        assert!(matches!(lift, Glide::Arrived));
        let stylus = prober.stylus_at(&session, &face);
        assert!(
            (stylus - Vector3::new(2.0, 0.0, CLEAR_MM)).norm() < 1e-9,
            "{stylus}"
        );
        assert_eq!(prober.deadline_s, 1.0);
    }
}
