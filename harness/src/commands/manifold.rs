//! `harness manifold build|train|eval SCENARIO`

use harness::offline::{self, ErrorStats};
use harness::python::bootstrap;
use harness::scenario::Scenario;
use policies::manifold::SamplerKind;
use policies::part::Part;

use super::{Ctx, Failure, load, outln};
use crate::cli::{ManifoldArgs, ManifoldCommand};
use crate::progress::OfflineBars;

pub fn run(ctx: &Ctx, command: &ManifoldCommand) -> Result<(), Failure> {
    match command {
        ManifoldCommand::Build(args) => {
            let (scenario, part) = prepare(ctx, args)?;
            let mut bars = OfflineBars::default();
            offline::built_manifold(
                &scenario,
                &part,
                &ctx.cache_dir,
                &mut bars,
                &mut std::io::stdout(),
            )
            .map_err(|e| Failure::Runtime(e.into()))?;
            Ok(())
        }
        ManifoldCommand::Train(args) => {
            let (scenario, part) = prepare(ctx, args)?;
            train(ctx, &scenario, &part)?;
            Ok(())
        }
        ManifoldCommand::Eval(args) => eval(ctx, args),
    }
}

fn prepare(ctx: &Ctx, args: &ManifoldArgs) -> Result<(Scenario, Part), Failure> {
    let (mut scenario, part) = load(&args.scenario)?;
    if let Some(n) = args.count {
        scenario.manifold.count = n;
    }
    let mlp = &mut scenario.projection.mlp;
    if let Some(w) = args.width {
        mlp.width = w;
    }
    if let Some(l) = args.layers {
        mlp.hidden_layers = l;
    }
    if let Some(e) = args.epochs {
        mlp.epochs = e;
    }
    mlp.validate()
        .map_err(|e| Failure::Input(anyhow::anyhow!("{}: {e}", args.scenario.display())))?;
    if scenario.manifold.sampler == SamplerKind::Contact {
        bootstrap::prepare(&ctx.root).map_err(|e| Failure::Environment(e.into()))?;
    }
    Ok((scenario, part))
}

/// Builds or reuses the manifold and the MLP; summaries go to stdout.
fn train(
    ctx: &Ctx,
    scenario: &Scenario,
    part: &Part,
) -> Result<
    (
        policies::projection::kdtree::KdProjection,
        offline::TrainedMlp,
    ),
    Failure,
> {
    offline::trained_mlp(
        scenario,
        part,
        &ctx.cache_dir,
        &mut OfflineBars::default(),
        &mut std::io::stdout(),
    )
    .map_err(|e| Failure::Runtime(e.into()))
}

fn eval(ctx: &Ctx, args: &ManifoldArgs) -> Result<(), Failure> {
    let (scenario, part) = prepare(ctx, args)?;
    let (kd, trained) = train(ctx, &scenario, &part)?;
    let e = offline::evaluate(&scenario, &kd, &trained.mlp, args.queries)
        .map_err(|e| Failure::Runtime(e.into()))?;
    let row = |name: &str, s: &ErrorStats| -> Result<(), Failure> {
        outln!(
            "{name:<22} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
            s.translation_mae_mm,
            s.translation_std_mm,
            s.rotation_mae_deg,
            s.rotation_std_deg
        );
        Ok(())
    };
    outln!("held-out queries: {}", e.queries);
    outln!(
        "{:<22} {:>10} {:>10} {:>10} {:>10}",
        "vs kd-tree NN",
        "MAE mm",
        "std mm",
        "MAE deg",
        "std deg"
    );
    row("mlp", &e.mlp_vs_kdtree)?;
    row("no projection", &e.identity_vs_kdtree)?;
    outln!(
        "time per 100 poses: kd-tree {:.3} ms, mlp {:.3} ms",
        e.kdtree_ms_per_100,
        e.mlp_ms_per_100
    );
    Ok(())
}
