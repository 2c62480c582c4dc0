//! Subcommands. Each is a thin shell over a library stage: parse flags, call, report.

mod annotate;
mod convert;
mod dataset;
mod demo;
mod evaluate;
mod export;
mod fuse;
mod inspect;
mod model;
mod simulate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Sea state (Hs, Tp, wave direction) around a DP vessel, estimated from its own motion.
#[derive(Debug, Parser)]
#[command(name = "seastate", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole pipeline on built-in defaults: simulate a few sea states, fuse, annotate with
    /// the built-in model, print truth against estimate.
    Demo(Box<demo::Args>),
    /// Show what recordings hold: per topic the schema, count, rate, time span and values;
    /// attachments and metadata.
    Inspect(inspect::Args),
    /// Simulate CSAD in DP in a regular or irregular long-crested sea, with IMUs, to labelled MCAP.
    #[command(allow_negative_numbers = true)]
    Simulate(Box<simulate::Args>),
    /// Convert lab logs (Qualisys TSV, VeriStand, TDMS, CSV) into recordings, run by run.
    Convert(Box<convert::Args>),
    /// Write a recording's IMUs or pose in a lab format (VeriStand, TDMS, CSV, QTM TSV).
    Export(Box<export::Args>),
    /// Estimate Hs, Tp and wave direction over sliding windows with an ONNX model.
    Annotate(Box<annotate::Args>),
    /// Score estimates against labels: MAPE of Hs and Tp, sector accuracy, confusion; report and plots.
    Evaluate(Box<evaluate::Args>),
    /// Fuse the IMU channels of recordings into the acceleration of CO (`/co/acceleration`).
    Fuse(Box<fuse::Args>),
    /// Datasets for training: build a Parquet table of labelled windows, check it, curate more.
    Dataset(Box<dataset::Args>),
    /// Inspect an ONNX model's card, or check it against its training framework's outputs.
    Model(model::Args),
}

/// Parses the command line and runs the chosen subcommand.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Model(args) => model::run(&args),
        Command::Inspect(args) => inspect::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Fuse(args) => fuse::run(&args),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::Annotate(args) => annotate::run(&args),
        Command::Convert(args) => convert::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Dataset(args) => dataset::run(&args),
    }
}

/// A progress bar on stderr for `len` items of work; hidden when stderr is not a terminal.
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// Worker threads: the `--jobs` given, else every core, and never more than `work` items.
pub fn jobs(requested: Option<usize>, work: usize) -> usize {
    requested
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, work.max(1))
}

/// Prints each failure and the batch count; exit code 1 when anything failed.
pub fn batch_exit(failed: &[String], total: usize, what: &str) -> std::process::ExitCode {
    for e in failed {
        eprintln!("seastate: error: {e}");
    }
    if failed.is_empty() {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("seastate: {} of {total} {what} failed", failed.len());
        std::process::ExitCode::from(1)
    }
}

/// Runs `work(model, k)` for every k in 0..`n` on `jobs` workers, each with its own ONNX Runtime
/// session: `first` (loaded up front, so a bad model is one line before any work) goes to one
/// worker, the others load `bytes`. A worker whose model does not load reports it through
/// `load_failed` and leaves its items to the others; items no worker reached stay `None`.
/// An item whose work panics gets `panicked(k, message)` as its result and the worker goes on.
pub fn with_models<T: Send>(
    n: usize,
    jobs: usize,
    first: seastate::annotate::onnx::OnnxModel,
    (bytes, name): (&[u8], &str),
    work: impl Fn(&mut seastate::annotate::onnx::OnnxModel, usize) -> T + Sync,
    panicked: impl Fn(usize, String) -> T + Sync,
    load_failed: impl Fn(&seastate::annotate::AnnotateError) + Sync,
) -> Vec<Option<T>> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let spare = Mutex::new(Some(first));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                let taken = spare.lock().expect("no poisoned lock").take();
                let mut model = match taken.map_or_else(
                    || seastate::annotate::onnx::OnnxModel::from_bytes(bytes, name, 1),
                    Ok,
                ) {
                    Ok(m) => m,
                    Err(e) => return load_failed(&e),
                };
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n {
                        break;
                    }
                    let r =
                        seastate::batch::isolated(|| work(&mut model, k)).unwrap_or_else(|p| panicked(k, p));
                    results.lock().expect("no poisoned lock")[k] = Some(r);
                }
            });
        }
    });
    results.into_inner().expect("no poisoned lock")
}
