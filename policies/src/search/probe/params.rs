//! The probe search's settings (scenario section `search.probe`).

use serde::{Deserialize, Serialize};

use crate::ranges::{
    Fields, NON_NEGATIVE, PART_MM, POSITIVE, Ranged, SPEED_MM_S, TILT_DEG, between, positive,
};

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

impl Ranged for ProbeParams {
    fn ranges(&self, f: &mut Fields) {
        f.one("tilt_deg", self.tilt_deg, between(5.0, 45.0));
        f.one("face_touches", self.face_touches as f64, between(3.0, 4.0));
        f.one("touch_margin_mm", self.touch_margin_mm, PART_MM);
        f.one("dip_depth_mm", self.dip_depth_mm, positive(10.0));
        f.many(
            "directions_deg",
            &self.directions_deg,
            between(-360.0, 360.0),
        );
        f.many(
            "extra_directions_deg",
            &self.extra_directions_deg,
            between(-360.0, 360.0),
        );
        f.one("max_trace_mm", self.max_trace_mm, PART_MM);
        f.one("max_sideways_mm", self.max_sideways_mm, PART_MM);
        f.one("trace_speed_mm_s", self.trace_speed_mm_s, SPEED_MM_S);
        f.one("move_speed_mm_s", self.move_speed_mm_s, SPEED_MM_S);
        f.one("wall_force_n", self.wall_force_n, positive(200.0));
        f.one("back_off_mm", self.back_off_mm, positive(10.0));
        f.many("stiffness", &self.stiffness, POSITIVE);
        f.many("fit_range", &self.fit_range, positive(45.0));
        f.many("fit_step", &self.fit_step, positive(10.0));
        f.one("max_fit_rms_mm", self.max_fit_rms_mm, positive(10.0));
        f.one("fine_pitch_mm", self.fine_pitch_mm, positive(10.0));
        f.one("fine_radius_mm", self.fine_radius_mm, NON_NEGATIVE);
        f.one("fine_yaw_deg", self.fine_yaw_deg, TILT_DEG);
        f.one(
            "upright_settle_s",
            self.upright_settle_s,
            between(0.0, 60.0),
        );
    }
}
