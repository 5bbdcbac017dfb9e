//! Pose vectors `[x, y, z, alpha, beta, gamma]` in mm and degrees, with
//! `R = Rz(gamma) Ry(beta) Rx(alpha)` (the paper's convention, which the project's design
//! brief fixes), their conversion to metre isometries, and pose helpers.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A pose as the paper writes it: mm and degrees.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseVec(pub [f64; 6]);

impl PoseVec {
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector * 1e3;
        let (a, b, g) = iso.rotation.euler_angles();
        Self([
            t.x,
            t.y,
            t.z,
            a.to_degrees(),
            b.to_degrees(),
            g.to_degrees(),
        ])
    }

    pub fn to_isometry(&self) -> Isometry3<f64> {
        let [x, y, z, a, b, g] = self.0;
        Isometry3::from_parts(
            Translation3::new(x * 1e-3, y * 1e-3, z * 1e-3),
            UnitQuaternion::from_euler_angles(a.to_radians(), b.to_radians(), g.to_radians()),
        )
    }
}

/// `[x, y, z, qw, qx, qy, qz]` in metres: the form poses take across the Python boundary.
pub fn to_wxyz(iso: &Isometry3<f64>) -> [f64; 7] {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

pub fn from_wxyz(v: &[f64; 7]) -> Isometry3<f64> {
    let q = nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]);
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    )
}

/// A pure translation, metres. `frame * t` moves along `frame`'s axes; `t * pose` moves
/// `pose` along the axes of the frame `pose` is expressed in (the task frame).
pub fn local_translation(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

/// A pure rotation by ZYX Euler angles (rad), `R = Rz(gamma) Ry(beta) Rx(alpha)`; exact
/// for any angles. `pose * r` rotates about `pose`'s own origin and axes.
pub fn local_rotation(alpha: f64, beta: f64, gamma: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(alpha, beta, gamma),
    )
}

/// A uniform draw from `[-half, half]`; exactly 0 (and no draw) when `half` is not
/// positive.
pub fn uniform_symmetric(rng: &mut impl Rng, half: f64) -> f64 {
    if half > 0.0 {
        rng.random_range(-half..=half)
    } else {
        0.0
    }
}

/// `pose * offset` (mm, deg) for an offset drawn uniformly within `offset_mm` in x, y, z
/// and `offset_deg` in alpha, beta, gamma.
pub fn offset_pose(
    rng: &mut impl Rng,
    pose: &[f64; 6],
    offset_mm: f64,
    offset_deg: f64,
) -> [f64; 6] {
    let mut u = |half: f64| uniform_symmetric(rng, half);
    let delta = PoseVec([
        u(offset_mm),
        u(offset_mm),
        u(offset_mm),
        u(offset_deg),
        u(offset_deg),
        u(offset_deg),
    ]);
    PoseVec::from_isometry(&(PoseVec(*pose).to_isometry() * delta.to_isometry())).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn pose_vector_round_trips_and_follows_zyx_convention() {
        let p = PoseVec([1.0, -2.0, 3.0, 4.0, -3.0, 2.0]);
        let back = PoseVec::from_isometry(&p.to_isometry());
        for k in 0..6 {
            assert!((back.0[k] - p.0[k]).abs() < 1e-9, "{back:?}");
        }
        // R = Rz(g) Ry(b) Rx(a): rotating x by alpha alone leaves the x axis fixed.
        let rx = PoseVec([0.0, 0.0, 0.0, 30.0, 0.0, 0.0]).to_isometry();
        assert!((rx.rotation * Vector3::x() - Vector3::x()).norm() < 1e-12);
        let composed = PoseVec([0.0, 0.0, 0.0, 10.0, 20.0, 30.0])
            .to_isometry()
            .rotation;
        let manual = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 20f64.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 10f64.to_radians());
        assert!(composed.angle_to(&manual) < 1e-12);
    }

    #[test]
    fn wxyz_round_trip() {
        let iso = PoseVec([5.0, 6.0, 7.0, 1.0, 2.0, 3.0]).to_isometry();
        let back = from_wxyz(&to_wxyz(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-15);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    }
}
