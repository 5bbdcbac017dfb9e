//! `harness manifold build|train|eval SCENARIO`

use std::io::Write;

use harness::offline::{self, BuiltManifold, ErrorStats};
use harness::python::bootstrap;
use harness::scenario::Scenario;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use policies::manifold::SamplerKind;
use policies::part::Part;
use policies::projection::kdtree::KdProjection;

use super::{Ctx, Failure, load};
use crate::cli::{ManifoldArgs, ManifoldCommand};

pub fn run(ctx: &Ctx, command: &ManifoldCommand) -> Result<(), Failure> {
    match command {
        ManifoldCommand::Build(args) => {
            let (scenario, part) = prepare(ctx, args)?;
            build(ctx, &scenario, &part, &mut std::io::stdout())?;
            Ok(())
        }
        ManifoldCommand::Train(args) => {
            let (scenario, part) = prepare(ctx, args)?;
            train(ctx, &scenario, &part, &mut std::io::stdout())?;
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

fn bar(len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Builds or reuses the manifold; its one-line summary goes to `out`.
pub fn build(
    ctx: &Ctx,
    scenario: &Scenario,
    part: &Part,
    out: &mut dyn Write,
) -> Result<BuiltManifold, Failure> {
    let progress = bar(
        scenario.manifold.count as u64,
        "{bar:40} {pos}/{len} contact poses  {elapsed} (eta {eta})",
    );
    let built = offline::manifold(scenario, part, &ctx.cache_dir, &mut |n| {
        progress.set_position(n as u64)
    })
    .map_err(|e| Failure::Runtime(e.into()))?;
    progress.finish_and_clear();
    let _ = writeln!(
        out,
        "manifold: {} poses ({} sampler, seed {}), {} in {:.1} s: {}",
        built.manifold.poses.len(),
        built.manifold.meta.sampler,
        built.manifold.meta.seed,
        if built.reused {
            "reused from the cache"
        } else {
            "built"
        },
        built.build_time_s,
        built.path.display()
    );
    Ok(built)
}

/// Builds or reuses the manifold and the MLP; summaries go to `out`.
pub fn train(
    ctx: &Ctx,
    scenario: &Scenario,
    part: &Part,
    out: &mut dyn Write,
) -> Result<(KdProjection, offline::TrainedMlp), Failure> {
    let built = build(ctx, scenario, part, out)?;
    let kd = KdProjection::new(built.manifold.poses, scenario.projection.scale)
        .map_err(|e| Failure::Runtime(e.into()))?;
    let cfg = &scenario.projection.mlp;
    let progress = bar(
        cfg.epochs as u64,
        "{bar:40} epoch {pos}/{len}  {elapsed} (eta {eta})  {msg}",
    );
    let trained = offline::mlp(
        scenario,
        &kd,
        &built.path,
        &ctx.cache_dir,
        &mut |epoch, loss| {
            progress.set_position(epoch as u64);
            progress.set_message(format!("loss {loss:.5}"));
        },
    )
    .map_err(|e| Failure::Runtime(e.into()))?;
    progress.finish_and_clear();
    let _ = writeln!(
        out,
        "mlp: {} x {} {:?}, {} parameters, {} in {:.1} s{}: {}",
        cfg.hidden_layers,
        cfg.width,
        cfg.activation,
        cfg.parameters(),
        if trained.reused {
            "reused from the cache"
        } else {
            "trained"
        },
        trained.train_time_s,
        trained
            .report
            .as_ref()
            .map(|r| format!(" ({} steps, final loss {:.5})", r.steps, r.final_loss))
            .unwrap_or_default(),
        trained.path.display()
    );
    Ok((kd, trained))
}

fn eval(ctx: &Ctx, args: &ManifoldArgs) -> Result<(), Failure> {
    let (scenario, part) = prepare(ctx, args)?;
    let (kd, trained) = train(ctx, &scenario, &part, &mut std::io::stdout())?;
    let e = offline::evaluate(&scenario, &kd, &trained.mlp, args.queries)
        .map_err(|e| Failure::Runtime(e.into()))?;
    let row = |name: &str, s: &ErrorStats| {
        println!(
            "{name:<22} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
            s.translation_mae_mm, s.translation_std_mm, s.rotation_mae_deg, s.rotation_std_deg
        );
    };
    println!("held-out queries: {}", e.queries);
    println!(
        "{:<22} {:>10} {:>10} {:>10} {:>10}",
        "vs kd-tree NN", "MAE mm", "std mm", "MAE deg", "std deg"
    );
    row("mlp", &e.mlp_vs_kdtree);
    row("no projection", &e.identity_vs_kdtree);
    println!(
        "time per 100 poses: kd-tree {:.3} ms, mlp {:.3} ms",
        e.kdtree_ms_per_100, e.mlp_ms_per_100
    );
    Ok(())
}
