//! The paper's sampler: probe the hole with the robot and keep the poses in contact.
//!
//! The hole is at a known pose. The peg is inserted to a series of depths from the
//! region's shallow end to its deep end; at each depth (held in z, so the peg does not
//! sink to the floor) a spiral in x, y and oscillation
//! in alpha, beta, gamma under low-stiffness impedance push it against the walls, with
//! amplitudes that shrink with depth (the constrained space is smaller deeper in, and
//! smaller motions protect the parts) and random perturbations of the setpoint (against
//! sampling bias, uniform within `perturbation_mm` / `perturbation_deg`). Every control period whose sensed force exceeds the threshold
//! contributes its hole-frame peg pose.

use std::f64::consts::TAU;

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{ManifoldError, ManifoldSpec, Pose6, Sampler};
use crate::pose::{PoseVec, local_translation, uniform_symmetric};
use crate::primitives::{self, Oscillation};
use crate::ranges::{AMPLITUDE_MM, FORCE_N, Fields, POSITIVE, Ranged, TILT_DEG, positive};
use crate::session::Session;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSamplerParams {
    pub stiffness: [f64; 6],
    /// Sensed force above which a pose counts as contact.
    pub force_threshold_n: f64,
    /// Spiral radius at the shallow and at the deep end of the region, mm.
    pub xy_amplitude_mm: [f64; 2],
    /// The tilt and yaw oscillation at the shallow and at the deep end of the region;
    /// each depth between takes a linear blend of the two.
    pub oscillation: [Oscillation; 2],
    pub spiral_period_s: f64,
    /// Half-width of the uniform random setpoint perturbation, mm and deg.
    pub perturbation_mm: f64,
    pub perturbation_deg: f64,
    /// Number of depths probed.
    pub levels: usize,
}

impl Default for ContactSamplerParams {
    fn default() -> Self {
        Self {
            stiffness: [300.0, 300.0, 500.0, 10.0, 10.0, 10.0],
            force_threshold_n: 2.0,
            xy_amplitude_mm: [1.5, 0.6],
            oscillation: [
                Oscillation::uniform(4.0, [0.7, 1.1, 0.5]),
                Oscillation::uniform(1.5, [0.7, 1.1, 0.5]),
            ],
            spiral_period_s: 1.3,
            perturbation_mm: 0.1,
            perturbation_deg: 0.3,
            levels: 6,
        }
    }
}

impl Ranged for ContactSamplerParams {
    fn ranges(&self, f: &mut Fields) {
        f.many("stiffness", &self.stiffness, POSITIVE);
        f.one("force_threshold_n", self.force_threshold_n, FORCE_N);
        f.many("xy_amplitude_mm", &self.xy_amplitude_mm, AMPLITUDE_MM);
        f.section("oscillation[0]", &self.oscillation[0]);
        f.section("oscillation[1]", &self.oscillation[1]);
        f.one("spiral_period_s", self.spiral_period_s, positive(60.0));
        f.one("perturbation_mm", self.perturbation_mm, AMPLITUDE_MM);
        f.one("perturbation_deg", self.perturbation_deg, TILT_DEG);
        f.count("levels", self.levels, 1, 1000);
    }
}

pub struct ContactSampler<'s, 'r> {
    pub session: &'s mut Session<'r>,
    /// The true hole pose, base frame.
    pub hole: Isometry3<f64>,
    pub params: ContactSamplerParams,
}

impl std::fmt::Debug for ContactSampler<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactSampler")
            .field("params", &self.params)
            .finish_non_exhaustive()
    }
}

impl Sampler for ContactSampler<'_, '_> {
    fn sample(
        &mut self,
        spec: &ManifoldSpec,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Pose6>, ManifoldError> {
        let p = &self.params;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let (shallow, deep) = (spec.region.min_depth_mm, spec.region.max_depth_mm.max(0.0));
        let levels = p.levels.max(1);
        let mut poses = Vec::with_capacity(spec.count);
        // Rounds over the levels until the count is reached (a level that finds few
        // contacts is made up by the others), at most four.
        for _round in 0..4 {
            if poses.len() >= spec.count {
                break;
            }
            for level in 0..levels {
                let s = if levels == 1 {
                    1.0
                } else {
                    level as f64 / (levels - 1) as f64
                };
                let depth_mm = shallow.abs().max(0.3) + s * (deep - shallow.abs().max(0.3));
                let amp_xy = (p.xy_amplitude_mm[0]
                    + s * (p.xy_amplitude_mm[1] - p.xy_amplitude_mm[0]))
                    * 1e-3;
                let [shallow_swing, deep_swing] = p.oscillation;
                let blend = |a: [f64; 3], b: [f64; 3]| -> [f64; 3] {
                    std::array::from_fn(|k| a[k] + s * (b[k] - a[k]))
                };
                let oscillation = Oscillation {
                    amplitude_deg: blend(shallow_swing.amplitude_deg, deep_swing.amplitude_deg),
                    frequency_hz: blend(shallow_swing.frequency_hz, deep_swing.frequency_hz),
                };
                // Insert straight to this depth, aligned with the (known) hole.
                let aligned = local_translation(0.0, 0.0, -depth_mm * 1e-3);
                primitives::move_to(self.session, &self.hole, &aligned, 0.01, 0.2, p.stiffness)?;
                // Each level takes an equal share of what is still missing, so a level that
                // found fewer contacts is made up by the later ones.
                let share = (spec.count - poses.len()).div_ceil(levels - level);
                let start = poses.len();
                let t0 = self.session.time_s();
                let max_steps = 40 * share;
                let mut steps = 0;
                while poses.len() - start < share && steps < max_steps {
                    let t = self.session.time_s() - t0;
                    steps += 1;
                    let phase = TAU * t / p.spiral_period_s;
                    // Radius breathes between 0 and the amplitude: both centre and walls.
                    let radius = amp_xy * (0.5 - 0.5 * (phase / 7.0).cos());
                    let mut noise = |half: f64| uniform_symmetric(&mut rng, half);
                    let xy = [
                        radius * phase.cos() + noise(p.perturbation_mm * 1e-3),
                        radius * phase.sin() + noise(p.perturbation_mm * 1e-3),
                    ];
                    let swing = oscillation.angles_at(t);
                    let tilt = p.perturbation_deg.to_radians();
                    let angles = swing.map(|angle| angle + noise(tilt));
                    let rel = primitives::setpoint([xy[0], xy[1], -depth_mm * 1e-3], angles);
                    let state = self.session.impedance(self.hole * rel, p.stiffness)?;
                    if state.force_norm() > p.force_threshold_n {
                        let h_t_p = self.hole.inverse() * state.peg;
                        poses.push(PoseVec::from_isometry(&h_t_p).0);
                        if poses.len() % 500 == 0 {
                            progress(poses.len());
                        }
                    }
                }
                // Back out to the shallow depth before the next level.
                let up = local_translation(0.0, 0.0, -shallow.abs().max(0.3) * 1e-3);
                primitives::move_to(self.session, &self.hole, &up, 0.01, 0.1, p.stiffness)?;
            }
        }
        poses.truncate(spec.count);
        progress(poses.len());
        if poses.is_empty() {
            return Err(ManifoldError::Sampling(
                "the probing motion made no contact above the force threshold".into(),
            ));
        }
        Ok(poses)
    }
}
