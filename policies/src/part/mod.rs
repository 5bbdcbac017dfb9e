//! Parts: the peg and the hole block as exact convex pieces.
//!
//! A part is a 2-D profile extruded along z. The peg is the profile; the hole is the
//! profile offset outward by the clearance ([`offset`]) cut into a block. Physics engines
//! collide only convex shapes, so both are split exactly into convex prisms
//! ([`decompose`]); the same prisms feed MuJoCo, PyBullet and parry3d ([`solid`]).
//! Because every block piece is a vertical prism, peg/block intersection reduces to 2-D
//! ([`collide`]); the capture region of a search is computed with it ([`capture`]).
//!
//! Frames (ARCHITECTURE.md, "Frames and units"): the peg frame has its origin at the centre of the peg tip,
//! +z towards the flange; the hole frame has its origin at the centre of the hole
//! mouth on the block's top face, +z out of the hole. Lengths here are millimetres.

pub mod builtin;
pub mod capture;
pub mod collide;
pub mod decompose;
pub mod offset;
pub mod profile;
pub mod solid;

use serde::{Deserialize, Serialize};

use crate::ranges::{Fields, PART_MM, Ranged, between, positive};

pub use builtin::{CrossSpec, ExtrusionSpec, GearSpec};
pub use decompose::ConvexPiece;
pub use profile::{Point2, Profile};
pub use solid::Prism;

/// What went wrong building a part; each names the scenario field to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PartError {
    #[error("{field}: a polygon needs at least 3 points, got {count}")]
    TooFewPoints { field: String, count: usize },
    #[error("{field}: point {index} is not a finite number")]
    NonFinite { field: String, index: usize },
    #[error("{field}: point {index} repeats the point before it; remove it")]
    RepeatedPoint { field: String, index: usize },
    #[error("{field}: the polygon has (almost) zero area; its points are collinear")]
    Degenerate { field: String },
    #[error(
        "{field}: the polygon is not simple: edge {edge_a} touches or crosses edge {edge_b} \
         (edge i runs from point i to point i+1); list the outline once, without crossings"
    )]
    SelfIntersecting {
        field: String,
        edge_a: usize,
        edge_b: usize,
    },
    #[error("part.clearance_mm: must be a positive number of millimetres, got {clearance}")]
    ClearanceNotPositive { clearance: f64 },
    #[error(
        "part.clearance_mm: {clearance} mm is too large for this profile: offsetting it \
         outward folds the hole outline over at edge {edge}, so a feature of the profile is \
         narrower than twice the clearance; use a smaller clearance"
    )]
    ClearanceTooLarge { clearance: f64, edge: usize },
    #[error("part.{field}: must be a positive number, got {value}")]
    NotPositive { field: &'static str, value: f64 },
    #[error("part.gear.teeth: a gear needs at least 3 teeth, got {0}")]
    TooFewTeeth(u32),
    #[error("part.polygon: required when part.kind is polygon (a list of [x, y] points in mm)")]
    MissingPolygon,
    #[error("part.{field}: only allowed when part.kind is {field}, but part.kind is {kind}")]
    WrongSection {
        field: &'static str,
        kind: &'static str,
    },
    #[error(
        "part.block_mm: the block {block:?} mm does not leave a wall of at least 1 mm around \
         the hole (hole outline spans {span:?} mm); make the block larger"
    )]
    BlockTooSmall { block: [f64; 2], span: [f64; 2] },
    #[error("convex decomposition failed: {0}")]
    Decomposition(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PartKind {
    Cross,
    Gear,
    Extrusion,
    Polygon,
}

impl PartKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Cross => "cross",
            Self::Gear => "gear",
            Self::Extrusion => "extrusion",
            Self::Polygon => "polygon",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HoleKind {
    /// A floor of `floor_mm` under the cut: the peg bottoms out at full depth.
    Blind,
    /// Cut through the block.
    Through,
}

/// The `part:` section of a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    pub kind: PartKind,
    /// Per side: a centred, aligned peg is this far from every wall.
    pub clearance_mm: f64,
    /// Depth of the cut, from the mouth to the floor.
    #[serde(default = "default_depth")]
    pub depth_mm: f64,
    #[serde(default = "default_peg_length")]
    pub peg_length_mm: f64,
    #[serde(default = "default_hole")]
    pub hole: HoleKind,
    #[serde(default = "default_floor")]
    pub floor_mm: f64,
    /// Outer size of the block in x and y; default: the hole plus a 15 mm wall.
    #[serde(default)]
    pub block_mm: Option<[f64; 2]>,
    #[serde(default)]
    pub polygon: Option<Vec<Point2>>,
    #[serde(default)]
    pub cross: Option<CrossSpec>,
    #[serde(default)]
    pub gear: Option<GearSpec>,
    #[serde(default)]
    pub extrusion: Option<ExtrusionSpec>,
}

fn default_depth() -> f64 {
    15.0
}
fn default_peg_length() -> f64 {
    60.0
}
fn default_hole() -> HoleKind {
    HoleKind::Blind
}
fn default_floor() -> f64 {
    5.0
}

impl PartSpec {
    /// A built-in part with default dimensions.
    pub fn builtin(kind: PartKind, clearance_mm: f64) -> Self {
        Self {
            kind,
            clearance_mm,
            depth_mm: default_depth(),
            peg_length_mm: default_peg_length(),
            hole: default_hole(),
            floor_mm: default_floor(),
            block_mm: None,
            polygon: None,
            cross: None,
            gear: None,
            extrusion: None,
        }
    }
}

/// The part's numbers, checked before the rest of a scenario, which is judged against them.
impl Ranged for PartSpec {
    fn ranges(&self, f: &mut Fields) {
        f.one("clearance_mm", self.clearance_mm, positive(10.0));
        f.one("depth_mm", self.depth_mm, PART_MM);
        f.one("peg_length_mm", self.peg_length_mm, PART_MM);
        f.one("floor_mm", self.floor_mm, PART_MM);
        if let Some(block) = &self.block_mm {
            f.many("block_mm", block, positive(1000.0));
        }
        if let Some(points) = &self.polygon {
            f.many("polygon", points.as_flattened(), between(-500.0, 500.0));
        }
        if let Some(c) = &self.cross {
            f.one("cross.span_mm", c.span_mm, PART_MM);
            f.one("cross.arm_width_mm", c.arm_width_mm, PART_MM);
        }
        if let Some(g) = &self.gear {
            f.one("gear.teeth", f64::from(g.teeth), between(3.0, 200.0));
            f.one("gear.tip_diameter_mm", g.tip_diameter_mm, PART_MM);
            f.one("gear.root_diameter_mm", g.root_diameter_mm, PART_MM);
        }
        if let Some(e) = &self.extrusion {
            f.one("extrusion.size_mm", e.size_mm, PART_MM);
            f.one("extrusion.slot_opening_mm", e.slot_opening_mm, PART_MM);
            f.one("extrusion.lip_mm", e.lip_mm, PART_MM);
            f.one("extrusion.chamber_width_mm", e.chamber_width_mm, PART_MM);
            f.one("extrusion.chamber_depth_mm", e.chamber_depth_mm, PART_MM);
        }
    }
}

/// A part ready for simulation and geometric queries.
#[derive(Debug, Clone)]
pub struct Part {
    pub spec: PartSpec,
    /// The peg's cross-section.
    pub profile: Profile,
    /// The hole's cross-section: the profile offset outward by the clearance.
    pub hole_outline: Profile,
    pub block_mm: [f64; 2],
    pub peg_pieces: Vec<ConvexPiece>,
    pub block_pieces: Vec<ConvexPiece>,
}

impl Part {
    pub fn build(spec: &PartSpec) -> Result<Self, PartError> {
        for (field, value) in [
            ("depth_mm", spec.depth_mm),
            ("peg_length_mm", spec.peg_length_mm),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PartError::NotPositive { field, value });
            }
        }
        if spec.hole == HoleKind::Blind && !(spec.floor_mm.is_finite() && spec.floor_mm > 0.0) {
            return Err(PartError::NotPositive {
                field: "floor_mm",
                value: spec.floor_mm,
            });
        }
        let points = profile_points(spec)?;
        let profile = Profile::new(points, "part.polygon")?;
        let hole_outline = offset::offset_outward(&profile, spec.clearance_mm)?;
        let (lo, hi) = hole_outline.bounds();
        // The block is centred on the hole frame's origin.
        let half_span = [lo[0].abs().max(hi[0].abs()), lo[1].abs().max(hi[1].abs())];
        let block_mm = spec
            .block_mm
            .unwrap_or([2.0 * half_span[0] + 30.0, 2.0 * half_span[1] + 30.0]);
        if block_mm[0] / 2.0 < half_span[0] + 1.0 || block_mm[1] / 2.0 < half_span[1] + 1.0 {
            return Err(PartError::BlockTooSmall {
                block: block_mm,
                span: [hi[0] - lo[0], hi[1] - lo[1]],
            });
        }
        let peg_pieces = decompose::convex_decomposition(profile.vertices(), &[])?;
        let (bx, by) = (block_mm[0] / 2.0, block_mm[1] / 2.0);
        let block = [[-bx, -by], [bx, -by], [bx, by], [-bx, by]];
        let block_pieces = decompose::convex_decomposition(&block, &[hole_outline.vertices()])?;
        Ok(Self {
            spec: spec.clone(),
            profile,
            hole_outline,
            block_mm,
            peg_pieces,
            block_pieces,
        })
    }
}

fn profile_points(spec: &PartSpec) -> Result<Vec<Point2>, PartError> {
    let kind = spec.kind.name();
    let misplaced = [
        ("polygon", spec.polygon.is_some(), PartKind::Polygon),
        ("cross", spec.cross.is_some(), PartKind::Cross),
        ("gear", spec.gear.is_some(), PartKind::Gear),
        ("extrusion", spec.extrusion.is_some(), PartKind::Extrusion),
    ];
    if let Some((field, _, _)) = misplaced
        .iter()
        .find(|(_, given, owner)| *given && *owner != spec.kind)
    {
        return Err(PartError::WrongSection { field, kind });
    }
    let positive = |field: &'static str, value: f64| {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(PartError::NotPositive { field, value })
        }
    };
    Ok(match spec.kind {
        PartKind::Polygon => spec.polygon.clone().ok_or(PartError::MissingPolygon)?,
        PartKind::Cross => {
            let c = spec.cross.clone().unwrap_or_default();
            positive("cross.span_mm", c.span_mm)?;
            positive("cross.arm_width_mm", c.arm_width_mm)?;
            if c.arm_width_mm >= c.span_mm {
                return Err(PartError::NotPositive {
                    field: "cross.span_mm - cross.arm_width_mm",
                    value: c.span_mm - c.arm_width_mm,
                });
            }
            builtin::cross(&c)
        }
        PartKind::Gear => {
            let g = spec.gear.clone().unwrap_or_default();
            if g.teeth < 3 {
                return Err(PartError::TooFewTeeth(g.teeth));
            }
            positive("gear.root_diameter_mm", g.root_diameter_mm)?;
            positive(
                "gear.tip_diameter_mm - gear.root_diameter_mm",
                g.tip_diameter_mm - g.root_diameter_mm,
            )?;
            builtin::gear(&g)
        }
        PartKind::Extrusion => {
            let e = spec.extrusion.clone().unwrap_or_default();
            for (field, v) in [
                ("extrusion.size_mm", e.size_mm),
                ("extrusion.slot_opening_mm", e.slot_opening_mm),
                ("extrusion.lip_mm", e.lip_mm),
                (
                    "extrusion.chamber_width_mm - extrusion.slot_opening_mm",
                    e.chamber_width_mm - e.slot_opening_mm,
                ),
                ("extrusion.chamber_depth_mm", e.chamber_depth_mm),
                (
                    "extrusion.size_mm - extrusion.chamber_width_mm",
                    e.size_mm - e.chamber_width_mm,
                ),
            ] {
                positive(field, v)?;
            }
            builtin::extrusion(&e)
        }
    })
}
