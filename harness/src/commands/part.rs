//! `harness part show SCENARIO [--export DIR]`

use anyhow::Context as _;
use policies::part::Prism;
use policies::part::solid::{to_obj, to_stl};

use super::{Ctx, Failure, load};
use crate::cli::{MeshFormat, PartShowArgs};

fn volume(prisms: &[Prism]) -> f64 {
    prisms.iter().map(Prism::volume).sum()
}

pub fn show(_ctx: &Ctx, args: &PartShowArgs) -> Result<(), Failure> {
    let (_, part) = load(&args.scenario)?;
    let (lo, hi) = part.profile.bounds();
    let peg = part.peg_prisms();
    let hole = part.hole_prisms();
    println!("part:        {}", part.spec.kind.name());
    println!("clearance:   {} mm per side", part.spec.clearance_mm);
    println!(
        "profile:     {} vertices, {:.3} mm^2, x {:.3}..{:.3} mm, y {:.3}..{:.3} mm",
        part.profile.vertices().len(),
        part.profile.area(),
        lo[0],
        hi[0],
        lo[1],
        hi[1]
    );
    println!(
        "hole:        outline {} vertices, {:.3} mm^2, depth {} mm, {:?}",
        part.hole_outline.vertices().len(),
        part.hole_outline.area(),
        part.spec.depth_mm,
        part.spec.hole
    );
    println!(
        "peg:         {} convex prisms, length {} mm, volume {:.1} mm^3",
        peg.len(),
        part.spec.peg_length_mm,
        volume(&peg)
    );
    println!(
        "hole block:  {} convex prisms, {:.3} x {:.3} mm, volume {:.1} mm^3",
        hole.len(),
        part.block_mm[0],
        part.block_mm[1],
        volume(&hole)
    );
    if let Some(dir) = &args.export {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(Failure::Runtime)?;
        let (ext, render): (&str, fn(&str, &[Prism]) -> String) = match args.format {
            MeshFormat::Obj => ("obj", to_obj),
            MeshFormat::Stl => ("stl", to_stl),
        };
        for (name, prisms) in [("peg", &peg), ("hole", &hole)] {
            let path = dir.join(format!("{}_{name}.{ext}", part.spec.kind.name()));
            std::fs::write(&path, render(name, prisms))
                .with_context(|| format!("writing {}", path.display()))
                .map_err(Failure::Runtime)?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}
