//! The paper's Table I, quoted: the figures our runs are read beside.
//!
//! From *Learning the Contact Manifold for Accurate Pose Estimation During Peg-in-Hole
//! Insertion of Complex Geometries*, Table I ("Pose estimation and insertion success rate
//! results"), on a real KUKA LBR iiwa. Its direct-insertion baseline "begins from a
//! partial insertion state", so both success rates are read as success from a partial
//! insertion. The registration time is its MLP's mean over 25 trials of 100
//! observations and 50 iterations (Results, "MLP-based Nearest-Neighbor Search"), not
//! per part.

/// One part's column of the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperColumn {
    pub clearance_mm: f64,
    pub trials: usize,
    pub translation_mae_mm: f64,
    pub translation_std_mm: f64,
    pub rotation_mae_deg: f64,
    pub rotation_std_deg: f64,
    /// Success of the direct insertion from a partial insertion, %.
    pub success_direct_pct: f64,
    /// Success of the method, %.
    pub success_method_pct: f64,
}

/// The MLP registration's mean time in the paper, ms (100 observations, 50 iterations).
pub const REGISTRATION_MS: f64 = 29.0;

/// The paper's column for `part` (`cross`, `gear`, `extrusion`).
pub fn column(part: &str) -> Option<PaperColumn> {
    let (clearance_mm, trials, t, ts, r, rs, direct, method) = match part {
        "cross" => (0.1, 40, 0.50, 0.18, 0.94, 1.17, 22.5, 80.0),
        "gear" => (0.3, 60, 0.09, 0.05, 0.36, 0.22, 20.0, 100.0),
        "extrusion" => (1.0, 50, 0.08, 0.06, 0.86, 0.91, 26.0, 100.0),
        _ => return None,
    };
    Some(PaperColumn {
        clearance_mm,
        trials,
        translation_mae_mm: t,
        translation_std_mm: ts,
        rotation_mae_deg: r,
        rotation_std_deg: rs,
        success_direct_pct: direct,
        success_method_pct: method,
    })
}
