//! The probe search against the prism stand-in (exact part geometry, no simulator): it
//! measures the face, traces the mouth, fits the hole and reaches a partial insertion
//! from draws over the scenarios' whole error box, on every built-in part.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Isometry3;
use policies::part::Part;
use policies::pose::{PoseVec, uniform_symmetric};
use policies::prism_standin::PrismStandIn;
use policies::search::{self, Search, SearchKind, SearchParams};
use policies::session::{Limits, Session};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const PERIOD_S: f64 = 0.004;

fn nominal() -> Isometry3<f64> {
    Isometry3::translation(0.55, 0.0, 0.1)
}

struct Outcome {
    reached: bool,
    depth_mm: f64,
    fit_error: Option<[f64; 6]>,
    report: String,
}

fn run(part: &Part, error: &PoseVec) -> Outcome {
    let params = SearchParams {
        max_time_s: 60.0,
        ..SearchParams::default()
    };
    let hole = nominal() * error.to_isometry();
    let mut robot = PrismStandIn::new(part, hole, params.start_pose(&nominal()));
    let initial = robot.state.clone();
    let limits = Limits {
        jam_force_n: 1e9, // the stand-in has no dynamics: its forces are springs only
        time_limit_s: 90.0,
        jam_filter_s: 0.02,
    };
    let mut session = Session::new(&mut robot, limits, PERIOD_S, 1.0, initial);
    let search = Search {
        kind: SearchKind::Probe,
        params: &params,
        part,
    };
    let outcome = search::reach_partial_insertion(&mut session, &nominal(), &search).unwrap();
    let depth_mm = -(hole.inverse() * session.state.peg).translation.z * 1e3;
    let probe = outcome.probe.clone().unwrap();
    Outcome {
        reached: outcome.reached(),
        depth_mm,
        fit_error: probe
            .hole_estimate
            .map(|e| PoseVec::from_isometry(&(hole.inverse() * e)).0),
        report: format!(
            "{:?}\ncontacts (tip in the true hole frame, mm deg): {:?}",
            probe.fit,
            probe
                .contacts
                .iter()
                .map(|c| PoseVec::from_isometry(&(hole.inverse() * c))
                    .0
                    .map(|v| (v * 100.0).round() / 100.0))
                .collect::<Vec<_>>()
        ),
    }
}

mod common;
use common::all_parts as parts;

#[test]
fn the_probe_search_reaches_a_partial_insertion_from_anywhere_in_the_error_box() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for (kind, part) in parts() {
        let clearance = part.spec.clearance_mm;
        for draw in 0..6 {
            let mut u = |h: f64| uniform_symmetric(&mut rng, h);
            let error = PoseVec([u(5.0), u(5.0), 0.0, u(5.0), u(5.0), u(5.0)]);
            let o = run(&part, &error);
            let e = o.fit_error.unwrap_or([f64::NAN; 6]);
            assert!(
                o.reached,
                "{kind:?} draw {draw} {error:?}: no partial insertion; {}",
                o.report
            );
            assert!(
                o.depth_mm > 0.5,
                "{kind:?} draw {draw}: a false detection at {} mm",
                o.depth_mm
            );
            // The fit: well inside the clearance and the yaw capture.
            assert!(
                e[0].hypot(e[1]) < clearance / 3.0,
                "{kind:?} draw {draw}: {e:?}"
            );
            assert!(e[5].abs() < 0.15, "{kind:?} draw {draw}: {e:?}");
            assert!(
                e[3].abs() < 0.05 && e[4].abs() < 0.05,
                "{kind:?} draw {draw}: tilt {e:?}"
            );
        }
    }
}
