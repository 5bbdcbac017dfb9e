//! The HTML report is one well-formed, self-contained document: parsed as XML, with its
//! tables and inline SVG charts, and nothing that would fetch from elsewhere.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use reports::report::{Report, Run, TrialTiming};
use reports::{Outcome, TrialIdentity, TrialRecord};

fn record(trial: u32, backend: &str, policy: &str, inserted: bool) -> TrialRecord {
    let identity = TrialIdentity {
        backend: backend.into(),
        hole_error: [1.0, -2.0, 0.0, 0.5, -0.5, 1.0],
        ..TrialIdentity::example(trial, policy)
    };
    TrialRecord {
        outcome: if inserted {
            Outcome::Inserted
        } else {
            Outcome::Jammed
        },
        reason: "r <&> \"quoted\"".into(),
        depth_mm: 10.0,
        peak_force_n: 20.0,
        max_penetration_mm: 0.01,
        sim_time_s: 12.0,
        observations: 100,
        registration_iterations: 20,
        partial_insertion: true,
        ..TrialRecord::unfinished(identity, [0.1 * f64::from(trial), 0.2, 0.0, 0.3, -0.1, 0.2])
    }
}

fn runs() -> Vec<Run> {
    ["mujoco", "pybullet"]
        .iter()
        .map(|backend| {
            let mut records = Vec::new();
            let mut timings = Vec::new();
            for trial in 0..12 {
                for (policy, inserted) in [("direct", trial % 3 == 0), ("manifold", trial % 4 != 0)]
                {
                    records.push(record(trial, backend, policy, inserted));
                    timings.push(TrialTiming {
                        trial,
                        policy: policy.into(),
                        wall_time_s: 5.0,
                        sim_time_s: 12.0,
                        registration_time_s: (policy == "manifold").then_some(0.05),
                    });
                }
            }
            Run {
                dir: PathBuf::from(format!("runs/{backend}")),
                records,
                timings,
            }
        })
        .collect()
}

#[test]
fn html_report_is_well_formed_self_contained_and_complete() {
    let report = Report::build(&runs());
    let html = reports::render::html(&report);
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc =
        roxmltree::Document::parse_with_options(&html, options).expect("the report parses as XML");
    let named = |name: &'static str| doc.descendants().filter(move |n| n.has_tag_name(name));

    // Four groups (2 backends x 2 policies), two paired rows.
    let tables: Vec<_> = named("table").collect();
    assert_eq!(tables.len(), 2);
    let rows = |t: &roxmltree::Node| t.children().filter(|n| n.has_tag_name("tr")).count();
    assert_eq!(rows(&tables[0]), 1 + 4);
    assert_eq!(rows(&tables[1]), 1 + 2);

    // Charts: success, two error distributions and registration time, each titled.
    let svgs: Vec<_> = named("svg").collect();
    assert_eq!(svgs.len(), 4);
    for svg in &svgs {
        assert!(svg.attribute("viewBox").is_some());
        assert!(svg.children().any(|n| n.has_tag_name("title")));
    }
    // A bar per group in the success chart.
    assert_eq!(
        svgs[0]
            .descendants()
            .filter(|n| n.has_tag_name("rect"))
            .count(),
        4
    );

    // Self-contained: no scripts, no fetched resources.
    assert_eq!(named("script").count(), 0);
    for node in doc.descendants() {
        for attr in ["src", "href"] {
            assert!(
                node.attribute(attr).is_none(),
                "{attr} on <{}>",
                node.tag_name().name()
            );
        }
    }

    // The numbers are the report's: 4 of 12 direct insertions = 33.3 %.
    let cells: Vec<String> = tables[0]
        .descendants()
        .filter(|n| n.has_tag_name("td"))
        .map(|n| n.text().unwrap_or_default().to_owned())
        .collect();
    assert!(cells.iter().any(|c| c == "33.3"), "{cells:?}");
    assert!(cells.iter().any(|c| c == "75.0"), "{cells:?}");
}

#[test]
fn every_format_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let files = reports::render::write_all(&Report::build(&runs()), dir.path()).unwrap();
    let names: Vec<_> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for name in [
        "report.md",
        "report.csv",
        "report.json",
        "report.html",
        "success.svg",
        "registration_time.svg",
    ] {
        assert!(names.iter().any(|n| n == name), "{name} missing: {names:?}");
    }
    let csv = std::fs::read_to_string(dir.path().join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(json["paired"].as_array().unwrap().len(), 2);
    assert_eq!(
        json["groups"][0]["translation_errors_mm"]
            .as_array()
            .unwrap()
            .len(),
        12
    );
    for svg in ["success.svg", "translation_error.svg"] {
        let text = std::fs::read_to_string(dir.path().join(svg)).unwrap();
        roxmltree::Document::parse(&text).expect("each SVG file is well-formed");
    }
}
