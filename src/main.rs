//! The `seastate` command line. Library errors are typed; this is the one place they are
//! turned into a line for a person and an exit code.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("seastate: error: {err:#}");
            ExitCode::from(1)
        }
    }
}
