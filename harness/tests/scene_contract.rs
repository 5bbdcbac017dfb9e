//! The scene contract with `envs/`: the schema the Python package checks configs against
//! is exactly what `harness::scene` defines, and the configs the harness sends pass it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::root;

use std::path::Path;

use harness::scenario::{Backend, Scenario};
use harness::scene::{scene_config, schema};
use policies::part::Part;

const SCHEMA: &str = "envs/insertion_envs/scene_schema.json";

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

/// The largest |x| of any vertex of a config's pieces.
fn max_abs_x(pieces: &serde_json::Value) -> f64 {
    pieces
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| p.as_array().unwrap())
        .map(|v| v[0].as_f64().unwrap().abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_part_and_backend_crosses_in_si_units() {
    for (kind, clearance) in [("cross", 0.1), ("gear", 0.3), ("extrusion", 1.0)] {
        for backend in Backend::ALL {
            let text = format!(
                "name: t\nbackend: {}\npart: {{kind: {kind}, clearance_mm: {clearance}}}\n\
                 physics: {{timestep_s: 0.0004, margin_mm: 0.05}}\n",
                backend.name()
            );
            let scenario = Scenario::parse(&text, Path::new("t.yaml")).unwrap();
            let part = Part::build(&scenario.part).unwrap();
            let config: serde_json::Value =
                serde_json::from_str(&scene_config(&scenario, &part).to_json()).unwrap();
            assert_eq!(config["backend"], backend.name());
            // Millimetres in the part, metres across the boundary.
            let (lo, hi) = part.profile.bounds();
            let profile_x = lo[0].abs().max(hi[0].abs()) * 1e-3;
            assert!(
                (max_abs_x(&config["peg_pieces"]) - profile_x).abs() < 1e-12,
                "{kind}"
            );
            assert!(
                (max_abs_x(&config["hole_pieces"]) - 0.5 * part.block_mm[0] * 1e-3).abs() < 1e-12,
                "{kind}"
            );
            assert_eq!(config["peg_length_m"], part.spec.peg_length_mm * 1e-3);
            // The engine's step: the scenario's, except PyBullet on the cross, whose 0.1 mm
            // takes a finer one (a tenth of the clearance: 4 ms / 14).
            let step = if backend == Backend::Pybullet && kind == "cross" {
                0.004 / 14.0
            } else {
                0.0004
            };
            assert_eq!(
                config["physics"]["timestep"],
                step,
                "{kind} on {}",
                backend.name()
            );
            assert!((config["physics"]["margin"].as_f64().unwrap() - 5e-5).abs() < 1e-15);
        }
    }
    // The defaults are a default scenario's, in SI units.
    let schema = schema().unwrap();
    let defaults = &schema["defaults"];
    assert_eq!(defaults["physics"]["timestep"], 0.001);
    assert_eq!(defaults["physics"]["max_penetration"], 0.002);
    assert_eq!(defaults["pybullet"]["collision_margin"], 0.0);
    assert_eq!(defaults["pybullet"]["sat"], true);
    assert!(defaults.get("peg_pieces").is_none());
}
