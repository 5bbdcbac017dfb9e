#![allow(clippy::unwrap_used)]

use super::face::{face_frame, fit_plane};
use super::stylus::{CLEAR_MM, Glide, Halt, Pace, Prober, SMOOTH_STRETCH, tilt_towards};
use super::*;
use crate::part::profile::Point2;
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
        let (d, corner) = crate::search::mouth::stylus(profile, 3.25, *direction, 0.0);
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
