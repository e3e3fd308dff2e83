//! The `peristalsis` command: a thin shell over `peristalsis_pipeline`.

use std::process::ExitCode;

use clap::Parser;
use peristalsis_pipeline::cli::{self, Cli};

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli::init_tracing(cli.verbose);
    match cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(cli::exit_code(&err))
        }
    }
}
