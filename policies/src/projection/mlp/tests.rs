use super::*;

#[test]
fn moving_back_along_the_ray_keeps_the_depth_and_moves_the_distance_asked() {
    let q: Pose6 = [0.3, -0.4, -7.0, 1.2, 0.0, -0.5];
    let length = radial_length(&q);
    for distance in [-0.5, 0.0, 0.25, length] {
        let moved = back_along_ray(&q, distance);
        assert_eq!(moved[2], q[2], "depth kept");
        // Along the ray from the aligned pose at that depth, by the distance asked.
        assert!((radial_length(&moved) - (length - distance)).abs() < 1e-12);
        let scale = 1.0 - distance / length;
        for k in [0, 1, 3, 4, 5] {
            assert!((moved[k] - q[k] * scale).abs() < 1e-12, "{k}: {moved:?}");
        }
    }
    let on_axis: Pose6 = [0.0, 0.0, -3.0, 0.0, 0.0, 0.0];
    assert_eq!(back_along_ray(&on_axis, 0.7), on_axis);
}

#[test]
fn a_pivoted_tilt_keeps_its_pivot_on_the_hole_axis() {
    use crate::pose::PoseVec;
    // 6 mm deep, tilted 1.5 deg and 0.8 deg, with an offset the pivot replaces.
    let q: Pose6 = [0.04, -0.03, -6.0, 1.5, -0.8, 0.3];
    for fraction in [0.0, 0.5, 1.0] {
        let turned = pivoted(&q, fraction);
        assert_eq!(
            [turned[2], turned[3], turned[4], turned[5]],
            [q[2], q[3], q[4], q[5]]
        );
        // The point of the peg's axis `fraction` of the engaged length above the tip,
        // carried by the turned pose: on the hole's axis, at its own height, to the
        // second order of the tilt (h theta^2 / 2 = 0.0027 mm at most here, against
        // the tip's offsets of 0.1 mm).
        let height_m = fraction * 6.0e-3;
        let pivot = PoseVec(turned).to_isometry() * nalgebra::Point3::new(0.0, 0.0, height_m);
        assert!(pivot.x.hypot(pivot.y) * 1e3 < 3e-3, "{fraction}: {pivot:?}");
        assert!(
            (pivot.z * 1e3 - (-6.0 + fraction * 6.0)).abs() < 3e-3,
            "{pivot:?}"
        );
        if fraction > 0.0 {
            // Without the turn the same point is off the axis by the tilt's lever.
            let unturned = PoseVec(q).to_isometry() * nalgebra::Point3::new(0.0, 0.0, height_m);
            assert!(unturned.x.hypot(unturned.y) * 1e3 > 0.05, "{unturned:?}");
        }
    }
    // Above the mouth there is no engaged length: the tip is the pivot.
    let above = pivoted(&[0.1, 0.1, 0.5, 2.0, 2.0, 0.0], 0.5);
    assert_eq!((above[0], above[1]), (0.0, 0.0));
}

#[test]
fn the_ray_heads_normal_is_the_gradient_of_its_distance_beyond_the_boundary() {
    // An untrained network is as good as a trained one for the chain rule: the
    // normal from the backward pass must match differences of its own projection.
    let config = MlpConfig {
        width: 24,
        hidden_layers: 2,
        activation: Activation::Tanh,
        seed: 3,
        ..MlpConfig::boundary()
    };
    let mlp = MlpProjection::new(
        config,
        [0.0, 0.0, -6.0, 0.0, 0.0, 0.0],
        [0.1, 0.1, 3.0, 1.0, 1.0, 0.3],
        MetricScale::default(),
    )
    .expect("network");
    let queries: Vec<Pose6> = vec![
        [0.05, -0.02, -4.0, 1.2, -0.7, 0.1],
        [-0.03, 0.06, -9.5, -0.4, 0.9, -0.2],
        [0.2, 0.1, -1.0, 0.3, 0.0, 0.05],
    ];
    let surface = mlp.project_onto_surface(&queries).expect("surface");
    let points = mlp.project(&queries).expect("points");
    // The network's radius, signed (an untrained one may give a negative one), from the
    // foot's scale along the ray: every query has a tilt about x.
    let beyond = |q: &Pose6| -> f64 {
        let foot = mlp.project(std::slice::from_ref(q)).expect("point")[0];
        radial_length(q) * (1.0 - foot[3] / q[3])
    };
    for ((q, s), p) in queries.iter().zip(&surface).zip(&points) {
        assert_eq!(s.point, *p, "the same foot as project()");
        let h = 1e-3;
        let gradient: [f64; 6] = std::array::from_fn(|k| {
            let (mut up, mut down) = (*q, *q);
            up[k] += h;
            down[k] -= h;
            (beyond(&up) - beyond(&down)) / (2.0 * h)
        });
        let norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
        for k in 0..6 {
            assert!(
                (s.normal[k] - gradient[k] / norm).abs() < 2e-3,
                "{q:?}: {k}: {:?} against {gradient:?}",
                s.normal
            );
        }
    }
}
