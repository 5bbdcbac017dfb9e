//! SE(3) exponential and logarithm (twist `[rho, phi]`, translation first) and the
//! iterated Lie-algebra mean of a set of poses.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};

fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `V(phi)`, which maps the twist's rho to the translation.
fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = hat(phi);
    if theta < 1e-8 {
        return Matrix3::identity() + 0.5 * k;
    }
    let t2 = theta * theta;
    Matrix3::identity()
        + (1.0 - theta.cos()) / t2 * k
        + (theta - theta.sin()) / (t2 * theta) * k * k
}

pub fn exp(twist: &Vector6<f64>) -> Isometry3<f64> {
    let rho = Vector3::new(twist[0], twist[1], twist[2]);
    let phi = Vector3::new(twist[3], twist[4], twist[5]);
    let rotation = UnitQuaternion::from_scaled_axis(phi);
    Isometry3::from_parts(Translation3::from(left_jacobian(&phi) * rho), rotation)
}

pub fn log(pose: &Isometry3<f64>) -> Vector6<f64> {
    let phi = pose.rotation.scaled_axis();
    let v = left_jacobian(&phi);
    let rho = v.try_inverse().unwrap_or_else(Matrix3::identity) * pose.translation.vector;
    Vector6::new(rho.x, rho.y, rho.z, phi.x, phi.y, phi.z)
}

/// The Karcher mean on SE(3): `M <- M exp(mean_i log(M^-1 X_i))` until the step is below
/// `tolerance` (twist norm) or `max_iterations` pass. Starts from the first pose.
pub fn mean(poses: &[Isometry3<f64>], tolerance: f64, max_iterations: usize) -> Isometry3<f64> {
    let Some(first) = poses.first() else {
        return Isometry3::identity();
    };
    let mut m = *first;
    for _ in 0..max_iterations {
        let n = poses.len() as f64;
        let step: Vector6<f64> = poses
            .iter()
            .map(|x| log(&(m.inverse() * x)))
            .sum::<Vector6<f64>>()
            / n;
        m *= exp(&step);
        // Products of unit quaternions drift off the unit sphere by rounding; renormalise
        // so the drift cannot compound.
        m.rotation.renormalize();
        if step.norm() < tolerance {
            break;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        )
    }

    #[test]
    fn exp_inverts_log() {
        for p in [
            pose([0.1, -0.2, 0.3], [0.4, -0.1, 0.2]),
            pose([1.0, 0.0, 0.0], [0.0, 0.0, 2.5]),
            Isometry3::identity(),
        ] {
            let back = exp(&log(&p));
            assert!((back.translation.vector - p.translation.vector).norm() < 1e-12);
            assert!(back.rotation.angle_to(&p.rotation) < 1e-12);
        }
    }

    #[test]
    fn mean_of_one_pose_and_of_symmetric_pairs() {
        let p = pose([0.3, 0.1, -0.2], [0.2, 0.1, -0.3]);
        let m = mean(&[p], 1e-12, 50);
        assert!((m.translation.vector - p.translation.vector).norm() < 1e-12);
        // Poses symmetric about c (c exp(+-xi)) average to c exactly.
        let c = pose([0.5, -0.5, 0.2], [0.1, 0.2, 0.3]);
        let xi = Vector6::new(0.1, 0.2, -0.1, 0.05, -0.1, 0.2);
        let m = mean(&[c * exp(&xi), c * exp(&-xi)], 1e-14, 100);
        assert!((m.translation.vector - c.translation.vector).norm() < 1e-10);
        assert!(m.rotation.angle_to(&c.rotation) < 1e-10);
        // Pure translations average arithmetically.
        let ts = [
            pose([1.0, 0.0, 0.0], [0.0; 3]),
            pose([0.0, 2.0, 0.0], [0.0; 3]),
            pose([0.0, 0.0, 3.0], [0.0; 3]),
        ];
        let m = mean(&ts, 1e-14, 100);
        assert!((m.translation.vector - Vector3::new(1.0 / 3.0, 2.0 / 3.0, 1.0)).norm() < 1e-12);
        // Rotations about one axis average their angles.
        let rs = [
            pose([0.0; 3], [0.0, 0.0, 0.1]),
            pose([0.0; 3], [0.0, 0.0, 0.5]),
        ];
        let m = mean(&rs, 1e-14, 100);
        assert!((m.rotation.angle() - 0.3).abs() < 1e-12);
    }
}
