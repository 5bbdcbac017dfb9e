//! The mouth traces from a dip and the fit of the hole to their wall contacts.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Vector3};

use super::stylus::{Glide, Halt, Pace, Prober};
use crate::search::mouth::{MouthFit, MouthModel, MouthObservation};
use crate::session::{Session, Stop};

/// A wall pushes mostly sideways; a stop with more vertical force than that is the peg
/// riding on the mouth's edge, which the walls-only fit would misread: the trace stops
/// there, but the pose is not used.
fn is_wall(force_in_face: &Vector3<f64>) -> bool {
    force_in_face.xy().norm() > force_in_face.z.abs()
}

/// Contacts whose tips are closer than this are one contact, m.
const SAME_CONTACT_M: f64 = 2e-5;

/// Contacts the fit needs at least: three unknowns.
const MIN_CONTACTS: usize = 4;

impl Prober<'_> {
    /// The mouth fit to `contacts` and the free poses seen so far; none with fewer than
    /// [`MIN_CONTACTS`].
    pub(super) fn fit(
        &self,
        model: &MouthModel,
        face: &Isometry3<f64>,
        contacts: &[Isometry3<f64>],
    ) -> Option<MouthFit> {
        // The same contact twice (a stylus that could not move off a wall) says nothing
        // new and would outweigh the others.
        let mut distinct: Vec<Isometry3<f64>> = Vec::new();
        for c in contacts {
            if distinct
                .iter()
                .all(|d| (d.translation.vector - c.translation.vector).norm() > SAME_CONTACT_M)
            {
                distinct.push(*c);
            }
        }
        let contacts = distinct;
        if contacts.len() < MIN_CONTACTS {
            return None;
        }
        let in_face = |pose: &Isometry3<f64>| {
            let mut rel = face.inverse() * pose;
            rel.translation.vector *= 1e3;
            model.section(&rel)
        };
        let observations: Vec<MouthObservation> = contacts
            .iter()
            .map(|c| MouthObservation {
                section: in_face(c),
                touching: true,
            })
            .chain(self.free.iter().map(|f| MouthObservation {
                section: in_face(f),
                touching: false,
            }))
            .collect();
        let p = self.params;
        Some(model.fit(&observations, [0.0; 3], p.fit_range, p.fit_step))
    }

    /// From the dipped stylus at `centre`, traces the walls along `directions` (deg, face
    /// frame) and sideways from each; the contact poses (base frame). Ends in the mouth
    /// where the last trace stopped: every caller lifts next. Inside the mouth it moves
    /// only at the trace speed, since a fast move there lags the arm into a wall.
    pub(super) fn trace(
        &mut self,
        session: &mut Session<'_>,
        face: &Isometry3<f64>,
        centre: Vector3<f64>,
        directions: &[f64],
    ) -> Result<Vec<Isometry3<f64>>, Stop> {
        let p = self.params;
        let dip = -p.dip_depth_mm;
        let mut contacts = Vec::new();
        for degrees in directions {
            // Lift, turn the stylus towards the trace, dip again at the centre.
            self.lift(session, face)?;
            self.turn_to(session, face, *degrees)?;
            let Some(centre) = self.lower(session, face, [centre.x, centre.y])? else {
                continue; // the cap would sit on the face here: skip this direction
            };
            let a = degrees.to_radians();
            let out = Vector3::new(a.cos(), a.sin(), 0.0);
            let side = Vector3::new((a + FRAC_PI_2).cos(), (a + FRAC_PI_2).sin(), 0.0);
            let far = centre + out * p.max_trace_mm;
            let wall = match self.glide(
                session,
                face,
                far,
                p.trace_speed_mm_s,
                Halt::Wall(p.wall_force_n),
                Pace::Steady,
            )? {
                Glide::OutOfTime => return Ok(contacts),
                Glide::Arrived => None,
                Glide::Stopped(pose, force) => Some((pose, force)),
            };
            let Some((pose, force)) = wall else {
                continue; // no wall within reach: the next direction lifts from here
            };
            if is_wall(&force) {
                contacts.push(pose);
            }
            let mut at_wall = self.stylus_at(session, face) - out * p.back_off_mm;
            at_wall.z = dip;
            for sign in [1.0, -1.0] {
                // Backed off the wall, then (second side) back from the first side's trace.
                self.glide(
                    session,
                    face,
                    at_wall,
                    p.trace_speed_mm_s,
                    Halt::Never,
                    Pace::Smooth,
                )?;
                let to = at_wall + side * (sign * p.max_sideways_mm);
                match self.glide(
                    session,
                    face,
                    to,
                    p.trace_speed_mm_s,
                    Halt::Wall(p.wall_force_n),
                    Pace::Steady,
                )? {
                    Glide::OutOfTime => return Ok(contacts),
                    Glide::Arrived => {}
                    Glide::Stopped(pose, force) => {
                        if is_wall(&force) {
                            contacts.push(pose);
                        }
                        let mut off = self.stylus_at(session, face) - side * (sign * p.back_off_mm);
                        off.z = dip;
                        self.glide(
                            session,
                            face,
                            off,
                            p.trace_speed_mm_s,
                            Halt::Never,
                            Pace::Smooth,
                        )?;
                    }
                }
            }
        }
        Ok(contacts)
    }
}
