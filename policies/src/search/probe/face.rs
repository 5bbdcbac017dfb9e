//! The block's top face: the stylus touches around the hole and the plane through them.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::stylus::{
    Glide, Halt, Pace, Prober, TOUCH_BELOW_MM, TOUCH_SETTLE_S, TOUCH_SPEED_MM_S, TOUCH_START_MM,
};
use crate::session::{Session, Stop};

/// The plane through `points` (least squares), normal towards `up`: `(normal, offset)`
/// with `normal . p = offset` on the plane.
pub(super) fn fit_plane(points: &[Vector3<f64>], up: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let centroid = points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p - centroid) * (p - centroid).transpose())
        .sum();
    let eigen = scatter.symmetric_eigen();
    let smallest = eigen.eigenvalues.imin();
    let mut normal: Vector3<f64> = eigen.eigenvectors.column(smallest).into_owned();
    if normal.dot(up) < 0.0 {
        normal = -normal;
    }
    (normal, normal.dot(&centroid))
}

/// The frame on the plane `normal . p = offset` under the estimate's origin, with z the
/// normal and x the estimate's x projected onto the plane.
pub(super) fn face_frame(
    estimate: &Isometry3<f64>,
    normal: &Vector3<f64>,
    offset: f64,
) -> Isometry3<f64> {
    let o = estimate.translation.vector;
    let origin = o - normal * (normal.dot(&o) - offset);
    let ex = estimate.rotation * Vector3::x();
    let x = (ex - normal * ex.dot(normal)).normalize();
    let y = normal.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, *normal]));
    Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

impl Prober<'_> {
    /// Touches the face with the stylus around the estimate; the contact points (base
    /// frame, m, the lowest corner under the plane found) and the plane.
    pub(super) fn measure_face(
        &mut self,
        session: &mut Session<'_>,
        estimate: &Isometry3<f64>,
        touch_radius_mm: f64,
    ) -> Result<Option<(Vector3<f64>, f64, usize)>, Stop> {
        let p = self.params;
        let above = TOUCH_START_MM;
        let mut touches: Vec<Isometry3<f64>> = Vec::new();
        // On the diagonals, where a square block reaches farthest (three or four of them).
        for k in 0..p.face_touches.clamp(3, 4) {
            let a = (45.0 + 90.0 * k as f64).to_radians();
            let point = Vector3::new(touch_radius_mm * a.cos(), touch_radius_mm * a.sin(), above);
            let here = self.stylus_at(session, estimate);
            let lifted = here.z.max(above);
            if let Glide::OutOfTime =
                self.move_over(session, estimate, Vector3::new(here.x, here.y, lifted))?
            {
                return Ok(None);
            }
            if let Glide::OutOfTime = self.move_over(session, estimate, point)? {
                return Ok(None);
            }
            let bottom = point - Vector3::new(0.0, 0.0, above + TOUCH_BELOW_MM);
            match self.glide(
                session,
                estimate,
                bottom,
                TOUCH_SPEED_MM_S,
                Halt::Contact,
                Pace::Steady,
            )? {
                Glide::OutOfTime => return Ok(None),
                Glide::Arrived => continue, // nothing there (off the block): skip it
                Glide::Stopped(..) => {
                    self.hold(session, TOUCH_SETTLE_S)?;
                    touches.push(session.state.peg);
                }
            }
            self.move_over(session, estimate, point)?;
        }
        if touches.len() < 3 {
            return Ok(None);
        }
        // The same corner touched every time; which one is lowest depends on the plane,
        // so find both together.
        let profile: Vec<Vector3<f64>> = self
            .profile
            .iter()
            .map(|v| Vector3::new(v[0], v[1], 0.0) * 1e-3)
            .collect();
        let mut normal = estimate.rotation * Vector3::z();
        let mut offset = 0.0;
        for _ in 0..3 {
            let points: Vec<Vector3<f64>> = touches
                .iter()
                .map(|t| {
                    profile
                        .iter()
                        .map(|v| (t * Point3::from(*v)).coords)
                        .min_by(|a, b| a.dot(&normal).total_cmp(&b.dot(&normal)))
                        .unwrap_or(t.translation.vector)
                })
                .collect();
            (normal, offset) = fit_plane(&points, &(estimate.rotation * Vector3::z()));
        }
        Ok(Some((normal, offset, touches.len())))
    }
}
