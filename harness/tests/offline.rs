//! The paper's manifold sampler, run in the simulator, produces real contact poses.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use harness::offline;
use harness::scenario::Backend;
use policies::manifold::SamplerKind;
use policies::manifold::geometric::GeometricSampler;

/// MuJoCo only: the paper samples its manifold offline in one simulator, and on PyBullet
/// this sampler never works the peg into the hole (measured: all 300 gear poses rest
/// 0-0.55 mm above the mouth), which docs/manifold.md records as open.
#[test]
fn contact_sampler_keeps_poses_that_touch_the_walls() {
    let mut scenario = common::scenario("gear", 0.3, Backend::Mujoco);
    scenario.manifold.sampler = SamplerKind::Contact;
    scenario.manifold.count = 300;
    scenario.manifold.contact.levels = 2;
    let (_, part) = common::cell(&scenario);
    let cache = tempfile::tempdir().unwrap();
    let built = offline::manifold(&scenario, &part, cache.path(), &mut offline::Silent).unwrap();
    assert!(!built.reused);
    assert_eq!(built.manifold.poses.len(), 300);
    assert_eq!(built.manifold.meta.sampler, "contact");
    let geometry = GeometricSampler::new(&part).unwrap();
    let far: Vec<f64> = built
        .manifold
        .poses
        .iter()
        .map(|p| geometry.distance(p))
        .filter(|d| *d > 0.02)
        .collect();
    // Sensed contact (force above the threshold) means geometric contact, up to the
    // engine's compliance and the control period's motion.
    assert!(
        far.len() <= 15,
        "{} of 300 poses are more than 0.02 mm from contact: {far:?}",
        far.len()
    );
    let depths: Vec<f64> = built.manifold.poses.iter().map(|p| p[2]).collect();
    assert!(
        depths
            .iter()
            .all(|z| *z < 0.5 && *z > -(scenario.manifold.region.max_depth_mm + 1.0)),
        "depths {depths:?}"
    );
    let again = offline::manifold(&scenario, &part, cache.path(), &mut offline::Silent).unwrap();
    assert!(again.reused && again.manifold == built.manifold);
}
