use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use seastate::annotate::model::model_bytes;
use seastate::annotate::onnx::OnnxModel;
use seastate::annotate::output::{annotate_file, AnnotateOptions, AnnotateSummary};
use seastate::recording::WriterOptions;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recordings with `/co/acceleration` (or IMUs, with --fuse).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output: a .mcap file for one input, else a folder (one file per input, same name).
    #[arg(short, long)]
    output: PathBuf,
    /// The ONNX model (exported by training/train.py); default: the built-in model
    /// (docs/model-card.md).
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Window stride [s].
    #[arg(long, default_value_t = 10.0)]
    stride: f64,
    /// Smoothing horizon [s] of `/sea_state/estimate_smoothed` (a DP system assumes 20 minutes).
    #[arg(long, default_value_t = 1200.0)]
    horizon: f64,
    /// Fuse the IMUs first when a recording has no /co/acceleration.
    #[arg(long)]
    fuse: bool,
    /// Windows per inference call.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

fn targets(a: &Args) -> anyhow::Result<Vec<(PathBuf, PathBuf)>> {
    if a.inputs.len() == 1 && a.output.extension().is_some_and(|e| e == "mcap") {
        return Ok(vec![(a.inputs[0].clone(), a.output.clone())]);
    }
    std::fs::create_dir_all(&a.output).with_context(|| format!("{}: cannot create", a.output.display()))?;
    a.inputs
        .iter()
        .map(|i| {
            let name = i
                .file_name()
                .with_context(|| format!("{}: not a file name", i.display()))?;
            Ok((i.clone(), a.output.join(name)))
        })
        .collect()
}

/// Annotates every input on all cores; prints truth against estimate; exit 1 if any failed.
pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    if !(a.stride > 0.0 && a.horizon > 0.0 && a.batch > 0) {
        bail!("--stride, --horizon and --batch must be positive");
    }
    let (bytes, name) = model_bytes(a.model.as_deref())?;
    // Load once up front so a bad model or a missing runtime is one clear line before any work.
    let first = OnnxModel::from_bytes(&bytes, &name, 1)?;
    let work = targets(a)?;
    for (i, o) in &work {
        if i.canonicalize()
            .ok()
            .is_some_and(|c| o.canonicalize().ok() == Some(c))
        {
            bail!(
                "{}: the output would replace the input; choose another output",
                o.display()
            );
        }
    }
    let opts = AnnotateOptions {
        stride_s: a.stride,
        horizon_s: a.horizon,
        batch: a.batch,
        fuse: a.fuse,
        writer: WriterOptions::stage("annotate").force(a.force),
    };
    let jobs = super::jobs(a.jobs, work.len());
    let bar = super::progress(work.len() as u64, "annotate");
    if work.len() < 2 {
        bar.finish_and_clear();
    }
    let results = super::with_models(
        work.len(),
        jobs,
        first,
        (&bytes, &name),
        |model, k| {
            let (input, output) = &work[k];
            let r = annotate_file(input, output, model, &opts).map_err(|e| e.to_string());
            if let Ok(s) = &r {
                bar.suspend(|| report(input, s));
            }
            bar.inc(1);
            r
        },
        |k, p| {
            bar.inc(1);
            Err(format!("{}: internal error: {p}", work[k].0.display()))
        },
        |e| bar.suspend(|| eprintln!("seastate: error: {e}")),
    );
    bar.finish_and_clear();
    let failed: Vec<String> = results
        .into_iter()
        .enumerate()
        .filter_map(|(k, r)| match r {
            Some(Ok(_)) => None,
            Some(Err(e)) => Some(e),
            None => Some(format!("{}: not annotated", work[k].0.display())),
        })
        .collect();
    Ok(super::batch_exit(&failed, work.len(), "files"))
}

/// One line per file: the last smoothed estimate against the label.
fn report(input: &Path, s: &AnnotateSummary) {
    let last = s.smoothed.last().expect("at least one window");
    let truth = s.truth.as_ref().map_or_else(
        || "no label".to_string(),
        |t| {
            format!(
                "truth Hs {:.4} m, Tp {:.3} s, sector {} ({:.0}°)",
                t.hs, t.tp, t.sector, t.direction_deg
            )
        },
    );
    println!(
        "{} -> {}: {} windows; estimate Hs {:.4} m, Tp {:.3} s, sector {}{}; {truth}",
        input.display(),
        s.output.display(),
        s.estimates.len(),
        last.hs,
        last.tp,
        last.sector,
        last.direction_deg
            .map_or_else(String::new, |d| format!(" ({d:.0}°)")),
    );
}
