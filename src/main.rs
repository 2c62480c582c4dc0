//! The `seastate` command line. Library errors are typed; this is the one place they are
//! turned into a line for a person and an exit code.

mod cli;

use std::process::ExitCode;

/// The ONNX Runtime library the build obtained, carried by the executable so that it still
/// runs when moved or installed; written out only when no other copy is found
/// (src/annotate/onnx.rs).
#[cfg(seastate_embed_ort)]
static ONNX_RUNTIME: &[u8] = include_bytes!(env!("SEASTATE_ORT_DYLIB"));

fn main() -> ExitCode {
    // Rust starts with SIGPIPE ignored, so a closed pipe (`| head`) makes println! panic; a
    // filter should end quietly instead. SIG_DFL is the default action, set before any thread.
    #[cfg(unix)]
    // SAFETY: signal() with SIG_DFL installs no handler code; nothing else runs yet.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    seastate::batch::install_panic_hook();
    #[cfg(seastate_embed_ort)]
    seastate::annotate::onnx::embed_runtime(ONNX_RUNTIME);
    if let Err(e) = seastate::output::install_interrupt_handler() {
        eprintln!("seastate: warning: no Ctrl-C handler ({e}); an interrupt may leave temporary files");
    }
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            let message = match err.chain().find_map(cli::remedy::remedy) {
                Some(remedy) => format!("{err:#} ({remedy})"),
                None => format!("{err:#}"),
            };
            eprintln!("seastate: error: {}", seastate::text::one_line(&message));
            ExitCode::from(1)
        }
    }
}
