//! Subcommands. Each is a thin shell over a library stage: parse flags, call, report.

mod annotate;
mod convert;
mod dataset;
mod demo;
mod doctor;
mod evaluate;
mod export;
mod fuse;
mod inspect;
mod model;
pub mod remedy;
mod simulate;
mod vessel;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;

use clap::{CommandFactory, Parser, Subcommand};
use seastate::simulate::campaign::Shard;

/// Sea state (Hs, Tp, wave direction) around a DP vessel, estimated from its own motion.
#[derive(Debug, Parser)]
#[command(name = "seastate", version, about, long_about = None)]
pub struct Cli {
    /// Print results and errors only: no warnings, no progress bars.
    #[arg(short, long, global = true)]
    quiet: bool,
    /// Also say what the command found and chose: the recordings a folder holds, the worker
    /// threads, the model and the ONNX Runtime library.
    #[arg(short, long, global = true, conflicts_with = "quiet")]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static VERBOSE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// A note for a person who asked for `--verbose`: what the command found or chose, on one line
/// on stderr.
pub fn info(message: &str) {
    if VERBOSE.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!("seastate: {}", seastate::text::one_line(message));
    }
}

/// A warning for a person, on one line on stderr (not with `--quiet`).
pub fn warn(message: &str) {
    if !QUIET.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!("seastate: warning: {}", seastate::text::one_line(message));
    }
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
    /// Bring your own vessel: import hydrodynamic data (Capytaine, WAMIT) into a vessel file,
    /// or show one.
    Vessel(vessel::Args),
    /// Say which ONNX Runtime library this installation uses and whether it and the built-in
    /// models load.
    Doctor(doctor::Args),
    /// Print a shell's completion script: `seastate completions bash > ~/.local/share/bash-completion/completions/seastate`.
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
    /// Write the man pages (seastate.1 and one per command) into a folder.
    Man {
        /// The folder (created if missing).
        #[arg(short, long)]
        output: PathBuf,
        /// Replace existing pages.
        #[arg(long)]
        force: bool,
    },
}

/// Parses the command line and runs the chosen subcommand.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    QUIET.store(cli.quiet, std::sync::atomic::Ordering::Relaxed);
    VERBOSE.store(cli.verbose, std::sync::atomic::Ordering::Relaxed);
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
        Command::Doctor(args) => doctor::run(&args),
        Command::Vessel(args) => vessel::run(&args),
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "seastate", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
        Command::Man { output, force } => man_pages(&output, force),
    }
}

/// seastate.1 and seastate-COMMAND.1 for every command, from the clap definitions.
fn man_pages(dir: &Path, force: bool) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let root = Cli::command();
    let mut pages = vec![("seastate".to_string(), root.clone())];
    for sub in root.get_subcommands() {
        let name = format!("seastate-{}", sub.get_name());
        pages.push((
            name.clone(),
            sub.clone().display_name(name.clone()).bin_name(name),
        ));
    }
    let mut files = Vec::new();
    for (name, cmd) in pages {
        let mut page = Vec::new();
        clap_mangen::Man::new(cmd).render(&mut page)?;
        files.push((dir.join(format!("{name}.1")), page));
    }
    seastate::output::write_files(&files, force)?;
    for (path, _) in &files {
        println!("{}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// A progress bar on stderr for `len` items of work; hidden when stderr is not a terminal.
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    if QUIET.load(std::sync::atomic::Ordering::Relaxed) {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// Worker threads: the `--jobs` given, else every core, and never more than `work` items
/// (`what` they are, for `--verbose`).
pub fn jobs(requested: Option<usize>, work: usize, what: &str) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = requested.unwrap_or(cores).clamp(1, work.max(1));
    info(&format!(
        "{work} {what} on {jobs} worker thread(s) ({cores} cores)"
    ));
    jobs
}

/// The model of `--model` (the built-in one without it), loaded once up front so that a bad
/// model or a missing runtime is one clear line before any work; its bytes and name go to the
/// other workers. With `--verbose`: which model, and which ONNX Runtime library.
pub fn load_model(
    path: Option<&Path>,
) -> anyhow::Result<(
    std::borrow::Cow<'static, [u8]>,
    String,
    seastate::annotate::onnx::OnnxModel,
)> {
    use seastate::annotate::onnx::{library_path, OnnxModel};
    let (bytes, name) = seastate::annotate::model::model_bytes(path)?;
    let model = OnnxModel::from_bytes(&bytes, &name, 1)?;
    if VERBOSE.load(std::sync::atomic::Ordering::Relaxed) {
        info(&format!(
            "model {name}: {} model, sha256 {}",
            model.card.kind, model.card.sha256
        ));
        if let Ok((lib, from)) = library_path() {
            info(&format!("ONNX Runtime {} ({from})", lib.display()));
        }
    }
    Ok((bytes, name, model))
}

/// Inputs with folders expanded into their *.mcap files (sorted).
pub fn expand(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("{}: cannot list", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|e| e == "mcap") && f.is_file())
                .collect();
            files.sort();
            if files.is_empty() {
                anyhow::bail!("{}: a folder without .mcap files", p.display());
            }
            info(&format!("{}: {} recordings", p.display(), files.len()));
            out.extend(files);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Where each input of a recording-to-recording stage goes: `output` itself for one input and
/// a `.mcap` output, else `output/<input's file name>` (the folder is created). Refused before
/// any work: an output that would replace an input, and two inputs with one file name
/// ([`seastate::output::check_targets`]).
pub fn targets(inputs: &[PathBuf], output: &Path) -> anyhow::Result<Vec<(PathBuf, PathBuf)>> {
    if output.as_os_str() == "-" {
        anyhow::bail!(
            "-o -: recordings are written to files, not to standard output; give a file or a folder"
        );
    }
    let is_file = output.extension().is_some_and(|e| e == "mcap");
    let work = if inputs.len() == 1 && is_file {
        vec![(inputs[0].clone(), output.to_path_buf())]
    } else if is_file {
        anyhow::bail!(
            "{}: {} inputs need an output folder, not a .mcap file",
            output.display(),
            inputs.len()
        );
    } else {
        if output.exists() && !output.is_dir() {
            anyhow::bail!(
                "{}: several inputs need an output folder, not a file",
                output.display()
            );
        }
        std::fs::create_dir_all(output).with_context(|| format!("{}: cannot create", output.display()))?;
        inputs
            .iter()
            .map(|i| {
                let name = i
                    .file_name()
                    .with_context(|| format!("{}: not a file name", i.display()))?;
                Ok((i.clone(), output.join(name)))
            })
            .collect::<anyhow::Result<_>>()?
    };
    seastate::output::check_targets(
        work.iter().map(|(i, _)| i.as_path()),
        work.iter().map(|(i, o)| (o.as_path(), i.as_path())),
    )?;
    Ok(work)
}

/// The IMU rig of `--rig` for a command that needs only the sensors' geometry (fuse,
/// simulate): `csad` (the lab's CSAD rig, built in, as for convert and export), or a rig file
/// (docs/convert.md), of which it takes the IMUs.
pub fn imu_rig(arg: &Path) -> anyhow::Result<seastate::simulate::imu::Rig> {
    use seastate::convert::rig::{csad_rig, RigFile};
    let name = arg.display();
    let file = if arg.as_os_str() == "csad" && !arg.exists() {
        csad_rig()
    } else {
        let text =
            std::fs::read_to_string(arg).with_context(|| format!("{name}: cannot read the rig file"))?;
        RigFile::from_json(&text).map_err(|e| anyhow::anyhow!("{name}: not a rig file: {e}"))?
    };
    if file.imus.is_empty() {
        anyhow::bail!("{name}: the rig names no IMUs");
    }
    file.validate().map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    file.imu_rig().map_err(|e| anyhow::anyhow!("{name}: {e}"))
}

/// The items of shard `spec` ("K/N": those at i with i mod N = K − 1, in the order given, as
/// `simulate --shard`), or all of them.
pub fn shard<T>(items: Vec<T>, shard: Shard) -> Vec<T> {
    items
        .into_iter()
        .enumerate()
        .filter(|(i, _)| shard.holds(*i))
        .map(|(_, x)| x)
        .collect()
}

/// `--shard K/N`, or the whole when it is not given.
pub fn parse_shard(spec: Option<&str>) -> anyhow::Result<Shard> {
    Ok(spec.map(Shard::parse).transpose()?.unwrap_or(Shard::ALL))
}

/// Says on stdout how one input of a batch went: `line` for a success, or with `--json` one
/// object, `{"input", ..fields}` or `{"input", "error"}`. (Failures' text goes to stderr with
/// the batch count, [`batch_exit`].)
pub fn tell<T>(
    input: &Path,
    r: &Result<T, String>,
    json: bool,
    line: impl FnOnce(&T),
    fields: impl FnOnce(&T) -> serde_json::Value,
) {
    match (r, json) {
        (Ok(s), false) => line(s),
        (Err(_), false) => {}
        (Ok(s), true) => {
            let mut object = serde_json::json!({ "input": input });
            if let (Some(o), serde_json::Value::Object(f)) = (object.as_object_mut(), fields(s)) {
                o.extend(f);
            }
            println!("{object}");
        }
        (Err(e), true) => println!("{}", serde_json::json!({ "input": input, "error": e })),
    }
}

/// Prints each failure and the batch count; exit code 1 when anything failed.
pub fn batch_exit(failed: &[String], total: usize, what: &str) -> std::process::ExitCode {
    for e in failed {
        eprintln!("seastate: error: {}", seastate::text::one_line(e));
    }
    if failed.is_empty() {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("seastate: {} of {total} {what} failed", failed.len());
        std::process::ExitCode::from(1)
    }
}

/// One input's result in a batch: the error on one line with its remedy, and whether it was
/// a full disk (`full`), which stops the batch.
pub fn batch_item<T, E: std::error::Error + 'static>(
    r: Result<T, E>,
    full: fn(&E) -> bool,
) -> (Result<T, String>, bool) {
    let stops = matches!(&r, Err(e) if full(e));
    (r.map_err(|e| remedy::describe(&e)), stops)
}

/// The line a batch ends with when a full disk stopped it: `left` of its `total` inputs (`what`)
/// were not started, and what to do about them (`redo`: the command, `done`: its participle).
pub fn tell_disk_full(left: usize, total: usize, what: &str, (redo, done): (&str, &str)) {
    eprintln!(
        "seastate: the disk is full: {left} of {total} {what} not {done}; free space and {redo} those (the finished outputs are kept)"
    );
}

/// Runs `work(model, k)` for every k in 0..`n` on `jobs` workers, each with its own ONNX Runtime
/// session: of `(first, bytes, name)`, `first` (loaded up front, so a bad model is one line
/// before any work) goes to one worker, the others load `bytes`. A worker whose model does not load reports it through
/// `load_failed` and leaves its items to the others; items no worker reached stay `None`.
/// An item whose work panics gets `panicked(k, message)` as its result and the worker goes on;
/// once a result `halts` the batch (a full disk), no new item is started.
pub fn with_models<T: Send>(
    n: usize,
    jobs: usize,
    (first, bytes, name): (seastate::annotate::onnx::OnnxModel, &[u8], &str),
    work: impl Fn(&mut seastate::annotate::onnx::OnnxModel, usize) -> T + Sync,
    panicked: impl Fn(usize, String) -> T + Sync,
    load_failed: impl Fn(&seastate::annotate::AnnotateError) + Sync,
    halts: impl Fn(&T) -> bool + Sync,
) -> Vec<Option<T>> {
    let spare = std::sync::Mutex::new(Some(first));
    seastate::batch::pool_until(
        n,
        jobs,
        || {
            let taken = spare.lock().unwrap_or_else(|p| p.into_inner()).take();
            match taken.map_or_else(
                || seastate::annotate::onnx::OnnxModel::from_bytes(bytes, name, 1),
                Ok,
            ) {
                Ok(m) => Some(m),
                Err(e) => {
                    load_failed(&e);
                    None
                }
            }
        },
        work,
        panicked,
        halts,
    )
}
