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
            if let Some(advice) = stored_file_advice(&err) {
                eprintln!("{advice}");
            }
            ExitCode::from(2)
        }
    }
}

/// The way out of a damaged result file of a run (made again by resuming the run), or what
/// a missing `run.json` means.
fn stored_file_advice(err: &anyhow::Error) -> Option<String> {
    use dualgrasp::files::StoredFileError;
    let e = err
        .chain()
        .find_map(|e| e.downcast_ref::<StoredFileError>())?;
    let damaged = matches!(
        e,
        StoredFileError::Truncated { .. } | StoredFileError::Garbled { .. }
    );
    let spec = e.path().file_name().is_some_and(|n| n == "run.json");
    match (damaged, spec) {
        (true, false) => Some(format!(
            "Fix: delete {} and rerun the run's `pipeline run … --resume`, which makes it again",
            e.path().display()
        )),
        (false, true) => Some(format!(
            "(is {} a run folder written by `pipeline run`?)",
            e.path().parent().unwrap_or(e.path()).display()
        )),
        _ => None,
    }
}
