//! `seastate doctor`: what this installation would use, and whether it works.

use std::process::ExitCode;

use seastate::annotate::model::{model_bytes, BUILT_IN};
use seastate::annotate::onnx::{
    embedded_size, library_candidates, library_path, runtime, sha256_hex, OnnxModel, ORT_VERSION,
};

#[derive(Debug, clap::Args)]
pub struct Args {}

/// Prints where ONNX Runtime is looked for and which copy is used, loads it and the built-in
/// models; exit 1 if annotate could not run.
pub fn run(_: &Args) -> anyhow::Result<ExitCode> {
    println!("seastate {}", env!("CARGO_PKG_VERSION"));
    let exe = std::env::current_exe().map_or_else(|e| format!("unknown ({e})"), |p| p.display().to_string());
    println!("executable  {exe}");
    println!("ONNX Runtime {ORT_VERSION} is looked for, in order:");
    if std::env::var_os("ORT_DYLIB_PATH").is_none() {
        println!("  ORT_DYLIB_PATH              not set");
    }
    for c in library_candidates() {
        let state = if c.present { "present" } else { "absent" };
        println!("  {:<27} {} ({state})", c.from, c.path.display());
    }
    if embedded_size().is_none() {
        println!("  carried by the executable   no (the build had no library)");
    }
    let (path, from) = match library_path() {
        Ok(p) => p,
        Err(e) => {
            println!("uses        nothing: {e}");
            return Ok(ExitCode::from(1));
        }
    };
    println!("uses        {} ({from})", path.display());
    if let Err(e) = runtime() {
        println!("loads       no: {e}");
        return Ok(ExitCode::from(1));
    }
    println!("loads       yes");
    let mut ok = true;
    for (name, ..) in BUILT_IN {
        let (bytes, shown) = model_bytes(Some(std::path::Path::new(name)))?;
        match OnnxModel::from_bytes(&bytes, &shown, 1) {
            Ok(m) => println!(
                "model       {name}: {} ({} Hz, {} s), sha256 {}",
                m.card.kind,
                m.card.sample_rate_hz,
                m.card.window_s,
                &sha256_hex(&bytes)[..16]
            ),
            Err(e) => {
                ok = false;
                println!("model       {name}: does not load: {e}");
            }
        }
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
