use clap::{Parser, Subcommand};
use htkit::cmd;
use std::process::ExitCode;

/// mimalloc, not the system's malloc: the same outputs, less CPU time where many small vectors
/// come and go (a WOMD scenario's tracks, map polylines and labels).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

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

/// A write past the file-size limit (`ulimit -f`) fails with EFBIG instead of killing the
/// process with SIGXFSZ: the writer's error path then removes its `.partial` file and names
/// the file, as for a full disk. (Rust's runtime ignores SIGPIPE the same way.)
#[cfg(unix)]
fn ignore_file_size_signal() {
    unsafe extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
    }
    // SIGXFSZ is 25 on Linux and the BSDs; SIG_IGN is 1.
    const SIGXFSZ: i32 = 25;
    const SIG_IGN: usize = 1;
    // SAFETY: signal(2) with SIG_IGN installs no handler code; it runs before any thread starts.
    unsafe {
        signal(SIGXFSZ, SIG_IGN);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    ignore_file_size_signal();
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
