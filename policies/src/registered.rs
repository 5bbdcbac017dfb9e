//! The paper's method online: search to a partial insertion, collect contact
//! observations, register them to the manifold (Algorithm 1), align the peg with the
//! estimated hole axis and insert along it.

use std::f64::consts::TAU;
use std::time::Instant;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::direct::{self, DirectParams, Finish};
use crate::pose::{local_rotation, local_translation};
use crate::primitives::{self, PushParams};
use crate::projection::Projection;
use crate::registration::{self, Registration, RegistrationParams};
use crate::session::{Session, Stop};

/// Observation collection (paper III-C): two stages within `t_obs`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollectParams {
    /// Total time budget t_obs; the first stage takes `first_stage_fraction` of it.
    pub t_obs_s: f64,
    pub first_stage_fraction: f64,
    /// How far below the partial insertion the first stage pushes, mm.
    pub target_depth_mm: f64,
    pub press_force_n: f64,
    /// Spiral radius (mm) and oscillation amplitude (deg), stage 1 then stage 2. The
    /// rotation amplitude must exceed the tilt freedom at the observation depth (about
    /// clearance / depth) plus the estimate's error, or the peg touches the walls in tilt
    /// on one side only and tilt stays unobserved.
    pub xy_amplitude_mm: [f64; 2],
    pub rotation_amplitude_deg: [f64; 2],
    pub rotation_frequency_hz: [f64; 3],
    pub spiral_period_s: f64,
    /// Observations kept after temporal downsampling.
    pub observations: usize,
    pub stiffness: [f64; 6],
}

impl Default for CollectParams {
    fn default() -> Self {
        Self {
            t_obs_s: 8.0,
            first_stage_fraction: 0.5,
            target_depth_mm: 3.0,
            press_force_n: 5.0,
            xy_amplitude_mm: [1.0, 0.4],
            rotation_amplitude_deg: [6.0, 4.0],
            rotation_frequency_hz: [0.9, 1.3, 0.6],
            spiral_period_s: 1.1,
            observations: 100,
            stiffness: [500.0, 500.0, 1000.0, 15.0, 15.0, 15.0],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ManifoldPolicyParams {
    pub collect: CollectParams,
    pub registration: RegistrationParams,
    pub align_speed_mm_s: f64,
    pub insert_stiffness: [f64; 6],
    pub insert: PushParams,
}

impl Default for ManifoldPolicyParams {
    fn default() -> Self {
        Self {
            collect: CollectParams::default(),
            registration: RegistrationParams::default(),
            align_speed_mm_s: 5.0,
            insert_stiffness: [1000.0, 1000.0, 1000.0, 30.0, 30.0, 30.0],
            insert: PushParams::default(),
        }
    }
}

/// What the policy came to believe, filled in as it goes (kept even if a limit stops it).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Belief {
    pub observations: usize,
    /// The downsampled contact poses that were registered (base frame).
    pub observed: Vec<Isometry3<f64>>,
    pub registration: Option<Registration>,
    pub registration_time_s: f64,
    /// Sim time at which the registration ran.
    pub registered_at_s: f64,
}

/// Keeps `count` observations evenly spread in time (all of them if fewer).
pub fn downsample<T: Clone>(items: &[T], count: usize) -> Vec<T> {
    if items.len() <= count || count == 0 {
        return items.to_vec();
    }
    (0..count)
        .map(|i| items[i * items.len() / count].clone())
        .collect()
}

/// Probes the engaged hole and returns the base-frame peg poses sensed in contact.
pub fn collect_observations(
    session: &mut Session<'_>,
    frame: &Isometry3<f64>,
    params: &CollectParams,
) -> Result<Vec<Isometry3<f64>>, Stop> {
    let start_z = primitives::measured_rel(session, frame).translation.z;
    let t0 = session.time_s();
    let stage1 = params.t_obs_s * params.first_stage_fraction;
    let press = params.press_force_n / params.stiffness[2].max(1e-9);
    let f = params.rotation_frequency_hz;
    let mut contacts = Vec::new();
    while session.time_s() - t0 < params.t_obs_s {
        let t = session.time_s() - t0;
        let stage = usize::from(t >= stage1);
        let (amp_xy, amp_rot) = (
            params.xy_amplitude_mm[stage] * 1e-3,
            params.rotation_amplitude_deg[stage].to_radians(),
        );
        // Stage 1 works down to the target depth; stage 2 stays there.
        let depth = params.target_depth_mm * 1e-3 * (t / stage1).min(1.0);
        let phase = TAU * t / params.spiral_period_s;
        let radius = amp_xy * (0.6 + 0.4 * (phase / 5.3).sin());
        let rel = local_translation(
            radius * phase.cos(),
            radius * phase.sin(),
            start_z - depth - press,
        ) * local_rotation(
            amp_rot * (TAU * f[0] * t).sin(),
            amp_rot * (TAU * f[1] * t).sin(),
            amp_rot * (TAU * f[2] * t).sin(),
        );
        let state = session.impedance(frame * rel, params.stiffness)?;
        if state.contact {
            contacts.push(state.peg);
        }
    }
    Ok(contacts)
}

pub fn run(
    session: &mut Session<'_>,
    hole_estimate: &Isometry3<f64>,
    search: &DirectParams,
    params: &ManifoldPolicyParams,
    projection: &dyn Projection,
    belief: &mut Belief,
) -> Result<Finish, Stop> {
    if !direct::reach_partial_insertion(session, hole_estimate, search)? {
        return Ok(Finish::SearchFailed);
    }
    let contacts = collect_observations(session, hole_estimate, &params.collect)?;
    let observations = downsample(&contacts, params.collect.observations);
    belief.observations = observations.len();
    belief.observed.clone_from(&observations);
    belief.registered_at_s = session.time_s();
    if observations.is_empty() {
        return Ok(Finish::SearchFailed);
    }
    let started = Instant::now();
    let registered = registration::register(
        &observations,
        hole_estimate,
        projection,
        &params.registration,
    )
    .map_err(|e| {
        Stop::Robot(crate::robot::RobotError::Backend(format!(
            "registration: {e}"
        )))
    })?;
    belief.registration_time_s = started.elapsed().as_secs_f64();
    let estimate = registered.estimate;
    belief.registration = Some(registered);
    // Align with the estimated axis at the current depth, then insert along it.
    let depth = primitives::measured_rel(session, &estimate).translation.z;
    let aligned = local_translation(0.0, 0.0, depth);
    primitives::move_to(
        session,
        &estimate,
        &aligned,
        params.align_speed_mm_s * 1e-3,
        0.3,
        params.insert_stiffness,
    )?;
    let advanced_m =
        primitives::push_along_axis(session, &estimate, &params.insert, params.insert_stiffness)?;
    Ok(Finish::Pushed { advanced_m })
}
