//! Moving the stylus: the tilted peg's leading corner aimed, glided, held, lifted, turned and lowered into the mouth.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::ProbeParams;
use crate::part::profile::Point2;
use crate::primitives::{self, measured_rel};
use crate::search::SearchParams;
use crate::search::mouth::stylus;
use crate::session::{Session, Stop};

/// Rotation tilting the peg by `tilt` so that its points along `direction` go down.
pub(super) fn tilt_towards(direction: &Vector3<f64>, tilt: f64) -> UnitQuaternion<f64> {
    let axis = Vector3::z().cross(direction);
    match Unit::try_new(axis, 1e-12) {
        Some(axis) => UnitQuaternion::from_axis_angle(&axis, tilt),
        None => UnitQuaternion::identity(),
    }
}

pub(super) struct Prober<'p> {
    pub(super) params: &'p ProbeParams,
    pub(super) search: &'p SearchParams,
    /// The stylus corner, peg frame (mm), and the peg's orientation in the frame that
    /// makes it lowest (see [`Self::aim`]).
    pub(super) corner: Vector3<f64>,
    pub(super) rotation: UnitQuaternion<f64>,
    pub(super) tilt_rad: f64,
    pub(super) cap_mm: f64,
    /// The peg's end-face outline, peg frame (mm).
    pub(super) profile: Vec<Point2>,
    pub(super) deadline_s: f64,
    pub(super) free: Vec<Isometry3<f64>>,
}

/// How a glide ended.
pub(super) enum Glide {
    Arrived,
    /// Stopped by contact; the measured peg pose (base frame) and the sensed force in the
    /// glide's frame.
    Stopped(Isometry3<f64>, Vector3<f64>),
    OutOfTime,
}

/// How a glide's target moves along its line.
#[derive(Clone, Copy)]
pub(super) enum Pace {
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
    pub(super) fn progress(self, fraction: f64) -> f64 {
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
pub(super) const SMOOTH_STRETCH: f64 = 1.5;

#[derive(Clone, Copy)]
pub(super) enum Halt {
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
    pub(super) fn aim(&mut self, direction_deg: f64) {
        let (d, corner) = stylus(&self.profile, self.cap_mm, direction_deg, AIM_WINDOW_DEG);
        let turn = direction_deg.to_radians() - d.y.atan2(d.x);
        self.rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn)
            * tilt_towards(&d, self.tilt_rad);
        self.corner = Vector3::new(corner[0], corner[1], 0.0);
    }

    /// The peg tip's pose (frame-relative, m) that puts the stylus corner at `point` (mm).
    pub(super) fn stylus_rel(&self, point: &Vector3<f64>) -> Isometry3<f64> {
        let tip = (point - self.rotation * self.corner) * 1e-3;
        Isometry3::from_parts(Translation3::from(tip), self.rotation)
    }

    /// The stylus corner's measured position in `frame` (mm).
    pub(super) fn stylus_at(&self, session: &Session<'_>, frame: &Isometry3<f64>) -> Vector3<f64> {
        let peg = measured_rel(session, frame);
        (peg * Point3::from(self.corner * 1e-3)).coords * 1e3
    }

    /// Moves the stylus target in a straight line to `to` (mm, `frame`) at `speed_mm_s`
    /// and `pace`, stopping early on `halt`; a trace ([`Halt::Wall`]) samples the free
    /// poses on the way.
    pub(super) fn glide(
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

    /// A [`Self::glide`] through free space: at the move speed, minimum-jerk, to its end.
    pub(super) fn move_over(
        &mut self,
        session: &mut Session<'_>,
        frame: &Isometry3<f64>,
        to: Vector3<f64>,
    ) -> Result<Glide, Stop> {
        let speed_mm_s = self.params.move_speed_mm_s;
        self.glide(session, frame, to, speed_mm_s, Halt::Never, Pace::Smooth)
    }

    /// Moves the tip target in a straight line (and the shortest turn) to `goal`
    /// (frame-relative, m), as [`Self::glide`].
    pub(super) fn glide_tip(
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

    pub(super) fn hold(&self, session: &mut Session<'_>, seconds: f64) -> Result<(), Stop> {
        let target = session.target;
        for _ in 0..(seconds / session.control_period_s).ceil() as usize {
            session.impedance(target, self.params.stiffness)?;
        }
        Ok(())
    }
}

/// A trace also stops when the vertical force exceeds this many times the wall force.
pub(super) const EDGE_FACTOR: f64 = 2.0;
/// Shortest hold above each dip point before lowering the stylus, s; the settle
/// ([`SETTLED`]) is what makes it dip where planned (the compliant arm lags a fast move
/// by millimetres). A fixed 0.3 s hold did that before the settle existed.
pub(super) const DIP_SETTLE_S: f64 = 0.1;
/// When a peg held in free space counts as at its target: well inside the 3.5 mm
/// clearance above the face and the dip's 0.15 mm depth tolerance.
pub(super) const SETTLED: primitives::Settled = primitives::Settled {
    position_m: 2e-4,
    angle_rad: 0.5 * std::f64::consts::PI / 180.0,
    for_s: 0.05,
};
/// The longest settle, s: then the search goes on from wherever the peg is.
pub(super) const SETTLE_MAX_S: f64 = 1.5;
/// Sim time between the free poses sampled while tracing, s.
pub(super) const FREE_SAMPLE_S: f64 = 0.25;
/// Height above the estimated face at which each touch starts, and how far below it
/// it may go, mm: the face under a touch point 25 mm out is up to 3 mm off the
/// estimate's for a 7 deg tilt error.
pub(super) const TOUCH_START_MM: f64 = 6.0;
pub(super) const TOUCH_BELOW_MM: f64 = 6.0;
/// Speed of every move that may meet the part, mm/s. MuJoCo's contact behaves as a
/// critically damped spring with the 2 ms time constant, so an impact at v sinks about
/// v x 2 ms / e: 7 mm/s keeps a touch near 5 um, within a tenth of the cross's clearance
/// (10 mm/s peaked at 10 um).
pub(super) const TOUCH_SPEED_MM_S: f64 = 7.0;
/// Hold at each touch before reading the pose, s.
pub(super) const TOUCH_SETTLE_S: f64 = 0.15;
/// How far (deg) the stylus direction may turn from a trace direction.
pub(super) const AIM_WINDOW_DEG: f64 = 0.0;
/// How far from its planned depth a lowered stylus may be, mm.
pub(super) const DEPTH_TOLERANCE_MM: f64 = 0.15;
/// Height of the stylus above the face when it moves over it, mm: at 40 mm/s the
/// compliant arm sags up to 2 mm below its target (cross, MuJoCo), and at 1.5 mm the
/// stylus scraped the face at speed (32 um penetration, a third of the cross's clearance).
pub(super) const CLEAR_MM: f64 = 3.5;
/// How much higher than [`CLEAR_MM`] the peg turns between trace directions, mm, and
/// how fast (a point 25 mm out, mm/s): the turn swings the compliant arm, and the swing
/// outlasts it. At the move speed (40 mm/s) and [`CLEAR_MM`] the tip swung 9 mm aside and
/// 2.9 mm down 0.3 s after a 90 deg turn of the tilt's heading, the tilt 3.5 deg past its
/// target, and the end face struck the block (cross, PyBullet, seed 1, trial 76: 0.016
/// mm); half the speed halves the swing (measured without the search: 8.6 -> 4.2 mm).
pub(super) const TURN_MARGIN_MM: f64 = 8.0;
pub(super) const TURN_SPEED_MM_S: f64 = 20.0;
/// Where a dip slows to the touch speed, mm above the face.
pub(super) const NEAR_FACE_MM: f64 = 1.5;

impl Prober<'_> {
    /// Lowers the stylus below the face at `point` (mm, face frame); where it is (at the
    /// dip depth), or none if the face holds it up or the budget is spent.
    pub(super) fn dip_at(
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
    pub(super) fn lift(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
    ) -> Result<Glide, Stop> {
        let here = self.stylus_at(session, face);
        let up = Vector3::new(here.x, here.y, here.z.max(CLEAR_MM));
        let deadline_s = std::mem::replace(&mut self.deadline_s, f64::INFINITY);
        let glide = self.move_over(session, face, up);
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
    pub(super) fn turn_to(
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
    pub(super) fn settle(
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
    pub(super) fn lower(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        [x, y]: [f64; 2],
    ) -> Result<Option<Vector3<f64>>, Stop> {
        let p = self.params;
        let above = Vector3::new(x, y, CLEAR_MM);
        if let Glide::OutOfTime = self.move_over(session, face, above)? {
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
}
