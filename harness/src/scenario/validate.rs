//! The checks serde cannot make: ranges, consistency between sections, and what each
//! engine can resolve. Run on load and again after command-line overrides.

use std::path::Path;

use super::{Backend, PolicyKind, Scenario, ScenarioError, pybullet_jam_penetration_mm};

impl Scenario {
    /// Checks values serde cannot: ranges, and what each engine can resolve. Run again
    /// after command-line overrides.
    pub fn validate(&self, path: &Path) -> Result<(), ScenarioError> {
        let invalid = |field: &str, message: String| ScenarioError::Invalid {
            path: path.to_owned(),
            field: field.to_owned(),
            message,
        };
        let positive = [
            ("control.period_s", self.control.period_s),
            ("physics.timestep_s", self.physics.timestep_s),
            (
                "physics.solref_timeconst_s",
                self.physics.solref_timeconst_s,
            ),
            (
                "physics.max_penetration_mm",
                self.physics.max_penetration_mm,
            ),
            ("physics.peg_density", self.physics.peg_density),
            ("success.time_limit_s", self.success.time_limit_s),
            ("success.jam_force_n", self.success.jam_force_n),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(
                    field,
                    format!("must be a positive number, got {value}"),
                ));
            }
        }
        if self.control.period_s < self.physics.timestep_s {
            return Err(invalid(
                "control.period_s",
                format!(
                    "{} s is shorter than physics.timestep_s {} s: the client cannot run faster \
                     than the simulator",
                    self.control.period_s, self.physics.timestep_s
                ),
            ));
        }
        if self.physics.solref_timeconst_s < 2.0 * self.physics.timestep_s {
            return Err(invalid(
                "physics.solref_timeconst_s",
                format!(
                    "{} s is below 2 x physics.timestep_s; MuJoCo cannot resolve a contact \
                     stiffer than that and would silently clamp it",
                    self.physics.solref_timeconst_s
                ),
            ));
        }
        let pb = &self.pybullet;
        if !(pb.collision_margin_mm.is_finite() && pb.collision_margin_mm >= 0.0) {
            return Err(invalid(
                "pybullet.collision_margin_mm",
                format!("must be zero or positive, got {}", pb.collision_margin_mm),
            ));
        }
        if pb.collision_margin_mm > 0.5 * self.part.clearance_mm {
            return Err(invalid(
                "pybullet.collision_margin_mm",
                format!(
                    "{} mm rounds the part's edges by more than half its {} mm clearance; use \
                     at most {} mm",
                    pb.collision_margin_mm,
                    self.part.clearance_mm,
                    0.5 * self.part.clearance_mm
                ),
            ));
        }
        if self.backend == Backend::Pybullet {
            let suggested = self.pybullet_timestep_s();
            if self.physics.timestep_s > suggested {
                return Err(invalid(
                    "physics.timestep_s",
                    format!(
                        "{} s is too coarse for PyBullet at {} mm clearance: pressed at the {} N \
                         jam force the peg would sink up to {:.3} mm into the hole's walls, more \
                         than half the clearance, and trials would report nonsense. Use \
                         physics.timestep_s: {suggested:.6} or less (docs/physics.md has the \
                         measurements)",
                        self.physics.timestep_s,
                        self.part.clearance_mm,
                        self.success.jam_force_n,
                        pybullet_jam_penetration_mm(
                            self.physics.timestep_s,
                            self.success.jam_force_n
                        )
                    ),
                ));
            }
        }
        for (field, value) in [
            ("pybullet.erp", pb.erp),
            ("pybullet.contact_erp", pb.contact_erp),
            ("pybullet.friction_erp", pb.friction_erp),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(invalid(field, format!("must lie in 0..1, got {value}")));
            }
        }
        if !(self.log.rate_hz.is_finite() && self.log.rate_hz >= 0.0) {
            return Err(invalid(
                "log.rate_hz",
                format!(
                    "must be zero (every control period) or positive, got {}",
                    self.log.rate_hz
                ),
            ));
        }
        if self.policies.contains(&PolicyKind::Manifold) {
            // The deepest observations: the partial insertion plus stage 1's descent.
            let deepest =
                self.search.engage_depth_mm + self.manifold_policy.collect.target_depth_mm;
            let region = self.manifold.region.max_depth_mm;
            if deepest > region {
                return Err(invalid(
                    "manifold_policy.collect.target_depth_mm",
                    format!(
                        "observations reach {deepest} mm below the mouth (search.\
                         engage_depth_mm + target_depth_mm) but the manifold only spans \
                         {region} mm (manifold.region.max_depth_mm): deeper contacts would \
                         project onto the region's edge and bias the estimate. Lower \
                         target_depth_mm to {} or raise max_depth_mm",
                        region - self.search.engage_depth_mm
                    ),
                ));
            }
            if deepest >= self.part.depth_mm {
                return Err(invalid(
                    "manifold_policy.collect.target_depth_mm",
                    format!(
                        "observations would reach {deepest} mm below the mouth, not above \
                         the {} mm hole's floor (part.depth_mm)",
                        self.part.depth_mm
                    ),
                ));
            }
        }
        if self.trials == 0 {
            return Err(invalid("trials", "must be at least 1".into()));
        }
        if self.policies.is_empty() {
            return Err(invalid(
                "policies",
                "name at least one policy: [direct]".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::scenario::tests::parse;

    #[test]
    fn invalid_values_name_their_field() {
        let err =
            parse("name: t\npart: {kind: gear, clearance_mm: 0.3}\ncontrol: {period_s: 0.0001}\n")
                .unwrap_err()
                .to_string();
        assert!(err.contains("control.period_s"), "{err}");
    }

    #[test]
    fn observations_deeper_than_the_manifold_are_refused() {
        let base = "name: t\npart: {kind: gear, clearance_mm: 0.3}\npolicies: [manifold]\n";
        let ok = format!("{base}manifold_policy: {{collect: {{target_depth_mm: 5}}}}\n");
        parse(&ok).unwrap();
        let deep = format!(
            "{base}manifold_policy: {{collect: {{target_depth_mm: 12}}}}\n\
             manifold: {{region: {{max_depth_mm: 8}}}}\n"
        );
        let err = parse(&deep).unwrap_err().to_string();
        assert!(
            err.contains("manifold_policy.collect.target_depth_mm")
                && err.contains("max_depth_mm")
                && err.contains("Lower target_depth_mm to 7"),
            "{err}"
        );
        // The direct policy alone does not collect: no constraint.
        parse(&deep.replace("[manifold]", "[direct]")).unwrap();
    }
}
