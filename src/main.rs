//! `pipeline`: the command-line front of dualgrasp. A thin layer over the library: parse,
//! resolve settings, call the library, map the outcome to an exit code
//! (0 all good, 1 some items failed but the outputs were written, 2 usage or fatal error).
use std::process::ExitCode;

use clap::Parser;

mod cmd;

fn main() -> ExitCode {
    dualgrasp::mujoco_log::install();
    let cli = cmd::Cli::parse();
    match cmd::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::from(2)
        }
    }
}
