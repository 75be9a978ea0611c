use clap::{Parser, Subcommand};
use htkit::cmd;
use std::process::ExitCode;

/// htkit: Argoverse → Parquet scene shards, maneuver labels and model evaluation.
#[derive(Parser)]
#[command(
    name = "htkit",
    version,
    about,
    propagate_version = true,
    after_help = "The usual order: preprocess (--label) -> eval -> show. `htkit <command> --help` gives each\ncommand's outputs, exit status and examples; scripts/run_sample.sh runs them all on the sample data."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Preprocess(cmd::preprocess::Args),
    Label(cmd::label::Args),
    Eval(cmd::eval::Args),
    Merge(cmd::merge::Args),
    Check(cmd::check::Args),
    Schema(cmd::schema::Args),
    Show(cmd::show::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Preprocess(a) => cmd::preprocess::run(a),
        Command::Label(a) => cmd::label::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::Check(a) => cmd::check::run(a),
        Command::Schema(a) => cmd::schema::run(a),
        Command::Show(a) => cmd::show::run(a),
    };
    match result {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            eprintln!("htkit: error: {e}");
            ExitCode::from(2)
        }
    }
}
