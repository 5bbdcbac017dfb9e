//! `harness`: seeded peg-in-hole trials in simulation. See README.md.

mod cli;
mod commands;

use harness::python;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    let ctx = commands::Ctx {
        root: python::bootstrap::project_root(),
    };
    let result = match &cli.command {
        cli::Command::Run(args) => commands::run::run(&ctx, args),
        cli::Command::Part {
            command: cli::PartCommand::Show(args),
        } => commands::part::show(&ctx, args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {failure}");
            ExitCode::from(failure.exit_code())
        }
    }
}
