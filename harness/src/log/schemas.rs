//! JSON Schemas of the logged messages. Foxglove recognises `foxglove.*` by name and
//! draws them in its 3-D panel; the `insertion.*` schemas are ours and plot as fields.

pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
pub const WRENCH: &str = "insertion.Wrench";
pub const CONTACT: &str = "insertion.Contact";
pub const COMMAND: &str = "insertion.Command";
pub const OBSERVATIONS: &str = "insertion.Observations";
pub const REGISTRATION: &str = "insertion.RegistrationIteration";
pub const RESULT: &str = "insertion.TrialResult";

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}},"required":["sec","nsec"]}"#;
const VECTOR3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]}"#;
const QUATERNION: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}"#;

/// The schema text of one of the names above.
pub fn schema(name: &str) -> String {
    let pose = format!(
        r#"{{"type":"object","properties":{{"position":{VECTOR3},"orientation":{QUATERNION}}},"required":["position","orientation"]}}"#
    );
    let color = r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}},"required":["r","g","b","a"]}"#;
    match name {
        FRAME_TRANSFORM => format!(
            r#"{{"title":"foxglove.FrameTransform","type":"object","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VECTOR3},"rotation":{QUATERNION}}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}"#
        ),
        SCENE_UPDATE => {
            let triangles = format!(
                r#"{{"type":"object","properties":{{"pose":{pose},"points":{{"type":"array","items":{VECTOR3}}},"color":{color},"colors":{{"type":"array","items":{color}}},"indices":{{"type":"array","items":{{"type":"integer","minimum":0}}}}}},"required":["pose","points","color","colors","indices"]}}"#
            );
            let empty = r#"{"type":"array","items":{"type":"object"}}"#;
            let entity = format!(
                r#"{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME},"frame_locked":{{"type":"boolean"}},"metadata":{empty},"arrows":{empty},"cubes":{empty},"spheres":{empty},"cylinders":{empty},"lines":{empty},"triangles":{{"type":"array","items":{triangles}}},"texts":{empty},"models":{empty}}},"required":["timestamp","frame_id","id","lifetime","frame_locked","triangles"]}}"#
            );
            format!(
                r#"{{"title":"foxglove.SceneUpdate","type":"object","properties":{{"deletions":{empty},"entities":{{"type":"array","items":{entity}}}}},"required":["deletions","entities"]}}"#
            )
        }
        WRENCH => format!(
            r#"{{"title":"insertion.Wrench","description":"Sensed force (N) and torque about the flange (N m), base frame","type":"object","properties":{{"timestamp":{TIME},"force":{VECTOR3},"torque":{VECTOR3},"force_norm":{{"type":"number"}}}},"required":["timestamp","force","torque","force_norm"]}}"#
        ),
        CONTACT => format!(
            r#"{{"title":"insertion.Contact","type":"object","properties":{{"timestamp":{TIME},"contact":{{"type":"boolean"}},"penetration_mm":{{"type":"number"}}}},"required":["timestamp","contact","penetration_mm"]}}"#
        ),
        COMMAND => format!(
            r#"{{"title":"insertion.Command","description":"The setpoint sent to the robot","type":"object","properties":{{"timestamp":{TIME},"mode":{{"type":"string","enum":["joint_position","cartesian_impedance"]}},"target":{pose},"joints":{{"type":"array","items":{{"type":"number"}}}},"stiffness":{{"type":"array","items":{{"type":"number"}}}},"damping_ratio":{{"type":"number"}},"duration_s":{{"type":"number"}}}},"required":["timestamp","mode","damping_ratio","duration_s"]}}"#
        ),
        OBSERVATIONS => format!(
            r#"{{"title":"insertion.Observations","description":"Peg poses sensed in contact (base frame), after downsampling","type":"object","properties":{{"timestamp":{TIME},"count":{{"type":"integer"}},"poses":{{"type":"array","items":{pose}}},"start":{pose}}},"required":["timestamp","count","poses"]}}"#
        ),
        REGISTRATION => format!(
            r#"{{"title":"insertion.RegistrationIteration","description":"The hole estimate after one iteration of Algorithm 1","type":"object","properties":{{"timestamp":{TIME},"iteration":{{"type":"integer"}},"estimate":{pose},"error_to_truth_mm":{{"type":"number"}},"error_to_truth_deg":{{"type":"number"}}}},"required":["timestamp","iteration","estimate","error_to_truth_mm","error_to_truth_deg"]}}"#
        ),
        RESULT => format!(
            r#"{{"title":"insertion.TrialResult","description":"The trial's line of results.jsonl","type":"object","properties":{{"timestamp":{TIME},"record":{{"type":"object"}}}},"required":["timestamp","record"]}}"#
        ),
        _ => String::from(r#"{"type":"object"}"#),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_with_a_title_and_required_fields() {
        for name in [
            FRAME_TRANSFORM,
            SCENE_UPDATE,
            WRENCH,
            CONTACT,
            COMMAND,
            OBSERVATIONS,
            REGISTRATION,
            RESULT,
        ] {
            let value: serde_json::Value = serde_json::from_str(&schema(name)).unwrap();
            assert_eq!(value["title"], name);
            assert!(value["required"].as_array().is_some_and(|r| !r.is_empty()));
        }
    }
}
