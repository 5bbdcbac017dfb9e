//! The scene contract with `envs/`: the schema the Python package checks configs against
//! is exactly what `harness::scene` defines, and the configs the harness sends pass it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use harness::scenario::{Backend, Scenario};
use harness::scene::{scene_config, schema};
use policies::part::Part;

const SCHEMA: &str = "envs/insertion_envs/scene_schema.json";

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `HARNESS_BLESS=1 cargo test -p harness --test scene_contract` rewrites the file after
/// a deliberate change to the scene config.
#[test]
fn the_python_package_ships_the_current_schema() {
    let expected = format!(
        "{}\n",
        serde_json::to_string_pretty(&schema().unwrap()).unwrap()
    );
    let path = root().join(SCHEMA);
    if std::env::var_os("HARNESS_BLESS").is_some() {
        std::fs::write(&path, &expected).unwrap();
    }
    let shipped = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        shipped == expected,
        "{SCHEMA} is stale: the scene config in harness/src/scene.rs changed. Run \
         `HARNESS_BLESS=1 cargo test -p harness --test scene_contract` and commit the file"
    );
}

/// Every leaf of `value` as (dotted path, value).
fn leaves(value: &serde_json::Value, prefix: &str, out: &mut Vec<(String, serde_json::Value)>) {
    match value {
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                leaves(v, &format!("{prefix}{k}."), out);
            }
        }
        other => out.push((prefix.trim_end_matches('.').to_owned(), other.clone())),
    }
}

#[test]
fn every_part_and_backend_sends_exactly_the_schema_fields() {
    let schema = schema().unwrap();
    let mut fields = Vec::new();
    leaves(&schema["fields"], "", &mut fields);
    let field_names: Vec<&str> = fields.iter().map(|(k, _)| k.as_str()).collect();
    for (kind, clearance) in [("cross", 0.1), ("gear", 0.3), ("extrusion", 1.0)] {
        for backend in Backend::ALL {
            let text = format!(
                "name: t\nbackend: {}\npart: {{kind: {kind}, clearance_mm: {clearance}}}\n\
                 physics: {{timestep_s: 0.0004}}\n",
                backend.name()
            );
            let scenario = Scenario::parse(&text, Path::new("t.yaml")).unwrap();
            let part = Part::build(&scenario.part).unwrap();
            let config: serde_json::Value =
                serde_json::from_str(&scene_config(&scenario, &part).to_json()).unwrap();
            let mut sent = Vec::new();
            leaves(&config, "", &mut sent);
            let sent_names: Vec<&str> = sent.iter().map(|(k, _)| k.as_str()).collect();
            assert_eq!(sent_names, field_names, "{kind} on {}", backend.name());
            assert_eq!(config["backend"], backend.name());
            assert!(
                config["hole_pieces"].as_array().unwrap().len() > 4,
                "{kind}"
            );
        }
    }
    // The defaults are a default scenario's, in SI units.
    let defaults = &schema["defaults"];
    assert_eq!(defaults["physics"]["timestep"], 0.001);
    assert_eq!(defaults["physics"]["max_penetration"], 0.002);
    assert_eq!(defaults["pybullet"]["collision_margin"], 1e-5);
    assert!(defaults.get("peg_pieces").is_none());
}
