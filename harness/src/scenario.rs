//! The scenario file: what to simulate, how many trials, and every physics and policy
//! setting, with defaults. Unknown keys are errors that name the file, the line and
//! the nearest valid key, so a typo never silently falls back to a default.

use std::path::{Path, PathBuf};

use policies::direct::DirectParams;
use policies::manifold::ManifoldSpec;
use policies::part::PartSpec;
use policies::projection::MetricScale;
use policies::projection::mlp::MlpConfig;
use policies::registered::ManifoldPolicyParams;
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read the scenario file: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        path: PathBuf,
        line: u64,
        column: u64,
        message: String,
    },
    #[error("{path}: {field}: {message}")]
    Invalid {
        path: PathBuf,
        field: String,
        message: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    Mujoco,
    Pybullet,
}

impl Backend {
    pub const ALL: [Backend; 2] = [Backend::Mujoco, Backend::Pybullet];

    pub fn name(self) -> &'static str {
        match self {
            Self::Mujoco => "mujoco",
            Self::Pybullet => "pybullet",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.name() == name)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// The paper's direct-insertion baseline.
    Direct,
    /// The paper's method: observations registered to the contact manifold.
    Manifold,
}

impl PolicyKind {
    pub const ALL: [PolicyKind; 2] = [PolicyKind::Direct, PolicyKind::Manifold];

    pub fn name(self) -> &'static str {
        match self {
            Self::Direct => "direct",
            Self::Manifold => "manifold",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Names the run directory and the report rows.
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "default_trials")]
    pub trials: u32,
    #[serde(default = "default_backend")]
    pub backend: Backend,
    /// Parent directory of run directories.
    #[serde(default = "default_out")]
    pub out: PathBuf,
    pub part: PartSpec,
    #[serde(default)]
    pub hole: HoleSpec,
    #[serde(default)]
    pub success: SuccessSpec,
    #[serde(default = "default_policies")]
    pub policies: Vec<PolicyKind>,
    #[serde(default)]
    pub direct: DirectParams,
    /// The manifold policy (its search is `direct.search`, shared with the baseline).
    #[serde(default)]
    pub manifold_policy: ManifoldPolicyParams,
    #[serde(default)]
    pub manifold: ManifoldSpec,
    #[serde(default)]
    pub projection: ProjectionSpec,
    #[serde(default)]
    pub control: ControlSpec,
    /// Settings every engine reads, and MuJoCo's own.
    #[serde(default)]
    pub physics: PhysicsSpec,
    /// PyBullet's own settings (read only with `backend: pybullet`).
    #[serde(default)]
    pub pybullet: PybulletSpec,
    #[serde(default)]
    pub robot: RobotSpec,
    #[serde(default)]
    pub controller: ControllerSpec,
    #[serde(default)]
    pub sensor: SensorSpec,
    #[serde(default)]
    pub log: LogSpec,
}

fn default_trials() -> u32 {
    30
}
fn default_backend() -> Backend {
    Backend::Mujoco
}
fn default_out() -> PathBuf {
    PathBuf::from("runs")
}
fn default_policies() -> Vec<PolicyKind> {
    vec![PolicyKind::Direct]
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProjectionKind {
    Kdtree,
    Mlp,
}

/// The projection onto the manifold used online.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProjectionSpec {
    pub kind: ProjectionKind,
    /// Per-dimension metric weights on [x, y, z, alpha, beta, gamma] (1 mm = 1 deg).
    pub scale: MetricScale,
    pub mlp: MlpConfig,
}

impl Default for ProjectionSpec {
    fn default() -> Self {
        Self {
            kind: ProjectionKind::Mlp,
            scale: MetricScale::default(),
            mlp: MlpConfig::default(),
        }
    }
}

/// Where the hole is and how wrong the robot's prior belief about it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoleSpec {
    /// Nominal hole-mouth position in the robot base frame (the prior estimate), metres.
    pub position_m: [f64; 3],
    /// Per-trial error, uniform in `[-x, x]` for x and y (z is known, as in the paper).
    pub error_xy_mm: f64,
    /// Per-trial error, uniform in `[-r, r]` for alpha, beta and gamma.
    pub error_rotation_deg: f64,
}

impl Default for HoleSpec {
    fn default() -> Self {
        Self {
            position_m: [0.55, 0.0, 0.10],
            error_xy_mm: 5.0,
            error_rotation_deg: 5.0,
        }
    }
}

/// What counts as a successful insertion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuccessSpec {
    /// The tip must reach `part.depth_mm - depth_tolerance_mm` in the true hole frame.
    pub depth_tolerance_mm: f64,
    /// Sim time allowed per trial.
    pub time_limit_s: f64,
    /// A sensed contact force above this (after the jam filter) is a jam; it ends the
    /// trial.
    pub jam_force_n: f64,
    /// Time constant of the low-pass filter on the force for the jam check.
    pub jam_filter_s: f64,
}

impl Default for SuccessSpec {
    fn default() -> Self {
        Self {
            depth_tolerance_mm: 0.5,
            time_limit_s: 60.0,
            jam_force_n: 60.0,
            jam_filter_s: 0.02,
        }
    }
}

/// The client side of the robot link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlSpec {
    /// Sim time per setpoint (the control rate is its inverse).
    pub period_s: f64,
    pub damping_ratio: f64,
}

impl Default for ControlSpec {
    fn default() -> Self {
        Self {
            period_s: 0.004,
            damping_ratio: 1.0,
        }
    }
}

/// Simulator settings; docs/physics.md says why each default is what it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSpec {
    pub timestep_s: f64,
    /// Contact softness: solref time constant and damping ratio.
    pub solref_timeconst_s: f64,
    pub solref_dampratio: f64,
    pub solimp: [f64; 5],
    /// Sliding, torsional and rolling friction.
    pub friction: [f64; 3],
    pub impratio: f64,
    pub cone: String,
    pub solver: String,
    pub iterations: u32,
    pub tolerance: f64,
    pub noslip_iterations: u32,
    pub multiccd: bool,
    pub margin_mm: f64,
    /// Penetration beyond this makes the trial a `sim_fault`.
    pub max_penetration_mm: f64,
    /// Density of the peg (aluminium by default), kg/m^3.
    pub peg_density: f64,
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            timestep_s: 0.001,
            solref_timeconst_s: 0.002,
            solref_dampratio: 1.0,
            solimp: [0.95, 0.99, 0.0001, 0.5, 2.0],
            friction: [0.3, 0.005, 0.0001],
            impratio: 10.0,
            cone: "elliptic".into(),
            solver: "newton".into(),
            iterations: 50,
            tolerance: 1e-10,
            noslip_iterations: 0,
            multiccd: true,
            margin_mm: 0.0,
            max_penetration_mm: 2.0,
            peg_density: 2700.0,
        }
    }
}

/// PyBullet's contact and solver settings; docs/physics.md has the measurements behind
/// each default. The timestep, friction coefficient, peg density and penetration limit
/// come from `physics`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PybulletSpec {
    /// Bullet's margin around every convex piece; the pieces are shrunk by it, so the
    /// surface stays where the part is and only convex edges round off by this radius.
    pub collision_margin_mm: f64,
    /// How far apart cached contact points survive.
    pub contact_breaking_threshold_mm: f64,
    pub solver_iterations: u32,
    /// Error reduction for joints, contacts and friction (0..1).
    pub erp: f64,
    pub contact_erp: f64,
    pub friction_erp: f64,
    /// Cone (true) or two-direction pyramid friction.
    pub cone_friction: bool,
}

impl Default for PybulletSpec {
    fn default() -> Self {
        Self {
            collision_margin_mm: 0.01,
            contact_breaking_threshold_mm: 0.1,
            solver_iterations: 100,
            erp: 0.2,
            contact_erp: 0.2,
            friction_erp: 0.2,
            cone_friction: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSpec {
    /// Viscous joint damping, N m s/rad.
    pub joint_damping: f64,
    /// Reflected rotor inertia per joint, kg m^2.
    pub armature: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            joint_damping: 0.5,
            armature: 0.1,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Null-space posture stiffness, N m/rad.
    pub null_stiffness: f64,
    pub null_damping_ratio: f64,
    /// Joint-position mode gains, N m/rad.
    pub joint_stiffness: [f64; 7],
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            null_stiffness: 20.0,
            null_damping_ratio: 1.0,
            joint_stiffness: [800.0, 800.0, 500.0, 500.0, 200.0, 100.0, 50.0],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Gaussian noise on the sensed force, N, and torque, N m.
    pub force_noise_std_n: f64,
    pub torque_noise_std_nm: f64,
    /// The contact flag is |F| above this.
    pub contact_threshold_n: f64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            force_noise_std_n: 0.2,
            torque_noise_std_nm: 0.01,
            contact_threshold_n: 2.0,
        }
    }
}

/// PyBullet's measured peak penetration while the peg is pressed with `force_n` against
/// the block: 0.112 mm at 60 N with a 1 ms step, halving with the step (0.056 mm at
/// 0.5 ms, 0.028 mm at 0.25 ms) and growing roughly as the square root of the force
/// (0.049 / 0.092 / 0.112 mm at 10 / 30 / 60 N). Contact ERP, global ERP, CFM and solver
/// iterations did not change it (docs/physics.md).
pub fn pybullet_jam_penetration_mm(timestep_s: f64, force_n: f64) -> f64 {
    0.112 * (timestep_s / 1e-3) * (force_n.max(0.0) / 60.0).sqrt()
}

/// The coarsest PyBullet step that keeps that penetration within half the clearance.
pub fn pybullet_max_timestep_s(clearance_mm: f64, jam_force_n: f64) -> f64 {
    let per_second = pybullet_jam_penetration_mm(1.0, jam_force_n);
    if per_second > 0.0 {
        0.5 * clearance_mm / per_second
    } else {
        f64::INFINITY
    }
}

/// Per-trial MCAP logs (docs/logs.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogSpec {
    /// Write `mcap/trialNNNN-<policy>.mcap` in the run directory.
    pub mcap: bool,
    /// Sample rate of the high-rate topics (peg frame, wrench, contact, setpoint), Hz of
    /// sim time; 0 logs every control period.
    pub rate_hz: f64,
    /// zstd-compressed chunks.
    pub compression: bool,
}

impl Default for LogSpec {
    fn default() -> Self {
        Self {
            mcap: true,
            rate_hz: 50.0,
            compression: true,
        }
    }
}

impl Scenario {
    /// The largest PyBullet step, no coarser than `physics.timestep_s`, that this part's
    /// clearance allows ([`pybullet_max_timestep_s`]) and that divides the control period.
    pub fn pybullet_timestep_s(&self) -> f64 {
        let max_dt = pybullet_max_timestep_s(self.part.clearance_mm, self.success.jam_force_n);
        if self.physics.timestep_s <= max_dt {
            return self.physics.timestep_s;
        }
        self.control.period_s / (self.control.period_s / max_dt).ceil()
    }

    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let scenario: Scenario = serde_saphyr::from_str(text).map_err(|e| parse_error(&e, path))?;
        scenario.validate(path)?;
        Ok(scenario)
    }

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
                self.direct.search.engage_depth_mm + self.manifold_policy.collect.target_depth_mm;
            let region = self.manifold.region.max_depth_mm;
            if deepest > region {
                return Err(invalid(
                    "manifold_policy.collect.target_depth_mm",
                    format!(
                        "observations reach {deepest} mm below the mouth (direct.search.\
                         engage_depth_mm + target_depth_mm) but the manifold only spans \
                         {region} mm (manifold.region.max_depth_mm): deeper contacts would \
                         project onto the region's edge and bias the estimate. Lower \
                         target_depth_mm to {} or raise max_depth_mm",
                        region - self.direct.search.engage_depth_mm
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

fn parse_error(error: &serde_saphyr::Error, path: &Path) -> ScenarioError {
    let (line, column) = error
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((0, 0));
    let message = match error.without_snippet() {
        serde_saphyr::Error::SerdeUnknownField {
            field, expected, ..
        } => unknown_key_message("key", field, expected),
        serde_saphyr::Error::SerdeUnknownVariant {
            variant, expected, ..
        } => unknown_key_message("value", variant, expected),
        other => {
            let text = first_line(&other.to_string());
            parse_unknown_field(&text).unwrap_or(text)
        }
    };
    ScenarioError::Parse {
        path: path.to_owned(),
        line,
        column,
        message,
    }
}

/// Some errors reach us already rendered ("unknown field `x`, expected one of `a`, `b`").
fn parse_unknown_field(text: &str) -> Option<String> {
    let rest = &text[text.find("unknown field `")? + "unknown field `".len()..];
    let (found, rest) = rest.split_once('`')?;
    let expected: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    Some(unknown_key_message("key", found, &expected))
}

fn first_line(text: &str) -> String {
    text.lines().next().unwrap_or_default().to_owned()
}

fn unknown_key_message(what: &str, found: &str, expected: &[&str]) -> String {
    let nearest = expected
        .iter()
        .min_by_key(|candidate| edit_distance(found, candidate));
    match nearest {
        Some(best) => format!(
            "unknown {what} `{found}`; did you mean `{best}`? (valid: {})",
            expected.join(", ")
        ),
        None => format!("unknown {what} `{found}`: none are allowed here"),
    }
}

/// Levenshtein distance, for suggesting the key a typo meant.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitute = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::parse(text, Path::new("scenarios/test.yaml"))
    }

    #[test]
    fn minimal_scenario_takes_defaults() {
        let s = parse("name: t\npart: {kind: gear, clearance_mm: 0.3}\n").unwrap();
        assert_eq!(s.trials, 30);
        assert_eq!(s.backend, Backend::Mujoco);
        assert_eq!(s.physics, PhysicsSpec::default());
    }

    #[test]
    fn misspelt_key_names_file_line_and_nearest_key() {
        let text = "name: t\npart:\n  kind: gear\n  clearence_mm: 0.3\n";
        let err = parse(text).unwrap_err().to_string();
        assert!(err.starts_with("scenarios/test.yaml:4:"), "{err}");
        assert!(
            err.contains("`clearence_mm`") && err.contains("did you mean `clearance_mm`"),
            "{err}"
        );
    }

    #[test]
    fn nested_typo_and_bad_variant_are_caught() {
        let err =
            parse("name: t\npart: {kind: gear, clearance_mm: 0.3}\nphysics:\n  timestep: 0.001\n")
                .unwrap_err()
                .to_string();
        assert!(
            err.contains(":4:") && err.contains("did you mean `timestep_s`"),
            "{err}"
        );
        let err = parse("name: t\npart: {kind: gaer, clearance_mm: 0.3}\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("did you mean `gear`"), "{err}");
    }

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

    #[test]
    fn documented_defaults_are_the_real_defaults() {
        let doc = include_str!("../../docs/scenario.md");
        let yaml = doc
            .split("```yaml\n")
            .nth(1)
            .and_then(|rest| rest.split("```").next())
            .unwrap();
        let documented = parse(yaml).unwrap();
        let mut defaults = parse("name: gear\npart: {kind: gear, clearance_mm: 0.3}\n").unwrap();
        // The doc lists every part section; only the one for the kind would be used.
        defaults.part.cross = documented.part.cross.clone();
        defaults.part.gear = documented.part.gear.clone();
        defaults.part.extrusion = documented.part.extrusion.clone();
        assert_eq!(documented, defaults);
        assert_eq!(
            documented.part.gear,
            Some(policies::part::GearSpec::default())
        );
        assert_eq!(
            documented.part.cross,
            Some(policies::part::CrossSpec::default())
        );
        assert_eq!(
            documented.part.extrusion,
            Some(policies::part::ExtrusionSpec::default())
        );
    }

    #[test]
    fn edit_distance_counts_single_edits() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("same", "same"), 0);
    }
}
