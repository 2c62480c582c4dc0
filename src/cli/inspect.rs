use std::path::PathBuf;
use std::process::ExitCode;

use seastate::inspect::{inspect_recording, render_text, TimeFormat};
use seastate::recording::Recording;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// MCAP files to inspect (written by seastate or by any other tool), or folders of them.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// One JSON object per file on stdout, for scripts.
    #[arg(long)]
    json: bool,
    /// Skip checking each JSON message against the schema registered in the file.
    #[arg(long)]
    no_validate: bool,
    /// How times print: auto (RFC 3339 for wall-clock times, seconds for a simulation's),
    /// rfc3339 or seconds.
    #[arg(long, default_value = "auto")]
    time_format: TimeFormat,
}

/// Inspects every file; a bad file is reported and the rest go on. Exit 1 if any failed.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let files = super::expand(&args.files)?;
    let bar = super::progress(files.len() as u64, "inspect");
    if files.len() < 2 {
        bar.finish_and_clear();
    }
    let mut failed = 0usize;
    for path in &files {
        let report = Recording::open(path).and_then(|rec| inspect_recording(&rec, !args.no_validate));
        bar.inc(1);
        match report {
            Ok(r) => {
                if !r.ok() {
                    failed += 1;
                }
                bar.suspend(|| {
                    if args.json {
                        println!("{}", serde_json::to_string(&r).expect("report serialises"));
                    } else {
                        print!("{}", render_text(&r, args.time_format));
                    }
                    for w in &r.warnings {
                        super::warn(w);
                    }
                    for p in &r.problems {
                        eprintln!("seastate: error: {}: {p}", r.file);
                    }
                });
            }
            Err(e) => {
                failed += 1;
                bar.suspend(|| eprintln!("seastate: error: {e}"));
            }
        }
    }
    bar.finish_and_clear();
    if failed > 0 {
        eprintln!("seastate: {failed} of {} files failed", files.len());
        Ok(ExitCode::from(1))
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
