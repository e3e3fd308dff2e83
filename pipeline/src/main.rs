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
            // Our error messages already quote their cause; add only causes not yet said.
            let mut message = err.to_string();
            for cause in err.chain().skip(1) {
                let text = cause.to_string();
                if !message.contains(&text) {
                    message.push_str(": ");
                    message.push_str(&text);
                }
            }
            eprintln!("error: {message}");
            ExitCode::from(cli::exit_code(&err))
        }
    }
}
