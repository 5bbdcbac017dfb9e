//! Every numeric field of a scenario and the range it must lie in. A value outside it is
//! refused before anything runs, naming the field, the value, the rule and the default.
//!
//! The bounds are of two kinds: what the quantity means (a stiffness is positive, a
//! fraction lies in 0..1, a noise std is not negative) and what the simulation can honour
//! (a 1 m deep hole, a 1 s physics step or a 45 deg hole error is not a tight-clearance
//! insertion any more). A test checks that every number a scenario holds has a rule here,
//! so a new field cannot be forgotten.

use super::Scenario;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Range {
    /// `0 < v <= max`.
    Positive { max: f64 },
    /// `min <= v <= max`.
    Between { min: f64, max: f64 },
}

use Range::{Between, Positive};

/// Positive, with no bound beyond finiteness.
const POSITIVE: Range = Positive { max: f64::MAX };
/// Zero or more.
const NON_NEGATIVE: Range = Between {
    min: 0.0,
    max: f64::MAX,
};
/// Lengths of a part, mm: a peg-in-hole cell on a bench.
const PART_MM: Range = Positive { max: 500.0 };
const FORCE_N: Range = Between {
    min: 0.0,
    max: 200.0,
};
const TILT_DEG: Range = Between {
    min: 0.0,
    max: 30.0,
};
const FREQUENCY_HZ: Range = Between {
    min: 0.0,
    max: 50.0,
};
const SPEED_MM_S: Range = Positive { max: 200.0 };
const DURATION_S: Range = Positive { max: 3600.0 };
const AMPLITUDE_MM: Range = Between {
    min: 0.0,
    max: 10.0,
};
const FRACTION: Range = Between { min: 0.0, max: 1.0 };

impl Range {
    pub(super) fn holds(self, value: f64) -> bool {
        value.is_finite()
            && match self {
                Positive { max } => value > 0.0 && value <= max,
                Between { min, max } => (min..=max).contains(&value),
            }
    }

    pub(super) fn describe(self) -> String {
        let bound = |v: f64| if v == f64::MAX { None } else { Some(v) };
        match self {
            Positive { max } => match bound(max) {
                Some(max) => format!("a positive number, at most {max}"),
                None => "a positive (finite) number".into(),
            },
            Between { min, max } => match bound(max) {
                Some(max) => format!("between {min} and {max}"),
                None if min == 0.0 => "zero or a positive (finite) number".into(),
                None => format!("at least {min} (finite)"),
            },
        }
    }
}

/// One field (an array's elements share the rule): its dotted path, values and range.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct NumericField {
    pub path: String,
    pub values: Vec<f64>,
    pub range: Range,
}

#[derive(Default)]
struct Fields(Vec<NumericField>);

impl Fields {
    fn one(&mut self, path: &str, value: f64, range: Range) {
        self.many(path, &[value], range);
    }

    fn many(&mut self, path: &str, values: &[f64], range: Range) {
        self.0.push(NumericField {
            path: path.to_owned(),
            values: values.to_vec(),
            range,
        });
    }

    fn count(&mut self, path: &str, value: usize, min: usize, max: usize) {
        self.one(
            path,
            value as f64,
            Between {
                min: min as f64,
                max: max as f64,
            },
        );
    }

    fn push(&mut self, prefix: &str, push: &policies::primitives::PushParams) {
        self.one(&format!("{prefix}.speed_mm_s"), push.speed_mm_s, SPEED_MM_S);
        self.one(
            &format!("{prefix}.max_lead_mm"),
            push.max_lead_mm,
            Between {
                min: 0.0,
                max: 100.0,
            },
        );
        self.one(
            &format!("{prefix}.stall_progress_mm"),
            push.stall_progress_mm,
            AMPLITUDE_MM,
        );
        self.one(
            &format!("{prefix}.stall_time_s"),
            push.stall_time_s,
            Positive { max: 60.0 },
        );
        self.one(&format!("{prefix}.max_time_s"), push.max_time_s, DURATION_S);
    }
}

/// The range of the numeric field at dotted `path` in `s`, if it has one.
pub(super) fn range_of(s: &Scenario, path: &str) -> Option<Range> {
    part_fields(s)
        .into_iter()
        .chain(setting_fields(s))
        .find(|f| f.path == path)
        .map(|f| f.range)
}

/// The part's numbers: checked first, as everything else is judged against them.
pub(super) fn part_fields(s: &Scenario) -> Vec<NumericField> {
    let mut f = Fields::default();
    let p = &s.part;
    f.one("part.clearance_mm", p.clearance_mm, Positive { max: 10.0 });
    f.one("part.depth_mm", p.depth_mm, PART_MM);
    f.one("part.peg_length_mm", p.peg_length_mm, PART_MM);
    f.one("part.floor_mm", p.floor_mm, PART_MM);
    if let Some(block) = &p.block_mm {
        f.many("part.block_mm", block, Positive { max: 1000.0 });
    }
    if let Some(points) = &p.polygon {
        let flat: Vec<f64> = points.iter().flatten().copied().collect();
        f.many(
            "part.polygon",
            &flat,
            Between {
                min: -500.0,
                max: 500.0,
            },
        );
    }
    if let Some(c) = &p.cross {
        f.one("part.cross.span_mm", c.span_mm, PART_MM);
        f.one("part.cross.arm_width_mm", c.arm_width_mm, PART_MM);
    }
    if let Some(g) = &p.gear {
        f.one(
            "part.gear.teeth",
            f64::from(g.teeth),
            Between {
                min: 3.0,
                max: 200.0,
            },
        );
        f.one("part.gear.tip_diameter_mm", g.tip_diameter_mm, PART_MM);
        f.one("part.gear.root_diameter_mm", g.root_diameter_mm, PART_MM);
    }
    if let Some(e) = &p.extrusion {
        f.one("part.extrusion.size_mm", e.size_mm, PART_MM);
        f.one("part.extrusion.slot_opening_mm", e.slot_opening_mm, PART_MM);
        f.one("part.extrusion.lip_mm", e.lip_mm, PART_MM);
        f.one(
            "part.extrusion.chamber_width_mm",
            e.chamber_width_mm,
            PART_MM,
        );
        f.one(
            "part.extrusion.chamber_depth_mm",
            e.chamber_depth_mm,
            PART_MM,
        );
    }
    f.0
}

/// Every other numeric field (the seeds excepted: any u64 is a seed).
pub(super) fn setting_fields(s: &Scenario) -> Vec<NumericField> {
    let mut f = Fields::default();
    f.count("trials", s.trials as usize, 1, 1_000_000);

    f.many(
        "hole.position_m",
        &s.hole.position_m,
        Between {
            min: -2.0,
            max: 2.0,
        },
    );
    f.one(
        "hole.error_xy_mm",
        s.hole.error_xy_mm,
        Between {
            min: 0.0,
            max: 50.0,
        },
    );
    f.one(
        "hole.error_rotation_deg",
        s.hole.error_rotation_deg,
        TILT_DEG,
    );

    let su = &s.success;
    f.one(
        "success.depth_tolerance_mm",
        su.depth_tolerance_mm,
        NON_NEGATIVE,
    );
    f.one("success.time_limit_s", su.time_limit_s, DURATION_S);
    f.one(
        "success.jam_force_n",
        su.jam_force_n,
        Positive { max: 1000.0 },
    );
    f.one(
        "success.jam_filter_s",
        su.jam_filter_s,
        Between {
            min: 0.0,
            max: 10.0,
        },
    );

    let se = &s.search;
    f.one(
        "search.approach_height_mm",
        se.approach_height_mm,
        Positive { max: 100.0 },
    );
    f.one(
        "search.approach_speed_mm_s",
        se.approach_speed_mm_s,
        SPEED_MM_S,
    );
    f.many("search.stiffness", &se.stiffness, POSITIVE);
    f.one("search.pitch_mm", se.pitch_mm, Positive { max: 50.0 });
    f.one("search.speed_mm_s", se.speed_mm_s, SPEED_MM_S);
    f.one(
        "search.max_radius_mm",
        se.max_radius_mm,
        Between {
            min: 0.0,
            max: 100.0,
        },
    );
    f.one("search.press_force_n", se.press_force_n, FORCE_N);
    f.many(
        "search.tilt_amplitude_deg",
        &se.tilt_amplitude_deg,
        TILT_DEG,
    );
    f.many(
        "search.tilt_frequency_hz",
        &se.tilt_frequency_hz,
        FREQUENCY_HZ,
    );
    f.one("search.engage_depth_mm", se.engage_depth_mm, PART_MM);
    f.one("search.max_time_s", se.max_time_s, DURATION_S);
    let pr = &se.probe;
    f.one(
        "search.probe.tilt_deg",
        pr.tilt_deg,
        Between {
            min: 5.0,
            max: 45.0,
        },
    );
    f.one(
        "search.probe.face_touches",
        pr.face_touches as f64,
        Between { min: 3.0, max: 4.0 },
    );
    f.one("search.probe.touch_margin_mm", pr.touch_margin_mm, PART_MM);
    f.one(
        "search.probe.dip_depth_mm",
        pr.dip_depth_mm,
        Positive { max: 10.0 },
    );
    f.many(
        "search.probe.directions_deg",
        &pr.directions_deg,
        Between {
            min: -360.0,
            max: 360.0,
        },
    );
    f.many(
        "search.probe.extra_directions_deg",
        &pr.extra_directions_deg,
        Between {
            min: -360.0,
            max: 360.0,
        },
    );
    f.one("search.probe.max_trace_mm", pr.max_trace_mm, PART_MM);
    f.one("search.probe.max_sideways_mm", pr.max_sideways_mm, PART_MM);
    f.one(
        "search.probe.trace_speed_mm_s",
        pr.trace_speed_mm_s,
        SPEED_MM_S,
    );
    f.one(
        "search.probe.move_speed_mm_s",
        pr.move_speed_mm_s,
        SPEED_MM_S,
    );
    f.one(
        "search.probe.wall_force_n",
        pr.wall_force_n,
        Positive { max: 200.0 },
    );
    f.one(
        "search.probe.back_off_mm",
        pr.back_off_mm,
        Positive { max: 10.0 },
    );
    f.many("search.probe.stiffness", &pr.stiffness, POSITIVE);
    f.many(
        "search.probe.fit_range",
        &pr.fit_range,
        Positive { max: 45.0 },
    );
    f.many(
        "search.probe.fit_step",
        &pr.fit_step,
        Positive { max: 10.0 },
    );
    f.one(
        "search.probe.max_fit_rms_mm",
        pr.max_fit_rms_mm,
        Positive { max: 10.0 },
    );
    f.one(
        "search.probe.fine_pitch_mm",
        pr.fine_pitch_mm,
        Positive { max: 10.0 },
    );
    f.one(
        "search.probe.fine_radius_mm",
        pr.fine_radius_mm,
        NON_NEGATIVE,
    );
    f.one("search.probe.fine_yaw_deg", pr.fine_yaw_deg, TILT_DEG);
    f.one(
        "search.probe.upright_settle_s",
        pr.upright_settle_s,
        Between {
            min: 0.0,
            max: 60.0,
        },
    );

    let d = &s.direct;
    f.many("direct.insert_stiffness", &d.insert_stiffness, POSITIVE);
    let w = &d.wiggle;
    f.one(
        "direct.wiggle.duration_s",
        w.duration_s,
        Between {
            min: 0.0,
            max: 3600.0,
        },
    );
    f.one("direct.wiggle.push_force_n", w.push_force_n, FORCE_N);
    f.one(
        "direct.wiggle.translation_amplitude_mm",
        w.translation_amplitude_mm,
        AMPLITUDE_MM,
    );
    f.one(
        "direct.wiggle.rotation_amplitude_deg",
        w.rotation_amplitude_deg,
        TILT_DEG,
    );
    f.many("direct.wiggle.frequency_hz", &w.frequency_hz, FREQUENCY_HZ);
    f.one("direct.wiggle.max_speed_mm_s", w.max_speed_mm_s, SPEED_MM_S);
    f.push("direct.push", &d.push);

    let m = &s.manifold_policy;
    let c = &m.collect;
    f.one(
        "manifold_policy.collect.t_obs_s",
        c.t_obs_s,
        Positive { max: 600.0 },
    );
    f.one(
        "manifold_policy.collect.first_stage_fraction",
        c.first_stage_fraction,
        FRACTION,
    );
    f.one(
        "manifold_policy.collect.target_depth_mm",
        c.target_depth_mm,
        Between {
            min: 0.0,
            max: 500.0,
        },
    );
    f.one(
        "manifold_policy.collect.press_force_n",
        c.press_force_n,
        FORCE_N,
    );
    f.many(
        "manifold_policy.collect.xy_amplitude_mm",
        &c.xy_amplitude_mm,
        AMPLITUDE_MM,
    );
    f.many(
        "manifold_policy.collect.rotation_amplitude_deg",
        &c.rotation_amplitude_deg,
        TILT_DEG,
    );
    f.many(
        "manifold_policy.collect.rotation_frequency_hz",
        &c.rotation_frequency_hz,
        FREQUENCY_HZ,
    );
    f.one(
        "manifold_policy.collect.spiral_period_s",
        c.spiral_period_s,
        Positive { max: 60.0 },
    );
    f.count(
        "manifold_policy.collect.observations",
        c.observations,
        1,
        100_000,
    );
    f.many(
        "manifold_policy.collect.stiffness",
        c.stiffness.as_flattened(),
        POSITIVE,
    );
    f.count(
        "manifold_policy.registration.iterations",
        m.registration.iterations,
        1,
        10_000,
    );
    f.one(
        "manifold_policy.registration.convergence_mm_deg",
        m.registration.convergence_mm_deg,
        NON_NEGATIVE,
    );
    f.count(
        "manifold_policy.registration.convergence_window",
        m.registration.convergence_window,
        1,
        1_000,
    );
    f.one(
        "manifold_policy.align_speed_mm_s",
        m.align_speed_mm_s,
        SPEED_MM_S,
    );
    f.many(
        "manifold_policy.insert_stiffness",
        &m.insert_stiffness,
        POSITIVE,
    );
    f.push("manifold_policy.insert", &m.insert);

    let ma = &s.manifold;
    f.count("manifold.count", ma.count, 1, 10_000_000);
    f.one(
        "manifold.region.xy_mm",
        ma.region.xy_mm,
        Positive { max: 100.0 },
    );
    f.one(
        "manifold.region.rotation_deg",
        ma.region.rotation_deg,
        Positive { max: 45.0 },
    );
    f.one(
        "manifold.region.max_depth_mm",
        ma.region.max_depth_mm,
        PART_MM,
    );
    f.one(
        "manifold.region.min_depth_mm",
        ma.region.min_depth_mm,
        Between {
            min: -500.0,
            max: 500.0,
        },
    );
    let cs = &ma.contact;
    f.many("manifold.contact.stiffness", &cs.stiffness, POSITIVE);
    f.one(
        "manifold.contact.force_threshold_n",
        cs.force_threshold_n,
        FORCE_N,
    );
    f.many(
        "manifold.contact.xy_amplitude_mm",
        &cs.xy_amplitude_mm,
        AMPLITUDE_MM,
    );
    f.many(
        "manifold.contact.rotation_amplitude_deg",
        &cs.rotation_amplitude_deg,
        TILT_DEG,
    );
    f.many(
        "manifold.contact.rotation_frequency_hz",
        &cs.rotation_frequency_hz,
        FREQUENCY_HZ,
    );
    f.one(
        "manifold.contact.spiral_period_s",
        cs.spiral_period_s,
        Positive { max: 60.0 },
    );
    f.one(
        "manifold.contact.perturbation_mm",
        cs.perturbation_mm,
        AMPLITUDE_MM,
    );
    f.one(
        "manifold.contact.perturbation_deg",
        cs.perturbation_deg,
        TILT_DEG,
    );
    f.count("manifold.contact.levels", cs.levels, 1, 1000);

    let pr = &s.projection;
    f.many("projection.scale", &pr.scale.0, POSITIVE);
    for (section, mlp) in [
        ("projection.mlp", &pr.mlp),
        ("projection.mlp_boundary", &pr.mlp_boundary),
    ] {
        let at = |key: &str| format!("{section}.{key}");
        f.count(&at("hidden_layers"), mlp.hidden_layers, 0, 64);
        f.count(&at("width"), mlp.width, 1, 65_536);
        f.one(
            &at("learning_rate"),
            mlp.learning_rate,
            Positive { max: 1.0 },
        );
        f.count(&at("batch_size"), mlp.batch_size, 1, 10_000_000);
        f.count(&at("epochs"), mlp.epochs, 1, 100_000);
        f.one(
            &at("offset_mm"),
            mlp.offset_mm,
            Between {
                min: 0.0,
                max: 50.0,
            },
        );
        f.one(&at("offset_deg"), mlp.offset_deg, TILT_DEG);
        f.one(
            &at("pivoted_share"),
            mlp.pivoted_share,
            Between { min: 0.0, max: 1.0 },
        );
        f.count(&at("normal_width"), mlp.normal_width, 1, 65_536);
        f.count(&at("normal_epochs"), mlp.normal_epochs, 1, 100_000);
    }

    let ph = &s.physics;
    // Contacts at 0.1-1 mm clearances and the controller are tuned for steps of a few
    // milliseconds at most; a coarser step lets the peg pass through the walls.
    f.one("physics.timestep_s", ph.timestep_s, Positive { max: 0.005 });
    f.one(
        "physics.solref_timeconst_s",
        ph.solref_timeconst_s,
        Positive { max: 0.1 },
    );
    f.one(
        "physics.solref_dampratio",
        ph.solref_dampratio,
        Positive { max: 10.0 },
    );
    // MuJoCo's solimp: dmin, dmax, width, midpoint, power.
    let open_fraction = Between {
        min: 0.0001,
        max: 0.9999,
    };
    f.many("physics.solimp[0..2]", &ph.solimp[..2], open_fraction);
    f.one("physics.solimp[2]", ph.solimp[2], POSITIVE);
    f.one("physics.solimp[3]", ph.solimp[3], open_fraction);
    f.one(
        "physics.solimp[4]",
        ph.solimp[4],
        Between {
            min: 1.0,
            max: f64::MAX,
        },
    );
    f.one(
        "physics.friction[0]",
        ph.friction[0],
        Positive { max: 10.0 },
    );
    f.many("physics.friction[1..3]", &ph.friction[1..], NON_NEGATIVE);
    f.one(
        "physics.impratio",
        ph.impratio,
        Between {
            min: 1.0,
            max: 1000.0,
        },
    );
    f.count("physics.iterations", ph.iterations as usize, 1, 10_000);
    f.one("physics.tolerance", ph.tolerance, NON_NEGATIVE);
    f.count(
        "physics.noslip_iterations",
        ph.noslip_iterations as usize,
        0,
        10_000,
    );
    f.one("physics.margin_mm", ph.margin_mm, NON_NEGATIVE);
    f.one(
        "physics.max_penetration_mm",
        ph.max_penetration_mm,
        Positive { max: 100.0 },
    );
    f.one(
        "physics.peg_density",
        ph.peg_density,
        Positive { max: 50_000.0 },
    );

    f.one(
        "control.period_s",
        s.control.period_s,
        Positive { max: 0.1 },
    );
    f.one(
        "control.damping_ratio",
        s.control.damping_ratio,
        Positive { max: 10.0 },
    );

    let pb = &s.pybullet;
    if let Some(step) = pb.timestep_s {
        f.one("pybullet.timestep_s", step, Positive { max: 0.005 });
    }
    f.one(
        "pybullet.collision_margin_mm",
        pb.collision_margin_mm,
        NON_NEGATIVE,
    );
    f.one(
        "pybullet.contact_breaking_threshold_mm",
        pb.contact_breaking_threshold_mm,
        Between {
            min: 0.0,
            max: 10.0,
        },
    );
    f.one(
        "pybullet.contact_slop_mm",
        pb.contact_slop_mm,
        Between { min: 0.0, max: 1.0 },
    );
    f.count(
        "pybullet.solver_iterations",
        pb.solver_iterations as usize,
        1,
        100_000,
    );
    f.one("pybullet.erp", pb.erp, FRACTION);
    f.one("pybullet.contact_erp", pb.contact_erp, FRACTION);
    f.one("pybullet.friction_erp", pb.friction_erp, FRACTION);

    f.one("robot.joint_damping", s.robot.joint_damping, NON_NEGATIVE);
    f.one(
        "robot.joint_friction_nm",
        s.robot.joint_friction_nm,
        NON_NEGATIVE,
    );
    f.one("robot.armature", s.robot.armature, NON_NEGATIVE);
    let co = &s.controller;
    f.one("controller.null_stiffness", co.null_stiffness, NON_NEGATIVE);
    f.one(
        "controller.null_damping_ratio",
        co.null_damping_ratio,
        NON_NEGATIVE,
    );
    f.many("controller.joint_stiffness", &co.joint_stiffness, POSITIVE);
    let sn = &s.sensor;
    f.one(
        "sensor.force_noise_std_n",
        sn.force_noise_std_n,
        NON_NEGATIVE,
    );
    f.one(
        "sensor.torque_noise_std_nm",
        sn.torque_noise_std_nm,
        NON_NEGATIVE,
    );
    f.one(
        "sensor.contact_threshold_n",
        sn.contact_threshold_n,
        FORCE_N,
    );
    f.one("log.rate_hz", s.log.rate_hz, NON_NEGATIVE);
    f.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::tests::parse;

    /// `path[i][j]` → (`path`, first index).
    fn base_and_index(path: &str) -> (&str, Option<usize>) {
        match path.split_once('[') {
            Some((base, rest)) => (base, rest.split(']').next().and_then(|i| i.parse().ok())),
            None => (path, None),
        }
    }

    fn covers(field: &str, leaf: &str) -> bool {
        let (leaf_base, leaf_index) = base_and_index(leaf);
        let Some((base, spec)) = field.split_once('[') else {
            return field == leaf_base;
        };
        let spec = spec.trim_end_matches(']');
        let Some(i) = leaf_index else { return false };
        base == leaf_base
            && match spec.split_once("..") {
                Some((a, b)) => {
                    (a.parse().unwrap_or(usize::MAX)..b.parse().unwrap_or(0)).contains(&i)
                }
                None => spec.parse() == Ok(i),
            }
    }

    fn numeric_leaves(value: &serde_json::Value, path: String, out: &mut Vec<String>) {
        match value {
            serde_json::Value::Object(map) => {
                for (k, v) in map {
                    let sep = if path.is_empty() { "" } else { "." };
                    numeric_leaves(v, format!("{path}{sep}{k}"), out);
                }
            }
            serde_json::Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    numeric_leaves(v, format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Number(_) => out.push(path),
            _ => {}
        }
    }

    #[test]
    fn every_number_a_scenario_holds_has_a_range() {
        // Every optional part section present, so its numbers are visited too.
        let s = parse(
            "name: t\npart:\n  kind: gear\n  clearance_mm: 0.3\n  block_mm: [60, 60]\n  \
             polygon: [[0, 0], [10, 0], [0, 10]]\n  cross: {}\n  gear: {}\n  extrusion: {}\n",
        );
        // The polygon and the other sections are refused by Part::build for a gear, not
        // by serde: the scenario itself parses.
        let s = s.unwrap();
        let mut leaves = Vec::new();
        numeric_leaves(
            &serde_json::to_value(&s).unwrap(),
            String::new(),
            &mut leaves,
        );
        let fields: Vec<String> = part_fields(&s)
            .into_iter()
            .chain(setting_fields(&s))
            .map(|f| f.path)
            .collect();
        let seeds = [
            "seed",
            "manifold.seed",
            "projection.mlp.seed",
            "projection.mlp_boundary.seed",
        ];
        let missing: Vec<&String> = leaves
            .iter()
            .filter(|leaf| !seeds.contains(&leaf.as_str()))
            .filter(|leaf| !fields.iter().any(|f| covers(f, leaf)))
            .collect();
        assert!(leaves.len() > 150, "{}", leaves.len());
        assert!(missing.is_empty(), "numbers without a range: {missing:?}");
    }

    #[test]
    fn the_defaults_lie_in_their_ranges() {
        let s = parse("name: t\npart: {kind: cross, clearance_mm: 0.1}\n").unwrap();
        for field in part_fields(&s).into_iter().chain(setting_fields(&s)) {
            for v in &field.values {
                assert!(field.range.holds(*v), "{} = {v}", field.path);
            }
        }
    }

    #[test]
    fn ranges_refuse_non_finite_values_and_name_their_bounds() {
        for range in [POSITIVE, NON_NEGATIVE, PART_MM, FRACTION] {
            assert!(!range.holds(f64::NAN) && !range.holds(f64::INFINITY));
            assert!(!range.holds(-1.0));
        }
        assert!(!POSITIVE.holds(0.0) && NON_NEGATIVE.holds(0.0));
        assert!(PART_MM.holds(500.0) && !PART_MM.holds(500.1));
        assert_eq!(PART_MM.describe(), "a positive number, at most 500");
        assert_eq!(
            NON_NEGATIVE.describe(),
            "zero or a positive (finite) number"
        );
    }
}
