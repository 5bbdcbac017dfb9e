//! Convex prisms: the 3-D pieces of peg and hole block, and their parry3d compounds.

use std::fmt::Write as _;

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::shape::{Compound, ConvexPolyhedron, SharedShape};

use super::profile::signed_area;
use super::{ConvexPiece, HoleKind, Part, PartError};

/// A convex polygon extruded from `z_min` to `z_max` (mm, in the part's own frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Prism {
    pub outline: ConvexPiece,
    pub z_min: f64,
    pub z_max: f64,
}

impl Prism {
    /// The bottom ring of vertices, then the top ring, counter-clockwise seen from +z.
    pub fn vertices(&self) -> Vec<[f64; 3]> {
        let ring = |z: f64| self.outline.iter().map(move |p| [p[0], p[1], z]);
        ring(self.z_min).chain(ring(self.z_max)).collect()
    }

    /// Outward-facing triangles over [`Prism::vertices`].
    pub fn triangles(&self) -> Vec<[usize; 3]> {
        let n = self.outline.len();
        let mut tris = Vec::with_capacity(4 * n);
        for i in 1..n - 1 {
            tris.push([0, i + 1, i]); // bottom, facing -z
            tris.push([n, n + i, n + i + 1]); // top, facing +z
        }
        for i in 0..n {
            let j = (i + 1) % n;
            tris.push([i, j, n + j]);
            tris.push([i, n + j, n + i]);
        }
        tris
    }

    pub fn volume(&self) -> f64 {
        signed_area(&self.outline) * (self.z_max - self.z_min)
    }

    fn shape(&self) -> Result<SharedShape, PartError> {
        let points: Vec<Vector> = self
            .vertices()
            .into_iter()
            .map(|v| Vector::new(v[0], v[1], v[2]))
            .collect();
        ConvexPolyhedron::from_convex_hull(&points)
            .map(SharedShape::new)
            .ok_or_else(|| PartError::Decomposition("a piece has no convex hull".into()))
    }
}

fn compound(prisms: &[Prism]) -> Result<Compound, PartError> {
    let shapes = prisms
        .iter()
        .map(|p| Ok((Pose::IDENTITY, p.shape()?)))
        .collect::<Result<Vec<_>, PartError>>()?;
    Ok(Compound::new(shapes))
}

impl Part {
    /// The peg: z from the tip (0) to `peg_length_mm`, in the peg frame.
    pub fn peg_prisms(&self) -> Vec<Prism> {
        self.peg_pieces
            .iter()
            .map(|outline| Prism {
                outline: outline.clone(),
                z_min: 0.0,
                z_max: self.spec.peg_length_mm,
            })
            .collect()
    }

    /// The hole block: walls from the floor of the cut (-depth) to the mouth (0), plus
    /// the floor slab for a blind hole, in the hole frame.
    pub fn hole_prisms(&self) -> Vec<Prism> {
        let depth = self.spec.depth_mm;
        let mut prisms: Vec<Prism> = self
            .block_pieces
            .iter()
            .map(|outline| Prism {
                outline: outline.clone(),
                z_min: -depth,
                z_max: 0.0,
            })
            .collect();
        if self.spec.hole == HoleKind::Blind {
            let (bx, by) = (self.block_mm[0] / 2.0, self.block_mm[1] / 2.0);
            prisms.push(Prism {
                outline: vec![[-bx, -by], [bx, -by], [bx, by], [-bx, by]],
                z_min: -depth - self.spec.floor_mm,
                z_max: -depth,
            });
        }
        prisms
    }

    pub fn peg_compound(&self) -> Result<Compound, PartError> {
        compound(&self.peg_prisms())
    }

    pub fn hole_compound(&self) -> Result<Compound, PartError> {
        compound(&self.hole_prisms())
    }
}

/// Wavefront OBJ text, one object per prism.
pub fn to_obj(name: &str, prisms: &[Prism]) -> String {
    let mut out = format!("# {name}: {} convex prisms, millimetres\n", prisms.len());
    let mut base = 1;
    for (k, prism) in prisms.iter().enumerate() {
        let _ = writeln!(out, "o {name}_{k}");
        let verts = prism.vertices();
        for v in &verts {
            let _ = writeln!(out, "v {} {} {}", v[0], v[1], v[2]);
        }
        for t in prism.triangles() {
            let _ = writeln!(out, "f {} {} {}", t[0] + base, t[1] + base, t[2] + base);
        }
        base += verts.len();
    }
    out
}

/// ASCII STL text of all prisms as one solid.
pub fn to_stl(name: &str, prisms: &[Prism]) -> String {
    let mut out = format!("solid {name}\n");
    for prism in prisms {
        let verts = prism.vertices();
        for t in prism.triangles() {
            let [a, b, c] = t.map(|i| verts[i]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
                .sqrt()
                .max(f64::MIN_POSITIVE);
            let _ = writeln!(
                out,
                "facet normal {} {} {}",
                n[0] / len,
                n[1] / len,
                n[2] / len
            );
            out.push_str("outer loop\n");
            for v in [a, b, c] {
                let _ = writeln!(out, "vertex {} {} {}", v[0], v[1], v[2]);
            }
            out.push_str("endloop\nendfacet\n");
        }
    }
    let _ = writeln!(out, "endsolid {name}");
    out
}
