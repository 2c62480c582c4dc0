//! The `seastate` command line. Library errors are typed; this is the one place they are
//! turned into a line for a person and an exit code.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    seastate::batch::install_panic_hook();
    if let Err(e) = seastate::output::install_interrupt_handler() {
        eprintln!("seastate: warning: no Ctrl-C handler ({e}); an interrupt may leave temporary files");
    }
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("seastate: error: {err:#}");
            ExitCode::from(1)
        }
    }
}
