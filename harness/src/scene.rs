//! The scene config handed to `insertion_envs.make_env`: part pieces in metres and the
//! scenario's physics, robot, controller and sensor settings, under the names the
//! Python side reads (envs/insertion_envs/env.py, `require`). Each piece is a convex prism:
//! its outline at the bottom, then the same outline at the top (`Prism::vertices`).

use policies::part::{Part, Prism};
use serde_json::{Value, json};

use crate::scenario::Scenario;

fn pieces_m(prisms: &[Prism]) -> Value {
    prisms
        .iter()
        .map(|p| {
            p.vertices()
                .into_iter()
                .map(|v| json!([v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3]))
                .collect::<Vec<_>>()
        })
        .collect()
}

pub fn scene_config(scenario: &Scenario, part: &Part) -> Value {
    let ph = &scenario.physics;
    let pb = &scenario.pybullet;
    json!({
        "backend": scenario.backend.name(),
        "peg_pieces": pieces_m(&part.peg_prisms()),
        "hole_pieces": pieces_m(&part.hole_prisms()),
        "peg_length_m": part.spec.peg_length_mm * 1e-3,
        "peg_density": ph.peg_density,
        "physics": {
            "timestep": ph.timestep_s,
            "solref_timeconst": ph.solref_timeconst_s,
            "solref_dampratio": ph.solref_dampratio,
            "solimp": ph.solimp,
            "friction": ph.friction,
            "impratio": ph.impratio,
            "cone": ph.cone,
            "solver": ph.solver,
            "iterations": ph.iterations,
            "tolerance": ph.tolerance,
            "noslip_iterations": ph.noslip_iterations,
            "multiccd": ph.multiccd,
            "margin": ph.margin_mm * 1e-3,
            "max_penetration": ph.max_penetration_mm * 1e-3,
        },
        "pybullet": {
            "collision_margin": pb.collision_margin_mm * 1e-3,
            "contact_breaking_threshold": pb.contact_breaking_threshold_mm * 1e-3,
            "solver_iterations": pb.solver_iterations,
            "erp": pb.erp,
            "contact_erp": pb.contact_erp,
            "friction_erp": pb.friction_erp,
            "cone_friction": pb.cone_friction,
        },
        "robot": {
            "joint_damping": scenario.robot.joint_damping,
            "armature": scenario.robot.armature,
        },
        "controller": {
            "null_stiffness": scenario.controller.null_stiffness,
            "null_damping_ratio": scenario.controller.null_damping_ratio,
            "joint_stiffness": scenario.controller.joint_stiffness,
        },
        "sensor": {
            "force_noise_std": scenario.sensor.force_noise_std_n,
            "torque_noise_std": scenario.sensor.torque_noise_std_nm,
            "contact_threshold": scenario.sensor.contact_threshold_n,
        },
    })
}
