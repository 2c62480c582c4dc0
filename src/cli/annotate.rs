use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use seastate::annotate::output::{
    annotate_file, AnnotateFileError, AnnotateOptions, AnnotateSummary, DEFAULT_BATCH, DEFAULT_HORIZON_S,
    DEFAULT_STRIDE_S,
};
use seastate::recording::WriterOptions;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recordings with `/co/acceleration` (or IMUs, with --fuse), or folders of them.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output: a .mcap file for one input, else a folder (one file per input, same name).
    #[arg(short, long)]
    output: PathBuf,
    /// The model: a built-in one by name (default: irregular seas; regular: regular waves), or an
    /// ONNX file exported by training/train.py (docs/model-card.md).
    #[arg(long, value_name = "NAME|FILE")]
    model: Option<PathBuf>,
    /// Window stride [s].
    #[arg(long, default_value_t = DEFAULT_STRIDE_S)]
    stride: f64,
    /// Smoothing horizon [s] of `/sea_state/estimate_smoothed` (a DP system assumes 20 minutes).
    #[arg(long, default_value_t = DEFAULT_HORIZON_S)]
    horizon: f64,
    /// Fuse the IMUs first when a recording has no /co/acceleration.
    #[arg(long)]
    fuse: bool,
    /// Windows per inference call.
    #[arg(long, default_value_t = DEFAULT_BATCH)]
    batch: usize,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
    /// One JSON object per input on stdout (input, output, windows, the flags counted, the last
    /// smoothed estimate with its intervals, the label, warnings; or the error), for scripts.
    #[arg(long)]
    json: bool,
    /// Work on shard K of N only: the inputs at i with i mod N = K − 1, in the order given
    /// (a Slurm array task, a Kubernetes indexed job), as `simulate --shard`.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

/// Annotates every input on all cores; prints truth against estimate; exit 1 if any failed.
pub fn run(a: &Args) -> anyhow::Result<ExitCode> {
    if !(a.stride > 0.0 && a.horizon > 0.0 && a.batch > 0) {
        bail!("--stride, --horizon and --batch must be positive");
    }
    let work = super::shard(
        super::targets(&super::expand(&a.inputs)?, &a.output)?,
        super::parse_shard(a.shard.as_deref())?,
    );
    let (bytes, name, first) = super::load_model(a.model.as_deref())?;
    let kind = first.card.kind.clone();
    let opts = AnnotateOptions {
        stride_s: a.stride,
        horizon_s: a.horizon,
        batch: a.batch,
        fuse_in_memory_samples: None,
        fuse: a.fuse,
        writer: WriterOptions::stage("annotate").force(a.force),
    };
    let jobs = super::jobs(a.jobs, work.len(), "recordings");
    let bar = super::progress(work.len() as u64, "annotate");
    if work.len() < 2 {
        bar.finish_and_clear();
    }
    let results = super::with_models(
        work.len(),
        jobs,
        (first, &bytes, &name),
        |model, k| {
            let (input, output) = &work[k];
            let (r, full) = super::batch_item(
                annotate_file(input, output, model, &opts),
                AnnotateFileError::exhausts_storage,
            );
            bar.suspend(|| super::tell(input, &r, a.json, |s| report(input, s, &kind), json_fields));
            bar.inc(1);
            (r, full)
        },
        |k, p| {
            bar.inc(1);
            (
                Err(format!("{}: internal error: {p}", work[k].0.display())),
                false,
            )
        },
        |e| bar.suspend(|| eprintln!("seastate: error: {e}")),
        // A full disk stops the batch: every later output would fail the same way.
        |(_, full)| *full,
    );
    bar.finish_and_clear();
    let disk_full = results.iter().flatten().any(|(_, full)| *full);
    let left = results.iter().filter(|r| r.is_none()).count();
    let failed: Vec<String> = results
        .into_iter()
        .enumerate()
        .filter_map(|(k, r)| match r {
            Some((Ok(_), _)) => None,
            Some((Err(e), _)) => Some(e),
            // Not started: the disk filled up, or no worker could load the model.
            None if disk_full => None,
            None => Some(format!("{}: not annotated", work[k].0.display())),
        })
        .collect();
    if disk_full && left > 0 {
        super::tell_disk_full(left, work.len(), "recordings", ("annotate", "annotated"));
    }
    Ok(super::batch_exit(&failed, work.len(), "files"))
}

/// " (90 %: lo–hi)" of an estimate with a standard deviation of its log.
fn interval(x: f64, log_std: Option<f64>, digits: usize) -> String {
    log_std.map_or_else(String::new, |s| {
        let [lo, hi] = seastate::annotate::interval_90(x, s);
        format!(" (90 %: {lo:.digits$}–{hi:.digits$})")
    })
}

/// "; N windows outside the model's domain (flag count, ...)", with a hint when the windows
/// look regular to an irregular-sea model; empty when every window is inside (or the model
/// describes no domain).
fn domain_note(s: &AnnotateSummary, kind: &str) -> String {
    if !s.has_domain {
        return "; the model describes no domain (no window checked)".into();
    }
    let flagged = s.flagged();
    if flagged == 0 {
        return "; every window in the model's domain".into();
    }
    let counts = s.flag_counts();
    let list: Vec<String> = counts.iter().map(|(f, n)| format!("{f} {n}")).collect();
    let hint = if kind != "regular"
        && counts
            .iter()
            .any(|(f, _)| *f == seastate::annotate::Flag::LooksRegular)
    {
        "; it looks like a regular wave: try --model regular"
    } else {
        ""
    };
    format!(
        "; {flagged} of {} windows outside the model's domain ({}){hint}",
        s.estimates.len(),
        list.join(", ")
    )
}

/// A success's fields for `--json` ([`super::tell`] adds the input).
fn json_fields(s: &AnnotateSummary) -> serde_json::Value {
    let flags: std::collections::BTreeMap<String, usize> = s
        .flag_counts()
        .into_iter()
        .map(|(f, n)| (f.code().to_string(), n))
        .collect();
    serde_json::json!({
        "output": s.output,
        "windows": s.estimates.len(),
        "flagged": s.flagged(),
        "flags": flags,
        "smoothed": s.smoothed.last(),
        "truth": s.truth,
        "warnings": s.warnings,
    })
}

/// One line per file: the last smoothed estimate against the label.
fn report(input: &Path, s: &AnnotateSummary, kind: &str) {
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
        "{} -> {}: {} windows; estimate Hs {:.4} m{}, Tp {:.3} s{}, sector {}{}; {truth}{}",
        input.display(),
        s.output.display(),
        s.estimates.len(),
        last.hs,
        interval(last.hs, last.hs_log_std, 4),
        last.tp,
        interval(last.tp, last.tp_log_std, 3),
        last.sector,
        last.direction_deg
            .map_or_else(String::new, |d| format!(" ({d:.0}°)")),
        domain_note(s, kind),
    );
    for w in &s.warnings {
        super::warn(w);
    }
}
