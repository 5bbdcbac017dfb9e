//! `harness report RUN_DIR... [--out DIR]`: the success-rate report over one or more run
//! directories, written as report.md, report.csv, report.json, report.html and SVGs.

use super::{Ctx, Failure};
use crate::cli::ReportArgs;
use reports::render;
use reports::report::{Report, Run};

pub fn run(_ctx: &Ctx, args: &ReportArgs) -> Result<(), Failure> {
    let out = match (&args.out, args.runs.as_slice()) {
        (Some(out), _) => out.clone(),
        (None, [single]) => single.join("report"),
        (None, _) => {
            return Err(Failure::Input(anyhow::anyhow!(
                "several run directories: name the report's directory with --out DIR"
            )));
        }
    };
    let runs = args
        .runs
        .iter()
        .map(|dir| Run::load(dir))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Failure::Input(e.into()))?;
    let report = Report::build(&runs);
    let files = render::write_all(&report, &out).map_err(|e| {
        Failure::Runtime(anyhow::anyhow!(
            "writing the report to {}: {e}",
            out.display()
        ))
    })?;
    super::emit(&render::markdown(&report))?;
    eprintln!(
        "harness: {} files written to {}",
        files.len(),
        out.display()
    );
    Ok(())
}
